// Scope: stereo — rectification from the rig, SGM disparity and per-box cone clustering on
// rendered frames of the synthetic world with exact ground truth; bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "conesight/sim/simulator.h"
#include "conesight/stereo/cone_cluster.h"
#include "conesight/stereo/disparity.h"

namespace conesight::stereo {
namespace {

const sim::CameraFrame& camera(const sim::SimFrame& f, const std::string& name) {
  for (const auto& c : f.cameras)
    if (c.camera == name) return c;
  throw std::out_of_range(name);
}

struct Frames {
  std::unique_ptr<sim::Simulator> sim;
  std::vector<sim::SimFrame> frames;
};

const Frames& frames() {
  static const Frames f = [] {
    Frames out;
    sim::SimulatorOptions o;
    o.seed = 101;
    o.frames = 40;
    o.drive.start_speed = 8.0;
    o.world.randomize_sensor = false;  // noise-free JPEG-free images: geometry only
    out.sim = std::make_unique<sim::Simulator>(core::default_rig(), o);
    for (int i = 0; i < 40; i += 8) out.frames.push_back(out.sim->frame(i));
    return out;
  }();
  return f;
}

TEST(Stereo, SimulatorRigNeedsNoRectification) {
  const StereoRectifier rect(frames().sim->rig());
  EXPECT_TRUE(rect.is_identity());
  EXPECT_NEAR(rect.baseline_m(), 0.10, 1e-9);
}

TEST(Stereo, ToedInPairGetsARectificationThatKeepsTheBaseline) {
  // A right camera yawed by 1 degree is not a rectified pair: the rectifier must build maps
  // (not the identity), keep the baseline and the image size.
  core::Rig rig = core::default_rig();
  auto& right = rig.cameras.at("stereo_right");
  right.T_vehicle_camera.linear() = core::rotation_from_rpy(0, 3 * M_PI / 180, 1 * M_PI / 180) *
                                    core::rotation_body_from_optical();
  const StereoRectifier rect(rig);
  EXPECT_FALSE(rect.is_identity());
  EXPECT_NEAR(rect.baseline_m(), 0.10, 1e-9);
  cv::Mat l(rig.camera("stereo_left").model().height(), rig.camera("stereo_left").model().width(),
            CV_8UC1, cv::Scalar(0));
  cv::Mat r = l.clone(), lo, ro;
  rect.rectify(l, r, lo, ro);
  EXPECT_EQ(lo.size(), l.size());
}

TEST(Stereo, SgmDisparityMatchesTheTruthOnCones) {
  // On the cone-coloured pixels the clustering uses (HSV S and V >= 0.3), SGM must find a
  // disparity for most and be sub-pixel: the paper's FPGA SGM reached 0.15 px effective after
  // averaging; per pixel on noisy 800x320 images a median well under half a pixel is expected.
  const DisparityEstimator sgm;
  std::vector<double> errors;
  int total = 0;
  for (const auto& f : frames().frames) {
    const auto& left = camera(f, "stereo_left");
    const auto& right = camera(f, "stereo_right");
    const auto d = sgm.compute(left.image, right.image);
    ASSERT_TRUE(d.ok()) << d.error().message;
    cv::Mat hsv;
    cv::cvtColor(left.image, hsv, cv::COLOR_BGR2HSV);
    for (const auto& l : left.labels.cones) {
      if (l.occlusion > 0.1) continue;
      for (int v = static_cast<int>(l.box.y_min + 1); v < l.box.y_max - 1; ++v)
        for (int u = static_cast<int>(l.box.x_min + 1); u < l.box.x_max - 1; ++u) {
          const auto px = hsv.at<cv::Vec3b>(v, u);
          const float truth = f.disparity.at<float>(v, u);
          if (px[1] < 77 || px[2] < 77 || truth <= 0) continue;
          ++total;
          const float est = d->at<float>(v, u);
          if (est > 0) errors.push_back(std::abs(est - truth));
        }
    }
  }
  ASSERT_GT(total, 200);
  std::sort(errors.begin(), errors.end());
  EXPECT_GT(static_cast<double>(errors.size()) / total, 0.8);
  EXPECT_LT(errors[errors.size() / 2], 0.4);
}

TEST(Stereo, ClusteringWithTrueDisparityFindsTheConeAndTheBiasCorrectionHelps) {
  const auto& rig = frames().sim->rig();
  const StereoRectifier rect(rig);
  const ConeClusterLocalizer corrected(rect.rectified_camera(), rect.baseline_m(),
                                       rect.T_vehicle_rectified());
  ClusterOptions raw_options;
  raw_options.correct_surface_bias = false;
  const ConeClusterLocalizer raw(rect.rectified_camera(), rect.baseline_m(),
                                 rect.T_vehicle_rectified(), raw_options);
  double err_corrected = 0, err_raw = 0;
  int n = 0;
  for (const auto& f : frames().frames) {
    const auto& left = camera(f, "stereo_left");
    for (const auto& l : left.labels.cones) {
      if (l.occlusion > 0.1 || l.truncation > 0 || l.box.height() < 8 || !l.upright) continue;
      const auto a = corrected.localize(left.image, f.disparity, l.box, l.cone_class);
      const auto b = raw.localize(left.image, f.disparity, l.box, l.cone_class);
      ASSERT_TRUE(a.ok()) << a.error().message;
      ASSERT_TRUE(b.ok());
      // Distance to the true base centre in the ground plane: the raw centroid also sits above
      // the ground, which is not an error of range.
      auto ground_err = [&](const core::Vec3& p) {
        return (p - l.p_cone_in_vehicle).head<2>().norm();
      };
      EXPECT_NEAR(a->p_cone_in_vehicle.z(), l.p_cone_in_vehicle.z(), 0.1)
          << "cone " << l.cone_id << " class " << static_cast<int>(l.cone_class) << " at "
          << l.distance_m << " m, box h " << l.box.height() << ", est "
          << a->p_cone_in_vehicle.transpose() << " truth " << l.p_cone_in_vehicle.transpose()
          << " pts " << a->cluster_points << "/" << a->points << " hue " << a->cluster_hue_deg;
      err_corrected += ground_err(a->p_cone_in_vehicle);
      err_raw += ground_err(rect.T_vehicle_rectified() * b->p_cone_in_camera);
      EXPECT_LT(ground_err(a->p_cone_in_vehicle), 0.15)
          << "cone " << l.cone_id << " at " << l.distance_m << " m";
      EXPECT_GT(a->cluster_points, 5);
      ++n;
    }
  }
  ASSERT_GE(n, 5);
  // A small cone's near surface is ~7 cm in front of its axis (pi/4 * 9 cm at the base).
  EXPECT_LT(err_corrected / n, 0.6 * err_raw / n);
}

// A hand-painted scene for the cluster choice: cones' triangles at their disparities in front
// of other coloured things at others, on grey (no hue); BGR colours, HSV hue in the comments.
struct PaintedScene {
  StereoRectifier rect{frames().sim->rig()};
  ConeClusterLocalizer loc{rect.rectified_camera(), rect.baseline_m(), rect.T_vehicle_rectified()};
  cv::Mat image, disparity;

  PaintedScene() {
    const core::CameraModel cam = rect.rectified_camera();
    image = cv::Mat(cam.height(), cam.width(), CV_8UC3, cv::Scalar(90, 90, 90));
    disparity = cv::Mat(cam.height(), cam.width(), CV_32FC1, cv::Scalar(0));
  }
  void paint(int u, int v, const cv::Vec3b& bgr, float d) {
    image.at<cv::Vec3b>(v, u) = bgr;
    disparity.at<float>(v, u) = d;
  }
};

const cv::Vec3b kYellow(30, 200, 230);  // hue 51
const cv::Vec3b kBlue(220, 110, 40);    // hue 217
const core::Box kBox{300, 150, 360, 220};

// The cone: a triangle with its apex at the box's top centre and its base along the bottom,
// 0.6 of the box wide.
bool in_cone(const core::Box& b, int u, int v) {
  const double t = (v - b.y_min) / b.height();  // 0 at the apex, 1 at the base
  return t >= 0 && t <= 1 && std::abs(u - 0.5 * (b.x_min + b.x_max)) <= 0.3 * t * b.width();
}

TEST(Stereo, SunlitGrassBehindAYellowConeDoesNotWinTheBox) {
  PaintedScene p;
  // The cone at disparity 21; yellow-green grass (hue 80) at 16 everywhere else in the box:
  // more grass points than cone points.
  for (int v = 150; v < 220; ++v)
    for (int u = 300; u < 360; ++u)
      in_cone(kBox, u, v) ? p.paint(u, v, kYellow, 21.f) : p.paint(u, v, {40, 190, 140}, 16.f);
  const auto est = p.loc.localize(p.image, p.disparity, kBox, core::ConeClass::kYellow);
  ASSERT_TRUE(est.ok()) << est.error().message;
  EXPECT_NEAR(est->disparity_px, 21.0, 0.5) << "hue " << est->cluster_hue_deg;
}

TEST(Stereo, ASameColourConeInTheBoxCornerDoesNotWinTheBox) {
  PaintedScene p;
  for (int v = 150; v < 220; ++v)
    for (int u = 300; u < 360; ++u) {
      if (u >= 340 && v < 175) {
        p.paint(u, v, kBlue, 14.f);  // the next cone of the row, farther, in the top right
      } else if (in_cone(kBox, u, v)) {
        // The box's own cone, most of its pixels without disparity (as near the image border):
        // fewer valid points than the corner's cone.
        p.paint(u, v, kBlue, (u + v) % 8 == 0 ? 16.5f : 0.f);
      }
    }
  const auto est = p.loc.localize(p.image, p.disparity, kBox, core::ConeClass::kBlue);
  ASSERT_TRUE(est.ok()) << est.error().message;
  EXPECT_NEAR(est->disparity_px, 16.5, 0.5) << est->cluster_points << " of " << est->points;
}

TEST(Stereo, ASameColourConeInFrontIsToldByItsBoxAndLeftOut) {
  PaintedScene p;
  const core::Box far{300, 150, 330, 190};
  const core::Box near{280, 160, 320, 230};  // its base is lower in the image: nearer
  for (int v = 140; v < 240; ++v)
    for (int u = 270; u < 340; ++u) {
      if (u > near.x_min && u < near.x_max && v > near.y_min && v < near.y_max) {
        p.paint(u, v, kBlue, 14.f);  // the near cone hides the far one's lower left
      } else if (in_cone(far, u, v)) {
        p.paint(u, v, kBlue, 10.f);
      }
    }
  // On its own the far box is mostly the near cone.
  const auto alone = p.loc.localize(p.image, cv::Mat(), p.disparity, far, core::ConeClass::kBlue);
  ASSERT_TRUE(alone.ok()) << alone.error().message;
  EXPECT_NEAR(alone->disparity_px, 14.0, 0.5);
  // With the frame's boxes the near cone's pixels are left out of the far box.
  const auto told =
      p.loc.localize(p.image, cv::Mat(), p.disparity, far, core::ConeClass::kBlue, {far, near});
  ASSERT_TRUE(told.ok()) << told.error().message;
  EXPECT_NEAR(told->disparity_px, 10.0, 0.5);
  // And the near cone keeps its own box: the far box does not reach lower.
  const auto near_est =
      p.loc.localize(p.image, cv::Mat(), p.disparity, near, core::ConeClass::kBlue, {far, near});
  ASSERT_TRUE(near_est.ok());
  EXPECT_NEAR(near_est->disparity_px, 14.0, 0.5);
}

// Yellow with brightness stripes across it (period 7 px) at column u, so that a shift changes
// the picture.
cv::Vec3b striped_yellow(double u) {
  const double k = 0.75 + 0.25 * std::sin(2 * M_PI * u / 7);
  return cv::Vec3b(cv::saturate_cast<uchar>(kYellow[0] * k),
                   cv::saturate_cast<uchar>(kYellow[1] * k),
                   cv::saturate_cast<uchar>(kYellow[2] * k));
}

// A textured cone whose right image is shifted by 21.3 px, in a disparity map that says 21
// (SGM's pixel locking): the sub-pixel fit finds the shift, and its result is weighted
// against SGM's median by their variances.
TEST(Stereo, TheSubPixelFitFindsTheShiftAndIsWeightedAgainstSgm) {
  PaintedScene p;
  const double d_true = 21.3;
  cv::Mat right(p.image.size(), CV_8UC3, cv::Scalar(90, 90, 90));
  for (int v = 150; v < 220; ++v) {
    for (int u = 300; u < 360; ++u) {
      if (in_cone(kBox, u, v)) p.paint(u, v, striped_yellow(u), 21.f);
    }
    // The right image at column x shows what the left shows at x + d_true; the texture runs
    // a pixel past the cone's outline, so that the fit's interpolation at the outline sees
    // the cone rather than an outline rounded to whole pixels.
    for (int x = 250; x < 360; ++x) {
      const double u = x + d_true;
      const int u0 = static_cast<int>(std::floor(u));
      if (in_cone(kBox, u0 - 1, v) || in_cone(kBox, u0, v) || in_cone(kBox, u0 + 1, v) ||
          in_cone(kBox, u0 + 2, v)) {
        right.at<cv::Vec3b>(v, x) = striped_yellow(u);
      }
    }
  }
  const auto run = [&](double sgm_sigma_px) {
    ClusterOptions o;
    o.disparity_sigma_px = sgm_sigma_px;
    const ConeClusterLocalizer loc(p.rect.rectified_camera(), p.rect.baseline_m(),
                                   p.rect.T_vehicle_rectified(), o);
    const auto est = loc.localize(p.image, right, p.disparity, kBox, core::ConeClass::kYellow);
    EXPECT_TRUE(est.ok()) << est.error().message;
    return est.ok() ? *est : StereoConeEstimate{};
  };
  const StereoConeEstimate fit_only = run(1e3), sgm_only = run(1e-4), by_default = run(0.2);
  ASSERT_TRUE(fit_only.disparity_refined);
  EXPECT_NEAR(fit_only.disparity_px, d_true, 0.05);
  EXPECT_GT(fit_only.disparity_fit_sigma_px, 0);
  EXPECT_LT(fit_only.disparity_fit_sigma_px, 0.05);
  EXPECT_NEAR(sgm_only.disparity_px, 21.0, 1e-3);
  // Hundreds of pixels: the fit is far surer than SGM's 0.2 px and carries the default.
  EXPECT_NEAR(by_default.disparity_px, fit_only.disparity_px, 0.02);
  // Equal variances: the mean of the two.
  const StereoConeEstimate equal = run(fit_only.disparity_fit_sigma_px);
  EXPECT_NEAR(equal.disparity_px, 0.5 * (21.0 + fit_only.disparity_px), 1e-6);
}

// Pixels of another surface in the cone's cluster (here a yellow board just behind the cone's
// left edge, 0.7 px less disparity, close enough in depth and colour to join the cone's
// cluster) pull the one-shift fit towards their disparity; left out by SGM's disparity
// (ClusterOptions::fit_disparity_gate_px) they do not.
TEST(Stereo, PixelsOfAnotherSurfaceAreLeftOutOfTheSubPixelFit) {
  PaintedScene p;
  const double d_cone = 21.3, d_board = 20.6;
  cv::Mat right(p.image.size(), CV_8UC3, cv::Scalar(90, 90, 90));
  // The board: the box's left third, behind the cone, in the box's lower half.
  const auto in_board = [](int u, int v) { return u >= 300 && u < 322 && v >= 185 && v < 220; };
  for (int v = 150; v < 220; ++v) {
    for (int u = 300; u < 360; ++u) {
      if (in_cone(kBox, u, v)) {
        p.paint(u, v, striped_yellow(u), 21.f);
      } else if (in_board(u, v)) {
        p.paint(u, v, striped_yellow(u + 3), 20.5f);
      }
    }
    // The right image: the cone where it covers, else the board, each at its own shift.
    for (int x = 250; x < 360; ++x) {
      const double uc = x + d_cone, ub = x + d_board;
      const int c0 = static_cast<int>(std::floor(uc)), b0 = static_cast<int>(std::floor(ub));
      if (in_cone(kBox, c0, v) || in_cone(kBox, c0 + 1, v)) {
        right.at<cv::Vec3b>(v, x) = striped_yellow(uc);
      } else if (in_board(b0, v) || in_board(b0 + 1, v)) {
        right.at<cv::Vec3b>(v, x) = striped_yellow(ub + 3);
      }
    }
  }
  const auto run = [&](double gate_px) {
    ClusterOptions o;
    o.disparity_sigma_px = 1e3;  // the fit alone
    o.fit_disparity_gate_px = gate_px;
    const ConeClusterLocalizer loc(p.rect.rectified_camera(), p.rect.baseline_m(),
                                   p.rect.T_vehicle_rectified(), o);
    const auto est = loc.localize(p.image, right, p.disparity, kBox, core::ConeClass::kYellow);
    EXPECT_TRUE(est.ok()) << est.error().message;
    return est.ok() ? *est : StereoConeEstimate{};
  };
  const StereoConeEstimate all = run(0), gated = run(ClusterOptions{}.fit_disparity_gate_px);
  ASSERT_TRUE(all.disparity_refined && gated.disparity_refined);
  EXPECT_NEAR(gated.disparity_px, d_cone, 0.05);
  EXPECT_GT(std::abs(all.disparity_px - d_cone), 0.1) << all.disparity_px;
}

// The fit's sigma is not overconfident when the image noise is correlated between
// neighbouring pixels, as a camera's is through its blur: a textured cone seen through noise
// blurred over ~1 px, 120 times, the fits' spread against the reported sigma. (White noise
// this strong on a texture this fine adds the bilinear interpolation's own bias, which no
// sigma describes; blur makes the noise smooth and the fit unbiased.)
TEST(Stereo, TheSubPixelFitsSigmaCountsCorrelatedPixelsAsFewer) {
  PaintedScene p;
  const double d_true = 21.3;
  const auto texture = [](double u, int v) {
    return 150 + 40 * std::sin(2 * M_PI * u / 7) + 20 * std::sin(2 * M_PI * v / 11);
  };
  ClusterOptions o;
  o.disparity_sigma_px = 1e3;  // the fit alone
  const ConeClusterLocalizer loc(p.rect.rectified_camera(), p.rect.baseline_m(),
                                 p.rect.T_vehicle_rectified(), o);
  cv::RNG rng(7);
  const auto noise = [&] {  // blurred by 1.2 px, 6 grey levels
    cv::Mat n(p.image.size(), CV_32FC1);
    rng.fill(n, cv::RNG::NORMAL, 0, 1);
    cv::GaussianBlur(n, n, cv::Size(0, 0), 1.2);
    cv::Scalar mean, sd;
    cv::meanStdDev(n, mean, sd);
    return cv::Mat(n * (6.0 / sd[0]));
  };
  // Yellow whose brightness carries the texture: hue and saturation stay the cone's.
  const auto shade = [](double g) {
    return cv::Vec3b(cv::saturate_cast<uchar>(kYellow[0] * g),
                     cv::saturate_cast<uchar>(kYellow[1] * g),
                     cv::saturate_cast<uchar>(kYellow[2] * g));
  };
  std::vector<double> errors, sigmas;
  for (int t = 0; t < 120; ++t) {
    const cv::Mat nl = noise(), nr = noise();
    cv::Mat left = p.image.clone(), right(p.image.size(), CV_8UC3, cv::Scalar(90, 90, 90));
    for (int v = 150; v < 220; ++v) {
      for (int u = 300; u < 360; ++u) {
        if (!in_cone(kBox, u, v)) continue;
        const double g = (texture(u, v) + nl.at<float>(v, u)) / 150;
        left.at<cv::Vec3b>(v, u) = shade(g);
        p.disparity.at<float>(v, u) = 21.f;
      }
      for (int x = 250; x < 345; ++x) {
        const double g = (texture(x + d_true, v) + nr.at<float>(v, x)) / 150;
        right.at<cv::Vec3b>(v, x) = shade(g);
      }
    }
    const auto est = loc.localize(left, right, p.disparity, kBox, core::ConeClass::kYellow);
    EXPECT_TRUE(est.ok() && est->disparity_refined);
    if (!est.ok()) continue;
    errors.push_back(est->disparity_px - d_true);
    sigmas.push_back(est->disparity_fit_sigma_px);
  }
  double se = 0;
  for (double e : errors) se += e * e;
  std::sort(sigmas.begin(), sigmas.end());
  const double rms = std::sqrt(se / errors.size()), sigma = sigmas[sigmas.size() / 2];
  // 120 trials: the rms is within about 6.5 % of the true spread (1 sigma), so a sigma that
  // is not overconfident gives a ratio below 1.2; counted as independent pixels it is 1.37.
  // The correlation sum is conservative for noise alone (docs/localization.md): not below 0.5.
  EXPECT_LT(rms / sigma, 1.2) << rms << " vs " << sigma;
  EXPECT_GT(rms / sigma, 0.5) << rms << " vs " << sigma;
}

TEST(Stereo, TheValueFilterCanFollowTheFramesExposure) {
  // A dim frame: grey road at V 0.16, a brighter sky band (the top 20 rows, 6 % of the
  // pixels) at V 0.46, and a blue cone at V 0.20 (S 0.82): below the paper's fixed 0.3, above
  // 0.3 of the frame's bright level.
  PaintedScene p;
  p.image.setTo(cv::Scalar(40, 40, 40));
  p.image.rowRange(0, 20).setTo(cv::Scalar(117, 117, 117));
  for (int v = 150; v < 220; ++v)
    for (int u = 300; u < 360; ++u)
      if (in_cone(kBox, u, v)) p.paint(u, v, {51, 26, 9}, 18.f);
  // The paper's fixed threshold (exposure_percentile 0) drops the whole cone.
  ClusterOptions fixed_options;
  fixed_options.exposure_percentile = 0;
  const ConeClusterLocalizer fixed(p.rect.rectified_camera(), p.rect.baseline_m(),
                                   p.rect.T_vehicle_rectified(), fixed_options);
  const auto lost = fixed.localize(p.image, p.disparity, kBox, core::ConeClass::kBlue);
  ASSERT_FALSE(lost.ok());
  EXPECT_NE(lost.error().message.find("too few coloured points"), std::string::npos);
  // Relative to the frame's 99th percentile (the default) it is kept.
  EXPECT_EQ(ClusterOptions().exposure_percentile, 0.99);
  const ConeClusterLocalizer& rel = p.loc;
  const auto dim = rel.localize(p.image, p.disparity, kBox, core::ConeClass::kBlue);
  ASSERT_TRUE(dim.ok()) << dim.error().message;
  EXPECT_NEAR(dim->disparity_px, 18.0, 0.5);
  // The frame's bright level is the sky band's V, once per frame for all its boxes; off: 1.
  const double exposure = rel.exposure_reference(p.image);
  EXPECT_NEAR(exposure, 117 / 255.0, 1e-9);
  EXPECT_EQ(fixed.exposure_reference(p.image), 1.0);
  const auto passed =
      rel.localize(p.image, cv::Mat(), p.disparity, kBox, core::ConeClass::kBlue, {}, exposure);
  ASSERT_TRUE(passed.ok());
  EXPECT_EQ(passed->disparity_px, dim->disparity_px);
  // Fully exposed (a white band, 6 % of the pixels): the fixed threshold again.
  p.image.rowRange(0, 20).setTo(cv::Scalar(255, 255, 255));
  EXPECT_FALSE(rel.localize(p.image, p.disparity, kBox, core::ConeClass::kBlue).ok());
  ClusterOptions bad;
  bad.exposure_percentile = 0.3;
  EXPECT_NE(bad.validate().find("exposure_percentile"), std::string::npos);
}

TEST(Stereo, BadInputFailsWithAReason) {
  const auto& f = frames().frames.front();
  const auto& left = camera(f, "stereo_left");
  const StereoRectifier rect(frames().sim->rig());
  const ConeClusterLocalizer loc(rect.rectified_camera(), rect.baseline_m(),
                                 rect.T_vehicle_rectified());
  auto r = loc.localize(left.image, f.disparity, core::Box{10, 10, 10, 20}, core::ConeClass::kBlue);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("empty"), std::string::npos);
  r = loc.localize(left.image, f.disparity, core::Box{5000, 10, 5100, 40}, core::ConeClass::kBlue);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("outside"), std::string::npos);
  const cv::Mat none(f.disparity.size(), CV_32FC1, cv::Scalar(0));
  r = loc.localize(left.image, none, core::Box{100, 100, 140, 150}, core::ConeClass::kBlue);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("no valid disparity"), std::string::npos);
  const DisparityEstimator sgm;
  EXPECT_FALSE(sgm.compute(left.image, cv::Mat()).ok());
  DisparityOptions bad;
  bad.num_disparities = 100;
  EXPECT_NE(bad.validate().find("multiple of 16"), std::string::npos);
}

}  // namespace
}  // namespace conesight::stereo
