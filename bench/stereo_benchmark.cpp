// Cost of the stereo pipeline (paper V-D) on a rendered frame of the default rig: SGM disparity
// of the full 800x320 pair, per-cone clustering with and without the sub-pixel refinement, and
// the road's tilt (SGM's plane alone, and with the direct photometric fit).
// Run: ./build/bench/stereo_benchmark
#include <benchmark/benchmark.h>

#include "conesight/sim/simulator.h"
#include "conesight/stereo/cone_cluster.h"
#include "conesight/stereo/disparity.h"
#include "conesight/stereo/ground_plane.h"

namespace {

using namespace conesight;

struct Fixture {
  std::unique_ptr<sim::Simulator> sim;
  sim::SimFrame frame;
  const sim::CameraFrame* left = nullptr;
  const sim::CameraFrame* right = nullptr;
  cv::Mat disparity;
};

// One rendered frame of a simulated lap and its SGM disparity.
Fixture make_fixture(std::uint64_t seed, int frame, double start_speed) {
  Fixture x;
  sim::SimulatorOptions o;
  o.seed = seed;
  o.frames = 20;
  if (start_speed > 0) o.drive.start_speed = start_speed;
  x.sim = std::make_unique<sim::Simulator>(core::default_rig(), o);
  x.frame = x.sim->frame(frame);
  for (const auto& c : x.frame.cameras) {
    if (c.camera == "stereo_left") x.left = &c;
    if (c.camera == "stereo_right") x.right = &c;
  }
  x.disparity = *stereo::DisparityEstimator().compute(x.left->image, x.right->image);
  return x;
}

const Fixture& fixture() {
  static const Fixture f = make_fixture(3, 10, 10);
  return f;
}

void BM_DisparitySgbm3Way800x320(benchmark::State& state) {
  const Fixture& f = fixture();
  const stereo::DisparityEstimator sgm;
  for (auto _ : state) benchmark::DoNotOptimize(sgm.compute(f.left->image, f.right->image));
}
BENCHMARK(BM_DisparitySgbm3Way800x320)->Unit(benchmark::kMillisecond)->UseRealTime();

void cluster(benchmark::State& state, bool refine) {
  const Fixture& f = fixture();
  const stereo::StereoRectifier rect(f.sim->rig());
  stereo::ClusterOptions o;
  o.refine_disparity = refine;
  const stereo::ConeClusterLocalizer loc(rect.rectified_camera(), rect.baseline_m(),
                                         rect.T_vehicle_rectified(), o);
  const auto& cones = f.left->labels.cones;
  // Once per frame, as the pipeline does (BM_ExposureReferencePerFrame times it).
  const double exposure = loc.exposure_reference(f.left->image);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& l = cones[i++ % cones.size()];
    benchmark::DoNotOptimize(loc.localize(f.left->image, f.right->image, f.disparity, l.box,
                                          l.cone_class, {}, exposure));
  }
  state.counters["cones_in_frame"] = static_cast<double>(cones.size());
}
void BM_ClusterPerCone(benchmark::State& s) { cluster(s, false); }
void BM_ClusterPerConeRefined(benchmark::State& s) { cluster(s, true); }
BENCHMARK(BM_ClusterPerCone)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ClusterPerConeRefined)->Unit(benchmark::kMicrosecond);

void BM_ExposureReferencePerFrame(benchmark::State& state) {
  const Fixture& f = fixture();
  const stereo::StereoRectifier rect(f.sim->rig());
  const stereo::ConeClusterLocalizer loc(rect.rectified_camera(), rect.baseline_m(),
                                         rect.T_vehicle_rectified());
  for (auto _ : state) benchmark::DoNotOptimize(loc.exposure_reference(f.left->image));
}
BENCHMARK(BM_ExposureReferencePerFrame)->Unit(benchmark::kMicrosecond);

// The road's tilt needs a textured road (the direct fit refuses a smooth one): seed 5's.
const Fixture& textured_fixture() {
  static const Fixture f = make_fixture(5, 12, 0);
  return f;
}

// 0: SGM's plane; 1: SGM's plane, then the direct fit from it; 2: the direct fit alone from the
// body's true tilt (as the pipeline runs it, from the tilt tracked so far).
void ground(benchmark::State& state, int mode) {
  const Fixture& f = textured_fixture();
  const stereo::StereoRectifier rect(f.sim->rig());
  const stereo::GroundPlaneEstimator est(rect.rectified_camera(), rect.baseline_m(),
                                         rect.T_vehicle_rectified());
  std::vector<core::Box> boxes;
  for (const auto& l : f.left->labels.cones) boxes.push_back(l.box);
  const core::Vec3 rpy = core::rpy_from_rotation(f.frame.vehicle.T_world_vehicle.linear());
  const core::Vec2 tracked(rpy(1), rpy(0));
  bool refined = false;
  for (auto _ : state) {
    const auto g = mode == 0   ? est.estimate(f.disparity, boxes)
                   : mode == 1 ? est.estimate(f.left->image, f.right->image, f.disparity, boxes)
                               : est.refine(f.left->image, f.right->image, tracked, boxes);
    refined = g.ok() && g->refined;
    benchmark::DoNotOptimize(g);
  }
  state.counters["refined"] = refined ? 1 : 0;
}
void BM_GroundPlaneFromDisparity(benchmark::State& s) { ground(s, 0); }
void BM_GroundPlaneFromDisparityRefined(benchmark::State& s) { ground(s, 1); }
void BM_GroundPlaneDirectFit(benchmark::State& s) { ground(s, 2); }
BENCHMARK(BM_GroundPlaneFromDisparity)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GroundPlaneFromDisparityRefined)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GroundPlaneDirectFit)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
