// Ray-casting renderer: analytic cones and clutter, a textured ground plane, sky, and a
// sensor model. See docs/sim-rendering.md for what is modelled and why.

#include "conesight/sim/renderer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <mutex>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <unordered_map>
#include <utility>

#include "conesight/core/random.h"
#include "render_internal.h"

namespace conesight::sim {

using render::band;
using render::clamp01;
using render::ConePart;
using render::ConeShape;
using render::D3;
using render::F3;
using render::fbm;
using render::M3;
using render::smoothstep;
using render::value_noise;

// ------------------------------------------------------------------------------------------
// Options

std::string SensorOptions::validate() const {
  std::ostringstream why;
  if (!(exposure_s >= 0) || !std::isfinite(exposure_s)) why << "exposure_s must be >= 0; ";
  if (!(full_well_e > 0) || !std::isfinite(full_well_e)) why << "full_well_e must be > 0; ";
  if (!(read_noise_e >= 0) || !std::isfinite(read_noise_e)) why << "read_noise_e must be >= 0; ";
  if (!(exposure_scale >= 0) || !std::isfinite(exposure_scale))
    why << "exposure_scale must be >= 0; ";
  if (!(vignetting >= 0 && vignetting <= 1)) why << "vignetting must be in [0, 1]; ";
  if (jpeg_quality < 0 || jpeg_quality > 100) why << "jpeg_quality must be in [0, 100]; ";
  if (!(gamma > 0) || !std::isfinite(gamma)) why << "gamma must be > 0; ";
  if (!(saturation >= 0) || !std::isfinite(saturation)) why << "saturation must be >= 0; ";
  if (!(white_balance.minCoeff() >= 0) || !white_balance.allFinite())
    why << "white_balance gains must be >= 0; ";
  if (!(lens_blur_px >= 0 && lens_blur_px <= 10)) why << "lens_blur_px must be in [0, 10]; ";
  std::string s = why.str();
  if (s.size() >= 2) s.resize(s.size() - 2);
  return s;
}

std::string RendererOptions::validate() const {
  std::ostringstream why;
  if (supersampling < 1 || supersampling > 8) why << "supersampling must be in [1, 8]; ";
  if (!(max_distance_m > 0) || !std::isfinite(max_distance_m))
    why << "max_distance_m must be > 0; ";
  std::string s = why.str();
  if (s.size() >= 2) s.resize(s.size() - 2);
  return s;
}

namespace {

// Scene radiance to sensor exposure at exposure_scale = 1: a sunny mid-day scene is then well
// exposed (asphalt near mid grey, white paint and the horizon sky close to saturation, as
// the auto-exposed real frames show).
constexpr double kSensorGain = 2.0;
constexpr int kTile = 8;  // small tiles: short object lists along the horizon
constexpr double kInf = std::numeric_limits<double>::infinity();

D3 to_d3(const core::Vec3& v) { return {v.x(), v.y(), v.z()}; }
M3 to_m3(const Eigen::Matrix3d& R) {
  M3 m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m.m[3 * i + j] = R(i, j);
  return m;
}
F3 to_f3(const core::Vec3& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
}
float fl(double v) { return static_cast<float>(v); }
std::uint32_t seed32(std::uint64_t s, std::uint64_t salt) {
  return static_cast<std::uint32_t>(core::Rng::derive(s, salt) >> 32);
}

/// A rigid frame of an object: world <-> local.
struct Frame {
  M3 R_local_world;  ///< rotation world -> local
  M3 R_world_local;
  D3 t_world_local;  ///< origin of the local frame in the world
  D3 to_local(D3 p_world) const { return R_local_world * (p_world - t_world_local); }
};

Frame make_frame(const core::Transform& T_world_local) {
  Frame f;
  f.R_world_local = to_m3(T_world_local.linear());
  f.R_local_world = f.R_world_local.transposed();
  f.t_world_local = to_d3(T_world_local.translation());
  return f;
}

struct ConeData {
  int id = -1;
  core::ConeClass cls = core::ConeClass::kBlue;
  Frame frame;
  ConeShape shape;
  D3 sun_local, up_local;
  F3 body, stripe;
  bool white_stripe = true;
  std::array<float, 4> stripe_lo{}, stripe_hi{};
  int n_stripes = 0;
  float dark_from = 1e9f;  ///< height above which the body is dark (another maker's cone), m
  float dirt = 0, wear = 0;
  std::uint32_t seed = 0;
  D3 lo, hi;    ///< local bounding box
  D3 sphere_c;  ///< bounding sphere centre, local
  double sphere_r2 = 0;
  bool upright = true;
};

struct ClutterData {
  ClutterKind kind = ClutterKind::kBarrier;
  ClutterShape shape = ClutterShape::kBox;
  Frame frame;
  D3 half;  ///< half extents x, y; z = full height
  D3 sun_local, up_local;
  F3 colour;
  std::uint32_t seed = 0;
  D3 sphere_c;
  double sphere_r2 = 0;
};

/// Unsigned distance to the track centreline on a raster (bilinear look-up).
struct GroundMap {
  double x0 = 0, y0 = 0, res = 0.1;
  int nx = 0, ny = 0;
  float far = 0;
  std::vector<float> d;
  bool empty() const { return d.empty(); }
  float distance(double x, double y) const {
    const double gx = (x - x0) / res, gy = (y - y0) / res;
    if (gx < 0 || gy < 0 || gx >= nx - 1 || gy >= ny - 1) return far;
    const int ix = static_cast<int>(gx), iy = static_cast<int>(gy);
    const float tx = fl(gx - ix), ty = fl(gy - iy);
    const float* r0 = &d[static_cast<size_t>(iy) * nx + ix];
    const float* r1 = r0 + nx;
    return (r0[0] * (1 - tx) + r0[1] * tx) * (1 - ty) + (r1[0] * (1 - tx) + r1[1] * tx) * ty;
  }
};

/// Objects whose shadow footprint (or base) overlaps each 2D cell, for shadows and ambient
/// occlusion on the ground.
struct ShadowGrid {
  double x0 = 0, y0 = 0, cell = 2.0;
  int nx = 0, ny = 0;
  std::vector<std::vector<int>> cells;
  const std::vector<int>* at(double x, double y) const {
    if (cells.empty()) return nullptr;
    const double gx = (x - x0) / cell, gy = (y - y0) / cell;
    if (gx < 0 || gy < 0 || gx >= nx || gy >= ny) return nullptr;
    return &cells[static_cast<size_t>(static_cast<int>(gy)) * nx + static_cast<int>(gx)];
  }
};

/// Rays of every pixel centre of one camera model, and the angular extent of every tile.
struct CameraLut {
  core::CameraIntrinsics k;
  int w = 0, h = 0, ntx = 0, nty = 0;
  std::vector<float> rays;  ///< 3 per pixel, unit, optical frame
  struct Rect {
    float x0, x1, y0, y1;  ///< normalised undistorted coordinates (x/z, y/z)
    bool all;              ///< some ray is near or behind z = 0: test every object
  };
  std::vector<Rect> tiles;
  std::vector<Rect> tile_rows;  ///< union of each row of tiles (rejects objects per row)
  D3 ray(int x, int y) const {
    const float* r = &rays[3 * (static_cast<size_t>(y) * w + x)];
    return {r[0], r[1], r[2]};
  }
  /// Ray through a sub-pixel offset (|ox|, |oy| <= 0.5) from the pixel centre, interpolated
  /// from the neighbours (distortion is smooth at the pixel scale).
  D3 sub_ray(int x, int y, double ox, double oy) const {
    const int xa = std::max(x - 1, 0), xb = std::min(x + 1, w - 1);
    const int ya = std::max(y - 1, 0), yb = std::min(y + 1, h - 1);
    const D3 gx = (ray(xb, y) - ray(xa, y)) * (1.0 / std::max(xb - xa, 1));
    const D3 gy = (ray(x, yb) - ray(x, ya)) * (1.0 / std::max(yb - ya, 1));
    return render::normalized(ray(x, y) + gx * ox + gy * oy);
  }
};

bool same_intrinsics(const core::CameraIntrinsics& a, const core::CameraIntrinsics& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
         a.cx == b.cx && a.cy == b.cy && a.distortion == b.distortion;
}

std::shared_ptr<CameraLut> build_lut(const core::CameraModel& cam) {
  auto lut = std::make_shared<CameraLut>();
  lut->k = cam.intrinsics();
  lut->w = cam.width();
  lut->h = cam.height();
  lut->ntx = (lut->w + kTile - 1) / kTile;
  lut->nty = (lut->h + kTile - 1) / kTile;
  lut->rays.resize(3 * static_cast<size_t>(lut->w) * lut->h);
  cv::parallel_for_(cv::Range(0, lut->h), [&](const cv::Range& r) {
    for (int y = r.start; y < r.end; ++y)
      for (int x = 0; x < lut->w; ++x) {
        const core::Vec3 d = cam.backproject(core::Vec2(x, y));
        float* o = &lut->rays[3 * (static_cast<size_t>(y) * lut->w + x)];
        o[0] = fl(d.x());
        o[1] = fl(d.y());
        o[2] = fl(d.z());
      }
  });
  lut->tiles.resize(static_cast<size_t>(lut->ntx) * lut->nty);
  for (int ty = 0; ty < lut->nty; ++ty)
    for (int tx = 0; tx < lut->ntx; ++tx) {
      CameraLut::Rect rc{1e9f, -1e9f, 1e9f, -1e9f, false};
      const int xe = std::min((tx + 1) * kTile, lut->w), ye = std::min((ty + 1) * kTile, lut->h);
      for (int y = ty * kTile; y < ye; ++y)
        for (int x = tx * kTile; x < xe; ++x) {
          const D3 d = lut->ray(x, y);
          if (d.z < 0.05) {
            rc.all = true;
            continue;
          }
          const float u = fl(d.x / d.z), v = fl(d.y / d.z);
          rc.x0 = std::min(rc.x0, u);
          rc.x1 = std::max(rc.x1, u);
          rc.y0 = std::min(rc.y0, v);
          rc.y1 = std::max(rc.y1, v);
        }
      // Sub-pixel samples reach half a pixel beyond the centres; inflate by 1.5 pixels.
      const float px = (rc.x1 - rc.x0) / std::max(xe - tx * kTile - 1, 1);
      const float py = (rc.y1 - rc.y0) / std::max(ye - ty * kTile - 1, 1);
      const float ix = 1.5f * std::max(px, fl(1.0 / lut->k.fx));
      const float iy = 1.5f * std::max(py, fl(1.0 / lut->k.fy));
      rc.x0 -= ix;
      rc.x1 += ix;
      rc.y0 -= iy;
      rc.y1 += iy;
      lut->tiles[static_cast<size_t>(ty) * lut->ntx + tx] = rc;
    }
  lut->tile_rows.resize(lut->nty);
  for (int ty = 0; ty < lut->nty; ++ty) {
    CameraLut::Rect u{1e9f, -1e9f, 1e9f, -1e9f, false};
    for (int tx = 0; tx < lut->ntx; ++tx) {
      const CameraLut::Rect& t = lut->tiles[static_cast<size_t>(ty) * lut->ntx + tx];
      u.all = u.all || t.all;
      u.x0 = std::min(u.x0, t.x0);
      u.x1 = std::max(u.x1, t.x1);
      u.y0 = std::min(u.y0, t.y0);
      u.y1 = std::max(u.y1, t.y1);
    }
    lut->tile_rows[ty] = u;
  }
  return lut;
}

F3 cone_body_colour(core::ConeClass c) {
  switch (c) {
    case core::ConeClass::kBlue:
      return {0.012f, 0.045f, 0.30f};
    case core::ConeClass::kYellow:
      return {0.78f, 0.52f, 0.012f};
    case core::ConeClass::kOrange:
    case core::ConeClass::kLargeOrange:
      return {0.88f, 0.19f, 0.02f};
  }
  return {0.5f, 0.5f, 0.5f};
}

/// The class's other common shade, for cones not made to the rules (ConeInstance::shade).
F3 cone_other_shade(core::ConeClass c) {
  switch (c) {
    case core::ConeClass::kBlue:
      return {0.02f, 0.22f, 0.60f};  // sky blue
    case core::ConeClass::kYellow:
      return {0.85f, 0.68f, 0.02f};  // lemon
    case core::ConeClass::kOrange:
    case core::ConeClass::kLargeOrange:
      return {0.80f, 0.08f, 0.02f};  // red-orange
  }
  return {0.5f, 0.5f, 0.5f};
}

enum class HitKind { kSky, kGround, kCone, kClutter, kCar };

struct Hit {
  HitKind kind = HitKind::kSky;
  double t = kInf;       ///< distance along the unit world ray, m
  int index = -1;        ///< cone or clutter index
  int part = 0;          ///< shape-specific part
  double veil_t = kInf;  ///< nearest see-through fence mesh in front, m
  int veil_index = -1;
};

/// The own car's nose and front wheels in the vehicle frame (x forward, y left, z up),
/// placed relative to the camera's position in that frame.
struct CarBody {
  struct Plane {
    D3 n;
    double c;  ///< inside: n . p <= c
  };
  std::array<Plane, 6> planes;
  D3 wheel_c[2];
  double wheel_r = 0.25, wheel_hw = 0.11;

  explicit CarBody(double cam_x) {
    const double x0 = cam_x + 0.2, x1 = cam_x + 1.95, L = x1 - x0;
    const double zt0 = 0.72, st = 0.32 / L, w0 = 0.36, sw = 0.22 / L;
    planes[0] = {{-1, 0, 0}, -x0};
    planes[1] = {{1, 0, 0}, x1};
    planes[2] = {{0, 0, -1}, -0.06};
    planes[3] = {render::normalized({st, 0, 1}), (zt0 + st * x0) / std::sqrt(st * st + 1)};
    planes[4] = {render::normalized({sw, 1, 0}), (w0 + sw * x0) / std::sqrt(sw * sw + 1)};
    planes[5] = {render::normalized({sw, -1, 0}), (w0 + sw * x0) / std::sqrt(sw * sw + 1)};
    wheel_c[0] = {cam_x + 0.8, 0.62, wheel_r};
    wheel_c[1] = {cam_x + 0.8, -0.62, wheel_r};
  }

  /// Nearest hit > 0 or -1; part 0 = bodywork (normal in *n), 1 = wheel.
  double intersect(D3 o, D3 d, int* part, D3* n) const {
    double t_in = 0, t_out = kInf;
    D3 n_in{0, 0, 1};
    bool ok = true;
    for (const Plane& p : planes) {
      const double den = dot(p.n, d), dist = p.c - dot(p.n, o);
      if (std::abs(den) < 1e-15) {
        if (dist < 0) ok = false;
        continue;
      }
      const double t = dist / den;
      if (den < 0) {
        if (t > t_in) {
          t_in = t;
          n_in = p.n;
        }
      } else {
        t_out = std::min(t_out, t);
      }
    }
    double best = (ok && t_in <= t_out && t_in > 0) ? t_in : -1;
    if (best > 0) {
      *part = 0;
      *n = n_in;
    }
    for (const D3& c : wheel_c) {
      // Cylinder along y: (x - cx)^2 + (z - cz)^2 = r^2, |y - cy| <= hw.
      const double ox = o.x - c.x, oz = o.z - c.z;
      const double A = d.x * d.x + d.z * d.z;
      if (A < 1e-15) continue;
      const double B = 2 * (ox * d.x + oz * d.z), C = ox * ox + oz * oz - wheel_r * wheel_r;
      const double disc = B * B - 4 * A * C;
      if (disc < 0) continue;
      const double sq = std::sqrt(disc);
      for (double t : {(-B - sq) / (2 * A), (-B + sq) / (2 * A)}) {
        if (t <= 0 || (best > 0 && t >= best)) continue;
        const double y = o.y + t * d.y - c.y;
        if (std::abs(y) > wheel_hw) continue;
        best = t;
        *part = 1;
        *n = render::normalized({ox + t * d.x, 0, oz + t * d.z});
        break;
      }
      // Side walls of the tyre.
      if (std::abs(d.y) > 1e-12) {
        for (double side : {c.y - wheel_hw, c.y + wheel_hw}) {
          const double t = (side - o.y) / d.y;
          if (t <= 0 || (best > 0 && t >= best)) continue;
          const double x = o.x + t * d.x - c.x, z = o.z + t * d.z - c.z;
          if (x * x + z * z > wheel_r * wheel_r) continue;
          best = t;
          *part = 1;
          *n = {0, d.y > 0 ? -1.0 : 1.0, 0};
        }
      }
    }
    return best;
  }
};

/// Per-render view of one object: the camera origin and rotation in its local frame.
struct ObjectView {
  D3 o;           ///< camera centre in the local frame
  M3 M;           ///< optical ray -> local ray
  D3 sc;          ///< bounding-sphere centre in the optical frame
  double sq = 0;  ///< |sc|^2 - r^2 (> 0: camera outside the sphere)
  /// Cheap rejection in the optical frame (a dot product) before rotating the ray.
  bool may_hit(D3 d_opt) const {
    const double b = dot(sc, d_opt);
    if (sq > 0 && b < 0) return false;
    return b * b >= sq;
  }
};

}  // namespace

// ------------------------------------------------------------------------------------------

namespace {

/// Everything precomputed from the scene at construction (read-only while rendering).
struct SceneData {
  Scene scene;
  RendererOptions opt;
  std::vector<ConeData> cones;
  std::vector<ClutterData> clutter;
  std::unordered_map<int, int> cone_index_by_id;
  GroundMap ground;         ///< fine (10 cm) raster near the centreline
  GroundMap ground_coarse;  ///< coarse (50 cm) raster out to the grass
  ShadowGrid grid;
  D3 sun{0, 0, 1};
  bool has_sun = false;
  F3 sun_rgb, sky_rgb, bounce_rgb, haze_rgb;
  std::uint32_t tex_seed = 0;

  mutable std::mutex lut_mutex;
  mutable std::vector<std::shared_ptr<CameraLut>> luts;

  SceneData(Scene s, RendererOptions o) : scene(std::move(s)), opt(o) {
    setup_light();
    setup_objects();
    build_ground_map();
    build_shadow_grid();
  }

  void setup_light() {
    const Environment& env = scene.environment;
    tex_seed = seed32(env.texture_seed, 0x7e47);
    core::Vec3 s = env.sun_direction;
    if (s.norm() < 1e-9) s = core::Vec3(0, 0, 1);
    s.normalize();
    sun = to_d3(s);
    has_sun = sun.z > 0.005 && env.sun_intensity > 0;
    // Low sun is warmer (longer path through the atmosphere).
    const float elev = fl(std::asin(std::clamp(sun.z, -1.0, 1.0)));
    const float warm = std::exp(-elev / 0.25f);
    const F3 sun_col = lerp(F3{1.0f, 0.97f, 0.92f}, F3{1.0f, 0.62f, 0.35f}, warm);
    sun_rgb = has_sun ? sun_col * fl(env.sun_intensity) * smoothstep(0.f, 0.08f, elev) : F3{};
    const float oc = clamp01(fl(env.overcast));
    F3 sky_avg = lerp(to_f3(env.sky_zenith), to_f3(env.sky_horizon), 0.5f);
    sky_avg = lerp(sky_avg, F3{0.8f, 0.8f, 0.82f} * luma(sky_avg) * 1.3f, oc);
    sky_rgb = sky_avg * fl(env.sky_intensity) * 1.6f;
    const F3 g = lerp(to_f3(env.asphalt_albedo), to_f3(env.grass_albedo), 0.3f);
    bounce_rgb = g * (sun_rgb * fl(std::max(sun.z, 0.0)) + sky_rgb) * 0.8f;
    haze_rgb = sky_radiance({1, 0, 0.02}, false);
  }

  double sky_scale() const { return 0.3 + scene.environment.sky_intensity; }

  /// Radiance of the sky in a world direction.
  F3 sky_radiance(D3 d, bool detail) const {
    const Environment& env = scene.environment;
    const float oc = clamp01(fl(env.overcast));
    const float e = fl(std::max(d.z, 0.0));
    F3 c = lerp(to_f3(env.sky_horizon), to_f3(env.sky_zenith), std::sqrt(e));
    const F3 grey = F3{0.78f, 0.79f, 0.82f} * (0.55f + 0.45f * luma(to_f3(env.sky_horizon)));
    c = lerp(c, grey, oc * 0.9f);
    if (detail && d.z > 0.01) {
      // Clouds on a plane high above: more and greyer under overcast.
      const float u = fl(d.x / (d.z + 0.08)), v = fl(d.y / (d.z + 0.08));
      const float n = fbm(u, v, 1.2f, 3, 0.f, tex_seed + 11u);
      const float cover = 0.3f + 0.55f * oc;
      const float m = smoothstep(1.f - cover, 1.f - cover + 0.22f, n) * (1.f - std::exp(-e * 10.f));
      const F3 cloud = lerp(F3{1.05f, 1.05f, 1.07f}, F3{0.62f, 0.63f, 0.66f}, oc);
      c = lerp(c, cloud * (0.8f + 0.3f * n), m);
    }
    // Horizon haze: a brighter band just above the horizon.
    c = lerp(c, to_f3(env.sky_horizon) * 1.08f, std::exp(-e * 14.f) * 0.6f);
    c = c * fl(sky_scale());
    if (has_sun) {
      const float cs = fl(std::max(dot(d, sun), 0.0));
      const float c2 = cs * cs, c4 = c2 * c2;
      // cos^600 ~ exp(-600 (1 - cos)) near the sun, negligible elsewhere.
      const float corona = cs > 0.98f ? 2.5f * std::exp(-600.f * (1.f - cs)) : 0.f;
      const float glow = 0.25f * c4 * c4 + corona + (cs > 0.99996f ? 40.f : 0.f);
      c = c + sun_rgb * (glow * (1.f - 0.85f * oc));
    }
    return c;
  }

  void setup_objects() {
    cones.reserve(scene.cones.size());
    for (size_t i = 0; i < scene.cones.size(); ++i) {
      const ConeInstance& ci = scene.cones[i];
      const core::ConeGeometry& g = core::cone_geometry(ci.cone_class);
      ConeData c;
      c.id = ci.id;
      c.cls = ci.cone_class;
      c.frame = make_frame(ci.T_world_cone);
      ConeShape& s = c.shape;
      // Another maker's cone may be slimmer, on a smaller plate; the plate never ends inside
      // the body, so the bounding box below holds.
      const double r_bottom = g.body_radius_bottom * ci.body_radius_scale;
      s.half_plate = std::max(g.base_width / 2 * ci.plate_scale, r_bottom + 0.002);
      s.plate_top = g.base_thickness;
      s.z0 = g.base_thickness;
      s.z1 = g.top_height;
      s.b = (g.body_radius_top - r_bottom) / std::max(s.z1 - s.z0, 1e-6);
      s.a = r_bottom - s.b * s.z0;
      s.r_top = g.body_radius_top;
      c.lo = {-s.half_plate, -s.half_plate, 0};
      c.hi = {s.half_plate, s.half_plate, s.z1};
      c.sphere_c = {0, 0, s.z1 / 2};
      c.sphere_r2 = 2 * s.half_plate * s.half_plate + s.z1 * s.z1 / 4 + 1e-6;
      s.sphere_z = c.sphere_c.z;
      s.sphere_r2 = c.sphere_r2;
      c.sun_local = c.frame.R_local_world * sun;
      c.up_local = c.frame.R_local_world * D3{0, 0, 1};
      c.upright = c.up_local.z > 0.9 && !ci.knocked_over;
      // Per-cone variation of the plastic (batches fade differently in the sun).
      core::Rng rng(core::Rng::derive(ci.appearance_seed, 0xc0e));
      const float j = fl(rng.uniform(0.9, 1.08));
      c.body = lerp(cone_body_colour(ci.cone_class), cone_other_shade(ci.cone_class),
                    fl(std::clamp(ci.shade, 0.0, 1.0))) *
               j;
      if (ci.dark_top > 0) c.dark_from = fl(g.height * (1 - std::clamp(ci.dark_top, 0.0, 1.0)));
      c.white_stripe = ci.cone_class != core::ConeClass::kYellow;
      c.stripe = c.white_stripe ? F3{0.85f, 0.85f, 0.84f} : F3{0.025f, 0.025f, 0.025f};
      const std::vector<core::Stripe>& bands = ci.bands.empty() ? g.stripes : ci.bands;
      c.n_stripes = static_cast<int>(std::min<size_t>(bands.size(), 4));
      for (int k = 0; k < c.n_stripes; ++k) {
        c.stripe_lo[k] = fl(bands[k].z_lo);
        c.stripe_hi[k] = fl(bands[k].z_hi);
      }
      c.dirt = clamp01(fl(ci.dirt));
      c.wear = clamp01(fl(ci.wear));
      c.seed = static_cast<std::uint32_t>(ci.appearance_seed) * 2654435761u + 17u;
      cone_index_by_id[c.id] = static_cast<int>(i);
      cones.push_back(c);
    }
    clutter.reserve(scene.clutter.size());
    for (const ClutterObject& co : scene.clutter) {
      ClutterData c;
      c.kind = co.kind;
      c.shape = co.shape;
      c.frame = make_frame(co.T_world_object);
      c.half = {std::abs(co.size.x()) / 2, std::abs(co.size.y()) / 2, std::abs(co.size.z())};
      c.sun_local = c.frame.R_local_world * sun;
      c.up_local = c.frame.R_local_world * D3{0, 0, 1};
      c.colour = to_f3(co.colour.cwiseMax(0.0).cwiseMin(1.0));
      c.seed = co.appearance_seed * 2246822519u + 3u;
      c.sphere_c = {0, 0, c.half.z / 2};
      c.sphere_r2 = c.half.x * c.half.x + c.half.y * c.half.y + c.half.z * c.half.z / 4 + 1e-6;
      clutter.push_back(c);
    }
  }

  void build_ground_map() {
    const TrackSurface& ts = scene.surface;
    if (ts.centreline.size() < 2) return;
    // Thin the polyline: neighbouring points closer than 0.5 m add cost, not shape.
    std::vector<core::Vec2> pts{ts.centreline.front()};
    for (const auto& p : ts.centreline)
      if ((p - pts.back()).norm() >= 0.5) pts.push_back(p);
    if (pts.back() != ts.centreline.back()) pts.push_back(ts.centreline.back());
    if (ts.closed) pts.push_back(pts.front());
    // Painted lines need centimetres, but only near the track; the asphalt/grass edge far
    // out is noise-perturbed by a metre anyway: a fine raster near the centreline and a
    // coarse one out to the edge (a single fine one costs ~100x more to build).
    const double r_fine = std::max(ts.half_width + ts.line_offset + ts.line_width, 0.0) + 1.5;
    const double r_coarse =
        std::max(ts.half_width + ts.asphalt_margin, ts.half_width + ts.line_offset) + 3.0;
    rasterize_distance(pts, 0.1, r_fine, &ground);
    rasterize_distance(pts, 0.5, r_coarse, &ground_coarse);
  }

  /// Unsigned distance to the polyline on a raster of resolution res, capped at rmax.
  static void rasterize_distance(const std::vector<core::Vec2>& pts, double res, double rmax,
                                 GroundMap* out) {
    double xmin = 1e300, ymin = 1e300, xmax = -1e300, ymax = -1e300;
    for (const auto& p : pts) {
      xmin = std::min(xmin, p.x());
      ymin = std::min(ymin, p.y());
      xmax = std::max(xmax, p.x());
      ymax = std::max(ymax, p.y());
    }
    GroundMap& m = *out;
    m.res = res;
    while ((xmax - xmin + 2 * rmax) * (ymax - ymin + 2 * rmax) / (m.res * m.res) > 3e7)
      m.res *= 1.5;
    m.x0 = xmin - rmax;
    m.y0 = ymin - rmax;
    m.nx = static_cast<int>((xmax - xmin + 2 * rmax) / m.res) + 2;
    m.ny = static_cast<int>((ymax - ymin + 2 * rmax) / m.res) + 2;
    m.far = static_cast<float>(rmax);
    m.d.assign(static_cast<size_t>(m.nx) * m.ny, m.far);
    for (size_t i = 0; i + 1 < pts.size(); ++i) {
      const core::Vec2 a = pts[i], b = pts[i + 1];
      const core::Vec2 ab = b - a;
      const double l2 = std::max(ab.squaredNorm(), 1e-12);
      const int gx0 = std::max(0, static_cast<int>((std::min(a.x(), b.x()) - rmax - m.x0) / m.res));
      const int gx1 =
          std::min(m.nx - 1, static_cast<int>((std::max(a.x(), b.x()) + rmax - m.x0) / m.res) + 1);
      const int gy0 = std::max(0, static_cast<int>((std::min(a.y(), b.y()) - rmax - m.y0) / m.res));
      const int gy1 =
          std::min(m.ny - 1, static_cast<int>((std::max(a.y(), b.y()) + rmax - m.y0) / m.res) + 1);
      for (int gy = gy0; gy <= gy1; ++gy) {
        float* row = &m.d[static_cast<size_t>(gy) * m.nx];
        const double py = m.y0 + gy * m.res;
        for (int gx = gx0; gx <= gx1; ++gx) {
          const double px = m.x0 + gx * m.res;
          const double t =
              std::clamp(((px - a.x()) * ab.x() + (py - a.y()) * ab.y()) / l2, 0.0, 1.0);
          const double dx = px - a.x() - t * ab.x(), dy = py - a.y() - t * ab.y();
          const float dd = fl(std::sqrt(dx * dx + dy * dy));
          if (dd < row[gx]) row[gx] = dd;
        }
      }
    }
  }

  /// Distance to the centreline, m: the fine raster near the track, the coarse one beyond.
  float centreline_distance(double x, double y) const {
    const float f = ground.distance(x, y);
    if (f < ground.far - 0.3f) return f;
    return std::max(ground_coarse.distance(x, y), f);
  }

  /// World xy box of an object and of its shadow on the ground.
  void footprint(const Frame& f, D3 lo, D3 hi, double* bx0, double* by0, double* bx1,
                 double* by1) const {
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    for (int k = 0; k < 8; ++k) {
      const D3 pl{(k & 1) ? hi.x : lo.x, (k & 2) ? hi.y : lo.y, (k & 4) ? hi.z : lo.z};
      const D3 p = f.R_world_local * pl + f.t_world_local;
      double sx = 0, sy = 0;
      if (has_sun && opt.shadows && p.z > 0) {
        // Where the corner's shadow falls, capped: very long low-sun shadows are faint.
        const double reach = std::min(p.z / std::max(sun.z, 0.02), 40.0);
        const double hn = std::hypot(sun.x, sun.y);
        if (hn > 1e-9) {
          sx = -sun.x / hn * reach * std::sqrt(1 - sun.z * sun.z);
          sy = -sun.y / hn * reach * std::sqrt(1 - sun.z * sun.z);
        }
      }
      x0 = std::min({x0, p.x, p.x + sx});
      x1 = std::max({x1, p.x, p.x + sx});
      y0 = std::min({y0, p.y, p.y + sy});
      y1 = std::max({y1, p.y, p.y + sy});
    }
    // Margin for ambient occlusion around cone bases.
    *bx0 = x0 - 0.3;
    *by0 = y0 - 0.3;
    *bx1 = x1 + 0.3;
    *by1 = y1 + 0.3;
  }

  void build_shadow_grid() {
    struct Item {
      int index;
      double x0, y0, x1, y1;
    };
    std::vector<Item> items;
    for (size_t i = 0; i < cones.size(); ++i) {
      Item it{static_cast<int>(i), 0, 0, 0, 0};
      footprint(cones[i].frame, cones[i].lo, cones[i].hi, &it.x0, &it.y0, &it.x1, &it.y1);
      items.push_back(it);
    }
    if (has_sun && opt.shadows) {
      for (size_t i = 0; i < clutter.size(); ++i) {
        const ClutterData& c = clutter[i];
        Item it{static_cast<int>(cones.size() + i), 0, 0, 0, 0};
        footprint(c.frame, {-c.half.x, -c.half.y, 0}, {c.half.x, c.half.y, c.half.z}, &it.x0,
                  &it.y0, &it.x1, &it.y1);
        items.push_back(it);
      }
    }
    if (items.empty()) return;
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    for (const Item& it : items) {
      x0 = std::min(x0, it.x0);
      y0 = std::min(y0, it.y0);
      x1 = std::max(x1, it.x1);
      y1 = std::max(y1, it.y1);
    }
    ShadowGrid& g = grid;
    g.cell = 2.0;
    while ((x1 - x0) * (y1 - y0) / (g.cell * g.cell) > 1e6) g.cell *= 2;
    g.x0 = x0;
    g.y0 = y0;
    g.nx = static_cast<int>((x1 - x0) / g.cell) + 1;
    g.ny = static_cast<int>((y1 - y0) / g.cell) + 1;
    g.cells.assign(static_cast<size_t>(g.nx) * g.ny, {});
    for (const Item& it : items) {
      const int cx0 = static_cast<int>((it.x0 - g.x0) / g.cell);
      const int cx1 = std::min(g.nx - 1, static_cast<int>((it.x1 - g.x0) / g.cell));
      const int cy0 = static_cast<int>((it.y0 - g.y0) / g.cell);
      const int cy1 = std::min(g.ny - 1, static_cast<int>((it.y1 - g.y0) / g.cell));
      for (int cy = cy0; cy <= cy1; ++cy)
        for (int cx = cx0; cx <= cx1; ++cx)
          g.cells[static_cast<size_t>(cy) * g.nx + cx].push_back(it.index);
    }
  }

  std::shared_ptr<const CameraLut> lut_for(const core::CameraModel& cam) const {
    std::lock_guard<std::mutex> lock(lut_mutex);
    for (const auto& l : luts)
      if (same_intrinsics(l->k, cam.intrinsics())) return l;
    auto l = build_lut(cam);
    if (luts.size() >= 8) luts.erase(luts.begin());
    luts.push_back(l);
    return l;
  }

  // ---------------------------------------------------------------------------------------
  // Geometry queries

  /// Ray against one clutter object in its local frame; part: 0 side, 1 top, 2 trunk,
  /// 3 canopy/head. Returns t or -1.
  double intersect_clutter(const ClutterData& c, D3 o, D3 d, double t_min, int* part) const {
    if (c.kind == ClutterKind::kTree || c.kind == ClutterKind::kPerson) {
      // Trees: trunk and an ellipsoid crown; people: body cylinder and a round head.
      const bool tree = c.kind == ClutterKind::kTree;
      const double r = std::min(c.half.x, c.half.y);
      const double split = c.half.z * (tree ? 0.35 : 0.83);
      const double rt = tree ? std::max(0.06, 0.09 * r) : r;
      bool cap = false;
      double best = render::intersect_cylinder(o, d, rt, split, t_min, &cap);
      int bp = 2;
      // Ellipsoid centre and radii.
      const D3 ce = tree ? D3{0, 0, c.half.z * 0.64} : D3{0, 0, c.half.z * 0.915};
      const D3 re = tree ? D3{c.half.x, c.half.y, c.half.z * 0.36}
                         : D3{std::min(r, 0.11), std::min(r, 0.11), c.half.z * 0.085};
      const D3 oe{(o.x - ce.x) / re.x, (o.y - ce.y) / re.y, (o.z - ce.z) / re.z};
      const D3 de{d.x / re.x, d.y / re.y, d.z / re.z};
      const double A = dot(de, de), B = dot(oe, de), C = dot(oe, oe) - 1;
      const double disc = B * B - A * C;
      if (disc >= 0) {
        const double t = (-B - std::sqrt(disc)) / A;
        if (t > t_min && (best < 0 || t < best)) {
          best = t;
          bp = 3;
        }
      }
      *part = bp;
      return best;
    }
    if (c.shape == ClutterShape::kCylinder) {
      bool cap = false;
      const double t =
          render::intersect_cylinder(o, d, std::max(c.half.x, c.half.y), c.half.z, t_min, &cap);
      *part = cap ? 1 : 0;
      return t;
    }
    int axis = 0;
    bool neg = false;
    const double t = render::intersect_aabb(o, d, {-c.half.x, -c.half.y, 0},
                                            {c.half.x, c.half.y, c.half.z}, t_min, &axis, &neg);
    *part = axis == 2 ? 1 : 0;
    return t;
  }

  /// Transmission of sunlight (0 shadow .. 1 lit) at a world point; skip_cone excludes the
  /// cone the point lies on.
  float sun_visibility(D3 p, int skip_cone) const {
    if (!has_sun || !opt.shadows) return 1.f;
    const std::vector<int>* cell = grid.at(p.x, p.y);
    if (!cell) return 1.f;
    const double oc = scene.environment.overcast;
    float vis = 1.f;
    const int nc = static_cast<int>(cones.size());
    for (int idx : *cell) {
      if (idx < nc) {
        if (idx == skip_cone) continue;
        const ConeData& c = cones[idx];
        const D3 o = c.frame.to_local(p);
        const double pen = 0.004 + 0.06 * oc;
        if (!render::hits_sphere(o, c.sun_local, c.sphere_c,
                                 c.sphere_r2 + 2 * pen * std::sqrt(c.sphere_r2) + pen * pen))
          continue;
        vis *= 1.f - render::cone_occlusion(c.shape, o, c.sun_local, pen, 0.0047 + 0.25 * oc);
      } else {
        const ClutterData& c = clutter[idx - nc];
        const D3 o = c.frame.to_local(p);
        if (!render::hits_sphere(o, c.sun_local, c.sphere_c, c.sphere_r2)) continue;
        int part = 0;
        if (intersect_clutter(c, o, c.sun_local, 1e-4, &part) > 0) {
          float tr = 0.f;
          if (c.kind == ClutterKind::kTree && part == 3) tr = 0.2f;  // light through leaves
          if (c.kind == ClutterKind::kFence) tr = 0.6f;              // mesh
          vis *= tr + (1.f - tr) * fl(oc) * 0.5f;
        }
      }
      if (vis <= 0.f) break;
    }
    return vis;
  }

  /// Sky light reaching the ground next to cone bases (contact shadow; what remains of a
  /// shadow under full overcast).
  float ground_ao(D3 p) const {
    const std::vector<int>* cell = grid.at(p.x, p.y);
    if (!cell) return 1.f;
    float ao = 1.f;
    const int nc = static_cast<int>(cones.size());
    for (int idx : *cell) {
      if (idx >= nc) break;  // cones come first in every cell
      const ConeData& c = cones[idx];
      const double dx = p.x - c.frame.t_world_local.x, dy = p.y - c.frame.t_world_local.y;
      const double r2 = dx * dx + dy * dy;
      const double s = c.shape.half_plate;
      if (r2 > 9 * s * s) continue;
      const double q = std::max(std::sqrt(r2) - (c.upright ? s : 0.5 * s), 0.0) / (0.7 * s);
      ao *= 1.f - (c.upright ? 0.45f : 0.3f) * fl(std::exp(-q * q));
    }
    return ao;
  }
};

}  // namespace

struct Renderer::Impl : SceneData {
  using SceneData::SceneData;
};

namespace {

struct RenderCtx {
  const SceneData* im = nullptr;
  const CameraLut* lut = nullptr;
  D3 o;          ///< camera centre, world
  M3 R;          ///< optical -> world
  double f = 1;  ///< mean focal length, pixels
  std::vector<ObjectView> cone_view, clutter_view;
  std::vector<int> tile_start, tile_items;  ///< CSR lists of object indices per tile
  bool car = false;
  std::optional<CarBody> car_body;
  ObjectView car_view;
  double max_t = 300;
};

/// Normalised rect of an object's local box seen from the camera; false when culled.
bool object_rect(const M3& R_cam_local, D3 o_local_in_cam, D3 lo, D3 hi, double max_t,
                 CameraLut::Rect* rc) {
  *rc = {1e9f, -1e9f, 1e9f, -1e9f, false};
  int behind = 0;
  double nearest = kInf;
  for (int k = 0; k < 8; ++k) {
    const D3 pl{(k & 1) ? hi.x : lo.x, (k & 2) ? hi.y : lo.y, (k & 4) ? hi.z : lo.z};
    const D3 p = R_cam_local * pl + o_local_in_cam;
    nearest = std::min(nearest, std::sqrt(dot(p, p)));
    if (p.z < 0.05) {
      ++behind;
      continue;
    }
    const float u = fl(p.x / p.z), v = fl(p.y / p.z);
    rc->x0 = std::min(rc->x0, u);
    rc->x1 = std::max(rc->x1, u);
    rc->y0 = std::min(rc->y0, v);
    rc->y1 = std::max(rc->y1, v);
  }
  if (behind == 8) return false;
  const D3 diag = hi - lo;
  if (nearest - std::sqrt(dot(diag, diag)) > max_t) return false;
  if (behind > 0) rc->all = true;
  return true;
}

bool rects_overlap(const CameraLut::Rect& a, const CameraLut::Rect& b) {
  if (a.all || b.all) return true;
  return a.x0 <= b.x1 && b.x0 <= a.x1 && a.y0 <= b.y1 && b.y0 <= a.y1;
}

/// Casts one ray (optical frame, unit). Counts cone hits into `unoccluded` when given.
Hit trace(const RenderCtx& cx, int tile, D3 d_opt, int* unoccluded) {
  const SceneData& im = *cx.im;
  Hit h;
  const D3 d = cx.R * d_opt;
  double best = cx.max_t;
  if (d.z < -1e-9 && cx.o.z > 0) {
    const double t = -cx.o.z / d.z;
    if (t < best) {
      best = t;
      h.kind = HitKind::kGround;
      h.t = t;
    }
  }
  const int nc = static_cast<int>(im.cones.size());
  const int car_idx = nc + static_cast<int>(im.clutter.size());
  const int b = cx.tile_start[tile], e = cx.tile_start[tile + 1];
  for (int k = b; k < e; ++k) {
    const int idx = cx.tile_items[k];
    if (idx == car_idx) {
      int part = 0;
      D3 n;
      const double t = cx.car_body->intersect(cx.car_view.o, cx.car_view.M * d_opt, &part, &n);
      if (t > 0 && t < best) {
        best = t;
        h.kind = HitKind::kCar;
        h.t = t;
        h.part = part;
      }
    } else if (idx < nc) {
      const ConeData& c = im.cones[idx];
      const ObjectView& v = cx.cone_view[idx];
      if (!v.may_hit(d_opt)) continue;
      const D3 dl = v.M * d_opt;
      ConePart part = ConePart::kNone;
      const double t = render::intersect_cone(c.shape, v.o, dl, 1e-6, &part);
      if (t <= 0 || t >= cx.max_t) continue;
      if (unoccluded) ++unoccluded[idx];
      if (t < best) {
        best = t;
        h.kind = HitKind::kCone;
        h.t = t;
        h.index = idx;
        h.part = static_cast<int>(part);
      }
    } else {
      const int ci = idx - nc;
      const ClutterData& c = im.clutter[ci];
      const ObjectView& v = cx.clutter_view[ci];
      if (!v.may_hit(d_opt)) continue;
      const D3 dl = v.M * d_opt;
      int part = 0;
      const double t = im.intersect_clutter(c, v.o, dl, 1e-6, &part);
      if (t <= 0 || t >= best) continue;
      if (c.kind == ClutterKind::kFence && part == 0) {
        // Fence mesh is see-through: only posts, rails and banners are opaque.
        const D3 p = v.o + dl * t;
        const double u = c.half.x >= c.half.y ? p.x : p.y;
        const double post = std::abs(std::remainder(u, 2.5));
        const bool banner = (c.seed & 3u) == 0 && p.z > 0.25 && p.z < 1.05;
        const bool opaque = post < 0.035 || p.z > c.half.z - 0.04 || p.z < 0.04 || banner;
        if (!opaque) {
          if (t < h.veil_t) {
            h.veil_t = t;
            h.veil_index = ci;
          }
          continue;
        }
      }
      best = t;
      h.kind = HitKind::kClutter;
      h.t = t;
      h.index = ci;
      h.part = part;
    }
  }
  if (h.veil_t >= h.t) h.veil_index = -1;
  return h;
}

/// Light arriving at a surface with unit normal n (world frame), without the albedo.
F3 irradiance(const SceneData& im, D3 n, float sun_vis) {
  const float ndl = fl(std::max(dot(n, im.sun), 0.0));
  const float up = fl(n.z);
  return im.sun_rgb * (ndl * sun_vis) + im.sky_rgb * (0.55f + 0.45f * up) +
         im.bounce_rgb * (0.5f - 0.5f * up);
}

F3 shade_ground(const RenderCtx& cx, D3 d, double t, double fp_base) {
  const SceneData& im = *cx.im;
  const Environment& env = im.scene.environment;
  const TrackSurface& ts = im.scene.surface;
  const D3 p = cx.o + d * t;
  const float x = fl(p.x), y = fl(p.y);
  // Footprint of the pixel on the ground, m (elongated at grazing angles).
  const float fp = fl(fp_base * t / std::sqrt(std::max(std::abs(d.z), 0.02)));
  const std::uint32_t s = im.tex_seed;
  float grass_w = 0.f, line = 0.f;
  if (!im.ground.empty()) {
    const float dist = im.centreline_distance(p.x, p.y);
    const float edge0 = fl(ts.half_width + ts.asphalt_margin);
    if (dist > edge0 + 1.2f + fp) {
      grass_w = 1.f;
    } else if (dist > edge0 - 1.2f - fp) {
      // Irregular asphalt edge.
      const float edge = edge0 + (fbm(x, y, 6.f, 2, fp, s + 5u) - 0.5f) * 1.6f;
      grass_w = smoothstep(edge - 0.12f - fp, edge + 0.12f + fp, dist);
    }
    if (ts.white_lines) {
      const float lc = fl(ts.half_width + ts.line_offset), lw = fl(ts.line_width) * 0.5f;
      line = band(dist, lc - lw, lc + lw, fp);
      if (line > 0.f) line *= 0.55f + 0.45f * fbm(x, y, 0.6f, 3, fp, s + 9u);
    }
  }
  F3 alb{0, 0, 0};
  if (grass_w < 1.f) {
    F3 a = to_f3(env.asphalt_albedo);
    const float large = value_noise(x * 0.12f, y * 0.12f, s + 1u);
    float v = 0.84f + 0.32f * large;
    v *= 0.82f + 0.36f * fbm(x, y, 0.25f, 3, fp, s + 2u);
    // Repaired patches: slightly darker irregular areas.
    v *= 1.f - 0.1f * smoothstep(0.8f, 0.83f, large);
    a = a * v * (1.f - 0.45f * fl(env.wet));
    alb = a * (1.f - grass_w);
  }
  if (grass_w > 0.f) {
    F3 g = to_f3(env.grass_albedo);
    const F3 dry{0.24f, 0.21f, 0.09f};
    g = lerp(g, dry, 0.6f * smoothstep(0.55f, 0.8f, fbm(x, y, 7.f, 2, fp, s + 6u)));
    const float v = (0.7f + 0.6f * fbm(x, y, 2.f, 2, fp, s + 7u)) *
                    (0.75f + 0.5f * fbm(x, y, 0.12f, 3, fp, s + 8u));
    alb = alb + g * (v * grass_w);
  }
  if (line > 0.f) alb = lerp(alb, F3{0.72f, 0.72f, 0.69f}, line * (1.f - grass_w));
  const float vis = im.sun_visibility(p, -1);
  const float ao = im.ground_ao(p);
  const float up = 1.f;
  F3 L = alb * (im.sun_rgb * (fl(std::max(im.sun.z, 0.0)) * vis) +
                im.sky_rgb * ((0.55f + 0.45f * up) * ao));
  if (env.wet > 0 && grass_w < 1.f) {
    // Wet asphalt mirrors the sky at grazing angles (Schlick's Fresnel).
    const float c = fl(std::abs(d.z));
    const float fr = 0.02f + 0.98f * std::pow(1.f - c, 5.f);
    const F3 sky = im.sky_radiance({d.x, d.y, -d.z}, false);
    L = L + sky * (fr * fl(env.wet) * 0.6f * (1.f - grass_w));
  }
  return L;
}

F3 shade_cone(const RenderCtx& cx, const Hit& h, D3 d_opt, double fp_base) {
  const SceneData& im = *cx.im;
  const ConeData& c = im.cones[h.index];
  const ObjectView& v = cx.cone_view[h.index];
  const D3 dl = v.M * d_opt;
  const D3 p = v.o + dl * h.t;
  const ConeShape& s = c.shape;
  D3 n{0, 0, 1};
  const auto part = static_cast<ConePart>(h.part);
  if (part == ConePart::kBody) {
    n = render::normalized({p.x, p.y, -s.b * (s.a + s.b * p.z)});
  } else if (part == ConePart::kPlate) {
    const double ax = std::abs(p.x) / s.half_plate, ay = std::abs(p.y) / s.half_plate;
    const double az = p.z / s.plate_top;
    if (ax >= ay && ax > az)
      n = {p.x > 0 ? 1.0 : -1.0, 0, 0};
    else if (ay > ax && ay > az)
      n = {0, p.y > 0 ? 1.0 : -1.0, 0};
    else
      n = {0, 0, p.z > s.plate_top * 0.5 ? 1.0 : -1.0};
  }
  const float fp = fl(fp_base * h.t);
  const float z = fl(p.z);
  const float phi = fl(std::atan2(p.y, p.x));
  F3 alb = c.body;
  float stripe_m = 0.f;
  if (part == ConePart::kBody) {
    for (int k = 0; k < c.n_stripes; ++k)
      stripe_m = std::max(stripe_m, band(z, c.stripe_lo[k], c.stripe_hi[k], fp));
    alb = lerp(alb, c.stripe * (c.white_stripe ? 1.15f * (1.f - 0.3f * c.wear) : 1.f), stripe_m);
  }
  if (part == ConePart::kBody || part == ConePart::kCap) {
    if (z > c.dark_from - fp)
      alb = lerp(alb, F3{0.03f, 0.03f, 0.035f}, band(z, c.dark_from, 1e3f, fp));
  } else if (part == ConePart::kPlate) {
    alb = alb * 0.85f;
  }
  // Wear: scuffs and scratches that dull the plastic and the reflective film.
  const float arc = phi * fl(s.a + s.b * p.z);
  if (c.wear > 0.f) {
    const float sc = value_noise(arc * 40.f, z * 90.f, c.seed) * 0.6f +
                     value_noise(arc * 9.f, z * 14.f, c.seed + 1u) * 0.4f;
    const float m = smoothstep(1.f - 0.45f * c.wear, 1.05f - 0.45f * c.wear, sc);
    alb = lerp(alb, F3{0.42f, 0.41f, 0.4f} * (0.5f + 0.5f * luma(alb)), m * 0.7f);
  }
  if (c.dirt > 0.f) {
    const float height_f = 1.f - clamp01(z / fl(s.z1));
    const float nz = fbm(arc * 6.f, z * 10.f, 1.f, 3, 0.f, c.seed + 2u);
    const float m = clamp01(c.dirt * (0.35f + 0.9f * height_f) * (0.5f + nz));
    alb = lerp(alb, alb * 0.35f + F3{0.07f, 0.055f, 0.04f}, m * 0.85f);
  }
  const D3 nw = c.frame.R_world_local * n;
  const D3 pw = c.frame.R_world_local * p + c.frame.t_world_local;
  const float vis = im.sun_visibility(pw, h.index);
  F3 L = alb * irradiance(im, nw, vis);
  // Plastic gloss; the white retro-reflective film is glossier while new.
  const D3 hv = render::normalized(c.sun_local - dl);
  const float ndh = fl(std::max(dot(n, hv), 0.0));
  const float ndl = fl(dot(n, c.sun_local));
  if (ndl > 0.f && vis > 0.f) {
    const float ks = 0.05f + (c.white_stripe ? 0.3f * stripe_m * (1.f - 0.6f * c.wear) : 0.f);
    const float spec = ks * std::pow(ndh, 40.f) * (1.f - 0.6f * c.dirt);
    L = L + im.sun_rgb * (spec * vis);
  }
  return L;
}

F3 shade_clutter(const RenderCtx& cx, const ClutterData& c, const ObjectView& v, double t, int part,
                 D3 d_opt, double fp_base) {
  const SceneData& im = *cx.im;
  const D3 dl = v.M * d_opt;
  const D3 p = v.o + dl * t;
  D3 n{0, 0, 1};
  const bool tall_person = c.kind == ClutterKind::kPerson;
  const bool tree = c.kind == ClutterKind::kTree;
  if (tree || tall_person) {
    if (part == 2) {
      n = render::normalized({p.x, p.y, 0});
    } else {
      const double rz = tree ? c.half.z * 0.36 : c.half.z * 0.085;
      const double rr = tree ? c.half.x : std::min(std::min(c.half.x, c.half.y), 0.11);
      const double zc = tree ? c.half.z * 0.64 : c.half.z * 0.915;
      n = render::normalized({p.x / (rr * rr), p.y / (rr * rr), (p.z - zc) / (rz * rz)});
    }
  } else if (c.shape == ClutterShape::kCylinder) {
    n = part == 1 ? D3{0, 0, 1} : render::normalized({p.x, p.y, 0});
  } else if (part != 1) {
    const double ax = std::abs(p.x) / std::max(c.half.x, 1e-6);
    const double ay = std::abs(p.y) / std::max(c.half.y, 1e-6);
    n = ax > ay ? D3{p.x > 0 ? 1.0 : -1.0, 0, 0} : D3{0, p.y > 0 ? 1.0 : -1.0, 0};
  }
  // Horizontal surface coordinate along the face, m.
  const bool along_x = std::abs(n.y) >= std::abs(n.x);
  const float u = c.shape == ClutterShape::kCylinder || tree || tall_person
                      ? fl(std::atan2(p.y, p.x) * std::max(c.half.x, 0.05))
                      : fl(along_x ? p.x : p.y);
  const float z = fl(p.z), hz = fl(c.half.z);
  const float fp = fl(fp_base * t);
  const std::uint32_t s = c.seed;
  F3 alb = c.colour;
  float gloss = 0.f;
  switch (c.kind) {
    case ClutterKind::kTyreWall: {
      // Stacked tyres: dark grooves between rows and a tread ring shading per tyre.
      const float row = z / 0.24f;
      const float fr = row - std::floor(row);
      const float groove =
          1.f - 0.55f * (1.f - smoothstep(0.f, 0.18f + fp * 4.f, std::min(fr, 1.f - fr)));
      const float col = u / 0.6f + 0.5f * std::floor(row);
      const float fc = col - std::floor(col);
      const float ring = 0.75f + 0.25f * std::abs(std::sin(fc * 3.14159f));
      alb = alb * (groove * ring * (0.85f + 0.3f * value_noise(u * 3.f, z * 3.f, s)));
      break;
    }
    case ClutterKind::kFence: {
      if ((s & 3u) == 0 && z > 0.25f && z < 1.05f) {
        // Sponsor banner.
        const F3 banner[3] = {{0.7f, 0.7f, 0.72f}, {0.05f, 0.12f, 0.45f}, {0.6f, 0.08f, 0.05f}};
        alb = banner[(s >> 2) % 3];
        if (band(z, 0.55f, 0.75f, fp) * value_noise(u * 2.f, 0.f, s) > 0.4f)
          alb = F3{0.9f, 0.9f, 0.9f} - alb * 0.5f;
      } else {
        alb = F3{0.32f, 0.33f, 0.33f};
      }
      break;
    }
    case ClutterKind::kBarrier: {
      // Segments of ~2 m with seams; red/white striping on every other barrier line.
      const float seg = u / 2.f;
      const float fs = seg - std::floor(seg);
      if ((s & 1u) && band(fs, 0.f, 0.5f, fp / 2.f) > 0.5f) alb = F3{0.75f, 0.75f, 0.73f};
      alb = alb * (1.f - 0.4f * (1.f - smoothstep(0.f, 0.02f + fp, std::min(fs, 1.f - fs) * 2.f)));
      alb = alb * (0.85f + 0.3f * fbm(u, z, 0.5f, 3, fp, s));
      break;
    }
    case ClutterKind::kBuilding: {
      if (part == 1) {
        alb = F3{0.22f, 0.22f, 0.23f};
        break;
      }
      const float fl_h = 3.2f, win_w = 1.3f, pitch = 2.6f;
      const float zf = z - std::floor(z / fl_h) * fl_h;
      const float uf = u - std::floor(u / pitch) * pitch;
      const float win = band(zf, 0.9f, 2.3f, fp) * band(uf, 0.6f, 0.6f + win_w, fp);
      const bool ground_floor = z < fl_h;
      const F3 glass =
          F3{0.05f, 0.065f, 0.085f} * (0.7f + 0.6f * render::cell_hash01(u, z, s, pitch, fl_h));
      alb = alb * (0.9f + 0.2f * fbm(u, z, 4.f, 2, fp, s));
      alb = lerp(alb, glass, win * (ground_floor && (s & 1u) ? 0.5f : 1.f));
      gloss = 0.2f * win;
      break;
    }
    case ClutterKind::kTree: {
      if (part == 2) {
        alb = F3{0.11f, 0.075f, 0.05f} * (0.8f + 0.4f * value_noise(u * 8.f, z * 2.f, s));
      } else {
        const float leaves = fbm(u, z, 0.8f, 4, fp, s + 1u);
        alb = alb * (0.45f + 1.1f * leaves);
        n = render::normalized(n + D3{leaves - 0.5, value_noise(u * 3.f, z * 3.f, s) - 0.5, 0});
      }
      break;
    }
    case ClutterKind::kPerson: {
      if (part == 3) {
        alb = z > hz * 0.95f ? F3{0.05f, 0.035f, 0.025f} : F3{0.42f, 0.27f, 0.19f};
      } else if (z < hz * 0.47f) {
        alb = F3{0.05f, 0.05f, 0.07f} * (1.f + fl(s & 3u) * 0.4f);  // trousers
      } else if ((s & 4u) && band(z, hz * 0.6f, hz * 0.66f, fp) > 0.5f) {
        alb = F3{0.8f, 0.8f, 0.3f};  // hi-vis band on a marshal's vest
      }
      break;
    }
    case ClutterKind::kOrangeObject: {
      alb = alb * (0.85f + 0.3f * fbm(u, z, 0.3f, 2, fp, s));
      if ((s & 1u) && band(z, hz * 0.45f, hz * 0.6f, fp) > 0.5f) alb = F3{0.8f, 0.8f, 0.78f};
      gloss = 0.08f;
      break;
    }
    case ClutterKind::kVehicle: {
      if (part == 1) {
        gloss = 0.3f;
      } else if (z < hz * 0.3f) {
        alb = F3{0.03f, 0.03f, 0.03f};  // wheels, sills
      } else if (z > hz * 0.58f && z < hz * 0.92f) {
        alb = F3{0.04f, 0.05f, 0.06f};  // windows
        gloss = 0.4f;
      } else {
        gloss = 0.25f;
      }
      break;
    }
    case ClutterKind::kPole: {
      alb = alb * (0.85f + 0.3f * value_noise(0.f, z * 0.5f, s));
      gloss = 0.15f;
      break;
    }
  }
  const D3 nw = c.frame.R_world_local * n;
  F3 L = alb * irradiance(im, nw, 1.f);
  if (gloss > 0.f) {
    // Glass and paint mirror the sky (Fresnel-weighted).
    const D3 dw = c.frame.R_world_local * dl;
    const D3 r = dw - nw * (2 * dot(dw, nw));
    const float cs = fl(std::abs(dot(dw, nw)));
    const float fr = gloss * (0.04f + 0.96f * std::pow(1.f - cs, 5.f));
    const F3 sky = r.z > 0 ? im.sky_radiance(r, false) : im.bounce_rgb;
    L = L * (1.f - fr) + sky * fr;
  }
  return L;
}

}  // namespace

namespace {

F3 shade_car(const RenderCtx& cx, const Hit& h, D3 d_opt) {
  const SceneData& im = *cx.im;
  const D3 dl = cx.car_view.M * d_opt;
  int part = 0;
  D3 n;
  cx.car_body->intersect(cx.car_view.o, dl, &part, &n);
  // Car frame normal to world: car_view.M maps optical to vehicle; R_world_vehicle =
  // R_world_optical * M^T.
  const D3 nw = cx.R * (cx.car_view.M.transposed() * n);
  const F3 alb = part == 1 ? F3{0.02f, 0.02f, 0.022f} : F3{0.018f, 0.02f, 0.03f};
  F3 L = alb * irradiance(im, nw, 1.f);
  const D3 dw = cx.R * d_opt;
  const D3 r = dw - nw * (2 * dot(dw, nw));
  const float cs = fl(std::abs(dot(dw, nw)));
  const float fr = (part == 1 ? 0.02f : 0.08f) * (0.04f + 0.96f * std::pow(1.f - cs, 5.f));
  L = L + (r.z > 0 ? im.sky_radiance(r, false) : im.bounce_rgb) * fr;
  (void)h;
  return L;
}

/// Colour of a traced ray.
F3 shade(const RenderCtx& cx, const Hit& h, D3 d_opt, double fp_base) {
  const SceneData& im = *cx.im;
  const D3 d = cx.R * d_opt;
  F3 L;
  switch (h.kind) {
    case HitKind::kSky:
      return im.sky_radiance(d, true);
    case HitKind::kGround:
      L = shade_ground(cx, d, h.t, fp_base);
      break;
    case HitKind::kCone:
      L = shade_cone(cx, h, d_opt, fp_base);
      break;
    case HitKind::kClutter:
      L = shade_clutter(cx, im.clutter[h.index], cx.clutter_view[h.index], h.t, h.part, d_opt,
                        fp_base);
      break;
    case HitKind::kCar:
      return shade_car(cx, h, d_opt);
  }
  if (h.veil_index >= 0) {
    // Fence mesh in front: a grey veil, denser at grazing angles.
    const ClutterData& c = im.clutter[h.veil_index];
    const ObjectView& v = cx.clutter_view[h.veil_index];
    const F3 mesh = shade_clutter(cx, c, v, h.veil_t, 1, d_opt, fp_base) * 0.0f +
                    F3{0.3f, 0.31f, 0.31f} * irradiance(im, {0, 0, 0.3}, 1.f);
    const D3 dl = v.M * d_opt;
    const double nx = c.half.x >= c.half.y ? dl.y : dl.x;
    const float a = clamp01(0.28f / std::max(fl(std::abs(nx)), 0.3f));
    L = lerp(L, mesh, a);
  }
  // Aerial perspective.
  const float fog = 1.f - std::exp(-fl(h.t / std::max(im.scene.environment.haze_distance_m, 1.0)));
  return lerp(L, im.haze_rgb, fog);
}

}  // namespace

// ------------------------------------------------------------------------------------------

Renderer::Renderer(Scene scene, RendererOptions options) {
  const std::string why = options.validate();
  if (!why.empty()) throw std::invalid_argument("RendererOptions: " + why);
  impl_ = std::make_unique<Impl>(std::move(scene), options);
}
Renderer::~Renderer() = default;
Renderer::Renderer(Renderer&&) noexcept = default;
Renderer& Renderer::operator=(Renderer&&) noexcept = default;

const Scene& Renderer::scene() const { return impl_->scene; }

namespace {

/// Fast approximately normal deviates from one 64-bit draw (sum of four 16-bit uniforms,
/// Irwin-Hall): the sensor needs millions per image and bit-exact reproducibility.
inline float gauss4(core::Rng& rng) {
  const std::uint64_t u = rng.next_u64();
  const double s =
      static_cast<double>((u & 0xffff) + ((u >> 16) & 0xffff) + ((u >> 32) & 0xffff) + (u >> 48));
  return static_cast<float>((s - 131070.0) * (1.0 / 37837.23));
}

/// A buffer from a per-thread pool: one of the same size and type that nobody but the pool
/// refers to any more (an earlier image's scratch, or an output its caller has released),
/// else a new one. Saves the page faults of fresh allocations (~30 MB per mono image), which
/// cost as much as a rendering pass; keyed by size because a rig alternates cameras.
cv::Mat pooled_buffer(int rows, int cols, int type) {
  thread_local std::vector<cv::Mat> pool;
  for (const cv::Mat& m : pool)
    if (m.rows == rows && m.cols == cols && m.type() == type && m.u != nullptr &&
        m.u->refcount == 1)
      return m;
  if (pool.size() >= 16) {
    // Forget the oldest free buffer (or the oldest at all; its holder keeps it alive).
    auto it = std::find_if(pool.begin(), pool.end(),
                           [](const cv::Mat& m) { return m.u && m.u->refcount == 1; });
    pool.erase(it != pool.end() ? it : pool.begin());
  }
  pool.emplace_back(rows, cols, type);
  return pool.back();
}

}  // namespace

RenderOutput Renderer::render(const RenderRequest& req) const {
  RenderOutput out;
  const Impl& im = *impl_;
  const int W = req.camera.width(), H = req.camera.height();
  if (W <= 0 || H <= 0) return out;  // default-constructed camera: nothing to draw

  RenderCtx cx;
  cx.im = &im;
  auto lut_ptr = im.lut_for(req.camera);
  const CameraLut& lut = *lut_ptr;
  cx.lut = &lut;
  cx.o = to_d3(req.T_world_camera.translation());
  cx.R = to_m3(req.T_world_camera.linear());
  const auto& K = req.camera.intrinsics();
  cx.f = 0.5 * (K.fx + K.fy);
  cx.max_t = im.opt.max_distance_m;
  const double fp_base = 1.0 / cx.f;

  // Per-object views and the per-tile candidate lists (screen-space culling).
  const M3 R_cw = cx.R.transposed();
  const int nc = static_cast<int>(im.cones.size());
  const int nl = static_cast<int>(im.clutter.size());
  cx.cone_view.resize(nc);
  cx.clutter_view.resize(nl);
  std::vector<CameraLut::Rect> rects(nc + nl + 1);
  std::vector<int> live;
  auto view_of = [&](const Frame& f, D3 lo, D3 hi, D3 sphere_c, double sphere_r2, ObjectView* v,
                     CameraLut::Rect* rc) {
    v->o = f.to_local(cx.o);
    v->M = f.R_local_world * cx.R;
    v->sc = R_cw * (f.R_world_local * sphere_c + f.t_world_local - cx.o);
    v->sq = dot(v->sc, v->sc) - sphere_r2;
    // Local -> optical: R_cw * R_world_local; local origin in the optical frame.
    const M3 R_cam_local = R_cw * f.R_world_local;
    const D3 t_cam = R_cw * (f.t_world_local - cx.o);
    return object_rect(R_cam_local, t_cam, lo, hi, cx.max_t, rc);
  };
  for (int i = 0; i < nc; ++i)
    if (view_of(im.cones[i].frame, im.cones[i].lo, im.cones[i].hi, im.cones[i].sphere_c,
                im.cones[i].sphere_r2, &cx.cone_view[i], &rects[i]))
      live.push_back(i);
  for (int i = 0; i < nl; ++i) {
    const ClutterData& c = im.clutter[i];
    if (view_of(c.frame, {-c.half.x, -c.half.y, 0}, {c.half.x, c.half.y, c.half.z}, c.sphere_c,
                c.sphere_r2, &cx.clutter_view[i], &rects[nc + i]))
      live.push_back(nc + i);
  }
  if (im.opt.car_body) {
    const core::Transform T_vehicle_camera = req.T_world_vehicle.inverse() * req.T_world_camera;
    cx.car = true;
    const double cam_x = T_vehicle_camera.translation().x();
    cx.car_body.emplace(cam_x);
    cx.car_view.o = to_d3(T_vehicle_camera.translation());
    cx.car_view.M = to_m3(T_vehicle_camera.linear());
    const M3 R_cam_vehicle = cx.car_view.M.transposed();
    const D3 t_cam = (R_cam_vehicle * cx.car_view.o) * -1.0;
    if (object_rect(R_cam_vehicle, t_cam, {cam_x + 0.1, -0.8, 0.0}, {cam_x + 2.0, 0.8, 0.8},
                    cx.max_t, &rects[nc + nl]))
      live.push_back(nc + nl);
  }
  const int ntiles = lut.ntx * lut.nty;
  cx.tile_start.assign(ntiles + 1, 0);
  cx.tile_items.clear();
  std::vector<int> row_live;
  for (int ty = 0; ty < lut.nty; ++ty) {
    row_live.clear();
    for (int idx : live)
      if (rects_overlap(lut.tile_rows[ty], rects[idx])) row_live.push_back(idx);
    for (int tx = 0; tx < lut.ntx; ++tx) {
      const int t = ty * lut.ntx + tx;
      for (int idx : row_live)
        if (rects_overlap(lut.tiles[t], rects[idx])) cx.tile_items.push_back(idx);
      cx.tile_start[t + 1] = static_cast<int>(cx.tile_items.size());
    }
  }

  // Pass 1: centre samples.
  // Two radiance buffers that passes ping-pong between (not in place).
  cv::Mat radiance = pooled_buffer(H, W, CV_32FC3);
  cv::Mat spare = pooled_buffer(H, W, CV_32FC3);
  out.depth = pooled_buffer(H, W, CV_32FC1);
  out.object_id = pooled_buffer(H, W, CV_32SC1);
  cv::Mat obj_index = pooled_buffer(H, W, CV_32SC1);  // internal: tells clutter objects apart
  std::vector<int> unoccluded(nc, 0);
  std::mutex merge_mutex;
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& r) {
    std::vector<int> local(nc, 0);
    for (int y = r.start; y < r.end; ++y) {
      auto* rad = radiance.ptr<cv::Vec3f>(y);
      auto* dep = out.depth.ptr<float>(y);
      auto* ids = out.object_id.ptr<int>(y);
      auto* oix = obj_index.ptr<int>(y);
      const int tile_row = (y / kTile) * lut.ntx;
      for (int x = 0; x < W; ++x) {
        const D3 d = lut.ray(x, y);
        const Hit h = trace(cx, tile_row + x / kTile, d, local.data());
        const F3 L = shade(cx, h, d, fp_base);
        rad[x] = cv::Vec3f(L.r, L.g, L.b);
        switch (h.kind) {
          case HitKind::kSky:
            dep[x] = std::numeric_limits<float>::infinity();
            ids[x] = kIdSky;
            oix[x] = -1;
            break;
          case HitKind::kGround:
            dep[x] = fl(h.t * d.z);
            ids[x] = kIdGround;
            oix[x] = -2;
            break;
          case HitKind::kCone:
            dep[x] = fl(h.t * d.z);
            ids[x] = im.cones[h.index].id;
            oix[x] = h.index;
            break;
          case HitKind::kClutter:
            dep[x] = fl(h.t * d.z);
            ids[x] = kIdClutter;
            oix[x] = nc + h.index;
            break;
          case HitKind::kCar:
            dep[x] = fl(h.t * d.z);
            ids[x] = kIdCarBody;
            oix[x] = -4;
            break;
        }
      }
    }
    std::lock_guard<std::mutex> lock(merge_mutex);
    for (int i = 0; i < nc; ++i) unoccluded[i] += local[i];
  });

  // Pass 2: supersample pixels on object edges (anti-aliasing).
  const int ss = im.opt.supersampling;
  if (ss > 1) {
    // Edges are found from obj_index only, so the radiance can be updated in place.
    cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& r) {
      for (int y = r.start; y < r.end; ++y) {
        const int* o0 = obj_index.ptr<int>(y);
        const int* om = obj_index.ptr<int>(std::max(y - 1, 0));
        const int* op = obj_index.ptr<int>(std::min(y + 1, H - 1));
        auto* dst = radiance.ptr<cv::Vec3f>(y);
        const int tile_row = (y / kTile) * lut.ntx;
        for (int x = 0; x < W; ++x) {
          const int c = o0[x];
          const bool edge = om[x] != c || op[x] != c || o0[std::max(x - 1, 0)] != c ||
                            o0[std::min(x + 1, W - 1)] != c;
          if (!edge) continue;
          F3 sum;
          for (int sy = 0; sy < ss; ++sy)
            for (int sx = 0; sx < ss; ++sx) {
              const double ox = (sx + 0.5) / ss - 0.5, oy = (sy + 0.5) / ss - 0.5;
              const D3 d = lut.sub_ray(x, y, ox, oy);
              const Hit h = trace(cx, tile_row + x / kTile, d, nullptr);
              sum = sum + shade(cx, h, d, fp_base / ss);
            }
          sum = sum * (1.f / static_cast<float>(ss * ss));
          dst[x] = cv::Vec3f(sum.r, sum.g, sum.b);
        }
      }
    });
  }

  // Pass 3: motion blur from the camera's motion during the exposure (per-pixel image flow
  // from depth; a few samples along it).
  const SensorOptions& so = req.sensor;
  const double T = std::isfinite(so.exposure_s) ? std::max(so.exposure_s, 0.0) : 0.0;
  const D3 v_c = R_cw * to_d3(req.velocity_world);
  const D3 w_c = R_cw * to_d3(req.angular_velocity_world);
  if (so.motion_blur && T > 0 && (dot(v_c, v_c) > 0 || dot(w_c, w_c) > 0)) {
    const float wx = fl(w_c.x), wy = fl(w_c.y), wz = fl(w_c.z);
    const float vx = fl(v_c.x), vy = fl(v_c.y), vz = fl(v_c.z);
    const float kfx = fl(K.fx * T), kfy = fl(K.fy * T);
    cv::Mat blurred = spare;
    cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& r) {
      for (int y = r.start; y < r.end; ++y) {
        const float* dep = out.depth.ptr<float>(y);
        const int* ids = out.object_id.ptr<int>(y);
        auto* dst = blurred.ptr<cv::Vec3f>(y);
        for (int x = 0; x < W; ++x) {
          const float* rr = &lut.rays[3 * (static_cast<size_t>(y) * W + x)];
          if (ids[x] == kIdCarBody || rr[2] < 0.05f) {
            dst[x] = radiance.at<cv::Vec3f>(y, x);
            continue;
          }
          const float iz = 1.f / rr[2];
          const float xn = rr[0] * iz, yn = rr[1] * iz;
          const float inv_z = dep[x] > 0 && dep[x] < 1e30f ? 1.f / dep[x] : 0.f;
          // Static point seen by a moving camera: p' = -w x p - v, with p = Z (xn, yn, 1).
          const float wqx = wy * 1.f - wz * yn, wqy = wz * xn - wx * 1.f, wqz = wx * yn - wy * xn;
          const float xd = -wqx + xn * wqz + (-vx + xn * vz) * inv_z;
          const float yd = -wqy + yn * wqz + (-vy + yn * vz) * inv_z;
          const float fx = kfx * xd, fy = kfy * yd;
          const float len = std::sqrt(fx * fx + fy * fy);
          // Sub-pixel smear is lost in the lens blur: skip it (most pixels at low speed).
          if (len < 0.75f) {
            dst[x] = radiance.at<cv::Vec3f>(y, x);
            continue;
          }
          // A sample every ~2 px (at most 4): smooth enough after the lens blur, cheap.
          const int n = std::clamp(1 + static_cast<int>(len * 0.5f), 2, 4);
          float a0 = 0, a1 = 0, a2 = 0;
          const float* base = radiance.ptr<float>(0);
          const size_t stride = radiance.step1();
          // Linear interpolation along the major axis of the flow only, nearest along the
          // minor one: half the taps of bilinear, and the smear hides the difference.
          const bool major_x = std::abs(fx) >= std::abs(fy);
          for (int k = 0; k < n; ++k) {
            const float s = (k + 0.5f) / n - 0.5f;
            const float sx = std::clamp(x + s * fx, 0.f, W - 1.001f);
            const float sy = std::clamp(y + s * fy, 0.f, H - 1.001f);
            int ix, iy;
            float t;
            size_t step;
            if (major_x) {
              ix = static_cast<int>(sx);
              iy = static_cast<int>(sy + 0.5f);
              t = sx - ix;
              step = 3;
            } else {
              ix = static_cast<int>(sx + 0.5f);
              iy = static_cast<int>(sy);
              t = sy - iy;
              step = stride;
            }
            const float* p0 = base + iy * stride + 3 * static_cast<size_t>(ix);
            const float* p1 = p0 + step;
            a0 += p0[0] + t * (p1[0] - p0[0]);
            a1 += p0[1] + t * (p1[1] - p0[1]);
            a2 += p0[2] + t * (p1[2] - p0[2]);
          }
          const float inv = 1.f / n;
          dst[x] = cv::Vec3f(a0 * inv, a1 * inv, a2 * inv);
        }
      }
    });
    std::swap(radiance, spare);
  }
  if (so.lens_blur_px > 0.05 && so.lens_blur_px <= 10) {
    // Not in place: OpenCV would copy the source into a fresh 12 MB buffer.
    cv::GaussianBlur(radiance, spare, cv::Size(0, 0), so.lens_blur_px, so.lens_blur_px,
                     cv::BORDER_REFLECT);
    std::swap(radiance, spare);
  }

  // Pass 4: the sensor: vignetting, exposure, shot and read noise, white balance,
  // saturation, gamma, 8-bit quantisation.
  const double full_well = so.full_well_e > 0 ? so.full_well_e : 10000.0;
  const float read2 = fl(std::pow(std::max(so.read_noise_e, 0.0), 2));
  const float gain = fl(std::max(so.exposure_scale, 0.0) * kSensorGain);
  const float fw = fl(full_well), inv_fw = fl(1.0 / full_well);
  const float vig = clamp01(fl(so.vignetting));
  const float sat = fl(std::max(so.saturation, 0.0));
  const F3 wb = to_f3(so.white_balance.cwiseMax(0.0));
  constexpr int kLutN = 16384;
  // The gamma table is kept per thread and rebuilt only when the gamma changes.
  thread_local std::vector<std::uint8_t> gamma_lut;
  thread_local double gamma_lut_of = -1;
  const double gamma = so.gamma > 0 ? so.gamma : 2.2;
  if (gamma_lut.size() != kLutN + 1 || gamma_lut_of != gamma) {
    gamma_lut.resize(kLutN + 1);
    for (int i = 0; i <= kLutN; ++i)
      gamma_lut[i] =
          cv::saturate_cast<std::uint8_t>(std::pow(i / double(kLutN), 1.0 / gamma) * 255.0);
    gamma_lut_of = gamma;
  }
  const std::uint8_t* glut = gamma_lut.data();
  const double rc2 = std::max(K.cx * K.cx, (W - 1 - K.cx) * (W - 1 - K.cx)) +
                     std::max(K.cy * K.cy, (H - 1 - K.cy) * (H - 1 - K.cy));
  const float inv_rc2 = fl(1.0 / std::max(rc2, 1.0));
  out.image = pooled_buffer(H, W, CV_8UC3);
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& r) {
    for (int y = r.start; y < r.end; ++y) {
      core::Rng rng(core::Rng::derive(req.noise_seed, 0x5e5e, static_cast<std::uint64_t>(y)));
      const auto* src = radiance.ptr<cv::Vec3f>(y);
      auto* dst = out.image.ptr<cv::Vec3b>(y);
      const float dy = fl(y - K.cy);
      for (int x = 0; x < W; ++x) {
        const float dx = fl(x - K.cx);
        const float g = gain * (1.f - vig * (dx * dx + dy * dy) * inv_rc2);
        float c[3] = {src[x][0] * g, src[x][1] * g, src[x][2] * g};
        for (float& v : c) {
          const float e = std::clamp(v, 0.f, 1.f) * fw;
          const float noisy = e + std::sqrt(e + read2) * gauss4(rng);
          v = std::clamp(noisy, 0.f, fw) * inv_fw;
        }
        c[0] *= wb.r;
        c[1] *= wb.g;
        c[2] *= wb.b;
        if (sat != 1.f) {
          const float l = 0.2126f * c[0] + 0.7152f * c[1] + 0.0722f * c[2];
          for (float& v : c) v = l + sat * (v - l);
        }
        auto q = [&](float v) { return glut[static_cast<int>(clamp01(v) * kLutN + 0.5f)]; };
        dst[x] = cv::Vec3b(q(c[2]), q(c[1]), q(c[0]));  // BGR
      }
    }
  });
  if (so.jpeg_quality > 0 && so.jpeg_quality <= 100) {
    std::vector<std::uint8_t> buf;
    if (cv::imencode(".jpg", out.image, buf, {cv::IMWRITE_JPEG_QUALITY, so.jpeg_quality})) {
      cv::Mat dec = cv::imdecode(buf, cv::IMREAD_COLOR);
      if (!dec.empty() && dec.size() == out.image.size()) out.image = dec;
    }
  }

  // Per-cone statistics from the id buffer.
  std::vector<int> vis(nc, 0);
  std::vector<std::array<int, 4>> box(nc, {W, H, -1, -1});
  for (int y = 0; y < H; ++y) {
    const int* oix = obj_index.ptr<int>(y);
    for (int x = 0; x < W; ++x) {
      const int i = oix[x];
      if (i < 0 || i >= nc) continue;
      ++vis[i];
      auto& b = box[i];
      b[0] = std::min(b[0], x);
      b[1] = std::min(b[1], y);
      b[2] = std::max(b[2], x);
      b[3] = std::max(b[3], y);
    }
  }
  for (int i = 0; i < nc; ++i) {
    if (unoccluded[i] <= 0) continue;
    ConePixels cp;
    cp.cone_id = im.cones[i].id;
    cp.unoccluded_pixels = unoccluded[i];
    cp.visible_pixels = vis[i];
    if (vis[i] > 0)
      // Pixel edges, as docs/conventions.md defines boxes: columns c0..c1 span c0-0.5..c1+0.5.
      cp.visible_box =
          core::Box{box[i][0] - 0.5, box[i][1] - 0.5, box[i][2] + 0.5, box[i][3] + 0.5};
    out.cones.push_back(cp);
  }
  return out;
}

}  // namespace conesight::sim
