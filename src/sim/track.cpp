#include "conesight/sim/track.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "conesight/core/random.h"
#include "conesight/core/statistics.h"
#include "polyline.h"

namespace conesight::sim {

using core::ConeClass;
using core::Vec2;
using detail::left_normal;

namespace {

constexpr double kPi = std::numbers::pi;

double deg_to_rad(double d) { return d * kPi / 180.0; }
// Centreline resampling target. The header promises <= 0.5 m.
constexpr double kCentreSpacing = 0.5;
// Random stream keys (Rng::derive) so that each part draws from its own stream.
constexpr std::uint64_t kStreamAutocross = 0x7472'6163'6b01;  // "track" + 1

// Skidpad dimensions, FS Rules D4 / FSG Competition Handbook (DV skidpad figure).
constexpr double kSkidpadInnerRadius = 15.25 / 2;                                // 7.625 m
constexpr double kSkidpadLane = 3.0;                                             // lane width
constexpr double kSkidpadOuterRadius = kSkidpadInnerRadius + kSkidpadLane;       // 10.625 m
constexpr double kSkidpadCentreRadius = kSkidpadInnerRadius + kSkidpadLane / 2;  // 9.125 m
constexpr double kSkidpadEntry = 15.0;  // staging to the timing line (centre of the eight)
constexpr double kSkidpadExit = 20.0;   // timing line to the end of the exit lane

// Acceleration, FS Rules D5.2 (75 m between the lines) and the FSG DV handbook (stop within
// 100 m behind the finish line in a lane marked with orange cones).
constexpr double kAccelLength = 75.0;
constexpr double kAccelBraking = 100.0;
constexpr double kAccelStaging = 2.5;  // rear axle behind the start line (0.3 m nose gap)

void add_cone(Track& t, ConeClass c, const Vec2& p) {
  t.cones.push_back({static_cast<int>(t.cones.size()), c, p});
}

// Index of the straightest point: the smallest peak |curvature| within +-window points.
int straightest_index(const std::vector<double>& kappa, int window) {
  const int n = static_cast<int>(kappa.size());
  int best = 0;
  double best_peak = 1e300;
  for (int i = 0; i < n; ++i) {
    double peak = 0;
    for (int d = -window; d <= window; ++d) {
      peak = std::max(peak, std::abs(kappa[((i + d) % n + n) % n]));
    }
    if (peak < best_peak) {
      best_peak = peak;
      best = i;
    }
  }
  return best;
}

// True when two parts of the loop more than `arc_gap` apart along it come closer than
// `min_dist`: neighbouring sections would share cones or asphalt.
bool sections_too_close(const std::vector<Vec2>& c, double spacing, double arc_gap,
                        double min_dist) {
  const int n = static_cast<int>(c.size());
  const int gap = static_cast<int>(std::ceil(arc_gap / spacing));
  const double d2 = min_dist * min_dist;
  for (int i = 0; i < n; ++i) {
    for (int j = i + gap; j < n; ++j) {
      if (n - (j - i) < gap) break;  // close again through the wrap-around
      if ((c[i] - c[j]).squaredNorm() < d2) return true;
    }
  }
  return false;
}

// Places cones along one closed side between the two big cones at arc positions `s_begin`
// and `s_end` (metres along the side, 0 at the timing line), with spacing that shrinks in
// corners. Returns positions and their arc positions.
void place_side(const std::vector<Vec2>& side, double s_begin, double s_end, const TrackOptions& o,
                double dense_before, double dense_after, std::vector<Vec2>& out,
                std::vector<double>& out_s) {
  const int n = static_cast<int>(side.size());
  const std::vector<double> s = detail::arc_lengths(side, true);
  const std::vector<double> k = detail::curvatures(side, true, 3);
  // Denser ahead of and in corners: use the peak curvature within +-3 m.
  const double step = s.back() / n;
  const int win = std::max(1, static_cast<int>(3.0 / step));
  std::vector<double> density(n);
  for (int i = 0; i < n; ++i) {
    double peak = 0;
    for (int d = -win; d <= win; ++d) peak = std::max(peak, std::abs(k[((i + d) % n + n) % n]));
    // At most ~23 degrees of heading change between neighbouring cones.
    const double spacing =
        std::clamp(0.4 / std::max(peak, 1e-6), o.min_cone_spacing, o.max_cone_spacing);
    density[i] = 1.0 / spacing;
    // The start/finish zone is lined closely (every ~2.5 m) as at the events.
    const double q = s[i];
    if (q <= dense_after || q >= s.back() - dense_before) {
      density[i] = std::max(density[i], 1.0 / std::max(2.5, o.min_cone_spacing));
    }
  }
  // Cumulative cone count over [s_begin, s_end].
  auto density_at = [&](double q) {
    const int i = std::clamp(static_cast<int>(q / step), 0, n - 1);
    return density[i];
  };
  const double ds = 0.05;
  std::vector<double> qs, cum;
  double acc = 0;
  for (double q = s_begin; q <= s_end + 1e-9; q += ds) {
    qs.push_back(q);
    cum.push_back(acc);
    acc += density_at(q) * ds;
  }
  const int count = std::max(1, static_cast<int>(std::ceil(acc)));
  auto point_at = [&](double q) {
    q = std::fmod(q, s.back());
    int i = static_cast<int>(std::upper_bound(s.begin(), s.end(), q) - s.begin()) - 1;
    i = std::clamp(i, 0, n - 1);
    const double len = s[i + 1] - s[i];
    const double u = len > 0 ? (q - s[i]) / len : 0;
    return Vec2(side[i] + u * (side[(i + 1) % n] - side[i]));
  };
  std::size_t j = 0;
  for (int c = 1; c < count; ++c) {
    const double target = acc * c / count;
    while (j + 1 < cum.size() && cum[j + 1] < target) ++j;
    out.push_back(point_at(qs[j]));
    out_s.push_back(qs[j]);
  }
}

Track build_closed_track(const std::string& name, std::vector<Vec2> centre, double width,
                         const TrackOptions& o) {
  Track t;
  t.name = name;
  t.kind = TrackKind::kAutocross;
  t.closed = true;
  t.width = width;
  // Start on the straightest section, and make it index 0 so that the timing line is at s = 0.
  const std::vector<double> kappa = detail::curvatures(centre, true, 3);
  const int start = straightest_index(kappa, static_cast<int>(15.0 / kCentreSpacing));
  std::rotate(centre.begin(), centre.begin() + start, centre.end());
  t.centreline = centre;
  t.start_index = 0;

  const std::vector<Vec2> tan = detail::tangents(centre, true);
  constexpr double kBigHalfGap = 0.6;    // big cones 1.2 m apart along each side
  constexpr double kOrangeBefore = 8.0;  // small orange cones in the staging area...
  constexpr double kOrangeAfter = 4.0;   // ...and just after the line
  for (int sign : {+1, -1}) {            // +1: left (blue), -1: right (yellow)
    std::vector<Vec2> side(centre.size());
    for (std::size_t i = 0; i < centre.size(); ++i) {
      side[i] = centre[i] + sign * 0.5 * width * left_normal(tan[i]);
    }
    const double len = detail::polyline_length(side, true);
    const ConeClass colour = sign > 0 ? ConeClass::kBlue : ConeClass::kYellow;
    const Vec2 n0 = sign * 0.5 * width * left_normal(tan[0]);
    add_cone(t, ConeClass::kLargeOrange, centre[0] + n0 - kBigHalfGap * tan[0]);
    add_cone(t, ConeClass::kLargeOrange, centre[0] + n0 + kBigHalfGap * tan[0]);
    std::vector<Vec2> pos;
    std::vector<double> arc;
    place_side(side, kBigHalfGap, len - kBigHalfGap, o, kOrangeBefore, kOrangeAfter, pos, arc);
    for (std::size_t i = 0; i < pos.size(); ++i) {
      const bool orange = arc[i] <= kOrangeAfter || arc[i] >= len - kOrangeBefore;
      add_cone(t, orange ? ConeClass::kOrange : colour, pos[i]);
    }
  }
  return t;
}

// A smooth random loop by Fourier series in polar form (flowing, blob-like), relative size.
bool fourier_loop(core::Rng& rng, double damp, std::vector<Vec2>& raw) {
  constexpr int kSamples = 1440;
  constexpr int kHarmonics = 6;  // k = 2..7
  double amp[kHarmonics + 2] = {}, phase[kHarmonics + 2] = {};
  for (int k = 2; k < kHarmonics + 2; ++k) {
    amp[k] = damp * rng.uniform(0.0, 0.55) / std::pow(k, 0.9);
    phase[k] = rng.uniform(0.0, 2 * kPi);
  }
  raw.resize(kSamples);
  bool ok = true;
  for (int i = 0; i < kSamples; ++i) {
    const double th = 2 * kPi * i / kSamples;
    double r = 1.0;
    for (int k = 2; k < kHarmonics + 2; ++k) r += amp[k] * std::cos(k * th + phase[k]);
    if (r < 0.2) ok = false;
    raw[i] = Vec2(r * std::cos(th), r * std::sin(th));
  }
  return ok;
}

// A random star-shaped polygon with its corners rounded by circular arcs (straights joined by
// constant-radius turns and hairpins, as autocross layouts are built), scaled so that its
// length is about `length`. Fails when a corner cannot keep min_turn_radius.
bool rounded_polygon_loop(core::Rng& rng, const TrackOptions& o, double length,
                          std::vector<Vec2>& raw) {
  const int k = rng.uniform_int(7, 14);
  std::vector<Vec2> v(k);
  for (int j = 0; j < k; ++j) {
    const double th = 2 * kPi * (j + rng.uniform(-0.35, 0.35)) / k;
    const double r = rng.uniform(0.3, 1.0);
    v[j] = Vec2(r * std::cos(th), r * std::sin(th));
  }
  // Fillets shorten the loop by roughly 10-15 %; aim the polygon a little longer.
  const double scale = 1.12 * length / detail::polyline_length(v, true);
  for (Vec2& p : v) p *= scale;
  std::vector<double> radius(k), tangent_len(k), half_angle(k);
  for (int j = 0; j < k; ++j) {
    const Vec2 u = (v[(j + k - 1) % k] - v[j]).normalized();
    const Vec2 w = (v[(j + 1) % k] - v[j]).normalized();
    const double alpha = std::acos(std::clamp(u.dot(w), -1.0, 1.0));  // angle at the corner
    if (alpha < deg_to_rad(25)) return false;                         // too pointed
    half_angle[j] = 0.5 * alpha;
    // A third of the corners are tight (hairpins, slow corners), the rest open.
    radius[j] = rng.bernoulli(0.35)
                    ? rng.uniform(o.min_turn_radius, o.min_turn_radius + 3.0)
                    : rng.uniform(o.min_turn_radius + 3.0, o.min_turn_radius + 20.0);
    tangent_len[j] = radius[j] / std::tan(half_angle[j]);
  }
  // Fillets of neighbouring corners must fit on their shared edge, with 2 m of straight.
  for (int j = 0; j < k; ++j) {
    const int n = (j + 1) % k;
    const double edge = (v[n] - v[j]).norm() - 2.0;
    const double need = tangent_len[j] + tangent_len[n];
    if (need > edge) {
      const double f = std::max(edge, 0.0) / need;
      for (int c : {j, n}) {
        tangent_len[c] *= f;
        radius[c] = tangent_len[c] * std::tan(half_angle[c]);
      }
    }
  }
  for (double r : radius) {
    if (r < o.min_turn_radius) return false;
  }
  raw.clear();
  for (int j = 0; j < k; ++j) {
    const Vec2 u = (v[(j + k - 1) % k] - v[j]).normalized();
    const Vec2 w = (v[(j + 1) % k] - v[j]).normalized();
    const Vec2 t1 = v[j] + tangent_len[j] * u;  // arc start (on the incoming edge)
    const Vec2 t2 = v[j] + tangent_len[j] * w;  // arc end (on the outgoing edge)
    const Vec2 centre = v[j] + (u + w).normalized() * (radius[j] / std::sin(half_angle[j]));
    double a0 = std::atan2((t1 - centre).y(), (t1 - centre).x());
    double a1 = std::atan2((t2 - centre).y(), (t2 - centre).x());
    double sweep = a1 - a0;
    while (sweep > kPi) sweep -= 2 * kPi;
    while (sweep < -kPi) sweep += 2 * kPi;
    const int steps = std::max(2, static_cast<int>(std::abs(sweep) * radius[j] / 0.2));
    for (int i = 0; i <= steps; ++i) {
      const double a = a0 + sweep * i / steps;
      raw.push_back(centre + radius[j] * Vec2(std::cos(a), std::sin(a)));
    }
    // The straight to the next corner's fillet is implied by the polyline segment.
  }
  return true;
}

Track generate_autocross(const TrackOptions& o, std::uint64_t seed) {
  core::Rng rng(core::Rng::derive(seed, kStreamAutocross));
  for (int attempt = 0; attempt < 400; ++attempt) {
    // Smaller wiggles as attempts fail, so a valid loop is always found quickly.
    const double damp = std::pow(0.99, attempt);
    // Most layouts are straights and corners; some are flowing (Fourier). After many failed
    // attempts fall back to the damped Fourier loops, which converge to an ellipse.
    const bool polygon = attempt < 300 && rng.bernoulli(0.65);
    const double sx = rng.uniform(0.75, 1.25), sy = 1.0 / sx;
    const double rot = rng.uniform(0.0, 2 * kPi);
    const double width = rng.uniform(o.min_width, o.max_width);
    const bool clockwise = rng.bernoulli(0.5);
    std::vector<Vec2> raw;
    bool ok = polygon ? rounded_polygon_loop(rng, o, o.autocross_length, raw)
                      : fourier_loop(rng, damp, raw);
    if (!polygon) {
      for (Vec2& p : raw) p = Vec2(sx * p.x(), sy * p.y());
    }
    for (Vec2& p : raw) {
      p = Vec2(std::cos(rot) * p.x() - std::sin(rot) * p.y(),
               std::sin(rot) * p.x() + std::cos(rot) * p.y());
    }
    if (!ok) continue;
    const double scale = o.autocross_length / detail::polyline_length(raw, true);
    for (Vec2& p : raw) p *= scale;
    if (clockwise) std::reverse(raw.begin(), raw.end());
    std::vector<Vec2> centre = detail::resample(raw, true, kCentreSpacing);
    const std::vector<double> kappa = detail::curvatures(centre, true, 3);
    double kmax = 0;
    for (double k : kappa) kmax = std::max(kmax, std::abs(k));
    if (kmax * o.min_turn_radius > 1.0) continue;
    if (detail::self_intersects(centre, true)) continue;
    // Separate sections by the track width plus 3 m of grass between the cone rows.
    if (sections_too_close(centre, kCentreSpacing, 2.5 * kPi * (width + 3.0), width + 3.0)) {
      continue;
    }
    Track t = build_closed_track("autocross-" + std::to_string(seed), centre, width, o);
    return t;
  }
  // Unreachable in practice (amplitudes shrink towards an ellipse); an ellipse is valid for
  // any options that pass validate().
  std::vector<Vec2> ellipse;
  const double r = o.autocross_length / (2 * kPi);
  for (int i = 0; i < 1000; ++i) {
    const double th = 2 * kPi * i / 1000;
    ellipse.emplace_back(r * std::cos(th), r * std::sin(th));
  }
  return build_closed_track("autocross-" + std::to_string(seed),
                            detail::resample(ellipse, true, kCentreSpacing),
                            0.5 * (o.min_width + o.max_width), o);
}

Track generate_acceleration(const TrackOptions& o) {
  Track t;
  t.name = "acceleration";
  t.kind = TrackKind::kAcceleration;
  t.closed = false;
  // FS Rules D5.2: at least 4.9 m between the cone rows (kept within the options' range).
  t.width = std::clamp(4.9, o.min_width, o.max_width);
  const double hw = 0.5 * t.width;
  const double end = kAccelLength + kAccelBraking;
  t.centreline = detail::resample({Vec2(-kAccelStaging, 0), Vec2(end, 0)}, false, kCentreSpacing);
  t.start_index = 0;
  // Timing lines: a big orange cone on each side just before and after the line.
  for (double x : {0.0, kAccelLength}) {
    for (double y : {hw, -hw}) {
      add_cone(t, ConeClass::kLargeOrange, Vec2(x - 0.3, y));
      add_cone(t, ConeClass::kLargeOrange, Vec2(x + 0.3, y));
    }
  }
  const double spacing = std::min(5.0, o.max_cone_spacing);
  const int n_track = static_cast<int>(std::ceil((kAccelLength - 0.6) / spacing));
  for (int i = 1; i < n_track; ++i) {
    const double x = 0.3 + i * (kAccelLength - 0.6) / n_track;
    add_cone(t, ConeClass::kBlue, Vec2(x, hw));
    add_cone(t, ConeClass::kYellow, Vec2(x, -hw));
  }
  // Braking zone: orange lane, closed by a row of orange cones across its end.
  const int n_brake = static_cast<int>(std::ceil((kAccelBraking - 0.3) / spacing));
  for (int i = 1; i <= n_brake; ++i) {
    const double x = kAccelLength + 0.3 + i * (kAccelBraking - 0.3) / n_brake;
    add_cone(t, ConeClass::kOrange, Vec2(x, hw));
    add_cone(t, ConeClass::kOrange, Vec2(x, -hw));
  }
  for (int i = 1; i < 4; ++i) add_cone(t, ConeClass::kOrange, Vec2(end + 1.0, -hw + i * hw / 2));
  // Staging area behind the start line: one orange gate, as at the events.
  add_cone(t, ConeClass::kOrange, Vec2(-5.0, hw));
  add_cone(t, ConeClass::kOrange, Vec2(-5.0, -hw));
  return t;
}

Track generate_skidpad() {
  Track t;
  t.name = "skidpad";
  t.kind = TrackKind::kSkidpad;
  t.closed = false;
  t.width = kSkidpadLane;
  const double yc = kSkidpadEntry;  // timing line and crossing of the eight
  const double xc = kSkidpadCentreRadius;
  // The drive: entry lane, two laps of the right circle (clockwise), two of the left
  // (counter-clockwise), exit lane (FS Rules D4.3 / FSG DV skidpad procedure).
  std::vector<Vec2> path;
  for (double y = 0; y < yc; y += 0.25) path.emplace_back(0, y);
  constexpr int kCircle = 240;
  for (int lap = 0; lap < 2; ++lap) {
    for (int i = 0; i < kCircle; ++i) {
      const double a = kPi - 2 * kPi * i / kCircle;  // clockwise from the crossing
      path.emplace_back(xc + xc * std::cos(a), yc + xc * std::sin(a));
    }
  }
  for (int lap = 0; lap < 2; ++lap) {
    for (int i = 0; i < kCircle; ++i) {
      const double a = 2 * kPi * i / kCircle;  // counter-clockwise from the crossing
      path.emplace_back(-xc + xc * std::cos(a), yc + xc * std::sin(a));
    }
  }
  for (double y = yc; y <= yc + kSkidpadExit + 1e-9; y += 0.25) path.emplace_back(0, y);
  t.centreline = detail::resample(path, false, kCentreSpacing);
  t.start_index = 0;

  // Right circle (driven clockwise): inner cones on the car's right -> yellow, outer -> blue.
  // Left circle (counter-clockwise): inner on the left -> blue, outer -> yellow.
  constexpr int kInner = 16;  // 3.0 m apart on the 7.625 m circle
  for (int i = 0; i < kInner; ++i) {
    const double a = 2 * kPi * (i + 0.5) / kInner;
    add_cone(t, ConeClass::kYellow,
             Vec2(xc + kSkidpadInnerRadius * std::cos(a), yc + kSkidpadInnerRadius * std::sin(a)));
    add_cone(t, ConeClass::kBlue,
             Vec2(-xc + kSkidpadInnerRadius * std::cos(a), yc + kSkidpadInnerRadius * std::sin(a)));
  }
  // Outer circles leave a gap where the lanes cross: 13 cones over 270 degrees (4.2 m apart).
  constexpr int kOuter = 13;
  for (int i = 0; i < kOuter; ++i) {
    const double a = -0.75 * kPi + 1.5 * kPi * i / (kOuter - 1);  // centred on the far side
    add_cone(t, ConeClass::kBlue,
             Vec2(xc + kSkidpadOuterRadius * std::cos(a), yc + kSkidpadOuterRadius * std::sin(a)));
    add_cone(t, ConeClass::kYellow,
             Vec2(-xc - kSkidpadOuterRadius * std::cos(a), yc + kSkidpadOuterRadius * std::sin(a)));
  }
  const double hw = 0.5 * kSkidpadLane;
  // Timing line at the crossing: big orange cones on both sides of the lane.
  for (double dy : {-0.5, 0.5}) {
    add_cone(t, ConeClass::kLargeOrange, Vec2(-hw, yc + dy));
    add_cone(t, ConeClass::kLargeOrange, Vec2(hw, yc + dy));
  }
  // Entry lane and exit lane in small orange cones; the exit is closed at its end.
  for (double y : {4.0, 8.0}) {
    add_cone(t, ConeClass::kOrange, Vec2(-hw, y));
    add_cone(t, ConeClass::kOrange, Vec2(hw, y));
  }
  for (int i = 0; i < 5; ++i) {
    const double y = yc + 9.0 + i * (kSkidpadExit - 9.0) / 4;
    add_cone(t, ConeClass::kOrange, Vec2(-hw, y));
    add_cone(t, ConeClass::kOrange, Vec2(hw, y));
  }
  add_cone(t, ConeClass::kOrange, Vec2(-hw / 2, yc + kSkidpadExit + 1.0));
  add_cone(t, ConeClass::kOrange, Vec2(hw / 2, yc + kSkidpadExit + 1.0));
  return t;
}

// ---- CSV cone maps ---------------------------------------------------------------------

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

bool parse_double(const std::string& text, double& out) {
  if (text.empty()) return false;
  char* end = nullptr;
  out = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size() && std::isfinite(out);
}

std::optional<ConeClass> tag_class(std::string tag) {
  for (char& c : tag) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (tag == "left" || tag == "blue") return ConeClass::kBlue;
  if (tag == "right" || tag == "yellow") return ConeClass::kYellow;
  if (tag == "big" || tag == "big_orange" || tag == "large_orange" || tag == "orange_big") {
    return ConeClass::kLargeOrange;
  }
  if (tag == "orange" || tag == "small_orange") return ConeClass::kOrange;
  return core::parse_cone_class(tag);
}

// Orders points into a short closed tour: nearest neighbour, then 2-opt. Cone rows are
// sampled densely along the side compared to the gaps between sections, so the shortest tour
// follows the row.
std::vector<Vec2> order_loop(std::vector<Vec2> p) {
  const int n = static_cast<int>(p.size());
  for (int i = 1; i < n; ++i) {
    int best = i;
    for (int j = i + 1; j < n; ++j) {
      if ((p[j] - p[i - 1]).squaredNorm() < (p[best] - p[i - 1]).squaredNorm()) best = j;
    }
    std::swap(p[i], p[best]);
  }
  for (int iter = 0; iter < 100; ++iter) {
    bool improved = false;
    for (int i = 0; i < n - 1; ++i) {
      for (int j = i + 2; j < n; ++j) {
        const Vec2& a = p[i];
        const Vec2& b = p[i + 1];
        const Vec2& c = p[j];
        const Vec2& d = p[(j + 1) % n];
        if (i == 0 && j == n - 1) continue;
        const double delta = (a - c).norm() + (b - d).norm() - (a - b).norm() - (c - d).norm();
        if (delta < -1e-9) {
          std::reverse(p.begin() + i + 1, p.begin() + j + 1);
          improved = true;
        }
      }
    }
    if (!improved) break;
  }
  return p;
}

int nearest_index(const std::vector<Vec2>& pts, const Vec2& q) {
  int best = 0;
  for (int i = 1; i < static_cast<int>(pts.size()); ++i) {
    if ((pts[i] - q).squaredNorm() < (pts[best] - q).squaredNorm()) best = i;
  }
  return best;
}

std::string file_stem(const std::string& path) {
  std::size_t slash = path.find_last_of('/');
  std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  std::size_t dot = base.find_last_of('.');
  return dot == std::string::npos ? base : base.substr(0, dot);
}

}  // namespace

TrackKind parse_track_kind(const std::string& name) {
  if (name == "autocross") return TrackKind::kAutocross;
  if (name == "acceleration") return TrackKind::kAcceleration;
  if (name == "skidpad") return TrackKind::kSkidpad;
  throw std::invalid_argument("unknown track kind '" + name +
                              "' (expected autocross, acceleration or skidpad)");
}

std::string track_kind_name(TrackKind kind) {
  switch (kind) {
    case TrackKind::kAutocross:
      return "autocross";
    case TrackKind::kAcceleration:
      return "acceleration";
    case TrackKind::kSkidpad:
      return "skidpad";
    case TrackKind::kFile:
      return "file";
  }
  return "unknown";
}

std::string TrackOptions::validate() const {
  auto finite = [](double v) { return std::isfinite(v); };
  if (!finite(min_width) || min_width < 3.0) {
    return "min_width: must be >= 3 m (FS rules: the track is at least 3 m wide)";
  }
  if (!finite(max_width) || max_width < min_width || max_width > 20.0) {
    return "max_width: must be in [min_width, 20] m";
  }
  if (!finite(min_cone_spacing) || min_cone_spacing <= 0.5) {
    return "min_cone_spacing: must be > 0.5 m";
  }
  if (!finite(max_cone_spacing) || max_cone_spacing < min_cone_spacing || max_cone_spacing > 10.0) {
    return "max_cone_spacing: must be in [min_cone_spacing, 10] m";
  }
  if (!finite(autocross_length) || autocross_length < 80.0 || autocross_length > 3000.0) {
    return "autocross_length: must be in [80, 3000] m";
  }
  // The inner cone row must keep a positive radius, with room for a cone.
  if (!finite(min_turn_radius) || min_turn_radius < 0.5 * max_width + 1.0) {
    return "min_turn_radius: must be >= max_width / 2 + 1 m (the inner cone row needs a "
           "positive radius)";
  }
  if (kind == TrackKind::kAutocross &&
      autocross_length < 2.5 * std::numbers::pi * (max_width + 3.0) + 20.0) {
    return "autocross_length: too short for max_width (sections would touch)";
  }
  if (kind == TrackKind::kFile && file.empty()) return "file: a CSV cone map is required";
  return "";
}

Track generate_track(const TrackOptions& options, std::uint64_t seed) {
  const std::string why = options.validate();
  if (!why.empty()) throw std::invalid_argument("track options: " + why);
  switch (options.kind) {
    case TrackKind::kAutocross:
      return generate_autocross(options, seed);
    case TrackKind::kAcceleration:
      return generate_acceleration(options);
    case TrackKind::kSkidpad:
      return generate_skidpad();
    case TrackKind::kFile:
      return load_track_csv(options.file);
  }
  throw std::invalid_argument("track options: unknown kind");
}

Track load_track_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the cone map");
  std::vector<Vec2> left, right;
  std::vector<ConePlacement> all;
  std::string line;
  int line_no = 0;
  bool first_data = true;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string stripped = trim(line);
    if (stripped.empty() || stripped[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ss(stripped);
    std::string field;
    while (std::getline(ss, field, ',')) f.push_back(trim(field));
    auto where = [&] { return path + ":" + std::to_string(line_no) + ": "; };
    double x = 0, y = 0;
    if (f.size() >= 3 && first_data && !parse_double(f[1], x)) {
      // A header row such as "tag,x,y".
      if (f[1] != "x" || f[2] != "y") {
        throw std::runtime_error(where() + "header must be 'tag,x,y', got '" + stripped + "'");
      }
      first_data = false;
      continue;
    }
    first_data = false;
    if (f.size() < 3) {
      throw std::runtime_error(where() + "expected at least 3 columns (tag,x,y), got " +
                               std::to_string(f.size()));
    }
    const std::optional<ConeClass> c = tag_class(f[0]);
    if (!c) {
      throw std::runtime_error(where() + "unknown cone tag '" + f[0] +
                               "' (expected left/right/big or blue/yellow/orange/big_orange)");
    }
    if (!parse_double(f[1], x)) {
      throw std::runtime_error(where() + "x '" + f[1] + "' is not a number");
    }
    if (!parse_double(f[2], y)) {
      throw std::runtime_error(where() + "y '" + f[2] + "' is not a number");
    }
    all.push_back({static_cast<int>(all.size()), *c, Vec2(x, y)});
    if (*c == ConeClass::kBlue) left.emplace_back(x, y);
    if (*c == ConeClass::kYellow) right.emplace_back(x, y);
  }
  if (left.size() < 3 || right.size() < 3) {
    throw std::runtime_error(path + ": needs at least 3 left/blue and 3 right/yellow cones, got " +
                             std::to_string(left.size()) + " and " + std::to_string(right.size()));
  }

  // Both rows as dense closed polylines, in the same direction.
  std::vector<Vec2> b = detail::resample(order_loop(left), true, 0.25);
  std::vector<Vec2> y = detail::resample(order_loop(right), true, 0.25);
  const int nb = static_cast<int>(b.size()), ny = static_cast<int>(y.size());
  {
    int votes = 0, prev = nearest_index(y, b[0]);
    for (int k = 1; k <= 32; ++k) {
      const int j = nearest_index(y, b[(k * nb / 32) % nb]);
      int d = ((j - prev) % ny + ny) % ny;
      if (d > ny / 2) d -= ny;
      votes += d > 0 ? 1 : (d < 0 ? -1 : 0);
      prev = j;
    }
    if (votes < 0) std::reverse(y.begin(), y.end());
  }
  // Match every blue sample to the nearest yellow sample, searching forward from the last
  // match so that opposite sections of the loop are never paired.
  std::vector<Vec2> mid;
  std::vector<double> widths;
  int j = nearest_index(y, b[0]);
  const int back = 40, ahead = 200;  // samples (0.25 m)
  for (int i = 0; i < nb; ++i) {
    int best = j;
    double best_d = 1e300;
    for (int d = -back; d <= ahead; ++d) {
      const int k = ((j + d) % ny + ny) % ny;
      const double dist = (y[k] - b[i]).squaredNorm();
      if (dist < best_d) {
        best_d = dist;
        best = k;
      }
    }
    j = best;
    mid.push_back(0.5 * (b[i] + y[best]));
    widths.push_back(std::sqrt(best_d));
  }
  // Smooth over +-2 m of blue row (cone rows are polygons), then resample.
  std::vector<Vec2> smooth(mid.size());
  const int w = 8;
  for (int i = 0; i < nb; ++i) {
    Vec2 acc(0, 0);
    for (int d = -w; d <= w; ++d) acc += mid[((i + d) % nb + nb) % nb];
    smooth[i] = acc / (2 * w + 1);
  }
  std::vector<Vec2> centre = detail::resample(smooth, true, kCentreSpacing);
  // Drive so that blue is on the left.
  {
    const std::vector<Vec2> t = detail::tangents(centre, true);
    double vote = 0;
    for (std::size_t i = 0; i < centre.size(); ++i) {
      const Vec2& nb_cone = left[nearest_index(left, centre[i])];
      vote += detail::cross2(t[i], nb_cone - centre[i]) > 0 ? 1 : -1;
    }
    if (vote < 0) std::reverse(centre.begin(), centre.end());
  }
  Track t;
  t.name = file_stem(path);
  t.kind = TrackKind::kFile;
  t.closed = true;
  t.centreline = centre;
  t.width = core::upper_median(std::move(widths));
  t.cones = all;
  // Start at the timing line: the big orange cones, else the small orange ones.
  Vec2 sum(0, 0);
  int count = 0;
  for (ConeClass want : {ConeClass::kLargeOrange, ConeClass::kOrange}) {
    for (const ConePlacement& c : all) {
      if (c.cone_class == want) {
        sum += c.position;
        ++count;
      }
    }
    if (count > 0) break;
  }
  t.start_index = count > 0 ? nearest_index(centre, sum / count) : 0;
  return t;
}

}  // namespace conesight::sim
