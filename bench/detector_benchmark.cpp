// Latency of the cone detector at the detector input (800x320), 2 threads: the shipped model
// when it is there, otherwise a randomly initialised network of the same preset (the cost of
// a forward pass does not depend on the weights). Reports the network's GFLOP so that the
// distance to the machine's peak is visible.
//   build/bench/detector_benchmark [--benchmark_repetitions=5]
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "conesight/detect/detector.h"
#include "conesight/train/detector_training.h"

namespace {

namespace fs = std::filesystem;
using conesight::detect::Detector;

// A preset, "compact_four_heads": compact with a fourth head at stride 4 (the training
// configuration's network.num_heads: 4; only the anchors' count changes the cost), or
// "compact_neck3": compact with three neck convolutions per head (network.neck_convs: 3).
conesight::detect::NetworkConfig network_for(const std::string& name) {
  if (name == "compact_neck3") {
    conesight::detect::NetworkConfig c = conesight::detect::compact_network();
    c.neck_convs = 3;
    return c;
  }
  if (name != "compact_four_heads") return conesight::detect::network_preset(name);
  conesight::detect::NetworkConfig c = conesight::detect::compact_network();
  c.num_heads = 4;
  std::vector<conesight::detect::BoxSize> finer;
  for (int i = 0; i < c.anchors_per_head; ++i) {
    finer.push_back({c.anchors[i].width / 2, c.anchors[i].height / 2});
  }
  c.anchors.insert(c.anchors.begin(), finer.begin(), finer.end());
  return c;
}

fs::path model_for(const std::string& preset) {
  const char* src = std::getenv("CONESIGHT_SOURCE_DIR");
  const fs::path shipped =
      fs::path(src ? src : CONESIGHT_SOURCE_DIR) / "models/detector" / (preset + ".pt");
  if (preset == "compact" && fs::exists(shipped)) return shipped;
  const fs::path tmp = fs::temp_directory_path() / ("conesight_bench_" + preset + ".pt");
  conesight::train::write_untrained_model(network_for(preset), 1, tmp);
  return tmp;
}

cv::Mat test_image(int w, int h) {
  cv::Mat im(h, w, CV_8UC3);
  cv::randu(im, 0, 255);
  cv::GaussianBlur(im, im, cv::Size(0, 0), 3);
  return im;
}

void BM_Detector(benchmark::State& state, const std::string& preset, const std::string& backend,
                 int threads = 2, double near_pass = 0) {
  torch::set_num_threads(threads);
  fs::path model = model_for(preset);
  if (backend == "opencv-dnn") {
    const fs::path stem = fs::temp_directory_path() / ("conesight_bench_dnn_" + preset);
    conesight::detect::export_darknet(model, stem);
    model = stem.string() + ".cfg";
  } else if (backend == "opencv-dnn-onnx") {
    const fs::path stem = fs::temp_directory_path() / ("conesight_bench_onnx_" + preset);
    conesight::detect::export_onnx(model, stem);
    model = stem.string() + ".onnx";
  }
  conesight::detect::DetectorOptions options;
  options.near_pass_scale = near_pass;
  options.near_pass_min_image_height_px = 0;  // 800x320 frames: the gate would skip it
  Detector det = Detector::load(model, options);
  const int batch = static_cast<int>(state.range(0));
  std::vector<cv::Mat> images(batch, test_image(800, 320));
  for (int i = 0; i < 3; ++i) benchmark::DoNotOptimize(det.detect(images));  // warm-up
  for (auto _ : state) benchmark::DoNotOptimize(det.detect(images));
  state.counters["GFLOP_per_image"] = det.network().gflops(800, 320);
  state.counters["images"] = batch;
  state.counters["threads"] = threads;
  state.counters["near_pass_scale"] = near_pass;
}

BENCHMARK_CAPTURE(BM_Detector, compact_libtorch, std::string("compact"), std::string("libtorch"))
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Detector, compact_opencv_dnn, std::string("compact"),
                  std::string("opencv-dnn"))
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Detector, compact_opencv_dnn_onnx, std::string("compact"),
                  std::string("opencv-dnn-onnx"))
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// With the near pass at half size (DetectorOptions::near_pass_scale): its extra cost.
BENCHMARK_CAPTURE(BM_Detector, compact_libtorch_near_pass, std::string("compact"),
                  std::string("libtorch"), 2, 0.5)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// One thread, as the pipeline runs it beside the disparity (docs/detector.md).
BENCHMARK_CAPTURE(BM_Detector, compact_libtorch_1_thread, std::string("compact"),
                  std::string("libtorch"), 1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Detector, compact_four_heads_libtorch, std::string("compact_four_heads"),
                  std::string("libtorch"))
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Detector, compact_neck3_libtorch, std::string("compact_neck3"),
                  std::string("libtorch"))
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Detector, tiny_libtorch, std::string("tiny"), std::string("libtorch"))
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
