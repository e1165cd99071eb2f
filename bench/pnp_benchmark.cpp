// Per-cone cost of monocular PnP (paper V-C): a clean fit, and a fit with one gross outlier
// that triggers the 7 leave-one-out retries; and the per-frame ground fit of 16 cones.
// Run: ./build/bench/pnp_benchmark
#include <benchmark/benchmark.h>

#include "conesight/core/rig.h"
#include "conesight/mono/ground_fit.h"
#include "conesight/mono/pnp.h"

namespace {

using namespace conesight;

mono::ConeObservation observe(const core::CameraModel& cam, const core::Transform& T, double x,
                              double y) {
  const core::Vec3 p(x, y, 0);
  core::Vec3 away = p - T.translation();
  away.z() = 0;
  away.normalize();
  const core::Vec3 right = away.cross(core::Vec3::UnitZ());
  mono::ConeObservation obs;
  const auto model = core::cone_keypoints(obs.cone_class);
  for (int i = 0; i < core::kNumKeypoints; ++i)
    obs.keypoints[i] =
        *cam.project(T.inverse() * (p + right * model[i].x() + core::Vec3::UnitZ() * model[i].z()));
  return obs;
}

void run(benchmark::State& state, bool outlier, mono::PnpSolver solver) {
  const core::Rig rig = core::default_rig();
  const auto cam = rig.camera("mono").model();
  const auto T = rig.camera("mono").T_vehicle_camera;
  mono::PnpOptions o;
  o.solver = solver;
  const mono::PnpLocalizer pnp(cam, T, o);
  auto obs = observe(cam, T, 8.0, 1.2);
  for (auto& k : obs.keypoints) k += core::Vec2(0.3, -0.2);
  obs.keypoints[1] += core::Vec2(0.5, 0.4);
  if (outlier) obs.keypoints[4] += core::Vec2(15, 10);
  for (auto _ : state) benchmark::DoNotOptimize(pnp.localize(obs));
}

void BM_PnpIppe(benchmark::State& s) { run(s, false, mono::PnpSolver::kIppe); }
void BM_PnpIppeWithRetries(benchmark::State& s) { run(s, true, mono::PnpSolver::kIppe); }
void BM_PnpSqpnp(benchmark::State& s) { run(s, false, mono::PnpSolver::kSqpnp); }
void BM_PnpIterative(benchmark::State& s) { run(s, false, mono::PnpSolver::kIterative); }
// One frame: 16 cones 4-25 m ahead on both sides, keypoints off by a few tenths of a pixel.
void BM_GroundFit16Cones(benchmark::State& state) {
  const core::Rig rig = core::default_rig();
  const auto cam = rig.camera("mono").model();
  const auto T = rig.camera("mono").T_vehicle_camera;
  const mono::PnpLocalizer pnp(cam, T);
  const mono::GroundFitter fitter(cam, T);
  std::vector<mono::ConeObservation> obs;
  std::vector<mono::ConeEstimate> est;
  int n = 0;
  for (double x = 4; x < 26; x += 2.8)
    for (double y : {-1.7, 1.7}) {
      auto o = observe(cam, T, x, y + 0.05 * x);
      for (auto& k : o.keypoints) k += core::Vec2(0.3 * ((n * 7) % 5 - 2), 0.2 * ((n * 3) % 5 - 2));
      ++n;
      obs.push_back(o);
      est.push_back(*pnp.localize(o));
    }
  for (auto _ : state) benchmark::DoNotOptimize(fitter.fit(obs, est));
  state.counters["cones"] = static_cast<double>(obs.size());
}

BENCHMARK(BM_PnpIppe)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_GroundFit16Cones)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PnpIppeWithRetries)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PnpSqpnp)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PnpIterative)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
