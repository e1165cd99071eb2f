// Scope: eval depth — binning and the non-dimensional constant on known numbers, and the
// oracle evaluation end to end on a small simulated recording, against tolerances from the
// requirements and from the keypoint-noise physics.
#include "conesight/eval/depth_eval.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "conesight/sim/simulator.h"
#include "support/scratch.h"

namespace conesight::eval {
namespace {

TEST(DepthEval, BinsAndSlopeOnKnownNumbers) {
  std::vector<ConeError> cones;
  for (double d : {1.0, 1.5, 3.0, 3.5, 3.9, 9.0}) cones.push_back({0, 0, d, 0.1 * d, 0, false});
  const auto bins = bin_errors(cones, 2.0, 10.0);
  ASSERT_EQ(bins.size(), 3u);
  EXPECT_EQ(bins[0].n, 2);
  EXPECT_DOUBLE_EQ(bins[0].lo, 0.0);
  EXPECT_NEAR(bins[0].mean_abs_error_m, 0.125, 1e-12);
  EXPECT_NEAR(bins[0].max_abs_error_m, 0.15, 1e-12);
  EXPECT_NEAR(bins[0].std_error_m, 0.025, 1e-12);
  EXPECT_EQ(bins[1].n, 3);
  EXPECT_DOUBLE_EQ(bins[2].lo, 8.0);
  // Max error exactly k * bin centre gives back k.
  std::vector<DistanceBin> exact;
  for (int b = 0; b < 5; ++b) exact.push_back({2.0 * b, 2.0 * b + 2, 5, 0, 0, 0.07 * (2 * b + 1)});
  EXPECT_NEAR(max_error_slope(exact, 10.0), 0.07, 1e-12);
  EXPECT_NEAR(max_error_slope(exact, 6.0), 0.07, 1e-12);
  exact[1].n = 1;  // too few samples: ignored
  exact[1].max_abs_error_m = 100;
  EXPECT_NEAR(max_error_slope(exact, 10.0), 0.07, 1e-12);
}

class OracleEval : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // The writer creates it, in this process's scratch space (removed at exit).
    dir_ = testing::scratch_file("depth_eval_recording");
    std::filesystem::remove_all(dir_);
    sim::SimulatorOptions o;
    o.seed = 4242;  // a seed no default run uses
    o.frames = 10;
    o.drive.start_speed = 6.0;
    const sim::Simulator simulator(core::default_rig(), o);
    io::RecordingMetadata meta;
    meta.seed = o.seed;
    io::RecordingWriter writer(dir_, simulator.rig(), meta);
    for (int i = 0; i < o.frames; ++i) writer.write(simulator.frame(i));
    writer.close();
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }

  static double mean_error(const PipelineReport& r, double lo, double hi, bool outliers = false) {
    double s = 0;
    int n = 0;
    for (const auto& c : r.cones)
      if (c.distance_m >= lo && c.distance_m < hi && (!outliers || c.outlier)) {
        s += c.error_m;
        ++n;
      }
    return n ? s / n : -1.0;
  }

  static std::filesystem::path dir_;
};
std::filesystem::path OracleEval::dir_;

TEST_F(OracleEval, ExactKeypointsGiveCentimetreMonoErrors) {
  const io::RecordingReader rec(dir_);
  DepthEvalOptions o;
  o.keypoint_noise_px = 0;
  o.outlier_fraction = 0;
  o.box_jitter = 0;
  o.max_distance_m = 20;
  // Exact keypoints are told as such (sigma 0.05 px), or the ground fit's tilt prior, weighed
  // against 1 px of assumed noise, would pull the plane by a few percent of the body's pitch.
  o.pnp.keypoint_sigma_px = 0.05;
  const DepthEvalReport r = evaluate_depth_oracle(rec, o);
  ASSERT_GT(r.mono.cones.size(), 20u);
  EXPECT_EQ(r.mono.failed, 0);
  EXPECT_GT(r.ground_fits, 0);
  // Labels are the exact silhouette points and PnP models them (the silhouette seen from the
  // camera), so each cone on its own and all of them on the fitted ground are found to the
  // centimetre, and the ground's tilt to a few hundredths of a degree.
  ASSERT_EQ(r.mono_without_ground_fit.cones.size(), r.mono.cones.size());
  for (const auto& c : r.mono_without_ground_fit.cones)
    EXPECT_LT(c.error_m, 0.03) << c.distance_m << " m, without the ground fit";
  for (const auto& c : r.mono.cones) EXPECT_LT(c.error_m, 0.03) << c.distance_m << " m";
  for (const auto& g : r.ground_fit_frames) {
    EXPECT_NEAR(g.pitch_deg, g.true_pitch_deg, 0.03) << "frame " << g.frame;
    EXPECT_NEAR(g.roll_deg, g.true_roll_deg, 0.03) << "frame " << g.frame;
  }
}

TEST_F(OracleEval, DefaultNoiseMeetsTheStereoRequirementAndMonoPhysics) {
  const io::RecordingReader rec(dir_);
  const DepthEvalReport r = evaluate_depth_oracle(rec, DepthEvalOptions{});
  ASSERT_GT(r.stereo.cones.size(), 20u);
  // Issue targets for stereo: <= 0.10 m below 10 m, <= 0.30 m out to 20 m (paper: 0.5 m).
  EXPECT_LE(mean_error(r.stereo, 0, 10), 0.10);
  EXPECT_LE(mean_error(r.stereo, 10, 20), 0.30);
  EXPECT_LT(r.stereo_effective_disparity_error_px, 0.15);  // the paper's figure
  // Mono: with 1 px keypoint noise on a cone 0.3 m tall and f = 597 px, the range error of
  // the scale is about D^2 sigma / (f sqrt(sum of squared keypoint offsets)), 0.13 m rms at
  // 5 m; the mean absolute error below 6 m must stay under that bound.
  EXPECT_LE(mean_error(r.mono, 0, 6), 0.13);
  // The ground fit: a cone's foot on a known plane is ~h / sqrt(S) = 12x more precise than its
  // scale, and the plane (pitch to ~0.3 deg from ~10 cones) costs part of that: at 6-20 m the
  // error must fall to well under 0.6 of the per-cone error.
  EXPECT_LT(mean_error(r.mono, 6, 20), 0.6 * mean_error(r.mono_without_ground_fit, 6, 20));
  ASSERT_FALSE(r.ground_fit_frames.empty());
  double se = 0;
  for (const auto& g : r.ground_fit_frames) {
    ASSERT_TRUE(g.has_truth);
    se += std::pow(g.pitch_deg - g.true_pitch_deg, 2);
  }
  EXPECT_LT(std::sqrt(se / r.ground_fit_frames.size()), 0.5);  // deg
  const nlohmann::json j = to_json(r);
  ASSERT_TRUE(j["mono"]["bins"].is_array());
  for (const auto& b : j["stereo"]["bins"])
    for (const char* key : {"lo", "hi", "n", "mean_abs_error_m", "std_error_m", "max_abs_error_m"})
      EXPECT_TRUE(b.contains(key)) << key;
  EXPECT_TRUE(j["mono"].contains("nondim_constant"));
  EXPECT_TRUE(j["stereo"].contains("effective_disparity_error_px"));
}

TEST_F(OracleEval, LeaveOneOutRetryCutsTheErrorOfOutlierCones) {
  const io::RecordingReader rec(dir_);
  DepthEvalOptions o;
  o.outlier_fraction = 1.0;  // every cone has one gross outlier: enough samples
  o.outlier_min = 0.3;
  o.outlier_max = 0.5;
  const DepthEvalReport r = evaluate_depth_oracle(rec, o);
  // The retry is per cone: compare the per-cone solutions with and without it.
  const double with = mean_error(r.mono_without_ground_fit, 0, 8, true);
  const double without = mean_error(r.mono_without_retry, 0, 8, true);
  ASSERT_GT(with, 0);
  EXPECT_LT(with, 0.6 * without);
}

TEST_F(OracleEval, TheRoadsTiltFromTheStereoPairIsMeasuredAndReportedBeside) {
  const io::RecordingReader rec(dir_);
  // This recording's road is faintly textured (band-passed texture 8-12 times the fit's
  // residual; textured asphalt 15-30) and a large object stands beside it during a launch:
  // there the direct fit is off by up to 0.2 degrees of pitch and 1.3 of roll, beyond its
  // covariance. By default every frame is refused for its texture, and the mono figures are
  // then exactly the cones' own fit (the stereo cones' feet, tested below, left aside).
  DepthEvalOptions road_only;
  road_only.stereo_cone_ground = false;
  const DepthEvalReport r = evaluate_depth_oracle(rec, road_only);
  EXPECT_TRUE(r.stereo_ground_frames.empty());
  ASSERT_GT(r.stereo_ground_failed, 0);
  ASSERT_FALSE(r.stereo_ground_failure_examples.empty());
  EXPECT_NE(r.stereo_ground_failure_examples[0].find("too little texture"), std::string::npos)
      << r.stereo_ground_failure_examples[0];
  ASSERT_EQ(r.mono_without_stereo_ground.cones.size(), r.mono.cones.size());
  for (std::size_t i = 0; i < r.mono.cones.size(); ++i)
    EXPECT_NEAR(r.mono.cones[i].error_m, r.mono_without_stereo_ground.cones[i].error_m, 1e-9);

  // With the texture gate lowered (8, its former default) it runs and is measured: the pitch's rms
  // over the recording stays within 0.1 degree (the frame's cones alone: ~0.1-0.3 degree), and it
  // is reported.
  DepthEvalOptions lax = road_only;
  lax.ground_plane.min_texture_ratio = 8.0;
  const DepthEvalReport r_lax = evaluate_depth_oracle(rec, lax);
  ASSERT_GE(r_lax.stereo_ground_frames.size(), 5u) << "seed 4242's road: no stereo ground";
  double se = 0;
  for (const auto& g : r_lax.stereo_ground_frames) {
    ASSERT_TRUE(g.has_truth);
    se += std::pow(g.pitch_deg - g.true_pitch_deg, 2);
  }
  EXPECT_LT(std::sqrt(se / r_lax.stereo_ground_frames.size()), 0.1);  // deg
  const nlohmann::json j = to_json(r_lax);
  EXPECT_TRUE(j["mono"].contains("without_stereo_ground"));
  EXPECT_EQ(j["stereo"]["ground"]["frames_refined"].get<int>(),
            static_cast<int>(r_lax.stereo_ground_frames.size()));

  // Off: no stereo ground, and the mono figures are the fit without it.
  DepthEvalOptions off = road_only;
  off.stereo_ground = false;
  const DepthEvalReport r_off = evaluate_depth_oracle(rec, off);
  EXPECT_TRUE(r_off.stereo_ground_frames.empty());
  EXPECT_EQ(r_off.mono_without_stereo_ground.attempted, 0);
  EXPECT_FALSE(to_json(r_off)["mono"].contains("without_stereo_ground"));
  ASSERT_EQ(r_off.mono.cones.size(), r_lax.mono_without_stereo_ground.cones.size());
  for (std::size_t i = 0; i < r_off.mono.cones.size(); ++i)
    EXPECT_NEAR(r_off.mono.cones[i].error_m, r_lax.mono_without_stereo_ground.cones[i].error_m,
                1e-9);
}

TEST_F(OracleEval, TheStereoConesFeetGiveTheTiltWhereTheRoadCannot) {
  // This recording's road is refused for its texture (above); the stereo cones' feet still
  // trace its plane where at least three cones are in range. Their tilt is checked against
  // the body's true attitude through its own sigma, and the mono fit with it is reported
  // beside the fit without (the same draws).
  const io::RecordingReader rec(dir_);
  const DepthEvalReport r = evaluate_depth_oracle(rec, DepthEvalOptions{});
  ASSERT_GE(r.cone_ground_frames.size(), 2u) << "seed 4242: no stereo cones' ground";
  for (const auto& g : r.cone_ground_frames) {
    ASSERT_TRUE(g.has_truth);
    EXPECT_LT(std::abs(g.pitch_deg - g.true_pitch_deg), 3 * g.sigma_pitch_deg) << g.frame;
    EXPECT_LT(std::abs(g.roll_deg - g.true_roll_deg), 3 * g.sigma_roll_deg) << g.frame;
  }
  const nlohmann::json j = to_json(r);
  ASSERT_TRUE(j["stereo"].contains("cone_ground"));
  EXPECT_EQ(j["stereo"]["cone_ground"]["frames_fitted"].get<int>(),
            static_cast<int>(r.cone_ground_frames.size()));
  EXPECT_TRUE(j["stereo"]["cone_ground"].contains("rms_pitch_error_deg"));
  EXPECT_EQ(r.mono_without_stereo_ground.cones.size(), r.mono.cones.size());
  DepthEvalOptions none;
  none.stereo_ground = false;
  none.stereo_cone_ground = false;
  const DepthEvalReport r_none = evaluate_depth_oracle(rec, none);
  EXPECT_TRUE(r_none.cone_ground_frames.empty());
  ASSERT_EQ(r_none.mono.cones.size(), r.mono_without_stereo_ground.cones.size());
  for (std::size_t i = 0; i < r_none.mono.cones.size(); ++i)
    EXPECT_NEAR(r_none.mono.cones[i].error_m, r.mono_without_stereo_ground.cones[i].error_m, 1e-9);
}

TEST_F(OracleEval, BadInput) {
  const io::RecordingReader rec(dir_);
  DepthEvalOptions o;
  o.bin_width_m = 0;
  EXPECT_THROW(evaluate_depth_oracle(rec, o), std::invalid_argument);
  EXPECT_NE(o.validate().find("bin_width_m"), std::string::npos);
}

}  // namespace
}  // namespace conesight::eval
