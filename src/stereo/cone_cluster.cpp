#include "conesight/stereo/cone_cluster.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <vector>

#include "conesight/core/statistics.h"

namespace conesight::stereo {
namespace {

// A box counts as a cone in front when its bottom edge is lower by more than this fraction of
// the box's height (box jitter of a few per cent must not make a neighbour at the same range
// hide half of a cone).
constexpr double kInFrontMargin = 0.1;

using core::Vec3;

struct Point {
  int u = 0, v = 0;
  float disparity = 0;
  Vec3 xyz;
  std::array<double, 3> rgb;  // 0..1
  double hue_deg;
};

// HSV of an 8-bit BGR pixel: h in degrees, s and v in 0..1 (the paper's thresholds are on
// this scale).
void hsv(const cv::Vec3b& bgr, double& h, double& s, double& v) {
  const double b = bgr[0] / 255.0, g = bgr[1] / 255.0, r = bgr[2] / 255.0;
  const double mx = std::max({r, g, b}), mn = std::min({r, g, b});
  v = mx;
  s = mx > 0 ? (mx - mn) / mx : 0;
  const double d = mx - mn;
  if (d <= 0) {
    h = 0;
  } else if (mx == r) {
    h = 60.0 * std::fmod((g - b) / d + 6.0, 6.0);
  } else if (mx == g) {
    h = 60.0 * ((b - r) / d + 2.0);
  } else {
    h = 60.0 * ((r - g) / d + 4.0);
  }
}

// The V (max of B, G, R, 0..1) below which `percentile` of the image's pixels lie, from every
// 4th row and column (16 000 pixels of an 800x320 frame); 1 when percentile is 0 (off).
double frame_exposure(const cv::Mat& bgr, double percentile) {
  if (percentile <= 0) return 1.0;
  std::array<int, 256> hist{};
  int total = 0;
  for (int v = 0; v < bgr.rows; v += 4) {
    const cv::Vec3b* c = bgr.ptr<cv::Vec3b>(v);
    for (int u = 0; u < bgr.cols; u += 4, ++total) ++hist[std::max({c[u][0], c[u][1], c[u][2]})];
  }
  const int above = static_cast<int>(std::floor((1 - percentile) * total));
  int count = 0, level = 255;
  for (; level > 0; --level) {
    count += hist[level];
    if (count > above) break;
  }
  return level / 255.0;
}

double hue_distance(double a, double b) {
  const double d = std::fmod(std::abs(a - b), 360.0);
  return std::min(d, 360.0 - d);
}

// Mean hue on the circle.
double mean_hue(const std::vector<const Point*>& pts) {
  double sx = 0, sy = 0;
  for (const Point* p : pts) {
    sx += std::cos(p->hue_deg * M_PI / 180);
    sy += std::sin(p->hue_deg * M_PI / 180);
  }
  double h = std::atan2(sy, sx) * 180 / M_PI;
  return h < 0 ? h + 360 : h;
}

using Feature = std::array<double, 6>;

double grey(const cv::Vec3b& c) { return 0.114 * c[0] + 0.587 * c[1] + 0.299 * c[2]; }

// Bilinear grey value and its x derivative of a BGR image at (x, y); false outside.
bool sample(const cv::Mat& img, double x, int y, double& value, double& dx) {
  const int x0 = static_cast<int>(std::floor(x));
  if (x0 < 0 || x0 + 1 >= img.cols || y < 0 || y >= img.rows) return false;
  const double a = x - x0;
  const cv::Vec3b* row = img.ptr<cv::Vec3b>(y);
  const double g0 = grey(row[x0]), g1 = grey(row[x0 + 1]);
  value = (1 - a) * g0 + a * g1;
  dx = g1 - g0;
  return true;
}

// Sub-pixel disparity of a set of pixels that share (nearly) one disparity: minimises
// sum (L(u, v) - R(u - d, v) - b)^2 over d and a brightness offset b by Gauss-Newton.
struct Refined {
  double disparity_px = 0;
  double sigma_px = 0;  // standard error of the fit (residual_correlation_inflation)
};
// How much less a fit's pixels know than independent ones would: per image axis 1 + 2 x the
// sum of the fit's residuals' correlations between pixels 1 to kMaxLag apart (each clamped to
// [0, 0.99]: an anti-correlation is not taken to know more), the two axes multiplied. The
// residuals of one cone are correlated through the image's blur and the bilinear sampling,
// and through what the model leaves out — a background pixel at the outline, an edge the
// shift does not follow — which leaves runs of same-signed residuals. For correlated noise
// alone this is conservative (test: the errors' rms 0.7 of the sigma, blur 1.2 px); on
// rendered far cones it is what keeps an overconfident fit from outvoting SGM.
double residual_correlation_inflation(const cv::Mat& left, const cv::Mat& right,
                                      const std::vector<cv::Point>& pixels, double d, double b) {
  constexpr int kMaxLag = 3;
  int u0 = std::numeric_limits<int>::max(), v0 = u0;
  int u1 = std::numeric_limits<int>::min(), v1 = u1;
  for (const cv::Point& p : pixels) {
    u0 = std::min(u0, p.x);
    u1 = std::max(u1, p.x);
    v0 = std::min(v0, p.y);
    v1 = std::max(v1, p.y);
  }
  const int w = u1 - u0 + 1, h = v1 - v0 + 1;
  std::vector<double> res(static_cast<std::size_t>(w) * h, 0.0);
  std::vector<char> valid(res.size(), 0);
  for (const cv::Point& p : pixels) {
    double r_val, r_dx;
    if (!sample(right, p.x - d, p.y, r_val, r_dx)) continue;
    const std::size_t i = static_cast<std::size_t>(p.y - v0) * w + (p.x - u0);
    res[i] = grey(left.at<cv::Vec3b>(p.y, p.x)) - r_val - b;
    valid[i] = 1;
  }
  const auto correlation = [&](int dv, int du) {
    double s = 0, s_a = 0, s_b = 0;
    for (int v = 0; v + dv < h; ++v) {
      for (int u = 0; u + du < w; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * w + u;
        const std::size_t j = static_cast<std::size_t>(v + dv) * w + (u + du);
        if (!valid[i] || !valid[j]) continue;
        s += res[i] * res[j];
        s_a += res[i] * res[i];
        s_b += res[j] * res[j];
      }
    }
    return s_a > 0 && s_b > 0 ? std::clamp(s / std::sqrt(s_a * s_b), 0.0, 0.99) : 0.0;
  };
  double fx = 1, fy = 1;
  for (int lag = 1; lag <= kMaxLag; ++lag) {
    fx += 2 * correlation(0, lag);
    fy += 2 * correlation(lag, 0);
  }
  return fx * fy;
}

std::optional<Refined> refine(const cv::Mat& left, const cv::Mat& right,
                              const std::vector<cv::Point>& pixels, double d0) {
  if (pixels.size() < 10) return std::nullopt;
  double d = d0, b = 0;
  double h00 = 0, h01 = 0, h11 = 0, sse = 0;
  int n = 0;
  for (int it = 0; it < 10; ++it) {
    h00 = h01 = h11 = sse = 0;
    double g0 = 0, g1 = 0;
    n = 0;
    for (const cv::Point& p : pixels) {
      double r_val, r_dx;
      if (!sample(right, p.x - d, p.y, r_val, r_dx)) continue;
      const double res = grey(left.at<cv::Vec3b>(p.y, p.x)) - r_val - b;
      const double jd = r_dx, jb = -1.0;  // d(res)/dd = +R_x, d(res)/db = -1
      h00 += jd * jd;
      h01 += jd * jb;
      h11 += jb * jb;
      g0 += jd * res;
      g1 += jb * res;
      sse += res * res;
      ++n;
    }
    if (n < 10) return std::nullopt;
    const double det = h00 * h11 - h01 * h01;
    if (!(std::abs(det) > 1e-9)) return std::nullopt;
    const double step_d = -(h11 * g0 - h01 * g1) / det;
    const double step_b = -(-h01 * g0 + h00 * g1) / det;
    d += step_d;
    b += step_b;
    if (!std::isfinite(d) || std::abs(d - d0) > 1.5) return std::nullopt;
    if (std::abs(step_d) < 1e-4) break;
  }
  // Var(d) = s^2 (H^-1)_00, s^2 the residual variance (two parameters fitted), is the
  // variance for independent pixels. A cone's pixels are not (the image's blur, the bilinear
  // sampling), and then the fit knows less than its pixel count says: with SGM weighted
  // against it by the variances, an overconfident fit on a far cone took the disparity
  // 0.3-0.4 px off where SGM was within 0.1 px (seed 2, docs/localization.md).
  const double det = h00 * h11 - h01 * h01;
  const double naive_var = sse / std::max(1, n - 2) * h11 / det;
  return Refined{d,
                 std::sqrt(naive_var * residual_correlation_inflation(left, right, pixels, d, b))};
}

}  // namespace

double cone_hue_deg(core::ConeClass c) {
  switch (c) {
    case core::ConeClass::kBlue:
      return 215.0;
    case core::ConeClass::kYellow:
      return 52.0;
    case core::ConeClass::kOrange:
    case core::ConeClass::kLargeOrange:
      return 18.0;
  }
  return 0.0;
}

std::string ClusterOptions::validate() const {
  if (min_saturation < 0 || min_saturation > 1) return "min_saturation: must be 0..1";
  if (min_value < 0 || min_value > 1) return "min_value: must be 0..1";
  if (!(exposure_percentile == 0 || (exposure_percentile >= 0.5 && exposure_percentile <= 1)))
    return "exposure_percentile: must be 0 (off) or 0.5..1";
  if (max_points < 10) return "max_points: must be at least 10";
  if (clusters < 1 || clusters > 8) return "clusters: must be 1..8";
  if (colour_scale_m < 0) return "colour_scale_m: must not be negative";
  if (kmeans_iterations < 1) return "kmeans_iterations: must be at least 1";
  if (min_points < 1) return "min_points: must be at least 1";
  if (!(disparity_sigma_px > 0)) return "disparity_sigma_px: must be positive";
  if (!(fit_disparity_gate_px >= 0)) return "fit_disparity_gate_px: must be >= 0 (0 = no gate)";
  if (merge_hue_deg < 0 || merge_hue_deg > 180) return "merge_hue_deg: must be 0..180";
  if (hue_tolerance_deg < 0 || hue_tolerance_deg > 180) return "hue_tolerance_deg: must be 0..180";
  if (!(hue_sigma_deg > 0)) return "hue_sigma_deg: must be positive";
  if (!(box_centre_sigma > 0)) return "box_centre_sigma: must be positive";
  return "";
}

ConeClusterLocalizer::ConeClusterLocalizer(core::CameraModel camera, double baseline_m,
                                           core::Transform T_vehicle_camera, ClusterOptions options)
    : camera_(std::move(camera)),
      baseline_(baseline_m),
      T_vehicle_camera_(T_vehicle_camera),
      options_(options) {
  const std::string why = options_.validate();
  if (!why.empty()) throw std::invalid_argument("cluster options: " + why);
  if (!(baseline_ > 0)) throw std::invalid_argument("stereo baseline must be positive");
}

double ConeClusterLocalizer::exposure_reference(const cv::Mat& left) const {
  return left.type() == CV_8UC3 ? frame_exposure(left, options_.exposure_percentile) : 1.0;
}

core::Result<StereoConeEstimate> ConeClusterLocalizer::localize(const cv::Mat& left,
                                                                const cv::Mat& disparity,
                                                                const core::Box& box,
                                                                core::ConeClass cone_class) const {
  return localize(left, cv::Mat(), disparity, box, cone_class);
}

core::Result<StereoConeEstimate> ConeClusterLocalizer::localize(
    const cv::Mat& left, const cv::Mat& right, const cv::Mat& disparity, const core::Box& box,
    core::ConeClass cone_class, const std::vector<core::Box>& frame_boxes, double exposure) const {
  if (left.type() != CV_8UC3) return core::fail("left image must be 8-bit BGR");
  if (!right.empty() && (right.type() != CV_8UC3 || right.size() != left.size()))
    return core::fail("right image must be 8-bit BGR of the left image's size");
  if (disparity.type() != CV_32FC1) return core::fail("disparity must be CV_32FC1");
  if (left.size() != disparity.size()) return core::fail("image and disparity sizes differ");
  if (left.cols != camera_.width() || left.rows != camera_.height())
    return core::fail("image size does not match the rectified camera");
  if (!(box.width() > 0) || !(box.height() > 0)) return core::fail("box is empty");
  // Pixels whose centres lie inside the box (boxes are given by pixel edges).
  const int u0 = std::max(0, static_cast<int>(std::ceil(box.x_min)));
  const int v0 = std::max(0, static_cast<int>(std::ceil(box.y_min)));
  const int u1 = std::min(left.cols - 1, static_cast<int>(std::floor(box.x_max)));
  const int v1 = std::min(left.rows - 1, static_cast<int>(std::floor(box.y_max)));
  if (u1 < u0 || v1 < v0) return core::fail("box lies outside the image");

  // Cones in front: boxes reaching lower (their base nearer on the ground) that overlap.
  std::vector<core::Box> in_front;
  for (const core::Box& o : frame_boxes) {
    const bool overlaps =
        o.x_min < box.x_max && o.x_max > box.x_min && o.y_min < box.y_max && o.y_max > box.y_min;
    if (overlaps && o.y_max > box.y_max + kInFrontMargin * box.height()) in_front.push_back(o);
  }
  auto hidden = [&](int u, int v) {
    for (const core::Box& o : in_front)
      if (u > o.x_min && u < o.x_max && v > o.y_min && v < o.y_max) return true;
    return false;
  };

  const auto& k = camera_.intrinsics();
  const double fb = k.fx * baseline_;
  const double min_value =
      options_.min_value * (exposure >= 0 ? exposure : exposure_reference(left));
  std::vector<Point> pts, pts_hidden;
  int with_disparity = 0;
  for (int v = v0; v <= v1; ++v) {
    const float* d = disparity.ptr<float>(v);
    const cv::Vec3b* c = left.ptr<cv::Vec3b>(v);
    for (int u = u0; u <= u1; ++u) {
      if (!(d[u] > 0.25f) || !std::isfinite(d[u])) continue;
      ++with_disparity;
      double h, s, val;
      hsv(c[u], h, s, val);
      if (s < options_.min_saturation || val < min_value) continue;
      const double z = fb / d[u];
      Point p;
      p.u = u;
      p.v = v;
      p.disparity = d[u];
      p.xyz = Vec3((u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z);
      p.rgb = {c[u][2] / 255.0, c[u][1] / 255.0, c[u][0] / 255.0};
      p.hue_deg = h;
      (hidden(u, v) ? pts_hidden : pts).push_back(p);
    }
  }
  if (static_cast<int>(pts.size()) < options_.min_points) {
    // Mostly hidden: the cone in front may still be told apart by the clustering below.
    pts.insert(pts.end(), pts_hidden.begin(), pts_hidden.end());
  }
  if (with_disparity == 0) return core::fail("no valid disparity in the box");
  if (static_cast<int>(pts.size()) < options_.min_points)
    return core::fail("too few coloured points with disparity in the box (" +
                      std::to_string(pts.size()) + ")");
  if (static_cast<int>(pts.size()) > options_.max_points) {
    // Deterministic, evenly spread subsample: every stride-th point in scan order.
    const double stride = static_cast<double>(pts.size()) / options_.max_points;
    std::vector<Point> sub;
    for (int i = 0; i < options_.max_points; ++i)
      sub.push_back(pts[static_cast<std::size_t>(i * stride)]);
    pts = std::move(sub);
  }

  // k-means in XYZ + scaled RGB, initialised at depth quantiles (deterministic; the cone,
  // what stands behind it and the ground in front separate mostly by depth).
  const int n = static_cast<int>(pts.size());
  const int kc = std::min(options_.clusters, n);
  auto feature = [&](const Point& p) {
    const double s = options_.colour_scale_m;
    return Feature{p.xyz.x(), p.xyz.y(), p.xyz.z(), s * p.rgb[0], s * p.rgb[1], s * p.rgb[2]};
  };
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return pts[a].xyz.z() < pts[b].xyz.z(); });
  std::vector<Feature> centres(kc);
  for (int c = 0; c < kc; ++c) centres[c] = feature(pts[order[(2 * c + 1) * n / (2 * kc)]]);
  std::vector<int> label(n, 0);
  for (int it = 0; it < options_.kmeans_iterations; ++it) {
    bool changed = false;
    for (int i = 0; i < n; ++i) {
      const Feature f = feature(pts[i]);
      int best = 0;
      double best_d = std::numeric_limits<double>::max();
      for (int c = 0; c < kc; ++c) {
        double d = 0;
        for (int j = 0; j < 6; ++j) d += (f[j] - centres[c][j]) * (f[j] - centres[c][j]);
        if (d < best_d) {
          best_d = d;
          best = c;
        }
      }
      changed |= label[i] != best;
      label[i] = best;
    }
    std::vector<Feature> sum(kc, Feature{});
    std::vector<int> count(kc, 0);
    for (int i = 0; i < n; ++i) {
      const Feature f = feature(pts[i]);
      for (int j = 0; j < 6; ++j) sum[label[i]][j] += f[j];
      ++count[label[i]];
    }
    for (int c = 0; c < kc; ++c)
      if (count[c] > 0)
        for (int j = 0; j < 6; ++j) centres[c][j] = sum[c][j] / count[c];
    if (!changed && it > 0) break;
  }

  // The cone is the cluster whose mean hue is closest to the class's colour; clusters too small
  // to be a cone do not compete. The stripe cuts the body in two, so k-means may split one
  // cone: clusters of a similar hue within a cone's size of the winner are part of it.
  const double target = cone_hue_deg(cone_class);
  struct Cluster {
    std::vector<const Point*> members;
    double hue = 0;
    Vec3 centroid = Vec3::Zero();
  };
  std::vector<Cluster> clusters(kc);
  for (int i = 0; i < n; ++i) clusters[label[i]].members.push_back(&pts[i]);
  // Ranking: a cluster of the cone's colour (within hue_tolerance_deg) beats any other; among
  // those the most points weighted by hue closeness and by lying where the box's own cone lies
  // (ClusterOptions::hue_sigma_deg and box_centre_sigma say why).
  int chosen = -1;
  std::pair<int, double> chosen_rank;
  for (int c = 0; c < kc; ++c) {
    Cluster& cl = clusters[c];
    if (cl.members.empty()) continue;
    cl.hue = mean_hue(cl.members);
    double u = 0, v = 0;
    for (const Point* p : cl.members) {
      cl.centroid += p->xyz;
      u += p->u;
      v += p->v;
    }
    const double m = static_cast<double>(cl.members.size());
    cl.centroid /= m;
    if (static_cast<int>(cl.members.size()) < options_.min_points) continue;
    const double dh = hue_distance(cl.hue, target);
    const bool fits = dh <= options_.hue_tolerance_deg;
    const double dx = (u / m - 0.5 * (box.x_min + box.x_max)) / box.width();
    const double dy = (v / m - (box.y_min + 0.6 * box.height())) / box.height();
    const double weight =
        std::exp(-std::pow(dh / options_.hue_sigma_deg, 2) -
                 (dx * dx + dy * dy) / (2 * options_.box_centre_sigma * options_.box_centre_sigma));
    const std::pair<int, double> rank(fits ? 1 : 0, fits ? weight * m : -dh);
    if (chosen < 0 || rank > chosen_rank) {
      chosen = c;
      chosen_rank = rank;
    }
  }
  if (chosen < 0) return core::fail("no cluster large enough to be a cone");
  const double cone_size = core::cone_geometry(cone_class).height * 1.5;
  std::vector<const Point*> chosen_pts;
  for (const Cluster& cl : clusters) {
    if (cl.members.empty()) continue;
    const bool same = &cl == &clusters[chosen] ||
                      (hue_distance(cl.hue, clusters[chosen].hue) < options_.merge_hue_deg &&
                       (cl.centroid - clusters[chosen].centroid).norm() < cone_size);
    if (same) chosen_pts.insert(chosen_pts.end(), cl.members.begin(), cl.members.end());
  }

  StereoConeEstimate est;
  est.points = n;
  est.cluster_points = static_cast<int>(chosen_pts.size());
  est.cluster_hue_deg = mean_hue(chosen_pts);
  Vec3 centroid = Vec3::Zero();
  for (const Point* p : chosen_pts) centroid += p->xyz;
  centroid /= chosen_pts.size();
  std::vector<float> ds;
  for (const Point* p : chosen_pts) ds.push_back(p->disparity);
  const double d_median = core::upper_median(std::move(ds));
  est.disparity_px = d_median;
  if (options_.refine_disparity && !right.empty()) {
    // The cone's own pixels: those of the chosen cluster. Taking every box pixel near the
    // cone's disparity instead lets in the ground just behind the cone (a 1 px window at 7 px
    // is 15 % of depth), which pulled the disparity low by ~0.04 px.
    std::vector<cv::Point> pixels;
    const double gate = options_.fit_disparity_gate_px;
    for (const Point* p : chosen_pts)
      if (gate <= 0 || std::abs(p->disparity - d_median) <= gate) pixels.emplace_back(p->u, p->v);
    if (const auto refined = refine(left, right, pixels, d_median)) {
      // The fit and SGM's median are two estimates of one disparity: weighted by their
      // variances, a far cone's fit on a few dozen pixels (seen 0.2-0.4 px off where SGM
      // was within 0.2 px) leans on SGM, a near cone's fit on hundreds of pixels wins.
      const double w_sgm = 1 / (options_.disparity_sigma_px * options_.disparity_sigma_px);
      const double w_fit = 1 / std::max(refined->sigma_px * refined->sigma_px, 1e-12);
      const double d = (w_sgm * d_median + w_fit * refined->disparity_px) / (w_sgm + w_fit);
      est.disparity_fit_sigma_px = refined->sigma_px;
      // Moving the whole surface to the refined disparity scales its points about the
      // optical centre by d_median / d.
      centroid *= d_median / d;
      est.disparity_px = d;
      est.disparity_refined = true;
    }
  }
  double spread2 = 0;
  for (const Point* p : chosen_pts) spread2 += (p->xyz - centroid).squaredNorm();
  est.cluster_spread_m = std::sqrt(spread2 / chosen_pts.size());
  est.surface_centroid_in_camera = centroid;

  Vec3 p_vehicle = T_vehicle_camera_ * centroid;
  if (options_.correct_surface_bias) {
    // Points on the body at height h lie on its near half: on average pi/4 r(h) in front of the
    // axis (r cos(theta) weighted by the projected area cos(theta)); points on the base plate's
    // top are spread around the axis. Heights are taken from the cluster's own bottom rather
    // than from z = 0, because the body pitches under braking and the ground is not at z = 0
    // of the vehicle frame then (1 degree is 35 cm at 20 m).
    const core::ConeGeometry& g = core::cone_geometry(cone_class);
    std::vector<double> z;
    z.reserve(chosen_pts.size());
    for (const Point* p : chosen_pts) z.push_back((T_vehicle_camera_ * p->xyz).z());
    std::vector<double> sorted = z;
    const std::size_t q = sorted.size() / 20;
    std::nth_element(sorted.begin(), sorted.begin() + q, sorted.end());
    // Two estimates of the ground under the cone, each robust to one failure: the cluster's
    // lowest points (wrong when the stripe or a shadow cut the lower body off the cluster)
    // and the box's bottom edge at the cone's depth (wrong when something hides the base).
    // Both err upwards, so the lower one is taken.
    const double z_cluster = sorted[q] - 0.5 * g.base_thickness;
    const double v_bottom = std::min(box.y_max, static_cast<double>(left.rows - 1));
    const double u_mid = 0.5 * (box.x_min + box.x_max);
    const Vec3 p_bottom((u_mid - k.cx) * centroid.z() / k.fx,
                        (v_bottom - k.cy) * centroid.z() / k.fy, centroid.z());
    const double z_ground = std::min(z_cluster, (T_vehicle_camera_ * p_bottom).z());
    double offset = 0;
    for (double zi : z) {
      const double h = zi - z_ground;
      if (h > g.base_thickness) offset += M_PI / 4 * g.radius_at(std::min(h, g.top_height));
    }
    offset /= static_cast<double>(z.size());
    Vec3 sight = p_vehicle - T_vehicle_camera_.translation();
    sight.z() = 0;
    if (sight.norm() > 1e-6) p_vehicle += sight.normalized() * offset;
    p_vehicle.z() = z_ground;
  }
  est.p_cone_in_vehicle = p_vehicle;
  est.p_cone_in_camera = T_vehicle_camera_.inverse() * p_vehicle;

  // Depth uncertainty from the disparity error (correlated within a box, so not reduced by
  // the point count); lateral from the cluster's spread.
  const double zc = std::max(centroid.z(), 0.1);
  const double sigma_z = zc * zc / fb * options_.disparity_sigma_px;
  const double sigma_lat = est.cluster_spread_m / std::sqrt(static_cast<double>(chosen_pts.size()));
  est.covariance_camera = core::Mat3::Zero();
  est.covariance_camera(0, 0) = sigma_lat * sigma_lat + 1e-6;
  est.covariance_camera(1, 1) = sigma_lat * sigma_lat + 1e-6;
  est.covariance_camera(2, 2) = sigma_z * sigma_z;
  return est;
}

}  // namespace conesight::stereo
