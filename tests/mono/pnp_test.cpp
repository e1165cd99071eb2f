// Scope: mono::PnpLocalizer — round trips at several distances and bearings, noise-consistent
// uncertainty, the leave-one-out retry, world plausibility flags and bad input.
#include "conesight/mono/pnp.h"

#include <gtest/gtest.h>

#include <cmath>

#include "conesight/core/random.h"
#include "conesight/core/rig.h"
#include "standing_cone.h"

namespace conesight::mono {
namespace {

using core::Vec2;
using core::Vec3;

using test_support::MonoCamera;
using test_support::paper_mono;

// Keypoints of a standing cone at (x, y) on the ground in the vehicle frame.
ConeObservation observe(const MonoCamera& s, core::ConeClass c, double x, double y) {
  return test_support::observe_standing(s, c, Vec3(x, y, 0));
}

TEST(Pnp, ExactKeypointsRecoverThePositionAtManyDistancesAndBearings) {
  const MonoCamera s = paper_mono();
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera);
  for (double d : {2.0, 4.0, 7.0, 10.0, 15.0}) {
    for (double bearing_deg : {-40.0, -15.0, 0.0, 20.0, 45.0}) {
      const double a = bearing_deg * M_PI / 180;
      const double x = s.T_vehicle_camera.translation().x() + d * std::cos(a);
      const double y = d * std::sin(a);
      for (auto c : {core::ConeClass::kBlue, core::ConeClass::kLargeOrange}) {
        const auto est = pnp.localize(observe(s, c, x, y));
        ASSERT_TRUE(est.ok()) << est.error().message;
        EXPECT_NEAR(est->p_cone_in_vehicle.x(), x, 1e-3 * d) << d << " m, " << bearing_deg;
        EXPECT_NEAR(est->p_cone_in_vehicle.y(), y, 1e-3 * d);
        EXPECT_NEAR(est->p_cone_in_vehicle.z(), 0.0, 1e-3 * d);
        EXPECT_LT(est->reprojection_error_px, 0.01);
        EXPECT_EQ(est->dropped_keypoint, -1);
        EXPECT_FALSE(est->tilted);
        EXPECT_FALSE(est->below_ground);
      }
    }
  }
}

TEST(Pnp, ErrorUnderKeypointNoiseMatchesTheReportedUncertainty) {
  // With sigma-px Gaussian keypoint noise the depth error should be of the size the covariance
  // predicts: the mean squared error over many trials within a factor of 2 of the mean variance.
  const MonoCamera s = paper_mono();
  PnpOptions o;
  o.keypoint_sigma_px = 1.0;
  o.retry_threshold_px = 100;  // noise only, no outliers: no retries
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera, o);
  core::Rng rng(5);
  for (double d : {4.0, 8.0}) {
    double se = 0, var = 0;
    const int n = 300;
    for (int t = 0; t < n; ++t) {
      ConeObservation obs = observe(s, core::ConeClass::kYellow, 0.8 + d, 1.0);
      for (auto& k : obs.keypoints) k += Vec2(rng.normal(), rng.normal()) * o.keypoint_sigma_px;
      const auto est = pnp.localize(obs);
      ASSERT_TRUE(est.ok());
      const double err = est->p_cone_in_vehicle.x() - (0.8 + d);
      se += err * err;
      var += est->covariance_vehicle(0, 0);
    }
    const double ratio = se / var;
    EXPECT_GT(ratio, 0.5) << d << " m";
    EXPECT_LT(ratio, 2.0) << d << " m";
  }
}

TEST(Pnp, LeaveOneOutRetryRemovesAGrossOutlier) {
  const MonoCamera s = paper_mono();
  PnpOptions with;
  PnpOptions without;
  without.retry_threshold_px = 1e9;
  const PnpLocalizer retry(s.camera, s.T_vehicle_camera, with);
  const PnpLocalizer plain(s.camera, s.T_vehicle_camera, without);
  ConeObservation obs = observe(s, core::ConeClass::kBlue, 7.0, -1.5);
  obs.keypoints[3] += Vec2(12.0, -9.0);  // mid_L_bot clicked far off
  const auto a = retry.localize(obs);
  const auto b = plain.localize(obs);
  ASSERT_TRUE(a.ok());
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(a->dropped_keypoint, 3);
  EXPECT_LT(a->reprojection_error_px, 0.01);
  const Vec3 truth(7.0, -1.5, 0.0);
  EXPECT_LT((a->p_cone_in_vehicle - truth).norm(), 0.01);
  EXPECT_GT((b->p_cone_in_vehicle - truth).norm(), 5 * (a->p_cone_in_vehicle - truth).norm());
}

TEST(Pnp, BadInputFailsWithAReason) {
  const MonoCamera s = paper_mono();
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera);
  ConeObservation obs = observe(s, core::ConeClass::kBlue, 5.0, 0.5);
  for (int i = 0; i < 4; ++i) obs.valid[i] = false;
  auto r = pnp.localize(obs);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("at least 4"), std::string::npos);

  obs = observe(s, core::ConeClass::kBlue, 5.0, 0.5);
  obs.keypoints[2] = Vec2(std::nan(""), 3.0);
  r = pnp.localize(obs);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("not finite"), std::string::npos);

  obs = observe(s, core::ConeClass::kBlue, 5.0, 0.5);
  obs.keypoints[0] = Vec2(1e6, -1e6);
  r = pnp.localize(obs);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("outside the image"), std::string::npos);

  PnpOptions bad;
  bad.keypoint_sigma_px = -1;
  EXPECT_FALSE(bad.validate().empty());
  EXPECT_THROW(PnpLocalizer(s.camera, s.T_vehicle_camera, bad), std::invalid_argument);
}

TEST(Pnp, KeypointsThatFitNoStandingConeFailInsteadOfLyingFarAway) {
  // A cone's keypoints upside down (a network's answer on a small, unclear crop: the tip at the
  // bottom of the box). No standing cone fits them; the best the solve finds is the cone
  // infinitely far away, all its keypoints projected onto one pixel, whose reprojection error
  // is just their spread. That must be a failure, not a cone 1e18 m ahead.
  const MonoCamera s = paper_mono();
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera);
  ConeObservation obs = observe(s, core::ConeClass::kBlue, 18.0, 1.0);
  double top = 1e9, bottom = -1e9;
  for (const Vec2& k : obs.keypoints) {
    top = std::min(top, k.y());
    bottom = std::max(bottom, k.y());
  }
  for (Vec2& k : obs.keypoints) k.y() = top + bottom - k.y();
  const auto est = pnp.localize(obs);
  ASSERT_FALSE(est.ok()) << "a cone at " << est->p_cone_in_camera.norm() << " m";
  EXPECT_NE(est.error().message.find("max_range_m"), std::string::npos) << est.error().message;
  // The same cone the right way up is found where it stands.
  EXPECT_TRUE(pnp.localize(observe(s, core::ConeClass::kBlue, 18.0, 1.0)).ok());
  PnpOptions bad;
  bad.max_range_m = 0;
  EXPECT_NE(bad.validate().find("max_range_m"), std::string::npos);
}

TEST(Pnp, ImplausibleSolutionsAreFlagged) {
  // Keypoints of a cone lying on its side (axis horizontal) give a tilted solution.
  const MonoCamera s = paper_mono();
  const PnpLocalizer pnp(s.camera, s.T_vehicle_camera);
  const core::Transform T_camera_vehicle = s.T_vehicle_camera.inverse();
  ConeObservation obs;
  obs.cone_class = core::ConeClass::kBlue;
  const auto model = core::cone_keypoints(obs.cone_class);
  const Vec3 base(5.0, 0.0, 0.1);
  for (int i = 0; i < core::kNumKeypoints; ++i) {
    // Axis along -y (lying sideways), the model's x along the vehicle x (towards the camera's
    // depth is fine for a view from above: the plane faces up).
    const Vec3 p = base + Vec3(model[i].x(), -model[i].z(), model[i].y());
    obs.keypoints[i] = *s.camera.project(T_camera_vehicle * p);
  }
  const auto est = pnp.localize(obs);
  ASSERT_TRUE(est.ok()) << est.error().message;
  EXPECT_TRUE(est->tilted) << "tilt " << est->tilt_deg;
}

}  // namespace
}  // namespace conesight::mono
