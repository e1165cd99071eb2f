#pragma once
/// @file
/// Formula Student cones: classes, dimensions, stripes and the 7 keypoints of the paper.
/// Dimensions and their source are tabulated in docs/cones.md.

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "conesight/core/geometry.h"

namespace conesight::core {

/// The four cone classes, in the order of the project's class indices.
enum class ConeClass { kBlue = 0, kYellow = 1, kOrange = 2, kLargeOrange = 3 };
/// Number of ConeClass values; class indices run 0 .. kNumConeClasses - 1.
inline constexpr int kNumConeClasses = 4;

/// Project names used in datasets: blue_cone, yellow_cone, orange_cone, large_orange_cone.
std::string_view cone_class_name(ConeClass c);
/// Parses a project class name or a common alias (e.g. "blue", "big_orange", "left",
/// "orange_big"); empty when unknown.
std::optional<ConeClass> parse_cone_class(std::string_view name);

/// A horizontal band of the cone body in another colour, heights in metres above ground.
struct Stripe {
  double z_lo = 0.0;  ///< bottom edge of the band, m above ground
  double z_hi = 0.0;  ///< top edge of the band, m above ground
};

/// Geometry of one cone type. The cone frame has its origin on the ground at the centre of
/// the base plate, z up along the cone's axis.
struct ConeGeometry {
  double base_width = 0.0;          ///< side of the square base plate, m
  double base_thickness = 0.0;      ///< height of the base plate, m
  double height = 0.0;              ///< overall height (ground to apex), m
  double body_radius_bottom = 0.0;  ///< radius of the body where it meets the plate, m
  double body_radius_top = 0.0;     ///< radius of the blunt top, m
  double top_height = 0.0;          ///< height of the blunt top's flat, m (apex keypoint)
  std::vector<Stripe> stripes;      ///< bands in the stripe colour, bottom to top

  /// Radius of the body at height z (0 outside the body).
  double radius_at(double z) const;

  /// Where the body's silhouette lies seen from an eye `rho` metres from the axis and
  /// `eye_height` metres above the cone's ground (both in the cone's frame): the sight lines
  /// touch the body along the generators at +-d around the direction to the eye, and this
  /// returns cos(d). Near 0 from afar at the cone's height; negative from above (the
  /// silhouette then lies behind the axis plane). NaN when the eye looks down the axis.
  double silhouette_cos(double rho, double eye_height) const;
};

/// Geometry of a class: small (228 x 228 x 325 mm) or large (285 x 285 x 505 mm).
const ConeGeometry& cone_geometry(ConeClass c);

/// True for the large orange cone.
inline bool is_large(ConeClass c) { return c == ConeClass::kLargeOrange; }

/// The keypoints of the paper, in its order.
enum class Keypoint { kTop = 0, kMidLTop, kMidRTop, kMidLBot, kMidRBot, kBotL, kBotR };
/// Number of Keypoint values; keypoint indices run 0 .. kNumKeypoints - 1.
inline constexpr int kNumKeypoints = 7;
/// Names: top, mid_L_top, mid_R_top, mid_L_bot, mid_R_bot, bot_L, bot_R.
std::string_view keypoint_name(int index);

/// The 7 keypoints in a view-aligned cone frame: origin on the ground at the cone's axis,
/// z up the axis, x to the viewer's right, y away from the viewer. They lie in the plane
/// y = 0 (the silhouette seen from afar): apex, stripe-band corners (top of the upper band,
/// bottom of the lower band) and the base of the body. Units: metres.
std::array<Vec3, kNumKeypoints> cone_keypoints(ConeClass c);

/// The same keypoints where a camera really sees them: the body's points on the silhouette
/// for an eye `rho` metres from the axis and `eye_height` above the ground (same frame as
/// `cone_keypoints`, the eye on the -y side). Seen from 1.2 m up at 5 m they lie ~1 cm behind
/// the plane y = 0, which tilts a fitted ground by ~0.05 deg if ignored. Falls back to
/// `cone_keypoints` when the eye looks down the axis.
std::array<Vec3, kNumKeypoints> cone_keypoints_seen_from(ConeClass c, double rho,
                                                         double eye_height);

/// One point of `cone_keypoints` moved onto the silhouette whose `ConeGeometry::silhouette_cos`
/// is `cos_d` (the apex, on the axis, stays). Used by `cone_keypoints_seen_from`, and by PnP on
/// subsets of the keypoints.
Vec3 keypoint_on_silhouette(const Vec3& keypoint, double cos_d);

}  // namespace conesight::core
