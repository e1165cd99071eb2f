// Scope: mono::GroundFitter and GroundTracker — a frame of cones on a tilted ground: exact data
// recovers the tilt and the cones, noisy data recovers them within the reported uncertainty and
// better than each cone alone, an outlier cone does not tilt the plane, bad input fails.
#include "conesight/mono/ground_fit.h"

#include <gtest/gtest.h>

#include <cmath>

#include "conesight/core/random.h"
#include "conesight/core/rig.h"
#include "standing_cone.h"

namespace conesight::mono {
namespace {

using core::Vec2;
using core::Vec3;

constexpr double kDeg = M_PI / 180.0;

struct Frame {
  std::vector<ConeObservation> observations;
  std::vector<Vec3> p_true_vehicle;
};

using test_support::MonoCamera;
using test_support::paper_mono;

// A slalom of cones 4..22 m ahead, both sides of the track, on the ground tilted by the body's
// pitch and roll (as the simulator moves the car), keypoints with Gaussian noise.
Frame make_frame(const MonoCamera& s, double pitch, double roll, double noise_px, core::Rng& rng) {
  const core::Mat3 R_vehicle_ground = core::rotation_from_rpy(roll, pitch, 0).transpose();
  const Vec3 up = R_vehicle_ground.col(2);
  Frame f;
  for (double x = 4; x <= 22; x += 3)
    for (double y : {-1.6, 1.6}) {
      const Vec3 base = R_vehicle_ground * Vec3(x, y + 0.1 * x, 0);
      ConeObservation obs = test_support::observe_standing(
          s, y < 0 ? core::ConeClass::kYellow : core::ConeClass::kBlue, base, up);
      for (auto& k : obs.keypoints) k += Vec2(rng.normal(), rng.normal()) * noise_px;
      f.observations.push_back(obs);
      f.p_true_vehicle.push_back(base);
    }
  return f;
}

std::vector<ConeEstimate> per_cone(const PnpLocalizer& pnp, const Frame& f) {
  std::vector<ConeEstimate> out;
  for (const auto& o : f.observations) {
    const auto e = pnp.localize(o);
    EXPECT_TRUE(e.ok()) << e.error().message;
    out.push_back(e.ok() ? *e : ConeEstimate{});
  }
  return out;
}

TEST(GroundFit, ExactKeypointsRecoverTheTiltAndTheCones) {
  const MonoCamera s = paper_mono();
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera);
  // A weak prior: with exact keypoints the geometry alone must give the tilt (the default
  // prior would pull it towards zero by a few percent).
  GroundFitOptions o;
  o.prior_sigma_deg = 30;
  const GroundFitter fitter(s.camera, s.T_vehicle_camera, o);
  core::Rng rng(1);
  for (const auto& [pitch_deg, roll_deg] : {std::pair{0.0, 0.0}, {1.2, -0.6}, {-0.8, 0.9}}) {
    const Frame f = make_frame(s, pitch_deg * kDeg, roll_deg * kDeg, 0.0, rng);
    const auto fit = fitter.fit(f.observations, per_cone(pnp, f));
    ASSERT_TRUE(fit.ok()) << fit.error().message;
    EXPECT_NEAR(fit->pitch_rad, pitch_deg * kDeg, 0.005 * kDeg);
    EXPECT_NEAR(fit->roll_rad, roll_deg * kDeg, 0.005 * kDeg);
    EXPECT_EQ(fit->cones_used, static_cast<int>(f.observations.size()));
    for (std::size_t i = 0; i < f.observations.size(); ++i) {
      ASSERT_TRUE(fit->on_ground[i]);
      EXPECT_LT((fit->cones[i].p_cone_in_vehicle - f.p_true_vehicle[i]).norm(), 0.005)
          << "cone " << i << " at pitch " << pitch_deg;
      EXPECT_LT(fit->cones[i].reprojection_error_px, 0.01);
    }
    EXPECT_NEAR(fit->ground_normal_in_vehicle().dot(
                    core::rotation_from_rpy(roll_deg * kDeg, pitch_deg * kDeg, 0).row(2)),
                1.0, 1e-8);
  }
}

TEST(GroundFit, NoisyKeypointsBeatEachConeAloneWithinTheReportedUncertainty) {
  // 1 px keypoint noise: a cone alone has ~0.4 m range error at 9 m (docs/localization.md);
  // the cone's foot on a known plane is ~h / sqrt(S) = 12x more precise, so with the plane
  // estimated from 14 cones the far cones must gain at least a factor 2.
  const MonoCamera s = paper_mono();
  PnpOptions po;
  po.retry_threshold_px = 100;
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera, po);
  const GroundFitter fitter(s.camera, s.T_vehicle_camera);
  core::Rng rng(7);
  double alone = 0, fitted = 0, z2_pitch = 0;
  int far = 0;
  const int trials = 40;
  for (int t = 0; t < trials; ++t) {
    const double pitch = rng.uniform(-1, 1) * kDeg, roll = rng.uniform(-1, 1) * kDeg;
    const Frame f = make_frame(s, pitch, roll, 1.0, rng);
    const auto own = per_cone(pnp, f);
    const auto fit = fitter.fit(f.observations, own);
    ASSERT_TRUE(fit.ok()) << fit.error().message;
    z2_pitch += std::pow(fit->pitch_rad - pitch, 2) / fit->covariance(0, 0);
    for (std::size_t i = 0; i < own.size(); ++i) {
      if (f.p_true_vehicle[i].x() < 12) continue;
      ++far;
      alone += (own[i].p_cone_in_vehicle - f.p_true_vehicle[i]).norm();
      fitted += (fit->cones[i].p_cone_in_vehicle - f.p_true_vehicle[i]).norm();
    }
  }
  EXPECT_LT(fitted, 0.5 * alone) << "mean error alone " << alone / far << " m, fitted "
                                 << fitted / far << " m";
  // The pitch error normalised by its reported sigma has unit variance (within a factor 2).
  EXPECT_GT(z2_pitch / trials, 0.5);
  EXPECT_LT(z2_pitch / trials, 2.0);
}

TEST(GroundFit, AConeWithWrongKeypointsDoesNotTiltThePlane) {
  const MonoCamera s = paper_mono();
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera);
  GroundFitOptions o;
  o.keypoint_sigma_px = 0.3;
  const GroundFitter fitter(s.camera, s.T_vehicle_camera, o);
  core::Rng rng(3);
  Frame f = make_frame(s, 0.5 * kDeg, 0.0, 0.3, rng);
  const Frame clean = f;
  // A near cone (strongest lever on the plane) seen 30 % too small, as if it stood 1.4x further.
  ConeObservation& bad = f.observations[0];
  Vec2 c = Vec2::Zero();
  for (const auto& p : bad.keypoints) c += p / core::kNumKeypoints;
  for (auto& p : bad.keypoints) p = c + 0.7 * (p - c);
  const auto fit = fitter.fit(f.observations, per_cone(pnp, f));
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_EQ(fit->cones_used, static_cast<int>(f.observations.size()) - 1);
  // The same frame without the bad cone: the plane and the other cones must not differ.
  std::vector<ConeObservation> rest(clean.observations.begin() + 1, clean.observations.end());
  Frame rest_frame;
  rest_frame.observations = rest;
  const auto reference = fitter.fit(rest, per_cone(pnp, rest_frame));
  ASSERT_TRUE(reference.ok()) << reference.error().message;
  EXPECT_NEAR(fit->pitch_rad, reference->pitch_rad, 0.01 * kDeg);
  EXPECT_NEAR(fit->roll_rad, reference->roll_rad, 0.01 * kDeg);
  EXPECT_NEAR(fit->pitch_rad, 0.5 * kDeg, 4 * std::sqrt(fit->covariance(0, 0)));
  for (std::size_t i = 1; i < f.observations.size(); ++i)
    EXPECT_LT((fit->cones[i].p_cone_in_vehicle - reference->cones[i - 1].p_cone_in_vehicle).norm(),
              0.01)
        << "cone " << i;
  // The bad cone itself is still placed on the plane.
  EXPECT_TRUE(fit->on_ground[0]);
  EXPECT_NEAR(fit->cones[0].p_cone_in_vehicle.z(), 0.0, 0.05);
}

TEST(GroundFit, ATrackedPriorTheConesContradictIsDropped) {
  // The body pitched by 1 deg since the last fit (a braking onset) while the tracked prior
  // still says -0.5 +- 0.1 deg: the cones alone pin the pitch to ~0.1 deg, 10 sigma away.
  const MonoCamera s = paper_mono();
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera);
  core::Rng rng(6);
  const Frame f = make_frame(s, 1.0 * kDeg, 0.2 * kDeg, 0.5, rng);
  const auto own = per_cone(pnp, f);
  GroundPrior stale;
  stale.pitch_roll = Vec2(-0.5 * kDeg, 0.2 * kDeg);
  stale.covariance = core::Mat2::Identity() * std::pow(0.1 * kDeg, 2);
  GroundFitOptions off;
  off.prior_gate_chi2 = 0;
  const auto trusting =
      GroundFitter(s.camera, s.T_vehicle_camera, off).fit(f.observations, own, stale);
  const GroundFitter fitter(s.camera, s.T_vehicle_camera);
  const auto gated = fitter.fit(f.observations, own, stale);
  const auto fresh = fitter.fit(f.observations, own);
  ASSERT_TRUE(trusting.ok() && gated.ok() && fresh.ok());
  EXPECT_FALSE(trusting->prior_rejected);
  EXPECT_GT(std::abs(trusting->pitch_rad - 1.0 * kDeg), 0.3 * kDeg);  // dragged to the prior
  EXPECT_TRUE(gated->prior_rejected);
  EXPECT_DOUBLE_EQ(gated->pitch_rad, fresh->pitch_rad);  // as with the static prior alone
  EXPECT_NEAR(gated->pitch_rad, 1.0 * kDeg, 4 * std::sqrt(gated->covariance(0, 0)));
  // A prior that agrees is kept, and sharpens the pitch.
  GroundPrior right = stale;
  right.pitch_roll = Vec2(1.0 * kDeg, 0.2 * kDeg);
  const auto agreed = fitter.fit(f.observations, own, right);
  ASSERT_TRUE(agreed.ok());
  EXPECT_FALSE(agreed->prior_rejected);
  EXPECT_LT(agreed->covariance(0, 0), fresh->covariance(0, 0));
}

TEST(GroundFit, AMeasurementTheConesContradictIsLeftOutAndOneThatAgreesKept) {
  // The frame's stereo measurements of the tilt: one right (1.0, 0.2 deg +- 0.05 / 0.2), one
  // 1.5 deg off in roll at a sigma of 0.2 (the road's fit pulled by a large object beside it),
  // the cones' own roll good to ~0.2 deg. The wrong one is left out, the right one sharpens
  // the pitch; the tracked prior (consistent) stays.
  const MonoCamera s = paper_mono();
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera);
  core::Rng rng(6);
  const Frame f = make_frame(s, 1.0 * kDeg, 0.2 * kDeg, 0.5, rng);
  const auto own = per_cone(pnp, f);
  const GroundFitter fitter(s.camera, s.T_vehicle_camera);
  GroundPrior tracked;
  tracked.pitch_roll = Vec2(1.0 * kDeg, 0.2 * kDeg);
  tracked.covariance = core::Mat2::Identity() * std::pow(0.3 * kDeg, 2);
  const core::Mat2 cov = Vec2(std::pow(0.05 * kDeg, 2), std::pow(0.2 * kDeg, 2)).asDiagonal();
  const GroundPrior right{Vec2(1.0 * kDeg, 0.2 * kDeg), cov};
  const GroundPrior wrong{Vec2(1.0 * kDeg, 1.7 * kDeg), cov};
  const auto both = fitter.fit(f.observations, own, tracked, {right, wrong});
  const auto only_right = fitter.fit(f.observations, own, tracked, {right});
  const auto none = fitter.fit(f.observations, own, tracked);
  ASSERT_TRUE(both.ok() && only_right.ok() && none.ok());
  ASSERT_EQ(both->measurements_used.size(), 2u);
  EXPECT_TRUE(both->measurements_used[0]);
  EXPECT_FALSE(both->measurements_used[1]);
  EXPECT_FALSE(both->prior_rejected);
  EXPECT_DOUBLE_EQ(both->roll_rad, only_right->roll_rad);  // as if never given
  EXPECT_LT(both->covariance(0, 0), 0.5 * none->covariance(0, 0));
  EXPECT_NEAR(both->roll_rad, 0.2 * kDeg, 3 * std::sqrt(both->covariance(1, 1)));
  // Without the gate the wrong one drags the roll.
  GroundFitOptions off;
  off.prior_gate_chi2 = 0;
  const auto trusting = GroundFitter(s.camera, s.T_vehicle_camera, off)
                            .fit(f.observations, own, tracked, {right, wrong});
  ASSERT_TRUE(trusting.ok());
  EXPECT_GT(std::abs(trusting->roll_rad - 0.2 * kDeg), 0.4 * kDeg);
}

TEST(GroundFit, BadInputFailsWithAReason) {
  const MonoCamera s = paper_mono();
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera);
  const GroundFitter fitter(s.camera, s.T_vehicle_camera);
  core::Rng rng(4);
  const Frame f = make_frame(s, 0, 0, 0.5, rng);
  const auto est = per_cone(pnp, f);

  const auto mismatch = fitter.fit(f.observations, {est.begin(), est.begin() + 2});
  ASSERT_FALSE(mismatch.ok());
  EXPECT_NE(mismatch.error().message.find("estimates"), std::string::npos);

  const auto one = fitter.fit({f.observations[0]}, {est[0]});
  ASSERT_FALSE(one.ok());
  EXPECT_NE(one.error().message.find("need 2"), std::string::npos);

  const auto none = fitter.fit({}, {});
  EXPECT_FALSE(none.ok());

  GroundFitOptions o;
  o.prior_sigma_deg = 0;
  EXPECT_NE(o.validate().find("prior_sigma_deg"), std::string::npos);
  EXPECT_THROW(GroundFitter(s.camera, s.T_vehicle_camera, o), std::invalid_argument);
  o = {};
  o.huber_px = -1;
  EXPECT_NE(o.validate().find("huber_px"), std::string::npos);
  o = {};
  o.prior_gate_chi2 = -1;
  EXPECT_NE(o.validate().find("prior_gate_chi2"), std::string::npos);
  EXPECT_EQ(GroundFitOptions{}.validate(), "");
}

TEST(GroundTracker, CarriesTheLastFitWidenedByTheElapsedTime) {
  GroundFitOptions o;
  o.tilt_rate_walk_deg_per_s_per_sqrt_s = 0;  // the random walk alone
  GroundTracker tracker(o);
  const double static_var = std::pow(o.prior_sigma_deg * kDeg, 2);
  // Nothing seen yet: the static prior.
  GroundPrior p = tracker.prior(0);
  EXPECT_TRUE(p.pitch_roll.isZero());
  EXPECT_NEAR(p.covariance(0, 0), static_var, 1e-15);

  GroundFit fit;
  fit.pitch_rad = 0.01;
  fit.roll_rad = -0.004;
  fit.covariance = core::Mat2::Identity() * std::pow(0.2 * kDeg, 2);
  tracker.update(fit, core::kNsPerSecond);
  const GroundPrior soon = tracker.prior(core::kNsPerSecond + 50 * core::kNsPerMillisecond);
  const GroundPrior later = tracker.prior(core::kNsPerSecond + 300 * core::kNsPerMillisecond);
  EXPECT_DOUBLE_EQ(soon.pitch_roll.x(), 0.01);
  EXPECT_DOUBLE_EQ(soon.pitch_roll.y(), -0.004);
  const double walk = std::pow(o.tilt_walk_deg_per_sqrt_s * kDeg, 2);
  EXPECT_NEAR(soon.covariance(0, 0), fit.covariance(0, 0) + walk * 0.05, 1e-12);
  EXPECT_GT(later.covariance(0, 0), soon.covariance(0, 0));
  // Long after, the old fit knows nothing the static prior does not.
  const GroundPrior stale = tracker.prior(100 * core::kNsPerSecond);
  EXPECT_TRUE(stale.pitch_roll.isZero());
  // Time going backwards (a new recording): start over.
  tracker.update(fit, 0);
  EXPECT_DOUBLE_EQ(tracker.prior(core::kNsPerMillisecond).pitch_roll.x(), 0.01);
  tracker.reset();
  EXPECT_TRUE(tracker.prior(core::kNsPerMillisecond).pitch_roll.isZero());
}

// What a GroundFitter does with a prior, linearised: the product of the prior and the frame's
// own measurement z (covariance R) of the tilt.
GroundFit fit_from(const GroundPrior& prior, const core::Vec2& z, const core::Mat2& R) {
  const core::Mat2 info = prior.covariance.inverse() + R.inverse();
  GroundFit fit;
  fit.covariance = info.inverse();
  const core::Vec2 m =
      fit.covariance * (prior.covariance.inverse() * prior.pitch_roll + R.inverse() * z);
  fit.pitch_rad = m.x();
  fit.roll_rad = m.y();
  return fit;
}

TEST(GroundTracker, WithTheRateCarriedItFollowsARampThatTheRandomWalkLags) {
  // The roll ramps at 4 deg/s (a car turning in), each 20 Hz frame measures the tilt to 0.25
  // deg. The random walk's prior stays where the last frame was, so its fit lags the ramp by
  // about rate * dt * (1 - K) / K; carrying the rate removes that lag.
  GroundFitOptions walk_only, with_rate;
  walk_only.tilt_walk_deg_per_sqrt_s = 1.5;
  walk_only.tilt_rate_walk_deg_per_s_per_sqrt_s = 0;
  with_rate.tilt_rate_walk_deg_per_s_per_sqrt_s = 10;
  EXPECT_EQ(with_rate.validate(), "");
  GroundTracker a(walk_only), b(with_rate);
  const core::Mat2 R = core::Mat2::Identity() * std::pow(0.25 * kDeg, 2);
  const double rate = 4 * kDeg;
  const core::TimeNs dt = 50 * core::kNsPerMillisecond;
  double lag_a = 0, lag_b = 0;
  const int n = 40;
  for (int k = 0; k < n; ++k) {
    const core::TimeNs t = k * dt;
    const core::Vec2 truth(0, rate * 0.05 * k);  // exact measurements: the lag alone
    const GroundFit fa = fit_from(a.prior(t), truth, R), fb = fit_from(b.prior(t), truth, R);
    if (k >= n / 2) {
      lag_a += (truth.y() - fa.roll_rad) / (n / 2);
      lag_b += (truth.y() - fb.roll_rad) / (n / 2);
    }
    a.update(fa, t);
    b.update(fb, t);
  }
  // Random walk 1.5 deg/sqrt(s) over 50 ms against 0.25 deg: K ~ 0.64, lag ~ 0.11 deg.
  EXPECT_GT(lag_a, 0.07 * kDeg);
  EXPECT_LT(std::abs(lag_b), 0.01 * kDeg);
  // Still level in pitch, and the rate is what the ramp's is.
  EXPECT_NEAR(b.prior(n * dt).pitch_roll.x(), 0, 1e-9);
  EXPECT_NEAR(b.prior(n * dt).pitch_roll.y(), rate * 0.05 * n, 0.01 * kDeg);
}

TEST(GroundTracker, WithTheRateCarriedAStaticTiltStaysAndARejectedPriorRestarts) {
  GroundFitOptions o;
  o.tilt_rate_walk_deg_per_s_per_sqrt_s = 10;
  GroundTracker tracker(o);
  const core::Mat2 R = core::Mat2::Identity() * std::pow(0.25 * kDeg, 2);
  const core::Vec2 level(0.5 * kDeg, -0.3 * kDeg);
  const core::TimeNs dt = 50 * core::kNsPerMillisecond;
  for (int k = 0; k < 20; ++k) tracker.update(fit_from(tracker.prior(k * dt), level, R), k * dt);
  const GroundPrior p = tracker.prior(20 * dt);
  // No drift: the rate it learnt is zero (the first frames' pull towards the static prior's
  // zero, 0.014 degrees in the first frame, has died away to below a thousandth of a degree).
  EXPECT_NEAR(p.pitch_roll.x(), level.x(), 1e-3 * kDeg);
  EXPECT_NEAR(p.pitch_roll.y(), level.y(), 1e-3 * kDeg);
  // A fit that threw the tracked prior out: the tracker starts from it, the rate forgotten, so
  // the prior a frame later is that fit widened, not extrapolated.
  GroundFit jump = fit_from(GroundPrior{core::Vec2::Zero(), R * 100}, core::Vec2(2 * kDeg, 0), R);
  jump.prior_rejected = true;
  tracker.update(jump, 20 * dt);
  EXPECT_NEAR(tracker.prior(21 * dt).pitch_roll.x(), jump.pitch_rad, 1e-12);
  GroundFitOptions bad = o;
  bad.tilt_rate_walk_deg_per_s_per_sqrt_s = -1;
  EXPECT_NE(bad.validate().find("tilt_rate_walk_deg_per_s_per_sqrt_s"), std::string::npos);
  bad = o;
  bad.tilt_rate_sigma_deg_per_s = 0;
  EXPECT_NE(bad.validate().find("tilt_rate_sigma_deg_per_s"), std::string::npos);
}

TEST(GroundPrior, AMeasurementOfTheTiltSharpensThePriorAsAProductOfGaussians) {
  GroundFitOptions o;
  const double s_static = o.prior_sigma_deg * kDeg;
  // The static prior (zero covariance) and a measurement 0.1 degree sure of pitch 0.8 degrees:
  // the product's pitch is the inverse-variance mean, its variance the inverse of the summed
  // information.
  const core::Mat2 meas_cov =
      core::Vec2(std::pow(0.1 * kDeg, 2), std::pow(0.2 * kDeg, 2)).asDiagonal();
  const GroundPrior fused =
      fuse_tilt(GroundPrior{}, core::Vec2(0.8 * kDeg, -0.3 * kDeg), meas_cov, o);
  const double w_static = 1 / (s_static * s_static), w_meas = 1 / meas_cov(0, 0);
  EXPECT_NEAR(fused.pitch_roll.x(), w_meas * 0.8 * kDeg / (w_static + w_meas), 1e-12);
  EXPECT_NEAR(fused.covariance(0, 0), 1 / (w_static + w_meas), 1e-15);
  EXPECT_LT(fused.covariance(1, 1), meas_cov(1, 1));
  EXPECT_LT(fused.pitch_roll.y(), 0);
  // Two equally sure beliefs meet halfway, with half the variance.
  GroundPrior tracked;
  tracked.pitch_roll = core::Vec2(0.2 * kDeg, 0);
  tracked.covariance = meas_cov;
  const GroundPrior halfway = fuse_tilt(tracked, core::Vec2(0.4 * kDeg, 0), meas_cov, o);
  EXPECT_NEAR(halfway.pitch_roll.x(), 0.3 * kDeg, 1e-12);
  EXPECT_NEAR(halfway.covariance(0, 0), meas_cov(0, 0) / 2, 1e-15);
  // A measurement without a usable covariance changes nothing.
  const GroundPrior same = fuse_tilt(tracked, core::Vec2(5 * kDeg, 0), core::Mat2::Zero(), o);
  EXPECT_EQ(same.pitch_roll, tracked.pitch_roll);
  EXPECT_EQ(same.covariance, tracked.covariance);
  const GroundPrior nan = fuse_tilt(tracked, core::Vec2(std::nan(""), 0), meas_cov, o);
  EXPECT_EQ(nan.pitch_roll, tracked.pitch_roll);
}

}  // namespace
}  // namespace conesight::mono
