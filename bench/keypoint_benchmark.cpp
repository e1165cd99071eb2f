// Latency of the keypoint network for one frame: 20 cones (the paper's load) cut from a
// 1600x640 mono image, resized and run as one batch, soft-argmax and mapping back included;
// 2 threads. The shipped model when it is there, otherwise an untrained network of the preset
// (the cost does not depend on the weights). The second argument: how many of the boxes are
// wider than tall (a lying cone's), each of which also runs turned (KeypointOptions).
//   build/bench/keypoint_benchmark [--benchmark_repetitions=5]
#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/imgproc.hpp>

#include "conesight/keypoints/keypoint_detector.h"

namespace {

namespace fs = std::filesystem;
using conesight::keypoints::KeypointDetector;

fs::path model_for(const std::string& preset) {
  const fs::path shipped = fs::path(CONESIGHT_SOURCE_DIR) / "models/keypoints/keypoints.pt";
  if (preset == "compact" && fs::exists(shipped)) return shipped;
  const fs::path tmp = fs::temp_directory_path() / ("conesight_bench_kp_" + preset + ".pt");
  conesight::keypoints::write_untrained_keypoint_model(
      conesight::keypoints::keypoint_network_preset(preset), 1, tmp);
  return tmp;
}

void BM_Keypoints(benchmark::State& state, const std::string& preset) {
  conesight::keypoints::KeypointOptions o;
  o.threads = 2;
  const KeypointDetector det = KeypointDetector::load(model_for(preset), o);
  cv::Mat image(640, 1600, CV_8UC3);
  cv::randu(image, 0, 255);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 2);
  // Cones from 15 to 200 px tall across the image, as on a track.
  std::vector<conesight::core::Box> boxes;
  const int n = static_cast<int>(state.range(0)), wide = static_cast<int>(state.range(1));
  for (int i = 0; i < n; ++i) {
    const double h = 15 + 185.0 * i / std::max(1, n - 1), w = (i < wide ? 1.5 : 0.7) * h;
    const double x = 40 + (1500.0 - w) * i / std::max(1, n - 1), y = 620 - h - 60 * (i % 3);
    boxes.push_back({x, y, x + w, y + h});
  }
  for (int i = 0; i < 3; ++i) benchmark::DoNotOptimize(det.detect(image, boxes));
  for (auto _ : state) benchmark::DoNotOptimize(det.detect(image, boxes));
  state.counters["MFLOP_per_crop"] = det.config().mflops();
  state.counters["crops"] = n;
  state.counters["wide"] = wide;
}

BENCHMARK_CAPTURE(BM_Keypoints, compact, std::string("compact"))
    ->Args({20, 0})
    ->Args({1, 0})
    ->Args({20, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Keypoints, rektnet, std::string("rektnet"))
    ->Args({20, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
