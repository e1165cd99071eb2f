// Renderer ground truth: ids, boxes and depth against analytic geometry of a hand-made
// scene seen through a pinhole camera.

#include "conesight/sim/renderer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "conesight/core/cone.h"

namespace conesight::sim {
namespace {

constexpr int kW = 640, kH = 480;
constexpr double kF = 600.0;

core::CameraModel pinhole() {
  core::CameraIntrinsics k;
  k.width = kW;
  k.height = kH;
  k.fx = k.fy = kF;
  k.cx = (kW - 1) / 2.0;
  k.cy = (kH - 1) / 2.0;
  return core::CameraModel(k);
}

/// Camera at (0, 0, height) looking along world +x, level (world = body frame).
core::Transform camera_pose(double height) {
  core::Transform T = core::Transform::Identity();
  T.linear() = core::rotation_body_from_optical();
  T.translation() = core::Vec3(0, 0, height);
  return T;
}

ConeInstance cone(int id, core::ConeClass c, double x, double y, double yaw = 0.3) {
  ConeInstance ci;
  ci.id = id;
  ci.cone_class = c;
  ci.T_world_cone = core::make_transform({x, y, 0}, 0, 0, yaw);
  ci.appearance_seed = static_cast<std::uint32_t>(id * 7 + 1);
  return ci;
}

Scene small_scene() {
  Scene s;
  s.cones.push_back(cone(10, core::ConeClass::kBlue, 6.0, 0.4));
  s.cones.push_back(cone(11, core::ConeClass::kYellow, 7.0, -0.9));
  s.cones.push_back(cone(12, core::ConeClass::kLargeOrange, 9.0, 1.3));
  s.cones.push_back(cone(13, core::ConeClass::kOrange, 5.0, -0.2));
  // No centreline: flat asphalt everywhere, no lines.
  return s;
}

RenderRequest request(double height = 1.0) {
  RenderRequest r;
  r.camera = pinhole();
  r.T_world_camera = camera_pose(height);
  r.noise_seed = 42;
  return r;
}

/// Pixel of a world point.
core::Vec2 pixel_of(const RenderRequest& r, const core::Vec3& p_world) {
  const auto px = r.camera.project(r.T_world_camera.inverse() * p_world);
  EXPECT_TRUE(px.has_value());
  return px.value_or(core::Vec2(-1, -1));
}

int id_at(const RenderOutput& out, int x, int y) {
  if (x < 0 || y < 0 || x >= out.object_id.cols || y >= out.object_id.rows)
    return std::numeric_limits<int>::min();
  return out.object_id.at<int>(y, x);
}

/// True when a pixel within `radius` pixels (Chebyshev) of p has the id.
bool id_near(const RenderOutput& out, const core::Vec2& p, int id, int radius) {
  const int x0 = static_cast<int>(std::lround(p.x())), y0 = static_cast<int>(std::lround(p.y()));
  for (int dy = -radius; dy <= radius; ++dy)
    for (int dx = -radius; dx <= radius; ++dx)
      if (id_at(out, x0 + dx, y0 + dy) == id) return true;
  return false;
}

/// Keypoints of a cone in the world, in its view-aligned frame as seen from the camera.
std::array<core::Vec3, core::kNumKeypoints> world_keypoints(const ConeInstance& c,
                                                            const core::Vec3& camera) {
  const core::Vec3 base = c.T_world_cone.translation();
  core::Vec3 away = base - camera;
  away.z() = 0;
  away.normalize();
  const core::Vec3 right(away.y(), -away.x(), 0);  // viewer's right, looking along `away`
  std::array<core::Vec3, core::kNumKeypoints> out;
  const auto kp = core::cone_keypoints(c.cone_class);
  for (int i = 0; i < core::kNumKeypoints; ++i)
    out[i] = base + kp[i].x() * right + kp[i].y() * away + kp[i].z() * core::Vec3::UnitZ();
  return out;
}

const ConePixels* find(const RenderOutput& out, int id) {
  for (const auto& c : out.cones)
    if (c.cone_id == id) return &c;
  return nullptr;
}

TEST(Renderer, OutputBuffersHaveTheCameraSizeAndTypes) {
  const Renderer r(small_scene());
  const RenderOutput out = r.render(request());
  ASSERT_EQ(out.image.type(), CV_8UC3);
  ASSERT_EQ(out.depth.type(), CV_32FC1);
  ASSERT_EQ(out.object_id.type(), CV_32SC1);
  EXPECT_EQ(out.image.cols, kW);
  EXPECT_EQ(out.image.rows, kH);
  EXPECT_EQ(out.depth.size(), out.image.size());
  EXPECT_EQ(out.object_id.size(), out.image.size());
  EXPECT_EQ(out.cones.size(), 4u);
}

TEST(Renderer, ProjectedKeypointsLandOnTheirCone) {
  const Scene scene = small_scene();
  const Renderer r(scene);
  const RenderRequest req = request();
  const RenderOutput out = r.render(req);
  const core::Vec3 cam = req.T_world_camera.translation();
  for (const ConeInstance& c : scene.cones) {
    SCOPED_TRACE("cone " + std::to_string(c.id));
    const core::ConeGeometry& g = core::cone_geometry(c.cone_class);
    // Base-plate centre (inside the plate: its projection is covered by the plate's front).
    const core::Vec2 base = pixel_of(req, c.T_world_cone * core::Vec3(0, 0, 0));
    EXPECT_TRUE(id_near(out, base, c.id, 0)) << base.transpose();
    // Apex on the blunt top: within a pixel (the cap is only a few pixels wide).
    const auto kp = world_keypoints(c, cam);
    EXPECT_TRUE(id_near(out, pixel_of(req, kp[0]), c.id, 1));
    // Silhouette points (stripe corners, body base): within 1 px of a cone pixel, and the
    // point a little inside the silhouette is on the cone exactly.
    for (int i = 1; i < core::kNumKeypoints; ++i) {
      const core::Vec2 p = pixel_of(req, kp[i]);
      EXPECT_TRUE(id_near(out, p, c.id, 1)) << core::keypoint_name(i) << " " << p.transpose();
      const core::Vec3 axis_point = c.T_world_cone.translation() + core::Vec3(0, 0, kp[i].z());
      // 2 pixels inside the silhouette, along the horizontal towards the axis.
      const double r_px = kF * g.radius_at(kp[i].z()) / (kp[i] - cam).norm();
      const core::Vec3 inside = axis_point + (kp[i] - axis_point) * std::max(0.0, 1 - 2 / r_px);
      EXPECT_EQ(id_at(out, static_cast<int>(std::lround(pixel_of(req, inside).x())),
                      static_cast<int>(std::lround(pixel_of(req, inside).y()))),
                c.id)
          << core::keypoint_name(i);
    }
    // A point a few pixels outside the silhouette is not this cone.
    const core::Vec3 axis_mid = c.T_world_cone.translation() + core::Vec3(0, 0, kp[3].z());
    const core::Vec3 outside = axis_mid + (kp[3] - axis_mid) * 1.6;
    const core::Vec2 po = pixel_of(req, outside);
    EXPECT_NE(
        id_at(out, static_cast<int>(std::lround(po.x())), static_cast<int>(std::lround(po.y()))),
        c.id);
  }
}

TEST(Renderer, KnockedOverConeIsIntersectedInItsOwnFrame) {
  Scene s;
  ConeInstance c = cone(5, core::ConeClass::kBlue, 6.0, 0.0);
  // Lying on its side, apex pointing to the viewer's left (world +y).
  c.T_world_cone = core::make_transform({6.0, 0.0, 0.09}, -M_PI / 2, 0, 0);
  c.knocked_over = true;
  s.cones.push_back(c);
  const Renderer r(s);
  const RenderRequest req = request();
  const RenderOutput out = r.render(req);
  const core::ConeGeometry& g = core::cone_geometry(c.cone_class);
  // Points on the axis inside the body, from the plate to near the tip.
  for (double z : {0.05, 0.15, 0.25, g.top_height - 0.01}) {
    const core::Vec2 p = pixel_of(req, c.T_world_cone * core::Vec3(0, 0, z));
    EXPECT_TRUE(id_near(out, p, 5, 1)) << "z=" << z;
  }
  // Where an upright cone's apex would be there is no cone.
  const core::Vec2 up = pixel_of(req, core::Vec3(6.0, 0.0, 0.3));
  EXPECT_NE(id_at(out, static_cast<int>(up.x()), static_cast<int>(up.y())), 5);
}

TEST(Renderer, VisibleBoxIsTightToTheIdMask) {
  const Renderer r(small_scene());
  const RenderOutput out = r.render(request());
  ASSERT_FALSE(out.cones.empty());
  for (const ConePixels& cp : out.cones) {
    int n = 0, x0 = kW, y0 = kH, x1 = -1, y1 = -1;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x)
        if (out.object_id.at<int>(y, x) == cp.cone_id) {
          ++n;
          x0 = std::min(x0, x);
          y0 = std::min(y0, y);
          x1 = std::max(x1, x);
          y1 = std::max(y1, y);
        }
    EXPECT_EQ(cp.visible_pixels, n);
    ASSERT_GT(n, 0);
    // Pixel edges (docs/conventions.md): columns x0..x1 span x0 - 0.5 .. x1 + 0.5.
    EXPECT_EQ(cp.visible_box.x_min, x0 - 0.5);
    EXPECT_EQ(cp.visible_box.y_min, y0 - 0.5);
    EXPECT_EQ(cp.visible_box.x_max, x1 + 0.5);
    EXPECT_EQ(cp.visible_box.y_max, y1 + 0.5);
    EXPECT_LE(cp.visible_pixels, cp.unoccluded_pixels);
  }
}

TEST(Renderer, GroundDepthIsTheRayPlaneDepth) {
  const Renderer r(small_scene());
  const RenderRequest req = request(1.0);
  const RenderOutput out = r.render(req);
  int checked = 0;
  for (int y = kH / 2 + 10; y < kH; y += 37)
    for (int x = 3; x < kW; x += 53) {
      if (out.object_id.at<int>(y, x) != kIdGround) continue;
      const core::Vec3 d = req.camera.backproject(core::Vec2(x, y));
      const core::Vec3 dw = req.T_world_camera.linear() * d;
      ASSERT_LT(dw.z(), 0);
      const double t = -1.0 / dw.z();
      const double z_expected = t * d.z();
      EXPECT_NEAR(out.depth.at<float>(y, x), z_expected, 1e-5 * z_expected + 1e-6) << x << "," << y;
      ++checked;
    }
  EXPECT_GT(checked, 20);
}

TEST(Renderer, ConeDepthIsNearTheAnalyticDepth) {
  const Scene scene = small_scene();
  const Renderer r(scene);
  const RenderRequest req = request(1.0);
  const RenderOutput out = r.render(req);
  const core::Transform T_cw = req.T_world_camera.inverse();
  for (const ConeInstance& c : scene.cones) {
    const core::ConeGeometry& g = core::cone_geometry(c.cone_class);
    const core::Vec3 base = c.T_world_cone.translation();
    core::Vec3 towards = req.T_world_camera.translation() - base;
    towards.z() = 0;
    towards.normalize();
    // The body point facing the camera at mid height.
    const double z = 0.5 * (g.base_thickness + g.top_height);
    const core::Vec3 p = base + towards * g.radius_at(z) + core::Vec3(0, 0, z);
    const core::Vec2 px = pixel_of(req, p);
    const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
    ASSERT_EQ(id_at(out, x, y), c.id);
    const double z_expected = (T_cw * p).z();
    // Half a pixel of offset on a surface sloped by at most ~1:1 moves depth by about
    // one pixel footprint.
    const double tol = 2.0 * z_expected / kF;
    EXPECT_NEAR(out.depth.at<float>(y, x), z_expected, tol) << "cone " << c.id;
    // The cone stands in front of the ground the same ray would meet.
    const core::Vec3 dw = req.T_world_camera.linear() * req.camera.backproject(core::Vec2(x, y));
    const double ground_z = (-1.0 / dw.z()) * req.camera.backproject(core::Vec2(x, y)).z();
    EXPECT_LT(out.depth.at<float>(y, x), ground_z);
  }
}

TEST(Renderer, SameRequestSameBytesOtherSeedOtherNoise) {
  const Renderer r(small_scene());
  RenderRequest req = request();
  req.velocity_world = core::Vec3(10, 0, 0);
  req.angular_velocity_world = core::Vec3(0, 0, 0.3);
  req.sensor.jpeg_quality = 90;
  const RenderOutput a = r.render(req);
  const RenderOutput b = r.render(req);
  ASSERT_EQ(a.image.size(), b.image.size());
  EXPECT_EQ(std::memcmp(a.image.data, b.image.data, a.image.total() * a.image.elemSize()), 0);
  EXPECT_EQ(std::memcmp(a.depth.data, b.depth.data, a.depth.total() * a.depth.elemSize()), 0);
  // A second renderer of the same scene (fresh caches) gives the same bytes too.
  const Renderer r2(small_scene());
  const RenderOutput c = r2.render(req);
  EXPECT_EQ(std::memcmp(a.image.data, c.image.data, a.image.total() * a.image.elemSize()), 0);

  req.noise_seed = 43;
  const RenderOutput d = r.render(req);
  EXPECT_NE(std::memcmp(a.image.data, d.image.data, a.image.total() * a.image.elemSize()), 0);
  // Ground truth does not depend on the noise.
  EXPECT_EQ(
      std::memcmp(a.object_id.data, d.object_id.data, a.object_id.total() * a.object_id.elemSize()),
      0);
}

TEST(Renderer, OccluderReducesVisibleButNotUnoccludedPixels) {
  // A low camera so that a near cone hides part of a far one.
  Scene alone;
  alone.cones.push_back(cone(1, core::ConeClass::kYellow, 6.0, 0.0));
  const RenderRequest req = request(0.3);
  const RenderOutput a = Renderer(alone).render(req);
  const ConePixels* fa = find(a, 1);
  ASSERT_NE(fa, nullptr);
  EXPECT_EQ(fa->visible_pixels, fa->unoccluded_pixels);
  // The occluder both before and after the target in the scene (intersection order).
  for (bool occluder_first : {false, true}) {
    SCOPED_TRACE(occluder_first ? "occluder first" : "occluder last");
    Scene both = alone;
    const ConeInstance occluder = cone(2, core::ConeClass::kBlue, 3.0, 0.03);
    if (occluder_first) {
      both.cones.insert(both.cones.begin(), occluder);
    } else {
      both.cones.push_back(occluder);
    }
    const RenderOutput b = Renderer(both).render(req);
    const ConePixels* fb = find(b, 1);
    ASSERT_NE(fb, nullptr);
    EXPECT_EQ(fb->unoccluded_pixels, fa->unoccluded_pixels);
    EXPECT_LT(fb->visible_pixels, fa->visible_pixels);
    EXPECT_GT(fa->visible_pixels - fb->visible_pixels, 10);
    ASSERT_NE(find(b, 2), nullptr);
    EXPECT_EQ(find(b, 2)->visible_pixels, find(b, 2)->unoccluded_pixels);
  }
}

TEST(Renderer, SkyHasInfiniteDepthAndSkyId) {
  const Renderer r(small_scene());
  const RenderOutput out = r.render(request(1.0));
  // A level camera: rows above the principal point look above the horizon.
  int sky = 0;
  for (int y = 0; y < kH / 2 - 2; y += 7)
    for (int x = 0; x < kW; x += 11) {
      EXPECT_EQ(out.object_id.at<int>(y, x), kIdSky) << x << "," << y;
      EXPECT_TRUE(std::isinf(out.depth.at<float>(y, x)));
      EXPECT_GT(out.depth.at<float>(y, x), 0.f);
      ++sky;
    }
  EXPECT_GT(sky, 100);
  // Rows well below: ground.
  EXPECT_EQ(out.object_id.at<int>(kH - 1, 2), kIdGround);
}

TEST(Renderer, ConesOutsideTheViewAreNotReported) {
  Scene s = small_scene();
  s.cones.push_back(cone(99, core::ConeClass::kBlue, -5.0, 0.0));  // behind the camera
  s.cones.push_back(cone(98, core::ConeClass::kBlue, 6.0, 20.0));  // far to the left
  const RenderOutput out = Renderer(s).render(request());
  EXPECT_EQ(find(out, 99), nullptr);
  EXPECT_EQ(find(out, 98), nullptr);
  EXPECT_NE(find(out, 10), nullptr);
}

TEST(Renderer, DistortedCameraKeepsKeypointsOnTheCone) {
  core::CameraIntrinsics k = pinhole().intrinsics();
  k.distortion = {-0.25, 0.06, 0.001, -0.001, 0};
  const Scene scene = small_scene();
  RenderRequest req = request();
  req.camera = core::CameraModel(k);
  const RenderOutput out = Renderer(scene).render(req);
  const core::Vec3 cam = req.T_world_camera.translation();
  for (const ConeInstance& c : scene.cones) {
    const auto kp = world_keypoints(c, cam);
    for (int i = 0; i < core::kNumKeypoints; ++i)
      EXPECT_TRUE(id_near(out, pixel_of(req, kp[i]), c.id, 1))
          << "cone " << c.id << " " << core::keypoint_name(i);
  }
}

TEST(Renderer, CarBodyCoversTheLowerImageOnly) {
  RendererOptions o;
  o.car_body = true;
  const Renderer r(small_scene(), o);
  RenderRequest req = request(1.2);
  // Camera 0.8 m ahead of the vehicle origin, pitched down 20 deg to see the nose.
  req.T_world_vehicle = core::Transform::Identity();
  req.T_world_camera.linear() =
      core::rotation_from_rpy(0, 20 * M_PI / 180, 0) * core::rotation_body_from_optical();
  req.T_world_camera.translation() = core::Vec3(0.8, 0, 1.2);
  const RenderOutput out = r.render(req);
  EXPECT_EQ(out.object_id.at<int>(kH - 1, kW / 2), kIdCarBody);
  EXPECT_NE(out.object_id.at<int>(0, kW / 2), kIdCarBody);
  EXPECT_FALSE(std::isinf(out.depth.at<float>(kH - 1, kW / 2)));
}

TEST(Renderer, InvalidOptionsAreRejectedAtConstruction) {
  RendererOptions o;
  o.supersampling = 0;
  EXPECT_FALSE(o.validate().empty());
  EXPECT_THROW(Renderer(Scene{}, o), std::invalid_argument);
  SensorOptions s;
  EXPECT_TRUE(s.validate().empty());
  s.vignetting = 2;
  EXPECT_FALSE(s.validate().empty());
}

TEST(Renderer, ExposureScalesBrightness) {
  const Renderer r(small_scene());
  RenderRequest req = request();
  req.sensor.read_noise_e = 0;
  const double m1 = cv::mean(r.render(req).image)[0];
  req.sensor.exposure_scale = 0.5;
  const double m2 = cv::mean(r.render(req).image)[0];
  EXPECT_LT(m2, m1 - 10);
}

}  // namespace
}  // namespace conesight::sim

namespace conesight::sim {
namespace {

double luminance_at(const RenderOutput& out, const core::Vec2& p) {
  const cv::Vec3b c = out.image.at<cv::Vec3b>(static_cast<int>(std::lround(p.y())),
                                              static_cast<int>(std::lround(p.x())));
  return 0.114 * c[0] + 0.587 * c[1] + 0.299 * c[2];
}

TEST(Renderer, ConesOwnBandsReplaceTheRuleBands) {
  // The same small orange cone, rule bands (white at 100-140 and 190-230 mm, orange between)
  // and a traffic cone's broad band over 120-240 mm: at 165 mm the first is orange (red well
  // above blue), the second white (blue near red).
  const double z = 0.165;
  Scene rule;
  rule.cones.push_back(cone(20, core::ConeClass::kOrange, 4.0, 0.0));
  Scene traffic = rule;
  traffic.cones[0].bands = {{0.12, 0.24}};
  RenderRequest req = request(0.5);
  req.sensor.read_noise_e = 0;
  const double r = core::cone_geometry(core::ConeClass::kOrange).radius_at(z);
  const core::Vec2 p = pixel_of(req, core::Vec3(4.0 - 0.9 * r, 0.0, z));
  const int x = static_cast<int>(std::lround(p.x())), y = static_cast<int>(std::lround(p.y()));
  auto bgr = [&](const Scene& s) {
    const RenderOutput out = Renderer(s).render(req);
    EXPECT_EQ(id_at(out, x, y), 20);
    return out.image.at<cv::Vec3b>(y, x);
  };
  const cv::Vec3b a = bgr(rule), b = bgr(traffic);
  EXPECT_GT(a[2], a[0] + 60) << a;
  EXPECT_LT(std::abs(b[2] - b[0]), 60) << b;
  EXPECT_GT(b[0], a[0] + 60) << a << " " << b;
}

TEST(Renderer, AnotherMakersConeIsSlimmerInItsShadeAndDarkTopped) {
  // A blue cone at 4 m, its plate turned 0.3 rad: the rules' one and another maker's (plate
  // 0.6 of the side, body 0.75 of the radius, sky blue, the top 15 % dark).
  const double d = 4.0, yaw = 0.3;
  Scene rule;
  rule.cones.push_back(cone(30, core::ConeClass::kBlue, d, 0.0, yaw));
  Scene other = rule;
  ConeInstance& c = other.cones[0];
  c.plate_scale = 0.6;
  c.body_radius_scale = 0.75;
  c.shade = 1.0;
  c.dark_top = 0.15;
  RenderRequest req = request(0.5);
  req.sensor.read_noise_e = 0;
  const RenderOutput a = Renderer(rule).render(req), b = Renderer(other).render(req);
  const ConePixels *pa = find(a, 30), *pb = find(b, 30);
  ASSERT_TRUE(pa && pb);
  // The box is as wide as the plate's footprint across the line of sight, side x (cos + sin
  // of its turn), at the plate's depth; the plate never ends inside the body.
  const core::ConeGeometry& g = core::cone_geometry(core::ConeClass::kBlue);
  const double across = std::cos(yaw) + std::sin(yaw);
  const double half_other = std::max(0.6 * g.base_width / 2, 0.75 * g.body_radius_bottom + 0.002);
  EXPECT_NEAR(pa->visible_box.width(), g.base_width * across * kF / d, 2.0);
  EXPECT_NEAR(pb->visible_box.width(), 2 * half_other * across * kF / d, 2.0);
  EXPECT_NEAR(pb->visible_box.height(), pa->visible_box.height(), 1.0);
  // Below the band (120-200 mm) the sky blue is far greener and brighter than the rules'
  // deep blue, and still blue (blue above green above red).
  auto bgr_at = [&](const RenderOutput& out, double z) {
    const core::Vec2 p = pixel_of(req, core::Vec3(d, 0.0, z));
    const int x = static_cast<int>(std::lround(p.x())), y = static_cast<int>(std::lround(p.y()));
    EXPECT_EQ(id_at(out, x, y), 30) << "z " << z;
    return out.image.at<cv::Vec3b>(y, x);
  };
  const cv::Vec3b low_a = bgr_at(a, 0.08), low_b = bgr_at(b, 0.08);
  EXPECT_GT(low_b[1], low_a[1] + 40) << low_a << " " << low_b;
  EXPECT_GT(low_b[0], low_b[1]);
  EXPECT_GT(low_b[1], low_b[2]);
  // The top 15 % (above 276 mm) is dark on the other cone, blue on the rules' one.
  const cv::Vec3b top_a = bgr_at(a, 0.30), top_b = bgr_at(b, 0.30);
  EXPECT_LT(top_b[0], top_a[0] - 30) << top_a << " " << top_b;
  EXPECT_LT(std::max({top_b[0], top_b[1], top_b[2]}) - std::min({top_b[0], top_b[1], top_b[2]}), 25)
      << top_b;
}

TEST(Renderer, ConeCastsAShadowAwayFromTheSun) {
  Scene s;
  s.cones.push_back(cone(1, core::ConeClass::kLargeOrange, 6.0, 0.0));
  s.environment.sun_direction = core::Vec3(0, 1, 0.7).normalized();  // from the left
  RenderRequest req = request(1.0);
  req.sensor.read_noise_e = 0;
  req.sensor.full_well_e = 1e9;  // no visible shot noise
  const RenderOutput out = Renderer(s).render(req);
  // Shadow of the axis at 0.2 m height: 0.2 / 0.7 m to the right (-y).
  const double off = 0.2 / 0.7;
  const core::Vec2 shadow = pixel_of(req, core::Vec3(6.0, -off, 0));
  const core::Vec2 lit = pixel_of(req, core::Vec3(6.0, off + 0.3, 0));
  ASSERT_EQ(id_at(out, static_cast<int>(std::lround(shadow.x())),
                  static_cast<int>(std::lround(shadow.y()))),
            kIdGround);
  EXPECT_LT(luminance_at(out, shadow), 0.8 * luminance_at(out, lit));
  // Without shadows the two points are alike.
  RendererOptions o;
  o.shadows = false;
  const RenderOutput flat = Renderer(s, o).render(req);
  EXPECT_NEAR(luminance_at(flat, shadow), luminance_at(flat, lit), 0.2 * luminance_at(flat, lit));
}

}  // namespace
}  // namespace conesight::sim
