#include "conesight/core/cone.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <string>

namespace conesight::core {
namespace {

// Rule dimensions (base and height) from the Formula Student Germany competition handbook;
// body radii and stripe heights are measured from photographs of the rule cones
// (docs/cones.md), the rules do not fix them.
ConeGeometry make_small(std::vector<Stripe> stripes) {
  ConeGeometry g;
  g.base_width = 0.228;
  g.base_thickness = 0.02;
  g.height = 0.325;
  g.body_radius_bottom = 0.09;
  g.body_radius_top = 0.02;
  g.top_height = 0.325;
  g.stripes = std::move(stripes);
  return g;
}

ConeGeometry make_large() {
  ConeGeometry g;
  g.base_width = 0.285;
  g.base_thickness = 0.025;
  g.height = 0.505;
  g.body_radius_bottom = 0.125;
  g.body_radius_top = 0.025;
  g.top_height = 0.505;
  g.stripes = {{0.19, 0.25}, {0.31, 0.37}};
  return g;
}

std::string normalise(std::string_view name) {
  std::string s;
  for (char ch : name) {
    if (ch == '-' || ch == ' ') ch = '_';
    s += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  }
  return s;
}

}  // namespace

std::string_view cone_class_name(ConeClass c) {
  switch (c) {
    case ConeClass::kBlue:
      return "blue_cone";
    case ConeClass::kYellow:
      return "yellow_cone";
    case ConeClass::kOrange:
      return "orange_cone";
    case ConeClass::kLargeOrange:
      return "large_orange_cone";
  }
  return "unknown";
}

std::optional<ConeClass> parse_cone_class(std::string_view name) {
  const std::string s = normalise(name);
  if (s == "blue_cone" || s == "blue" || s == "left") return ConeClass::kBlue;
  if (s == "yellow_cone" || s == "yellow" || s == "right") return ConeClass::kYellow;
  if (s == "orange_cone" || s == "orange" || s == "small_orange" || s == "small_orange_cone")
    return ConeClass::kOrange;
  if (s == "large_orange_cone" || s == "large_orange" || s == "big_orange" ||
      s == "big_orange_cone" || s == "orange_big" || s == "big" || s == "large")
    return ConeClass::kLargeOrange;
  return std::nullopt;
}

double ConeGeometry::radius_at(double z) const {
  if (z < base_thickness || z > top_height) return 0.0;
  const double t = (z - base_thickness) / (top_height - base_thickness);
  return body_radius_bottom + t * (body_radius_top - body_radius_bottom);
}

double ConeGeometry::silhouette_cos(double rho, double eye_height) const {
  // The body is r(z) = r0 - k z; a sight line from the eye touches it where the surface normal
  // (cos phi, sin phi, k) is orthogonal to it, which gives rho cos(d) = r0 - k eye_height.
  const double k = (body_radius_bottom - body_radius_top) / (top_height - base_thickness);
  const double c = body_radius_bottom + k * base_thickness - k * eye_height;
  if (!(rho > 1e-9) || std::abs(c) >= rho) return std::numeric_limits<double>::quiet_NaN();
  return c / rho;
}

const ConeGeometry& cone_geometry(ConeClass c) {
  static const ConeGeometry kBlueYellow = make_small({{0.12, 0.20}});
  static const ConeGeometry kOrange = make_small({{0.10, 0.14}, {0.19, 0.23}});
  static const ConeGeometry kLarge = make_large();
  switch (c) {
    case ConeClass::kBlue:
    case ConeClass::kYellow:
      return kBlueYellow;
    case ConeClass::kOrange:
      return kOrange;
    case ConeClass::kLargeOrange:
      return kLarge;
  }
  return kBlueYellow;
}

std::string_view keypoint_name(int index) {
  static constexpr std::string_view kNames[kNumKeypoints] = {
      "top", "mid_L_top", "mid_R_top", "mid_L_bot", "mid_R_bot", "bot_L", "bot_R"};
  if (index < 0 || index >= kNumKeypoints) return "unknown";
  return kNames[index];
}

std::array<Vec3, kNumKeypoints> cone_keypoints(ConeClass c) {
  const ConeGeometry& g = cone_geometry(c);
  const double z_mid_top = g.stripes.back().z_hi;
  const double z_mid_bot = g.stripes.front().z_lo;
  const double z_bot = g.base_thickness;
  const double r_top = g.radius_at(z_mid_top);
  const double r_bot = g.radius_at(z_mid_bot);
  const double r_base = g.radius_at(z_bot);
  return {Vec3(0, 0, g.top_height),   Vec3(-r_top, 0, z_mid_top), Vec3(r_top, 0, z_mid_top),
          Vec3(-r_bot, 0, z_mid_bot), Vec3(r_bot, 0, z_mid_bot),  Vec3(-r_base, 0, z_bot),
          Vec3(r_base, 0, z_bot)};
}

Vec3 keypoint_on_silhouette(const Vec3& keypoint, double cos_d) {
  const double r = std::abs(keypoint.x());
  if (r < 1e-12) return keypoint;
  // The eye is at angle -90 deg (on -y); the generators at -90 +- d.
  const double sin_d = std::sqrt(1.0 - cos_d * cos_d);
  return Vec3(keypoint.x() < 0 ? -r * sin_d : r * sin_d, -r * cos_d, keypoint.z());
}

std::array<Vec3, kNumKeypoints> cone_keypoints_seen_from(ConeClass c, double rho,
                                                         double eye_height) {
  std::array<Vec3, kNumKeypoints> k = cone_keypoints(c);
  const double cos_d = cone_geometry(c).silhouette_cos(rho, eye_height);
  if (!std::isfinite(cos_d)) return k;
  for (Vec3& p : k) p = keypoint_on_silhouette(p, cos_d);
  return k;
}

}  // namespace conesight::core
