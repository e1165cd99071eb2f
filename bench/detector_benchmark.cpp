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

// The NMS alone on N candidate boxes (the network's boxes above the score threshold: a few per
// cone, as the anchors and cells that fire on one cone give), hard against soft
// (DetectorOptions::soft_nms_sigma), both with the weighted NMS's fusion. The pipeline's
// threshold of 0.5 leaves about 100; eval detector's 0.01 some thousands.
void BM_Nms(benchmark::State& state, double soft_sigma) {
  const int n = static_cast<int>(state.range(0));
  cv::RNG rng(3);
  std::vector<conesight::detect::Detection> boxes;
  while (static_cast<int>(boxes.size()) < n) {
    const double x = rng.uniform(0.0, 780.0), y = rng.uniform(40.0, 200.0);
    const double h = rng.uniform(8.0, 60.0), w = 0.8 * h;
    for (int k = 0; k < 4 && static_cast<int>(boxes.size()) < n; ++k) {
      const double dx = rng.gaussian(0.1 * w), dy = rng.gaussian(0.1 * h);
      boxes.push_back({conesight::core::ConeClass::kBlue,
                       {x + dx, y + dy, x + dx + w, y + dy + h},
                       rng.uniform(0.01, 1.0)});
    }
  }
  conesight::detect::DetectorOptions options;
  options.soft_nms_sigma = soft_sigma;
  options.score_threshold = 0.01;
  const conesight::detect::NmsOptions nms = options.nms();
  for (auto _ : state) benchmark::DoNotOptimize(conesight::detect::non_max_suppression(boxes, nms));
  state.counters["boxes"] = n;
}
BENCHMARK_CAPTURE(BM_Nms, hard, 0.0)->Arg(100)->Arg(2000)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Nms, soft, 0.1)->Arg(100)->Arg(2000)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
