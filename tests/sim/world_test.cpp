// Scope: sim::build_scene and sim::randomize_sensor — cone poses (upright, leaning, knocked
// over on the ground), unique ids, clutter clearance from cones and the lane, hard negatives
// near the edge, environment and sensor randomisation ranges, determinism.
#include "conesight/sim/world.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <utility>

namespace conesight::sim {
namespace {

using core::Vec2;
using core::Vec3;

Track track_of(TrackKind kind, std::uint64_t seed) {
  TrackOptions o;
  o.kind = kind;
  return generate_track(o, seed);
}

// Points on the cone's solid (base plate corners and body rings), in the world frame.
std::vector<Vec3> cone_points(const ConeInstance& c) {
  const core::ConeGeometry& g = core::cone_geometry(c.cone_class);
  std::vector<Vec3> pts;
  const double h = 0.5 * g.base_width;
  for (double x : {-h, h})
    for (double y : {-h, h})
      for (double z : {0.0, g.base_thickness}) pts.push_back(c.T_world_cone * Vec3(x, y, z));
  for (int i = 0; i <= 20; ++i) {
    const double z = g.base_thickness + (g.top_height - g.base_thickness) * i / 20.0;
    const double r = g.radius_at(z);
    for (int a = 0; a < 36; ++a) {
      const double th = 2 * std::numbers::pi * a / 36;
      pts.push_back(c.T_world_cone * Vec3(r * std::cos(th), r * std::sin(th), z));
    }
  }
  return pts;
}

double footprint_distance(const ClutterObject& o, const Vec2& q) {
  const Vec3 l = o.T_world_object.inverse() * Vec3(q.x(), q.y(), 0);
  if (o.shape == ClutterShape::kCylinder) {
    return std::max(0.0, std::hypot(l.x(), l.y()) - 0.5 * o.size.x());
  }
  return std::hypot(std::max(0.0, std::abs(l.x()) - 0.5 * o.size.x()),
                    std::max(0.0, std::abs(l.y()) - 0.5 * o.size.y()));
}

double dist_to_centreline(const Track& t, const Vec2& p) {
  double best = 1e300;
  const std::size_t n = t.centreline.size();
  const std::size_t segs = t.closed ? n : n - 1;
  for (std::size_t i = 0; i < segs; ++i) {
    const Vec2 a = t.centreline[i], b = t.centreline[(i + 1) % n];
    const double u = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    best = std::min(best, (p - (a + u * (b - a))).norm());
  }
  return best;
}

TEST(WorldOptions, ValidateNamesTheKey) {
  EXPECT_EQ(WorldOptions{}.validate(), "");
  WorldOptions o;
  o.lean_probability = 1.5;
  EXPECT_NE(o.validate().find("lean_probability"), std::string::npos);
  o = {};
  o.clutter_objects = -1;
  EXPECT_NE(o.validate().find("clutter_objects"), std::string::npos);
  o = {};
  o.clutter_min_clearance_m = -1;
  EXPECT_NE(o.validate().find("clutter_min_clearance_m"), std::string::npos);
  o = {};
  o.traffic_cone_probability = 1.2;
  EXPECT_NE(o.validate().find("traffic_cone_probability"), std::string::npos);
  o = {};
  o.cone_variety_probability = -0.1;
  EXPECT_NE(o.validate().find("cone_variety_probability"), std::string::npos);
  o.traffic_cone_probability = 1.2;
  EXPECT_THROW(build_scene(track_of(TrackKind::kAutocross, 0), o, 0), std::invalid_argument);
}

class Scenes : public ::testing::TestWithParam<std::tuple<TrackKind, int>> {};

TEST_P(Scenes, ClutterKeepsClearanceAndConesAreUnique) {
  const auto [kind, seed] = GetParam();
  const Track track = track_of(kind, seed);
  WorldOptions o;
  o.clutter_objects = 120;
  const Scene scene = build_scene(track, o, seed);
  ASSERT_EQ(scene.cones.size(), track.cones.size());
  std::set<int> ids;
  for (std::size_t i = 0; i < scene.cones.size(); ++i) {
    ids.insert(scene.cones[i].id);
    EXPECT_EQ(scene.cones[i].id, track.cones[i].id);
    EXPECT_EQ(scene.cones[i].cone_class, track.cones[i].cone_class);
    EXPECT_GE(scene.cones[i].dirt, 0.0);
    EXPECT_LE(scene.cones[i].dirt, o.dirt_max);
    EXPECT_GE(scene.cones[i].wear, 0.0);
    EXPECT_LE(scene.cones[i].wear, 1.0);
  }
  EXPECT_EQ(ids.size(), scene.cones.size());
  EXPECT_GT(scene.clutter.size(), 0.6 * o.clutter_objects);
  EXPECT_LE(scene.clutter.size(), static_cast<std::size_t>(o.clutter_objects));
  for (const ClutterObject& c : scene.clutter) {
    for (const ConeInstance& cone : scene.cones) {
      const Vec2 p = cone.T_world_cone.translation().head<2>();
      EXPECT_GE(footprint_distance(c, p), o.clutter_min_clearance_m)
          << "clutter kind " << static_cast<int>(c.kind) << " too close to cone " << cone.id;
    }
    // Nothing stands on the driving lane.
    const Vec2 centre = c.T_world_object.translation().head<2>();
    EXPECT_GT(dist_to_centreline(track, centre) - 0.5 * std::hypot(c.size.x(), c.size.y()),
              0.5 * track.width);
    EXPECT_GT(c.size.minCoeff(), 0.0);
    EXPECT_NEAR(c.T_world_object.translation().z(), 0.0, 1e-12);
    EXPECT_TRUE((c.colour.array() >= 0).all() && (c.colour.array() <= 1).all());
  }
  EXPECT_EQ(scene.surface.centreline, track.centreline);
  EXPECT_DOUBLE_EQ(scene.surface.half_width, 0.5 * track.width);
}

INSTANTIATE_TEST_SUITE_P(Seeds, Scenes,
                         ::testing::Combine(::testing::Values(TrackKind::kAutocross,
                                                              TrackKind::kAcceleration,
                                                              TrackKind::kSkidpad),
                                            ::testing::Range(0, 6)));

TEST(World, ClutterHasEveryKindAndHardNegativesNearTheEdge) {
  std::set<ClutterKind> kinds;
  int orange_near = 0;
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    const Track track = track_of(TrackKind::kAutocross, seed);
    const Scene scene = build_scene(track, WorldOptions{}, seed);
    for (const ClutterObject& c : scene.clutter) {
      kinds.insert(c.kind);
      if (c.kind == ClutterKind::kOrangeObject) {
        double nearest = 1e9;
        for (const ConeInstance& cone : scene.cones) {
          nearest =
              std::min(nearest, footprint_distance(c, cone.T_world_cone.translation().head<2>()));
        }
        orange_near += nearest < 6.0;
      }
    }
  }
  EXPECT_EQ(kinds.size(), 9u);
  EXPECT_GE(orange_near, 5);
}

TEST(World, ConePosesUprightLeaningKnocked) {
  WorldOptions o;
  o.lean_probability = 0.3;
  o.knocked_probability = 0.3;
  o.max_position_jitter_m = 0.05;
  const Track track = track_of(TrackKind::kAutocross, 4);
  const Scene scene = build_scene(track, o, 4);
  int upright = 0, leaning = 0, knocked = 0;
  for (std::size_t i = 0; i < scene.cones.size(); ++i) {
    const ConeInstance& c = scene.cones[i];
    const Vec3 axis = c.T_world_cone.linear().col(2);
    const double tilt = std::acos(std::clamp(axis.z(), -1.0, 1.0)) * 180 / std::numbers::pi;
    double zmin = 1e9;
    for (const Vec3& p : cone_points(c)) zmin = std::min(zmin, p.z());
    const Vec2 shift = c.T_world_cone.translation().head<2>() - track.cones[i].position;
    if (c.knocked_over) {
      ++knocked;
      // Lying on its side, touching the ground, nothing below it.
      EXPECT_NEAR(zmin, 0.0, 1e-3) << "cone " << c.id;
      EXPECT_GT(tilt, 80.0);
      EXPECT_LT(tilt, 110.0);
      EXPECT_LT(shift.norm(), 0.5 + o.max_position_jitter_m + 0.3);
    } else if (tilt > 0.5) {
      ++leaning;
      EXPECT_NEAR(zmin, 0.0, 1e-3) << "cone " << c.id;
      EXPECT_GE(tilt, 2.0 - 1e-6);
      EXPECT_LE(tilt, o.max_lean_deg + 1e-6);
      EXPECT_LT(shift.norm(), o.max_position_jitter_m + 0.05);
    } else {
      ++upright;
      EXPECT_NEAR(c.T_world_cone.translation().z(), 0.0, 1e-12);
      EXPECT_NEAR(axis.z(), 1.0, 1e-12);
      EXPECT_LE(shift.norm(), o.max_position_jitter_m + 1e-12);
    }
  }
  const double n = scene.cones.size();
  // Binomial bounds (4 sigma) on the fractions.
  for (auto [count, p] :
       {std::pair{knocked, 0.3}, std::pair{leaning, 0.3}, std::pair{upright, 0.4}}) {
    EXPECT_NEAR(count, n * p, 4 * std::sqrt(n * p * (1 - p)));
  }
}

TEST(World, EnvironmentRandomisedWithinRanges) {
  const Track track = track_of(TrackKind::kAutocross, 0);
  double min_over = 1, max_over = 0, min_elev = 90, max_elev = 0;
  int wet = 0;
  for (std::uint64_t seed = 0; seed < 60; ++seed) {
    WorldOptions o;
    o.clutter_objects = 0;
    const Environment e = build_scene(track, o, seed).environment;
    EXPECT_NEAR(e.sun_direction.norm(), 1.0, 1e-9);
    const double elev = std::asin(e.sun_direction.z()) * 180 / std::numbers::pi;
    min_elev = std::min(min_elev, elev), max_elev = std::max(max_elev, elev);
    EXPECT_GE(elev, 4.9);
    EXPECT_LE(elev, 62.1);
    EXPECT_GE(e.overcast, 0.0);
    EXPECT_LE(e.overcast, 1.0);
    min_over = std::min(min_over, e.overcast), max_over = std::max(max_over, e.overcast);
    EXPECT_GE(e.sun_intensity, 0.0);
    EXPECT_LE(e.sun_intensity, 1.2);
    EXPECT_GT(e.sky_intensity, 0.1);
    for (const Vec3& c : {e.sky_zenith, e.sky_horizon, e.asphalt_albedo, e.grass_albedo}) {
      EXPECT_TRUE((c.array() >= 0).all() && (c.array() <= 1).all());
    }
    EXPECT_LT(e.asphalt_albedo.maxCoeff(), 0.25);
    EXPECT_GE(e.wet, 0.0);
    EXPECT_LE(e.wet, 1.0);
    wet += e.wet > 0;
    if (e.wet > 0) {
      EXPECT_GT(e.overcast, 0.6);
    }
  }
  EXPECT_LT(min_over, 0.15);
  EXPECT_GT(max_over, 0.85);
  EXPECT_LT(min_elev, 25);
  EXPECT_GT(max_elev, 50);
  EXPECT_GT(wet, 0);
  // Off: the default light, still a seed-dependent texture.
  WorldOptions fixed;
  fixed.randomize_environment = false;
  const Environment a = build_scene(track, fixed, 1).environment;
  EXPECT_EQ(a.sun_direction, Environment{}.sun_direction);
  EXPECT_NE(a.texture_seed, build_scene(track, fixed, 2).environment.texture_seed);
}

TEST(World, DeterministicInSeed) {
  const Track track = track_of(TrackKind::kAutocross, 3);
  const Scene a = build_scene(track, {}, 11), b = build_scene(track, {}, 11);
  const Scene c = build_scene(track, {}, 12);
  ASSERT_EQ(a.cones.size(), b.cones.size());
  for (std::size_t i = 0; i < a.cones.size(); ++i) {
    EXPECT_TRUE(a.cones[i].T_world_cone.isApprox(b.cones[i].T_world_cone, 0));
    EXPECT_EQ(a.cones[i].appearance_seed, b.cones[i].appearance_seed);
  }
  ASSERT_EQ(a.clutter.size(), b.clutter.size());
  for (std::size_t i = 0; i < a.clutter.size(); ++i) {
    EXPECT_EQ(a.clutter[i].size, b.clutter[i].size);
    EXPECT_TRUE(a.clutter[i].T_world_object.isApprox(b.clutter[i].T_world_object, 0));
  }
  EXPECT_EQ(a.environment.sun_direction, b.environment.sun_direction);
  EXPECT_NE(a.environment.sun_direction, c.environment.sun_direction);
  EXPECT_FALSE(a.cones[0].T_world_cone.isApprox(c.cones[0].T_world_cone, 1e-12));
}

/// The default world of a track and seed, and the same world with `o`. A share of cones drawn
/// otherwise (traffic cones, other makers') draws from each cone's own look, so every pose,
/// look and class must stay the default's.
std::pair<Scene, Scene> default_and(const Track& track, const WorldOptions& o, std::uint64_t seed) {
  std::pair<Scene, Scene> s{build_scene(track, {}, seed), build_scene(track, o, seed)};
  EXPECT_EQ(s.first.cones.size(), s.second.cones.size());
  for (std::size_t i = 0; i < std::min(s.first.cones.size(), s.second.cones.size()); ++i) {
    const ConeInstance &a = s.first.cones[i], &b = s.second.cones[i];
    SCOPED_TRACE("cone " + std::to_string(a.id));
    EXPECT_TRUE(a.T_world_cone.isApprox(b.T_world_cone, 0));
    EXPECT_EQ(a.appearance_seed, b.appearance_seed);
    EXPECT_EQ(a.cone_class, b.cone_class);
  }
  return s;
}

TEST(World, TrafficConesGetBroadBandsAndMoveNothingElse) {
  const Track track = track_of(TrackKind::kSkidpad, 5);
  WorldOptions o;
  o.traffic_cone_probability = 0.5;
  const auto [rule, half] = default_and(track, o, 5);
  ASSERT_EQ(rule.cones.size(), half.cones.size());
  int orange = 0, traffic = 0;
  for (std::size_t i = 0; i < rule.cones.size(); ++i) {
    const ConeInstance &a = rule.cones[i], &b = half.cones[i];
    SCOPED_TRACE("cone " + std::to_string(a.id));
    EXPECT_TRUE(a.bands.empty());
    const bool is_orange = a.cone_class == core::ConeClass::kOrange || core::is_large(a.cone_class);
    if (!is_orange) {
      EXPECT_TRUE(b.bands.empty());
      continue;
    }
    ++orange;
    if (b.bands.empty()) continue;
    ++traffic;
    const double h = core::cone_geometry(b.cone_class).height;
    if (core::is_large(b.cone_class)) {
      // Two broad bands, the lower below the upper, as the real set's tall traffic cones.
      ASSERT_EQ(b.bands.size(), 2u);
      EXPECT_GE(b.bands[0].z_lo, 0.18 * h - 1e-12);
      EXPECT_LE(b.bands[0].z_hi, 0.48 * h + 1e-12);
      EXPECT_GE(b.bands[1].z_lo, 0.55 * h - 1e-12);
      EXPECT_LE(b.bands[1].z_hi, 0.86 * h + 1e-12);
      for (const core::Stripe& band : b.bands) EXPECT_GE(band.z_hi - band.z_lo, 0.08 * h);
      continue;
    }
    ASSERT_EQ(b.bands.size(), 1u);
    EXPECT_GE(b.bands[0].z_lo, 0.30 * h - 1e-12);
    EXPECT_LE(b.bands[0].z_lo, 0.45 * h + 1e-12);
    EXPECT_GE(b.bands[0].z_hi, 0.65 * h - 1e-12);
    EXPECT_LE(b.bands[0].z_hi, 0.82 * h + 1e-12);
  }
  // The skidpad's orange cones (20 on this one); half of them, within 4 binomial sigmas.
  ASSERT_GE(orange, 16);
  EXPECT_NEAR(traffic, 0.5 * orange, 4 * std::sqrt(0.25 * orange));
  o.traffic_cone_probability = 1.0;
  for (const ConeInstance& c : build_scene(track, o, 5).cones) {
    if (c.cone_class == core::ConeClass::kOrange) {
      EXPECT_EQ(c.bands.size(), 1u);
    } else if (core::is_large(c.cone_class)) {
      EXPECT_EQ(c.bands.size(), 2u);
    }
  }
}

TEST(World, ConeVarietyDrawsWithinItsRangesAndMovesNothingElse) {
  const Track track = track_of(TrackKind::kAutocross, 8);
  WorldOptions o;
  o.cone_variety_probability = 0.5;
  const auto [rule, half] = default_and(track, o, 8);
  ASSERT_EQ(rule.cones.size(), half.cones.size());
  int varied = 0, dark = 0;
  for (std::size_t i = 0; i < rule.cones.size(); ++i) {
    const ConeInstance &a = rule.cones[i], &b = half.cones[i];
    SCOPED_TRACE("cone " + std::to_string(a.id));
    // The rules' cone by default.
    EXPECT_EQ(a.plate_scale, 1.0);
    EXPECT_EQ(a.body_radius_scale, 1.0);
    EXPECT_EQ(a.shade, 0.0);
    EXPECT_EQ(a.dark_top, 0.0);
    if (b.plate_scale == 1.0) {
      EXPECT_EQ(b.body_radius_scale, 1.0);
      EXPECT_EQ(b.shade, 0.0);
      EXPECT_EQ(b.dark_top, 0.0);
      continue;
    }
    ++varied;
    EXPECT_GE(b.plate_scale, 0.6);
    EXPECT_LT(b.plate_scale, 1.0);
    EXPECT_GE(b.body_radius_scale, 0.75);
    EXPECT_LE(b.body_radius_scale, 1.0);
    EXPECT_GE(b.shade, 0.0);
    EXPECT_LE(b.shade, 1.0);
    if (b.dark_top > 0) {
      ++dark;
      EXPECT_GE(b.dark_top, 0.08);
      EXPECT_LE(b.dark_top, 0.2);
    }
  }
  // Half of the cones, and 40 % of those dark-topped, each within 4 binomial sigmas.
  const int n = static_cast<int>(rule.cones.size());
  ASSERT_GE(n, 100);
  EXPECT_NEAR(varied, 0.5 * n, 4 * std::sqrt(0.25 * n));
  EXPECT_NEAR(dark, 0.4 * varied, 4 * std::sqrt(0.24 * varied));
  o.cone_variety_probability = 1.0;
  for (const ConeInstance& c : build_scene(track, o, 8).cones) EXPECT_LT(c.plate_scale, 1.0);
}

TEST(Sensor, RandomisedWithinRangesAndDeterministic) {
  const SensorOptions base;
  const Track track = track_of(TrackKind::kAutocross, 0);
  int jpeg = 0;
  double dark_scale = 0, bright_scale = 0;
  int dark_n = 0, bright_n = 0;
  for (std::uint64_t seed = 0; seed < 100; ++seed) {
    const Environment env = build_scene(track, {}, seed).environment;
    const SensorOptions s = randomize_sensor(base, env, seed);
    EXPECT_GT(s.exposure_scale, 0.0);
    EXPECT_LE(s.exposure_scale, 4.0);
    EXPECT_GE(s.exposure_s, 2e-4);
    EXPECT_LE(s.exposure_s, 0.02);
    EXPECT_GT(s.read_noise_e, 0.5 * base.read_noise_e);
    EXPECT_LT(s.read_noise_e, 2.0 * base.read_noise_e);
    EXPECT_NEAR(s.white_balance.x(), 1.0, 0.1 + 1e-12);
    EXPECT_NEAR(s.white_balance.z(), 1.0, 0.1 + 1e-12);
    EXPECT_NEAR(s.saturation, 1.0, 0.2 + 1e-12);
    EXPECT_GE(s.vignetting, 0.0);
    EXPECT_LE(s.vignetting, 0.9);
    EXPECT_TRUE(s.jpeg_quality == 0 || (s.jpeg_quality >= 55 && s.jpeg_quality <= 95));
    jpeg += s.jpeg_quality > 0;
    const double light = env.sun_intensity * env.sun_direction.z() + env.sky_intensity;
    if (light < 0.5) dark_scale += s.exposure_scale, ++dark_n;
    if (light > 1.0) bright_scale += s.exposure_scale, ++bright_n;
    const SensorOptions again = randomize_sensor(base, env, seed);
    EXPECT_EQ(again.exposure_scale, s.exposure_scale);
    EXPECT_EQ(again.jpeg_quality, s.jpeg_quality);
  }
  EXPECT_GT(jpeg, 15);
  EXPECT_LT(jpeg, 60);
  // Auto-exposure opens up in dim light.
  ASSERT_GT(dark_n, 0);
  ASSERT_GT(bright_n, 0);
  EXPECT_GT(dark_scale / dark_n, bright_scale / bright_n);
}

}  // namespace
}  // namespace conesight::sim
