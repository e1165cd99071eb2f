#pragma once
/// @file
/// The synthetic world: cones, clutter, ground and light, in the world frame (ground plane
/// z = 0, z up, metres). Built from a track by sim::build_scene (world.h) and drawn by
/// sim::Renderer (renderer.h).

#include <cstdint>
#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/geometry.h"

namespace conesight::sim {

/// One cone in the world.
struct ConeInstance {
  int id = -1;  ///< unique within the scene
  /// Colour class; also picks the renderer's geometry and bands (core::cone_geometry).
  core::ConeClass cone_class = core::ConeClass::kBlue;
  /// Cone frame (origin at base-plate centre on the ground, z up the axis) to world.
  /// Upright cones only rotate about z; leaning or knocked-over ones tilt.
  core::Transform T_world_cone = core::Transform::Identity();
  bool knocked_over = false;          ///< lying on its side; its labels say upright = false
  double dirt = 0.0;                  ///< 0 clean .. 1 very dirty (darkens and desaturates)
  double wear = 0.0;                  ///< 0 new .. 1 worn (scuffs, duller reflective stripes)
  std::uint32_t appearance_seed = 0;  ///< per-cone texture variation
  /// This cone's bands (heights in m above its ground), drawn instead of its class's rule
  /// bands (core::cone_geometry); empty: the rule bands. The keypoints stay the rule bands'
  /// (core::cone_keypoints), so a cone with its own bands is no keypoint ground truth.
  std::vector<core::Stripe> bands;
  /// Another maker's cone (WorldOptions::cone_variety_probability); 1, 1, 0, 0: the rules'.
  /// Only the renderer uses them (its boxes and ids follow the drawn shape); like `bands`, a
  /// cone with a shape of its own is no keypoint ground truth, and poses, a truncated cone's
  /// full box and its truncation come from the rules' shape.
  double plate_scale = 1.0;        ///< side of the base plate over the rules' side
  double body_radius_scale = 1.0;  ///< body radius at the plate over the rules' radius
  double shade = 0.0;              ///< 0: the class's rule colour .. 1: its other common shade
  double dark_top = 0.0;           ///< share of the height, from the top, drawn dark (0: none)
};

/// Shapes of non-cone objects.
enum class ClutterShape { kBox, kCylinder };

/// What a clutter object stands for (drives its texture and colours).
enum class ClutterKind {
  kTyreWall,
  kFence,
  kBarrier,
  kBuilding,
  kTree,
  kPerson,
  kOrangeObject,  ///< orange things that are not cones (buckets, vests, signs)
  kVehicle,
  kPole,
};

/// A non-cone object standing on the ground.
struct ClutterObject {
  /// Drives texture and colours; trees also get a trunk and a crown, people a head.
  ClutterKind kind = ClutterKind::kBarrier;
  ClutterShape shape = ClutterShape::kBox;  ///< upright box or cylinder, see `size`
  /// Object frame (origin at the centre of its footprint on the ground, z up) to world.
  core::Transform T_world_object = core::Transform::Identity();
  /// Box: full extents along x, y, z. Cylinder: x = y = diameter, z = height. Metres.
  core::Vec3 size{1, 1, 1};
  core::Vec3 colour{0.5, 0.5, 0.5};   ///< base albedo, linear RGB 0..1
  std::uint32_t appearance_seed = 0;  ///< per-object texture variation
};

/// The drivable surface: asphalt within half_width of the centreline, grass beyond.
struct TrackSurface {
  std::vector<core::Vec2> centreline;  ///< world xy, metres
  bool closed = true;                  ///< the centreline is a loop
  double half_width = 2.5;             ///< asphalt half width, m
  double asphalt_margin = 4.0;         ///< extra asphalt beyond the cones (a car park), m
  bool white_lines = true;             ///< painted edge lines
  double line_width = 0.08;            ///< width of a painted edge line, m
  /// Lateral distance of the painted line's centre outside the track edge (half_width), m;
  /// a little outside so the line does not run under the cones.
  double line_offset = 0.3;
};

/// Light and weather.
struct Environment {
  core::Vec3 sun_direction{0.3, 0.2, 0.9};      ///< unit vector towards the sun, world frame
  double sun_intensity = 1.0;                   ///< direct light scale (0 under full overcast)
  double sky_intensity = 0.35;                  ///< ambient sky light scale
  double overcast = 0.0;                        ///< 0 clear .. 1 fully overcast (soft shadows)
  core::Vec3 sky_zenith{0.25, 0.45, 0.85};      ///< linear RGB
  core::Vec3 sky_horizon{0.75, 0.82, 0.92};     ///< linear RGB
  core::Vec3 asphalt_albedo{0.12, 0.12, 0.13};  ///< linear RGB 0..1
  core::Vec3 grass_albedo{0.12, 0.20, 0.07};    ///< linear RGB 0..1
  double wet = 0.0;                             ///< 0 dry .. 1 wet (darker, specular asphalt)
  std::uint64_t texture_seed = 0;               ///< texture noise of ground and objects
  /// Distance over which aerial perspective (haze) fades objects to the horizon colour
  /// (e-folding length), m; shorter under overcast and haze.
  double haze_distance_m = 900.0;
};

/// Everything the renderer draws besides the car itself.
struct Scene {
  std::vector<ConeInstance> cones;     ///< their ids are the renderer's id buffer values
  std::vector<ClutterObject> clutter;  ///< build_scene keeps them clear of cones and lane
  TrackSurface surface;                ///< ground along the centreline
  Environment environment;             ///< sun, sky, weather and ground albedos
};

}  // namespace conesight::sim
