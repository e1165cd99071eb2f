// Scope: core cone classes, rule dimensions and the 7 keypoints.
#include "conesight/core/cone.h"

#include <gtest/gtest.h>

namespace conesight::core {
namespace {

TEST(Cone, RuleDimensions) {
  // Formula Student rules: small 228 x 228 x 325 mm, large 285 x 285 x 505 mm.
  for (ConeClass c : {ConeClass::kBlue, ConeClass::kYellow, ConeClass::kOrange}) {
    EXPECT_DOUBLE_EQ(cone_geometry(c).base_width, 0.228);
    EXPECT_DOUBLE_EQ(cone_geometry(c).height, 0.325);
  }
  EXPECT_DOUBLE_EQ(cone_geometry(ConeClass::kLargeOrange).base_width, 0.285);
  EXPECT_DOUBLE_EQ(cone_geometry(ConeClass::kLargeOrange).height, 0.505);
  EXPECT_EQ(cone_geometry(ConeClass::kBlue).stripes.size(), 1u);
  EXPECT_EQ(cone_geometry(ConeClass::kOrange).stripes.size(), 2u);
  EXPECT_EQ(cone_geometry(ConeClass::kLargeOrange).stripes.size(), 2u);
}

TEST(Cone, KeypointsSeenFromAnEyeAreWhereItsSightLinesTouchTheBody) {
  for (int ci = 0; ci < kNumConeClasses; ++ci) {
    const auto c = static_cast<ConeClass>(ci);
    const auto& g = cone_geometry(c);
    const double k = (g.body_radius_bottom - g.body_radius_top) / (g.top_height - g.base_thickness);
    for (const auto& [rho, h] : {std::pair{5.0, 1.2}, {12.0, 1.2}, {3.0, 0.2}, {40.0, 0.1}}) {
      const Vec3 eye(0, -rho, h);  // the view-aligned frame's viewer side
      const auto kp = cone_keypoints_seen_from(c, rho, h);
      const auto flat = cone_keypoints(c);
      EXPECT_EQ(kp[0], flat[0]);  // the apex does not move
      for (int i = 1; i < kNumKeypoints; ++i) {
        // On the body at its height, and the sight line is tangent: orthogonal to the
        // surface normal (cos phi, sin phi, k) of r(z) = r0 - k z.
        const double r = std::hypot(kp[i].x(), kp[i].y());
        EXPECT_NEAR(r, g.radius_at(kp[i].z()), 1e-12);
        EXPECT_DOUBLE_EQ(kp[i].z(), flat[i].z());
        const Vec3 n(kp[i].x() / r, kp[i].y() / r, k);
        EXPECT_NEAR((kp[i] - eye).normalized().dot(n.normalized()), 0.0, 1e-9) << rho << " " << h;
        EXPECT_EQ(kp[i].x() < 0, flat[i].x() < 0);  // left stays left
        // Seen from above the body's top, the silhouette lies behind the axis plane.
        if (h > g.top_height) {
          EXPECT_GT(kp[i].y(), 0.0);
        }
      }
    }
  }
}

TEST(Cone, KeypointsLieOnTheSilhouetteAndAreOrdered) {
  for (int ci = 0; ci < kNumConeClasses; ++ci) {
    const auto c = static_cast<ConeClass>(ci);
    const auto& g = cone_geometry(c);
    const auto kp = cone_keypoints(c);
    EXPECT_DOUBLE_EQ(kp[0].z(), g.height);
    for (int i = 1; i < kNumKeypoints; i += 2) {
      // Pairs are mirror images, left has negative x (viewer's left), on the body's radius.
      EXPECT_DOUBLE_EQ(kp[i].z(), kp[i + 1].z());
      EXPECT_LT(kp[i].x(), 0);
      EXPECT_DOUBLE_EQ(kp[i].x(), -kp[i + 1].x());
      EXPECT_NEAR(kp[i + 1].x(), g.radius_at(kp[i].z()), 1e-12);
      EXPECT_DOUBLE_EQ(kp[i].y(), 0.0);
    }
    EXPECT_GT(kp[1].z(), kp[3].z());
    EXPECT_GT(kp[3].z(), kp[5].z());
  }
}

TEST(Cone, ClassNamesRoundTripAndAliases) {
  for (int ci = 0; ci < kNumConeClasses; ++ci) {
    const auto c = static_cast<ConeClass>(ci);
    EXPECT_EQ(parse_cone_class(cone_class_name(c)), c);
  }
  EXPECT_EQ(parse_cone_class("big_orange"), ConeClass::kLargeOrange);
  EXPECT_EQ(parse_cone_class("Large-Orange-Cone"), ConeClass::kLargeOrange);
  EXPECT_EQ(parse_cone_class("left"), ConeClass::kBlue);
  EXPECT_FALSE(parse_cone_class("purple_cone").has_value());
  EXPECT_EQ(keypoint_name(3), "mid_L_bot");
}

}  // namespace
}  // namespace conesight::core
