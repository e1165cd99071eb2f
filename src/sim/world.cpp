#include "conesight/sim/world.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "conesight/core/random.h"
#include "polyline.h"

namespace conesight::sim {

using core::ConeClass;
using core::Rng;
using core::Vec2;
using core::Vec3;

namespace {

constexpr double kPi = std::numbers::pi;
enum Stream : std::uint64_t {
  kCones = 11,
  kClutter = 12,
  kEnvironment = 13,
  kSensor = 14,
  kTrafficBands = 15,
  kConeVariety = 16
};

double deg(double d) { return d * kPi / 180.0; }

// Lowest z of a cone's solid after rotating it by R (cone frame origin stays put): the base
// plate's corners and the body's silhouette, sampled.
double lowest_z(const core::ConeGeometry& g, const core::Mat3& R) {
  double zmin = 1e300;
  const double h = 0.5 * g.base_width;
  for (double x : {-h, h}) {
    for (double y : {-h, h}) {
      for (double z : {0.0, g.base_thickness}) zmin = std::min(zmin, (R * Vec3(x, y, z)).z());
    }
  }
  for (int i = 0; i <= 16; ++i) {
    const double z = g.base_thickness + (g.top_height - g.base_thickness) * i / 16.0;
    const double r = g.radius_at(z);
    for (int a = 0; a < 16; ++a) {
      const double th = 2 * kPi * a / 16;
      zmin = std::min(zmin, (R * Vec3(r * std::cos(th), r * std::sin(th), z)).z());
    }
  }
  return zmin;
}

// Pose of a cone lying on its side: it rests on the top rim and the outer edge of the base
// plate, so its axis points slightly below horizontal towards the tip (the base is wider).
core::Transform knocked_pose(const core::ConeGeometry& g, const Vec2& p, double yaw) {
  const double half = 0.5 * g.base_width;
  const double beta =
      kPi / 2 + std::atan2(half - g.body_radius_top, g.top_height - g.base_thickness);
  const core::Mat3 R =
      (Eigen::AngleAxisd(yaw, Vec3::UnitZ()) * Eigen::AngleAxisd(beta, Vec3::UnitY()))
          .toRotationMatrix();
  core::Transform T = core::Transform::Identity();
  T.linear() = R;
  T.translation() = Vec3(p.x(), p.y(), -lowest_z(g, R));
  return T;
}

// Pose of a cone leaning by `tilt` towards `dir`: it pivots on the base plate's edge (as on a
// stone or a crack), so nothing sinks into the ground.
core::Transform leaning_pose(const core::ConeGeometry& g, const Vec2& p, double yaw, double tilt,
                             double dir) {
  const Vec3 axis(-std::sin(dir), std::cos(dir), 0.0);  // horizontal, perpendicular to dir
  const core::Mat3 R =
      (Eigen::AngleAxisd(tilt, axis) * Eigen::AngleAxisd(yaw, Vec3::UnitZ())).toRotationMatrix();
  core::Transform T = core::Transform::Identity();
  T.linear() = R;
  T.translation() = Vec3(p.x(), p.y(), -lowest_z(g, R));
  return T;
}

// Footprint of a clutter object for clearance tests: distance from a point to it.
double footprint_distance(const ClutterObject& o, const Vec2& q) {
  const Vec3 local = o.T_world_object.inverse() * Vec3(q.x(), q.y(), 0.0);
  if (o.shape == ClutterShape::kCylinder) {
    return std::max(0.0, Vec2(local.x(), local.y()).norm() - 0.5 * o.size.x());
  }
  const double dx = std::max(0.0, std::abs(local.x()) - 0.5 * o.size.x());
  const double dy = std::max(0.0, std::abs(local.y()) - 0.5 * o.size.y());
  return std::hypot(dx, dy);
}

double footprint_radius(const ClutterObject& o) { return 0.5 * std::hypot(o.size.x(), o.size.y()); }

Vec3 jitter_colour(Rng& rng, const Vec3& c, double amount) {
  Vec3 out;
  const double bright = rng.uniform(1 - amount, 1 + amount);
  for (int i = 0; i < 3; ++i) {
    out[i] = std::clamp(c[i] * bright * rng.uniform(1 - amount / 2, 1 + amount / 2), 0.0, 1.0);
  }
  return out;
}

struct Placer {
  const Track& track;
  const Scene& scene;
  const WorldOptions& opt;
  std::vector<Vec2> tangents;
  double sign_outside = 1.0;  // +1: the left normal points out of the loop

  // True when the object keeps the clearance from every cone, stays off the driving lane
  // (and `min_track_dist` from the centreline), and does not overlap other clutter.
  bool fits(const ClutterObject& o, double min_track_dist) const {
    for (const ConeInstance& c : scene.cones) {
      const Vec2 p = c.T_world_cone.translation().head<2>();
      if (footprint_distance(o, p) < opt.clutter_min_clearance_m) return false;
    }
    const Vec2 centre = o.T_world_object.translation().head<2>();
    const double r = footprint_radius(o);
    if (detail::point_polyline_distance(centre, track.centreline, track.closed) - r <
        min_track_dist) {
      return false;
    }
    for (const ClutterObject& other : scene.clutter) {
      const Vec2 oc = other.T_world_object.translation().head<2>();
      if ((oc - centre).norm() < r + footprint_radius(other)) return false;
    }
    return true;
  }
};

ClutterObject make_object(ClutterKind kind, ClutterShape shape, const Vec2& p, double yaw,
                          const Vec3& size, const Vec3& colour, Rng& rng) {
  ClutterObject o;
  o.kind = kind;
  o.shape = shape;
  o.T_world_object = core::make_transform(Vec3(p.x(), p.y(), 0.0), 0.0, 0.0, yaw);
  o.size = size;
  o.colour = colour;
  o.appearance_seed = static_cast<std::uint32_t>(rng.next_u64());
  return o;
}

// A random object of a kind, at the origin with yaw 0 (placed by the caller).
ClutterObject random_object(ClutterKind kind, Rng& rng) {
  switch (kind) {
    case ClutterKind::kPerson: {
      // Standing people: a cylinder of shoulder width; clothes of any colour (some hi-vis).
      static const Vec3 kClothes[] = {{0.05, 0.05, 0.06}, {0.08, 0.10, 0.25}, {0.45, 0.45, 0.45},
                                      {0.60, 0.05, 0.05}, {0.75, 0.65, 0.05}, {0.85, 0.30, 0.02},
                                      {0.10, 0.25, 0.10}, {0.80, 0.80, 0.80}};
      const Vec3 c = kClothes[rng.uniform_int(0, 7)];
      const double h = rng.uniform(1.55, 1.95);
      return make_object(kind, ClutterShape::kCylinder, Vec2::Zero(), 0.0, Vec3(0.5, 0.5, h),
                         jitter_colour(rng, c, 0.2), rng);
    }
    case ClutterKind::kOrangeObject: {
      // Hard negatives: buckets, hi-vis vests on stands, signs, crates.
      const int type = rng.uniform_int(0, 3);
      const Vec3 orange = jitter_colour(rng, Vec3(0.85, 0.25, 0.02), 0.2);
      if (type == 0) {  // bucket
        const double d = rng.uniform(0.28, 0.35);
        return make_object(kind, ClutterShape::kCylinder, Vec2::Zero(), 0.0,
                           Vec3(d, d, rng.uniform(0.3, 0.4)), orange, rng);
      }
      if (type == 1) {  // sign or vest on a stand: thin, cone-sized to person-sized
        return make_object(kind, ClutterShape::kBox, Vec2::Zero(), 0.0,
                           Vec3(rng.uniform(0.4, 0.8), 0.05, rng.uniform(0.4, 1.2)), orange, rng);
      }
      if (type == 2) {  // crate or toolbox
        return make_object(
            kind, ClutterShape::kBox, Vec2::Zero(), 0.0,
            Vec3(rng.uniform(0.3, 0.6), rng.uniform(0.3, 0.5), rng.uniform(0.2, 0.45)), orange,
            rng);
      }
      // Orange barrel or bollard (taller than a cone, cylindrical)
      const double d = rng.uniform(0.25, 0.6);
      return make_object(kind, ClutterShape::kCylinder, Vec2::Zero(), 0.0,
                         Vec3(d, d, rng.uniform(0.7, 1.1)), orange, rng);
    }
    case ClutterKind::kVehicle: {
      static const Vec3 kPaint[] = {{0.7, 0.7, 0.72},  {0.05, 0.05, 0.05}, {0.3, 0.3, 0.32},
                                    {0.5, 0.05, 0.05}, {0.1, 0.15, 0.35},  {0.85, 0.85, 0.85}};
      const bool van = rng.bernoulli(0.3);
      return make_object(
          kind, ClutterShape::kBox, Vec2::Zero(), 0.0,
          van ? Vec3(rng.uniform(4.8, 6.0), 2.0, rng.uniform(2.0, 2.6))
              : Vec3(rng.uniform(3.9, 4.8), rng.uniform(1.7, 1.9), rng.uniform(1.4, 1.6)),
          jitter_colour(rng, kPaint[rng.uniform_int(0, 5)], 0.15), rng);
    }
    case ClutterKind::kPole: {
      const double d = rng.uniform(0.08, 0.25);
      return make_object(kind, ClutterShape::kCylinder, Vec2::Zero(), 0.0,
                         Vec3(d, d, rng.uniform(2.5, 9.0)),
                         jitter_colour(rng, Vec3(0.45, 0.45, 0.45), 0.3), rng);
    }
    case ClutterKind::kTree: {
      const double d = rng.uniform(2.5, 7.0);
      return make_object(kind, ClutterShape::kCylinder, Vec2::Zero(), 0.0,
                         Vec3(d, d, rng.uniform(5.0, 16.0)),
                         jitter_colour(rng, Vec3(0.06, 0.12, 0.04), 0.35), rng);
    }
    case ClutterKind::kBuilding: {
      static const Vec3 kWalls[] = {{0.55, 0.55, 0.55},
                                    {0.6, 0.55, 0.45},
                                    {0.35, 0.35, 0.38},
                                    {0.7, 0.7, 0.7},
                                    {0.45, 0.3, 0.25}};
      return make_object(kind, ClutterShape::kBox, Vec2::Zero(), 0.0,
                         Vec3(rng.uniform(10, 50), rng.uniform(8, 30), rng.uniform(4, 18)),
                         jitter_colour(rng, kWalls[rng.uniform_int(0, 4)], 0.15), rng);
    }
    case ClutterKind::kTyreWall:
      return make_object(kind, ClutterShape::kBox, Vec2::Zero(), 0.0,
                         Vec3(rng.uniform(3, 6), 0.65, rng.uniform(0.5, 1.0)),
                         jitter_colour(rng, Vec3(0.03, 0.03, 0.03), 0.3), rng);
    case ClutterKind::kFence:
      return make_object(kind, ClutterShape::kBox, Vec2::Zero(), 0.0,
                         Vec3(3.5, 0.06, rng.uniform(1.0, 2.0)),
                         jitter_colour(rng, Vec3(0.5, 0.52, 0.5), 0.25), rng);
    case ClutterKind::kBarrier: {
      static const Vec3 kBarrier[] = {{0.6, 0.6, 0.58}, {0.75, 0.1, 0.08}, {0.8, 0.8, 0.8}};
      return make_object(kind, ClutterShape::kBox, Vec2::Zero(), 0.0,
                         Vec3(2.0, rng.uniform(0.4, 0.6), rng.uniform(0.8, 1.0)),
                         jitter_colour(rng, kBarrier[rng.uniform_int(0, 2)], 0.15), rng);
    }
  }
  return {};
}

void dress_cones(const Track& track, const WorldOptions& opt, std::uint64_t seed, Scene& scene) {
  Rng rng(Rng::derive(seed, kCones));
  for (const ConePlacement& pl : track.cones) {
    // Each cone draws the same number of numbers so that cones never shift each other.
    const double jr = opt.max_position_jitter_m * std::sqrt(rng.uniform());
    const double ja = rng.uniform(0, 2 * kPi);
    const double yaw = rng.uniform(0, kPi / 2);  // the base is square: 90 degrees cover all
    const double state = rng.uniform();
    const double tilt = deg(rng.uniform(2.0, opt.max_lean_deg));
    const double dir = rng.uniform(0, 2 * kPi);
    const double dirt = rng.uniform(0, opt.dirt_max);
    const double wear = std::pow(rng.uniform(), 2.0);  // most cones are in decent shape
    const double knock_shift = rng.uniform(0.1, 0.5);
    const std::uint32_t look = static_cast<std::uint32_t>(rng.next_u64());

    const core::ConeGeometry& g = core::cone_geometry(pl.cone_class);
    Vec2 p = pl.position + jr * Vec2(std::cos(ja), std::sin(ja));
    ConeInstance c;
    c.id = pl.id;
    c.cone_class = pl.cone_class;
    c.dirt = dirt;
    c.wear = wear;
    c.appearance_seed = look;
    const bool orange = pl.cone_class == core::ConeClass::kOrange || core::is_large(pl.cone_class);
    if (orange && opt.traffic_cone_probability > 0) {
      // From the cone's own look, so that the share never moves another cone's draws.
      Rng bands(Rng::derive(look, kTrafficBands));
      // A band from U(lo_min, lo_max) to U(hi_min, hi_max) of the height.
      auto band = [&](double lo_min, double lo_max, double hi_min, double hi_max) {
        const double lo = bands.uniform(lo_min, lo_max), hi = bands.uniform(hi_min, hi_max);
        return core::Stripe{lo * g.height, hi * g.height};
      };
      if (bands.uniform() < opt.traffic_cone_probability) {
        // Large ones are tall traffic cones, as bgracing's: two bands, half the body white.
        if (core::is_large(pl.cone_class)) {
          c.bands = {band(0.18, 0.32, 0.40, 0.48), band(0.55, 0.65, 0.74, 0.86)};
        } else {
          c.bands = {band(0.30, 0.45, 0.65, 0.82)};
        }
      }
    }
    if (opt.cone_variety_probability > 0) {
      // All five numbers drawn whatever the pick, so that any share gives a varied cone the
      // same shape as any other share does.
      Rng v(Rng::derive(look, kConeVariety));
      const double pick = v.uniform();
      const double plate = v.uniform(0.6, 1.0), body = v.uniform(0.75, 1.0);
      const double shade = v.uniform(), top = v.uniform(), top_share = v.uniform(0.08, 0.2);
      if (pick < opt.cone_variety_probability) {
        c.plate_scale = plate;
        c.body_radius_scale = body;
        c.shade = shade;
        c.dark_top = top < 0.4 ? top_share : 0.0;
      }
    }
    if (state < opt.knocked_probability) {
      // Knocked over by a car: pushed a little and lying on its side.
      p += knock_shift * Vec2(std::cos(dir), std::sin(dir));
      c.knocked_over = true;
      c.T_world_cone = knocked_pose(g, p, dir);
    } else if (state < opt.knocked_probability + opt.lean_probability) {
      c.T_world_cone = leaning_pose(g, p, yaw, tilt, dir);
    } else {
      c.T_world_cone = core::make_transform(Vec3(p.x(), p.y(), 0.0), 0.0, 0.0, yaw);
    }
    scene.cones.push_back(c);
  }
}

void add_clutter(const Track& track, const WorldOptions& opt, std::uint64_t seed, Scene& scene) {
  Rng rng(Rng::derive(seed, kClutter));
  if (opt.clutter_objects <= 0 || track.centreline.size() < 2) return;
  Placer placer{track, scene, opt, detail::tangents(track.centreline, track.closed)};
  // Left normals point out of a clockwise loop.
  if (track.closed) placer.sign_outside = detail::signed_area(track.centreline) < 0 ? 1 : -1;
  const double hw = 0.5 * track.width;
  const int n = static_cast<int>(track.centreline.size());
  Vec2 lo = track.centreline[0], hi = lo;
  for (const Vec2& p : track.centreline) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Vec2 middle = 0.5 * (lo + hi);
  const double extent = 0.5 * (hi - lo).norm();

  // Places `o` at lateral offset `lateral` (metres from the centreline, signed by side) next
  // to a random centreline point, aligned with the track when `align`.
  auto try_near_track = [&](ClutterObject o, double lat_lo, double lat_hi, bool outside_only,
                            bool align, double min_track_dist) {
    for (int attempt = 0; attempt < 40; ++attempt) {
      const int i = rng.uniform_int(0, n - 1);
      const double side = outside_only ? placer.sign_outside : (rng.bernoulli(0.5) ? 1 : -1);
      const double lateral = rng.uniform(lat_lo, lat_hi);
      const Vec2 t = placer.tangents[i];
      const Vec2 p = track.centreline[i] + side * lateral * detail::left_normal(t);
      const double yaw = align ? std::atan2(t.y(), t.x()) : rng.uniform(0, 2 * kPi);
      o.T_world_object = core::make_transform(Vec3(p.x(), p.y(), 0.0), 0.0, 0.0, yaw);
      if (placer.fits(o, min_track_dist)) {
        scene.clutter.push_back(o);
        return true;
      }
    }
    return false;
  };
  auto try_far = [&](ClutterObject o, double r_lo, double r_hi) {
    for (int attempt = 0; attempt < 40; ++attempt) {
      const double a = rng.uniform(0, 2 * kPi);
      const double r = extent + rng.uniform(r_lo, r_hi);
      const Vec2 p = middle + r * Vec2(std::cos(a), std::sin(a));
      // Buildings face the track roughly; trees do not care.
      o.T_world_object =
          core::make_transform(Vec3(p.x(), p.y(), 0.0), 0.0, 0.0, a + rng.uniform(-0.3, 0.3));
      if (placer.fits(o, hw + 10.0)) {
        scene.clutter.push_back(o);
        return true;
      }
    }
    return false;
  };

  // Budget per kind (fractions of clutter_objects), chosen from what onboard frames show:
  // barriers and tyre walls along the outside, people and parked cars around, a tree line
  // and buildings at the horizon, and a few orange things that are not cones.
  const int total = opt.clutter_objects;
  auto share = [&](double f) { return static_cast<int>(std::lround(f * total)); };
  const int n_orange = std::max(1, share(0.12));
  const int n_people = share(0.15);
  const int n_vehicles = share(0.08);
  const int n_poles = share(0.07);
  const int n_trees = share(0.15);
  const int n_buildings = share(0.08);
  int n_walls = total - n_orange - n_people - n_vehicles - n_poles - n_trees - n_buildings;

  // Walls: runs of consecutive segments along parts of the outer edge.
  while (n_walls > 0) {
    const ClutterKind kind = rng.uniform() < 0.45  ? ClutterKind::kTyreWall
                             : rng.uniform() < 0.5 ? ClutterKind::kBarrier
                                                   : ClutterKind::kFence;
    const int run = std::min(n_walls, rng.uniform_int(3, 8));
    const double lateral = hw + rng.uniform(4.0, 12.0);
    const double side = track.closed ? placer.sign_outside : (rng.bernoulli(0.5) ? 1 : -1);
    const int i0 = rng.uniform_int(0, n - 1);
    ClutterObject proto = random_object(kind, rng);
    const double spacing_pts = (proto.size.x() + 0.05) / 0.5;  // centreline is ~0.5 m apart
    for (int k = 0; k < run; ++k) {
      int i = i0 + static_cast<int>(std::lround(k * spacing_pts));
      if (track.closed)
        i %= n;
      else if (i >= n)
        break;
      const Vec2 t = placer.tangents[i];
      const Vec2 p = track.centreline[i] + side * lateral * detail::left_normal(t);
      ClutterObject o = proto;
      o.appearance_seed = static_cast<std::uint32_t>(rng.next_u64());
      o.T_world_object =
          core::make_transform(Vec3(p.x(), p.y(), 0.0), 0.0, 0.0, std::atan2(t.y(), t.x()));
      if (placer.fits(o, hw + 3.0)) scene.clutter.push_back(o);
    }
    n_walls -= run;
  }
  // Orange hard negatives: most close to the track edge, just beyond the clearance.
  for (int k = 0; k < n_orange; ++k) {
    ClutterObject o = random_object(ClutterKind::kOrangeObject, rng);
    const double r = footprint_radius(o);
    const double near_lo = hw + opt.clutter_min_clearance_m + r;
    try_near_track(o, near_lo, near_lo + (rng.bernoulli(0.7) ? 3.0 : 15.0), false, false, hw + 0.5);
  }
  for (int k = 0; k < n_people; ++k) {
    try_near_track(random_object(ClutterKind::kPerson, rng), hw + 3.0, hw + 15.0, false, false,
                   hw + 2.0);
  }
  for (int k = 0; k < n_vehicles; ++k) {
    try_near_track(random_object(ClutterKind::kVehicle, rng), hw + 8.0, hw + 30.0, false,
                   rng.bernoulli(0.5), hw + 5.0);
  }
  for (int k = 0; k < n_poles; ++k) {
    try_near_track(random_object(ClutterKind::kPole, rng), hw + 4.0, hw + 25.0, false, false,
                   hw + 3.0);
  }
  for (int k = 0; k < n_trees; ++k) {
    try_far(random_object(ClutterKind::kTree, rng), 20.0, 120.0);
  }
  for (int k = 0; k < n_buildings; ++k) {
    try_far(random_object(ClutterKind::kBuilding, rng), 60.0, 220.0);
  }
}

Environment random_environment(Rng& rng) {
  Environment env;
  // Time of day between 08:00 and 19:00 at a central European summer event: the sun climbs
  // to ~60 degrees at noon; elevation follows a sine over the day.
  const double hour = rng.uniform(8.0, 19.0);
  const double elevation = deg(std::max(5.0, 62.0 * std::sin(kPi * (hour - 5.0) / 15.0)));
  const double azimuth = rng.uniform(0, 2 * kPi);  // track orientation is random anyway
  env.sun_direction = Vec3(std::cos(elevation) * std::cos(azimuth),
                           std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
  // Weather: clear, broken cloud or overcast (the real onboard frames are mostly overcast).
  const double w = rng.uniform();
  env.overcast =
      w < 0.35 ? rng.uniform(0.0, 0.2) : (w < 0.6 ? rng.uniform(0.2, 0.7) : rng.uniform(0.7, 1.0));
  // Direct light: clouds block it; low sun passes more air (dimmer).
  const double air = 0.55 + 0.45 * std::clamp(std::sin(elevation) / std::sin(deg(40)), 0.0, 1.0);
  env.sun_intensity = std::max(0.0, (1.0 - 0.95 * env.overcast) * air * rng.uniform(0.9, 1.1));
  env.sky_intensity = (0.3 + 0.3 * env.overcast) * rng.uniform(0.85, 1.15);
  // Sky: blue zenith when clear, grey when overcast; warmer horizon at low sun.
  const double warm = std::clamp(1.0 - std::sin(elevation) / std::sin(deg(25)), 0.0, 1.0);
  const Vec3 clear_zenith(rng.uniform(0.15, 0.3), rng.uniform(0.35, 0.5), rng.uniform(0.75, 0.95));
  const Vec3 clear_horizon = Vec3(0.75, 0.82, 0.92) + warm * Vec3(0.15, 0.02, -0.15);
  const double grey = rng.uniform(0.55, 0.8);
  const Vec3 cloud(grey, grey * 1.01, grey * 1.04);
  env.sky_zenith = (1 - env.overcast) * clear_zenith + env.overcast * cloud;
  env.sky_horizon = (1 - env.overcast) * clear_horizon + env.overcast * (cloud * 1.08);
  env.sky_zenith = env.sky_zenith.cwiseMin(1.0);
  env.sky_horizon = env.sky_horizon.cwiseMin(1.0);
  // Wet only under cloud.
  env.wet = env.overcast > 0.6 && rng.bernoulli(0.3) ? rng.uniform(0.3, 1.0) : 0.0;
  // Asphalt from fresh black to worn grey car park; grass from green to dry.
  const double a = rng.uniform(0.07, 0.2);
  env.asphalt_albedo = Vec3(a, a, a * rng.uniform(1.0, 1.1));
  const double dry = rng.bernoulli(0.25) ? rng.uniform(0.3, 1.0) : rng.uniform(0.0, 0.2);
  env.grass_albedo =
      (1 - dry) * Vec3(rng.uniform(0.07, 0.14), rng.uniform(0.14, 0.24), rng.uniform(0.04, 0.08)) +
      dry * Vec3(0.25, 0.23, 0.12);
  env.haze_distance_m = rng.uniform(500.0, 1500.0) * (1.0 - 0.6 * env.overcast);
  env.texture_seed = rng.next_u64();
  return env;
}

}  // namespace

std::string WorldOptions::validate() const {
  auto bad = [](double v, double lo, double hi) { return !std::isfinite(v) || v < lo || v > hi; };
  if (bad(lean_probability, 0.0, 1.0)) return "lean_probability: must be in [0, 1]";
  if (bad(knocked_probability, 0.0, 1.0)) return "knocked_probability: must be in [0, 1]";
  if (lean_probability + knocked_probability > 1.0) {
    return "lean_probability: lean_probability + knocked_probability must be <= 1";
  }
  if (bad(max_position_jitter_m, 0.0, 0.5)) return "max_position_jitter_m: must be in [0, 0.5] m";
  if (bad(dirt_max, 0.0, 1.0)) return "dirt_max: must be in [0, 1]";
  if (clutter_objects < 0 || clutter_objects > 5000) return "clutter_objects: must be in [0, 5000]";
  if (bad(clutter_min_clearance_m, 0.0, 50.0)) {
    return "clutter_min_clearance_m: must be in [0, 50] m";
  }
  if (bad(max_lean_deg, 2.0, 30.0)) return "max_lean_deg: must be in [2, 30] degrees";
  if (bad(traffic_cone_probability, 0.0, 1.0)) return "traffic_cone_probability: must be in [0, 1]";
  if (bad(cone_variety_probability, 0.0, 1.0)) return "cone_variety_probability: must be in [0, 1]";
  return "";
}

Scene build_scene(const Track& track, const WorldOptions& options, std::uint64_t seed) {
  const std::string why = options.validate();
  if (!why.empty()) throw std::invalid_argument("world options: " + why);
  Scene scene;
  dress_cones(track, options, seed, scene);
  Rng env_rng(Rng::derive(seed, kEnvironment));
  if (options.randomize_environment) {
    scene.environment = random_environment(env_rng);
  } else {
    scene.environment.texture_seed = env_rng.next_u64();
  }
  scene.surface.centreline = track.centreline;
  scene.surface.closed = track.closed;
  scene.surface.half_width = 0.5 * track.width;
  if (options.randomize_environment) {
    // Tracks are laid out on car parks (wide tarmac) or airfields/lanes (narrow tarmac
    // with grass close by); painted lines sometimes.
    scene.surface.asphalt_margin =
        env_rng.bernoulli(0.6) ? env_rng.uniform(4.0, 25.0) : env_rng.uniform(0.5, 3.0);
    scene.surface.white_lines = env_rng.bernoulli(0.5);
  }
  add_clutter(track, options, seed, scene);
  return scene;
}

SensorOptions randomize_sensor(const SensorOptions& base, const Environment& env,
                               std::uint64_t seed) {
  Rng rng(Rng::derive(seed, kSensor));
  SensorOptions s = base;
  // Auto-exposure: compensate most of the scene brightness relative to the default light,
  // and lengthen the exposure before adding gain under cloud (more motion blur, as on the
  // real frames).
  auto brightness = [](const Environment& e) {
    return e.sun_intensity * std::max(0.1, e.sun_direction.normalized().z()) + e.sky_intensity;
  };
  const double ratio = brightness(Environment{}) / std::max(0.05, brightness(env));
  const double exposure_gain = std::clamp(ratio, 0.5, 4.0);
  s.exposure_s = std::clamp(base.exposure_s * std::clamp(exposure_gain, 0.5, 2.5), 2e-4, 0.02);
  // Imperfect metering: +-25 % around the compensated value.
  s.exposure_scale = std::clamp(
      base.exposure_scale * std::pow(exposure_gain, 0.85) * std::exp(rng.normal(0.0, 0.15)), 0.3,
      4.0);
  s.read_noise_e = base.read_noise_e * rng.uniform(0.7, 1.6);
  s.full_well_e = base.full_well_e * rng.uniform(0.8, 1.2);
  s.vignetting = std::clamp(base.vignetting + rng.uniform(-0.15, 0.15), 0.0, 0.9);
  s.saturation = base.saturation * rng.uniform(0.8, 1.2);
  s.gamma = base.gamma * rng.uniform(0.95, 1.05);
  // White balance error of a few percent, red and blue against green.
  s.white_balance = Vec3(base.white_balance.x() * rng.uniform(0.9, 1.1), base.white_balance.y(),
                         base.white_balance.z() * rng.uniform(0.9, 1.1));
  s.lens_blur_px = std::max(0.0, base.lens_blur_px * rng.uniform(0.7, 1.5));
  // A third of recordings went through JPEG (datasets scraped from video often are).
  const bool jpeg = rng.bernoulli(0.35);
  const int quality = rng.uniform_int(55, 95);
  if (jpeg) s.jpeg_quality = quality;
  return s;
}

}  // namespace conesight::sim
