// Scope: stereo — the ground's tilt from the disparity of the road (GroundPlaneEstimator):
// analytic planes with noise and objects on them, rendered frames against the simulator's true
// body attitude, bad input; the tilt from the stereo cones' feet (ground_tilt_from_cones).
#include "conesight/stereo/ground_plane.h"

#include <gtest/gtest.h>

#include <cmath>

#include "conesight/core/random.h"
#include "conesight/sim/simulator.h"
#include "conesight/stereo/disparity.h"

namespace conesight::stereo {
namespace {

constexpr double kDeg = M_PI / 180.0;

struct StereoSetup {
  core::Rig rig = core::default_rig();
  StereoRectifier rect{rig};
  GroundPlaneEstimator make(GroundPlaneOptions o = {}) const {
    return GroundPlaneEstimator(rect.rectified_camera(), rect.baseline_m(),
                                rect.T_vehicle_rectified(), o);
  }
  // The disparity of the ground tilted by (pitch, roll), where its ray meets it ahead; 0 (no
  // disparity) elsewhere; Gaussian noise of `sigma` px.
  cv::Mat plane_disparity(double pitch, double roll, double sigma, std::uint64_t seed) const {
    const auto& k = rect.rectified_camera().intrinsics();
    const core::Transform& T = rect.T_vehicle_rectified();
    const core::Vec3 n = core::rotation_from_rpy(roll, pitch, 0).row(2).transpose();
    cv::Mat d(k.height, k.width, CV_32FC1, cv::Scalar(0));
    core::Rng rng(seed);
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        const core::Vec3 ray = T.linear() * core::Vec3((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1);
        const double den = n.dot(ray);
        if (den >= -1e-6) continue;
        const double z = -n.dot(T.translation()) / den;  // along the optical axis
        if (z > 200) continue;
        d.at<float>(v, u) = static_cast<float>(k.fx * rect.baseline_m() / z + sigma * rng.normal());
      }
    return d;
  }
};

TEST(StereoGround, RecoversTheTiltOfANoisyPlane) {
  const StereoSetup s;
  const GroundPlaneEstimator est = s.make();
  for (const auto& [pitch_deg, roll_deg] :
       std::vector<std::pair<double, double>>{{0.0, 0.0}, {1.2, -0.4}, {-0.8, 0.9}}) {
    const cv::Mat d = s.plane_disparity(pitch_deg * kDeg, roll_deg * kDeg, 0.3, 7);
    const auto g = est.estimate(d);
    ASSERT_TRUE(g.ok()) << g.error().message;
    // Independent 0.3 px noise on thousands of points: far below the floor.
    EXPECT_NEAR(g->pitch_rad / kDeg, pitch_deg, 0.02) << pitch_deg << " " << roll_deg;
    EXPECT_NEAR(g->roll_rad / kDeg, roll_deg, 0.02) << pitch_deg << " " << roll_deg;
    EXPECT_GE(std::sqrt(g->covariance(0, 0)),
              GroundPlaneOptions{}.disparity_sigma_floor_deg * kDeg);
    EXPECT_GT(g->points, 1000);
  }
}

TEST(StereoGround, ObjectsOnTheGroundAreLeftOut) {
  // A car-sized block 10 m ahead (1.5 m tall, 1.8 m wide, facing the camera) on a level
  // ground: without the gate its pixels would pull the plane up by ~1 degree.
  const StereoSetup s;
  cv::Mat d = s.plane_disparity(0.5 * kDeg, 0.0, 0.2, 3);
  const auto& k = s.rect.rectified_camera().intrinsics();
  const core::Transform T_rect_vehicle = s.rect.T_vehicle_rectified().inverse();
  const core::Vec3 top_left = T_rect_vehicle * core::Vec3(10, 0.9, 1.5);
  const core::Vec3 bottom_right = T_rect_vehicle * core::Vec3(10, -0.9, 0.0);
  const int u0 = static_cast<int>(k.cx + k.fx * top_left.x() / top_left.z());
  const int u1 = static_cast<int>(k.cx + k.fx * bottom_right.x() / bottom_right.z());
  const int v0 = std::max(0, static_cast<int>(k.cy + k.fy * top_left.y() / top_left.z()));
  const int v1 =
      std::min(k.height - 1, static_cast<int>(k.cy + k.fy * bottom_right.y() / bottom_right.z()));
  ASSERT_LT(u0, u1);
  ASSERT_LT(v0, v1);
  const float block = static_cast<float>(k.fx * s.rect.baseline_m() / top_left.z());
  d(cv::Rect(u0, v0, u1 - u0, v1 - v0)).setTo(block);
  const auto g = s.make().estimate(d);
  ASSERT_TRUE(g.ok()) << g.error().message;
  EXPECT_NEAR(g->pitch_rad / kDeg, 0.5, 0.03);
  EXPECT_NEAR(g->roll_rad / kDeg, 0.0, 0.03);
  // Left out by a box as well.
  const auto boxed =
      s.make().estimate(d, {core::Box{double(u0), double(v0), double(u1), double(v1)}});
  ASSERT_TRUE(boxed.ok());
  EXPECT_NEAR(boxed->pitch_rad / kDeg, 0.5, 0.03);
}

TEST(StereoGround, RenderedFramesGiveTheBodysPitchWithinTheirSigma) {
  // Braking and cornering in the simulator tilt the body; SGM on the rendered pair must give
  // that tilt within three of the estimate's own standard deviations, and with the simulator's
  // true disparity within 0.03 degrees (what is left: the ground's texture, not the matcher).
  sim::SimulatorOptions o;
  o.seed = 5;
  o.frames = 30;
  const sim::Simulator sim(core::default_rig(), o);
  const StereoRectifier rect(sim.rig());
  const GroundPlaneEstimator est(rect.rectified_camera(), rect.baseline_m(),
                                 rect.T_vehicle_rectified());
  const DisparityEstimator sgm;
  int checked = 0;
  for (int i = 0; i < 30; i += 6) {
    const sim::SimFrame f = sim.frame(i);
    const cv::Mat* left = nullptr;
    const cv::Mat* right = nullptr;
    std::vector<core::Box> boxes;
    for (const auto& c : f.cameras) {
      if (c.camera == sim.rig().stereo.left) {
        left = &c.image;
        for (const auto& l : c.labels.cones) boxes.push_back(l.box);
      }
      if (c.camera == sim.rig().stereo.right) right = &c.image;
    }
    ASSERT_TRUE(left && right);
    const core::Vec3 rpy = core::rpy_from_rotation(f.vehicle.T_world_vehicle.linear());
    const auto exact = est.estimate(f.disparity, boxes);
    ASSERT_TRUE(exact.ok()) << exact.error().message;
    EXPECT_NEAR(exact->pitch_rad / kDeg, rpy(1) / kDeg, 0.03) << "frame " << i;
    EXPECT_NEAR(exact->roll_rad / kDeg, rpy(0) / kDeg, 0.03) << "frame " << i;
    const auto d = sgm.compute(*left, *right);
    ASSERT_TRUE(d.ok());
    const auto g0 = est.estimate(*d, boxes);
    ASSERT_TRUE(g0.ok()) << g0.error().message;
    const auto g = est.estimate(*left, *right, *d, boxes);
    ASSERT_TRUE(g.ok()) << g.error().message;
    // SGM's plane alone is within its own (wider) sigma; the direct fit within its sigma.
    EXPECT_FALSE(g0->refined);
    EXPECT_NEAR(g0->pitch_rad, rpy(1), 3 * std::sqrt(g0->covariance(0, 0))) << "frame " << i;
    EXPECT_NEAR(g0->roll_rad, rpy(0), 3 * std::sqrt(g0->covariance(1, 1))) << "frame " << i;
    EXPECT_TRUE(g->refined) << "frame " << i;
    EXPECT_NEAR(g->pitch_rad, rpy(1), 3 * std::sqrt(g->covariance(0, 0))) << "frame " << i;
    EXPECT_NEAR(g->roll_rad, rpy(0), 3 * std::sqrt(g->covariance(1, 1))) << "frame " << i;
    ++checked;
  }
  EXPECT_EQ(checked, 5);
}

TEST(StereoGround, AnUntexturedRoadKeepsTheDisparitysPlane) {
  // Two images of flat grey with independent sensor noise: nothing on the road to match, so
  // the direct fit must not be kept (it would follow the noise and claim 0.05 degrees).
  const StereoSetup s;
  const auto& k = s.rect.rectified_camera().intrinsics();
  cv::Mat left(k.height, k.width, CV_8UC3, cv::Scalar(110, 110, 110)), right = left.clone();
  cv::Mat noise_l(k.height, k.width, CV_8UC3), noise_r(k.height, k.width, CV_8UC3);
  cv::randn(noise_l, 0, 2);
  cv::randn(noise_r, 0, 2);
  left += noise_l;
  right += noise_r;
  const cv::Mat d = s.plane_disparity(0.3 * kDeg, 0.0, 0.3, 5);
  const auto g = s.make().estimate(left, right, d);
  ASSERT_TRUE(g.ok()) << g.error().message;
  EXPECT_FALSE(g->refined);
  EXPECT_NEAR(g->pitch_rad / kDeg, 0.3, 0.05);
  EXPECT_GE(std::sqrt(g->covariance(0, 0)), GroundPlaneOptions{}.disparity_sigma_floor_deg * kDeg);
}

TEST(StereoGround, BadInputFailsWithAMessage) {
  const StereoSetup s;
  const GroundPlaneEstimator est = s.make();
  const auto& k = s.rect.rectified_camera().intrinsics();
  const auto empty = est.estimate(cv::Mat());
  ASSERT_FALSE(empty.ok());
  EXPECT_NE(empty.error().message.find("CV_32FC1"), std::string::npos);
  const auto small = est.estimate(cv::Mat(10, 10, CV_32FC1, cv::Scalar(5)));
  ASSERT_FALSE(small.ok());
  EXPECT_NE(small.error().message.find("10x10"), std::string::npos);
  // No valid disparity at all (OpenCV marks invalid pixels with min_disparity - 1).
  const auto none = est.estimate(cv::Mat(k.height, k.width, CV_32FC1, cv::Scalar(-1)));
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().message.find("ground points"), std::string::npos);
  // A ground tilted by 8 degrees is not the car's ground.
  const auto steep = est.estimate(s.plane_disparity(8 * kDeg, 0, 0.0, 1));
  EXPECT_FALSE(steep.ok());

  GroundPlaneOptions o;
  o.max_range_m = 2;
  EXPECT_NE(o.validate().find("max_range_m"), std::string::npos);
  EXPECT_THROW(s.make(o), std::invalid_argument);
  EXPECT_THROW(GroundPlaneEstimator(s.rect.rectified_camera(), 0.0, s.rect.T_vehicle_rectified()),
               std::invalid_argument);
}

// The feet of cones on the ground tilted by (pitch, roll), shifted by a common offset, each
// height with the options' own noise.
std::vector<core::Vec3> feet_on(double pitch, double roll, double offset, int n, core::Rng& rng,
                                const ConeGroundOptions& o = {}) {
  const core::Vec3 normal = core::rotation_from_rpy(roll, pitch, 0).row(2).transpose();
  std::vector<core::Vec3> feet;
  for (int i = 0; i < n; ++i) {
    const double x = rng.uniform(4, 20), y = rng.uniform(-4, 4);
    // On the plane n . p = 0: z = -(n_x x + n_y y) / n_z.
    const double z = -(normal.x() * x + normal.y() * y) / normal.z();
    const double sigma = o.height_sigma_m + o.height_sigma_per_m * std::hypot(x, y);
    feet.emplace_back(x, y, z + offset + rng.normal(0, sigma));
  }
  return feet;
}

TEST(ConeGround, TheTiltFromConesFeetIsUnbiasedWithinItsCovariance) {
  // 400 frames of 8 cones, tilts up to 2 degrees, a common offset of 2 cm rms: the squared
  // Mahalanobis error (2 dof) averages 2 for an exact covariance; the chi-square scaling
  // (never below 1) and the floors make it a little smaller, never larger.
  core::Rng rng(31);
  double d2_sum = 0, pitch_bias = 0;
  const int trials = 400;
  for (int t = 0; t < trials; ++t) {
    const double pitch = rng.uniform(-2, 2) * kDeg, roll = rng.uniform(-2, 2) * kDeg;
    const auto g = ground_tilt_from_cones(feet_on(pitch, roll, rng.normal(0, 0.02), 8, rng));
    ASSERT_TRUE(g.ok()) << g.error().message;
    EXPECT_GE(g->points, 7);  // the 3-sigma gate takes a good foot now and then
    const core::Vec2 e(g->pitch_rad - pitch, g->roll_rad - roll);
    d2_sum += e.dot(g->covariance.ldlt().solve(e));
    pitch_bias += e(0);
  }
  EXPECT_GT(d2_sum / trials, 1.0);
  EXPECT_LT(d2_sum / trials, 2.4);
  EXPECT_LT(std::abs(pitch_bias / trials), 0.02 * kDeg);
}

TEST(ConeGround, AFootOffTheGroundIsLeftOut) {
  core::Rng rng(32);
  auto feet = feet_on(1.0 * kDeg, -0.5 * kDeg, 0.0, 9, rng);
  const auto clean = ground_tilt_from_cones(feet);
  ASSERT_TRUE(clean.ok());
  feet[3].z() += 0.3;  // a cone on a kerb, or a cluster on the cone behind
  const auto g = ground_tilt_from_cones(feet);
  ASSERT_TRUE(g.ok()) << g.error().message;
  EXPECT_EQ(g->points, 8);
  EXPECT_LT(std::abs(g->pitch_rad - 1.0 * kDeg), 3 * std::sqrt(g->covariance(0, 0)));
  EXPECT_LT(std::abs(g->roll_rad + 0.5 * kDeg), 3 * std::sqrt(g->covariance(1, 1)));
}

TEST(ConeGround, TooFewOrCollinearConesFailWithAMessage) {
  core::Rng rng(33);
  auto two = feet_on(0, 0, 0, 2, rng);
  const auto g2 = ground_tilt_from_cones(two);
  ASSERT_FALSE(g2.ok());
  EXPECT_NE(g2.error().message.find("fewer than 3"), std::string::npos) << g2.error().message;
  // Out of range or not finite: not counted.
  auto far = feet_on(0, 0, 0, 2, rng);
  far.emplace_back(40, 0, 0);
  far.emplace_back(std::nan(""), 1, 0);
  EXPECT_FALSE(ground_tilt_from_cones(far).ok());
  // In one line straight ahead: nothing says the roll.
  std::vector<core::Vec3> line{{5, 0, 0}, {8, 0, 0.01}, {12, 0, 0}, {16, 0, -0.01}};
  const auto gl = ground_tilt_from_cones(line);
  ASSERT_FALSE(gl.ok());
  EXPECT_NE(gl.error().message.find("line"), std::string::npos) << gl.error().message;
  ConeGroundOptions bad;
  bad.height_sigma_m = 0;
  const auto gb = ground_tilt_from_cones(feet_on(0, 0, 0, 6, rng), bad);
  ASSERT_FALSE(gb.ok());
  EXPECT_NE(gb.error().message.find("height_sigma_m"), std::string::npos);
}

}  // namespace
}  // namespace conesight::stereo
