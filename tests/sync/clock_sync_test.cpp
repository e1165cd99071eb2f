// Scope: sync — mono clock translation against the simulator's timing model (drift, USB
// jitter, drops, a clock step), re-stamping to the trigger and the 15 ms drop rule.
#include "conesight/sync/clock_sync.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "conesight/sim/camera_clock.h"

namespace conesight::sync {
namespace {

std::vector<core::TimeNs> stereo_stamps(const std::vector<sim::FrameTiming>& t) {
  std::vector<core::TimeNs> s;
  for (const auto& f : t) s.push_back(f.stereo_stamp_ns);
  return s;
}

TEST(ClockSync, RestampedMonoStampsAreWithinAMicrosecondOfTheTruth) {
  sim::ClockOptions o;  // the simulator's defaults: 35 ppm drift, 6 ms + 3 ms exp. jitter
  const auto timing = sim::simulate_timing(o, 2000, 17);
  const auto stereo = stereo_stamps(timing);
  MonoClockTranslator tr;
  int checked = 0, dropped = 0;
  double worst_us = 0;
  for (const auto& f : timing) {
    if (!f.mono_delivered) continue;
    tr.add(f.mono_camera_stamp_ns, f.mono_host_receive_ns);
    const auto t = tr.translate(f.mono_camera_stamp_ns);
    if (!t || f.index < 40) continue;  // warm-up: 2 s
    const Restamp r = restamp(*t, stereo);
    if (!r.kept) {
      ++dropped;
      continue;
    }
    EXPECT_EQ(r.stamp_ns, f.stereo_stamp_ns) << "frame " << f.index;
    worst_us = std::max(worst_us, std::abs(double(r.stamp_ns - f.exposure_true_ns)) / 1e3);
    ++checked;
  }
  EXPECT_GT(checked, 1800);
  EXPECT_EQ(dropped, 0);
  // The paper's claim: sub-microsecond. PTP jitter is 0.2 us rms in the simulator.
  EXPECT_LT(worst_us, 1.0);
  EXPECT_NEAR(tr.drift_ppm(), o.mono_drift_ppm, 2.0);
}

TEST(ClockSync, TranslationFollowsTheLowerEnvelopeNotTheMean) {
  sim::ClockOptions o;
  o.mono_drop_probability = 0;
  const auto timing = sim::simulate_timing(o, 600, 5);
  MonoClockTranslator tr;
  for (const auto& f : timing) tr.add(f.mono_camera_stamp_ns, f.mono_host_receive_ns);
  // Translated = exposure + the constant minimum delay (readout + latency); the jitter
  // (3 ms mean) must not show: spread of (translated - exposure) well under 0.5 ms.
  double lo = 1e18, hi = -1e18;
  for (std::size_t i = 300; i < timing.size(); ++i) {
    const double d =
        double(*tr.translate(timing[i].mono_camera_stamp_ns) - timing[i].exposure_true_ns);
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  EXPECT_LT(hi - lo, 0.5e6);
  const double min_delay_ms = o.mono_readout_ms + o.transfer_latency_ms;
  EXPECT_NEAR(lo / 1e6, min_delay_ms, 0.5);
}

TEST(ClockSync, AClockStepRestartsTheFit) {
  sim::ClockOptions o;
  o.mono_drop_probability = 0;
  auto timing = sim::simulate_timing(o, 400, 9);
  for (std::size_t i = 200; i < timing.size(); ++i) timing[i].mono_camera_stamp_ns += 5'000'000'000;
  const auto stereo = stereo_stamps(timing);
  MonoClockTranslator tr;
  int wrong = 0;
  for (const auto& f : timing) {
    tr.add(f.mono_camera_stamp_ns, f.mono_host_receive_ns);
    const auto t = tr.translate(f.mono_camera_stamp_ns);
    if (!t || f.index < 40 || (f.index >= 200 && f.index < 240)) continue;
    const Restamp r = restamp(*t, stereo);
    wrong += !r.kept || r.stamp_ns != f.stereo_stamp_ns;
  }
  EXPECT_EQ(tr.steps_detected(), 1);
  EXPECT_EQ(wrong, 0);
}

TEST(ClockSync, RestampDropRule) {
  const std::vector<core::TimeNs> stereo = {0, 50'000'000, 100'000'000};
  Restamp r = restamp(64'000'000, stereo);  // 14 ms from 50 ms: kept
  EXPECT_TRUE(r.kept);
  EXPECT_EQ(r.stamp_ns, 50'000'000);
  EXPECT_EQ(r.shift_ns, -14'000'000);
  r = restamp(66'000'000, stereo);  // 16 ms from 50, 34 from 100: dropped
  EXPECT_FALSE(r.kept);
  r = restamp(130'000'000, stereo);  // 30 ms past the last
  EXPECT_FALSE(r.kept);
  EXPECT_FALSE(restamp(5, {}).kept);
  ClockSyncOptions bad;
  bad.window = 1;
  EXPECT_THROW(MonoClockTranslator{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace conesight::sync
