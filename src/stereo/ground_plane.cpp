#include "conesight/stereo/ground_plane.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <utility>

#include "conesight/core/random.h"

namespace conesight::stereo {

using core::Mat2;
using core::Mat3;
using core::Vec2;
using core::Vec3;

namespace {

constexpr double kDeg = M_PI / 180.0;

// The ground's upward normal in the vehicle frame for a body attitude (pitch, roll); the
// same convention as mono::GroundFit::ground_normal_in_vehicle.
Vec3 ground_normal(double pitch, double roll) {
  return core::rotation_from_rpy(roll, pitch, 0).row(2).transpose();
}

// 1 where a pixel lies in one of the boxes (the frame's cones: not road).
cv::Mat box_mask(int width, int height, const std::vector<core::Box>& boxes) {
  cv::Mat mask(height, width, CV_8UC1, cv::Scalar(0));
  for (const core::Box& b : boxes) {
    const int u0 = std::max(0, static_cast<int>(std::floor(b.x_min)));
    const int v0 = std::max(0, static_cast<int>(std::floor(b.y_min)));
    const int u1 = std::min(width - 1, static_cast<int>(std::ceil(b.x_max)));
    const int v1 = std::min(height - 1, static_cast<int>(std::ceil(b.y_max)));
    if (u1 >= u0 && v1 >= v0) mask(cv::Rect(u0, v0, u1 - u0 + 1, v1 - v0 + 1)).setTo(1);
  }
  return mask;
}

// A pixel's ground point: p = c + Z ray, with the variance of its height over the plane from
// the disparity's error along the ray.
struct GroundPoint {
  Vec3 p;
  Vec3 ray;        // vehicle frame, scaled so that p = camera centre + Z ray
  double range_m;  // Z, along the optical axis
};

// One pixel of the direct fit: its column and row in its pyramid level's image, the
// normalised coordinates (x, y, 1) of its centre and its grey value in the left image.
struct FitPixel {
  int u, v;
  Vec3 x;
  float l;
};

// The result of the direct fit at one pyramid level.
struct DirectFit {
  Eigen::Vector3d q;  // pitch, roll, brightness offset
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  double sse_w = 0, wsum = 0;  // Huber-weighted squared residuals and weights
  int used = 0;
  bool ok = false;
};

// Gauss-Newton on (pitch, roll, brightness offset) minimising sum rho(L(u, v) - R(u - d, v) - b)
// with d the plane's disparity at the pixel (`coeffs(pitch, roll) . x`), Huber weights at
// 1.345 robust sigmas of the residual.
template <typename Coeffs>
DirectFit direct_fit(const cv::Mat& R, const cv::Mat& R_dx, const std::vector<FitPixel>& px,
                     const Coeffs& coeffs, Eigen::Vector3d q, int iterations, int min_pixels,
                     double inv_scale) {
  constexpr double kH = 1e-6;
  auto sample = [](const cv::Mat& img, double x, int y) {
    const int x0 = static_cast<int>(std::floor(x));
    const double t = x - x0;
    const float* row = img.ptr<float>(y);
    return (1 - t) * row[x0] + t * row[x0 + 1];
  };
  DirectFit f;
  double scale = 0;
  std::vector<double> res;
  res.reserve(px.size());
  for (int it = 0; it < iterations; ++it) {
    const Vec3 a = coeffs(q(0), q(1));
    const Vec3 a_p = (coeffs(q(0) + kH, q(1)) - coeffs(q(0) - kH, q(1))) / (2 * kH);
    const Vec3 a_r = (coeffs(q(0), q(1) + kH) - coeffs(q(0), q(1) - kH)) / (2 * kH);
    res.clear();
    f.H.setZero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    f.sse_w = f.wsum = 0;
    f.used = 0;
    for (const FitPixel& p : px) {
      const double xr = p.u - inv_scale * a.dot(p.x);
      if (!(xr >= 0 && xr + 1 < R.cols)) continue;
      const double r = p.l - sample(R, xr, p.v) - q(2);
      res.push_back(std::abs(r));
      const double w =
          (scale > 0 && std::abs(r) > 1.345 * scale) ? 1.345 * scale / std::abs(r) : 1.0;
      const double gx = sample(R_dx, xr, p.v);
      const Eigen::Vector3d J(gx * inv_scale * a_p.dot(p.x), gx * inv_scale * a_r.dot(p.x), -1.0);
      f.H += w * J * J.transpose();
      g += w * J * r;
      f.sse_w += w * r * r;
      f.wsum += w;
      ++f.used;
    }
    if (f.used < min_pixels) return f;
    // Robust sigma for the next pass: 1.4826 x the median absolute residual.
    std::nth_element(res.begin(), res.begin() + res.size() / 2, res.end());
    scale = std::max(1.4826 * res[res.size() / 2], 1e-3);
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(f.H);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return f;
    const Eigen::Vector3d step = -ldlt.solve(g);
    if (!step.allFinite()) return f;
    q += step;
    if (it > 0 && step.head<2>().norm() < 1e-6) break;
  }
  f.q = q;
  f.ok = q.allFinite();
  return f;
}
}  // namespace

std::string GroundPlaneOptions::validate() const {
  if (!(min_range_m >= 0)) return "min_range_m: must not be negative";
  if (!(max_range_m > min_range_m)) return "max_range_m: must be above min_range_m";
  if (stride_px < 1) return "stride_px: must be at least 1";
  if (!(disparity_sigma_px > 0)) return "disparity_sigma_px: must be positive";
  if (!(gate_sigma > 0)) return "gate_sigma: must be positive";
  if (!(gate_floor_m >= 0)) return "gate_floor_m: must not be negative";
  if (!(max_tilt_deg > 0 && max_tilt_deg < 45)) return "max_tilt_deg: must be in (0, 45)";
  if (min_points < 3) return "min_points: must be at least 3";
  if (!(disparity_sigma_floor_deg >= 0)) return "disparity_sigma_floor_deg: must not be negative";
  if (!(refined_pitch_floor_deg >= 0)) return "refined_pitch_floor_deg: must not be negative";
  if (!(refined_roll_floor_deg >= 0)) return "refined_roll_floor_deg: must not be negative";
  if (max_iterations < 1) return "max_iterations: must be at least 1";
  if (ransac_trials < 1) return "ransac_trials: must be at least 1";
  if (!(photometric_blur_px >= 0)) return "photometric_blur_px: must not be negative";
  if (!(max_refine_step_deg > 0)) return "max_refine_step_deg: must be positive";
  if (!(min_texture_ratio >= 0)) return "min_texture_ratio: must not be negative";
  return "";
}

GroundPlaneEstimator::GroundPlaneEstimator(core::CameraModel camera, double baseline_m,
                                           core::Transform T_vehicle_camera,
                                           GroundPlaneOptions options)
    : camera_(std::move(camera)),
      baseline_(baseline_m),
      T_vehicle_camera_(T_vehicle_camera),
      options_(options) {
  const std::string why = options_.validate();
  if (!why.empty()) throw std::invalid_argument("stereo ground options: " + why);
  if (!(baseline_ > 0)) throw std::invalid_argument("stereo ground: baseline must be positive");
}

core::Result<GroundPlaneEstimate> GroundPlaneEstimator::estimate(
    const cv::Mat& disparity, const std::vector<core::Box>& exclude) const {
  if (disparity.empty() || disparity.type() != CV_32FC1)
    return core::fail("stereo ground: the disparity map must be CV_32FC1");
  if (disparity.cols != camera_.width() || disparity.rows != camera_.height())
    return core::fail("stereo ground: the disparity map is " + std::to_string(disparity.cols) +
                      "x" + std::to_string(disparity.rows) + ", the camera " +
                      std::to_string(camera_.width()) + "x" + std::to_string(camera_.height()));
  const auto& k = camera_.intrinsics();
  const double fb = k.fx * baseline_;
  const Mat3& R = T_vehicle_camera_.linear();
  const Vec3 c = T_vehicle_camera_.translation();
  const double max_slope = std::tan(options_.max_tilt_deg * kDeg);

  const cv::Mat boxed = box_mask(k.width, k.height, exclude);
  std::vector<GroundPoint> pts;
  pts.reserve(static_cast<std::size_t>(disparity.total() / (options_.stride_px * 2)));
  for (int v = 0; v < disparity.rows; v += options_.stride_px) {
    const float* row = disparity.ptr<float>(v);
    const std::uint8_t* in_box = boxed.ptr<std::uint8_t>(v);
    for (int u = 0; u < disparity.cols; u += options_.stride_px) {
      const double d = row[u];
      if (!(d >= 0.5) || in_box[u]) continue;
      const double z = fb / d;
      const Vec3 ray = R * Vec3((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
      const Vec3 p = c + z * ray;
      if (p.x() < options_.min_range_m || p.x() > options_.max_range_m) continue;
      // First pass: anything within the largest tilt of the calibrated ground.
      if (std::abs(p.z()) > 0.1 + max_slope * p.head<2>().norm()) continue;
      pts.push_back({p, ray, z});
    }
  }
  if (static_cast<int>(pts.size()) < options_.min_points)
    return core::fail("stereo ground: " + std::to_string(pts.size()) +
                      " ground points with a disparity, fewer than " +
                      std::to_string(options_.min_points));

  // A point's height over the plane is the residual; its sigma the height error a disparity
  // error makes along the ray.
  const double sd = options_.disparity_sigma_px;
  auto sigma_of = [&](const GroundPoint& gp, const Vec3& n) {
    return std::abs(n.dot(gp.ray)) * gp.range_m * gp.range_m * sd / fb;
  };
  auto gate_of = [&](double sigma) { return options_.gate_sigma * sigma + options_.gate_floor_m; };

  // Start: the plane through the vehicle origin and two points that the most points agree
  // with (RANSAC, deterministic). A least-squares start would be dragged by whatever stands
  // on the ground (a car ahead, a wall), and the gate would then lock onto it.
  Vec2 q(0, 0);
  {
    const std::size_t step = std::max<std::size_t>(1, pts.size() / 2000);
    core::Rng rng(0x67726f756e64ULL);
    int best = -1;
    for (int t = 0; t < options_.ransac_trials; ++t) {
      const auto& a = pts[static_cast<std::size_t>(rng.uniform_int(0, int(pts.size()) - 1))];
      const auto& b = pts[static_cast<std::size_t>(rng.uniform_int(0, int(pts.size()) - 1))];
      Vec3 n = a.p.cross(b.p);
      if (n.norm() < 1e-6) continue;
      n.normalize();
      if (n.z() < 0) n = -n;
      if (n.z() < std::cos(options_.max_tilt_deg * kDeg)) continue;
      int score = 0;
      for (std::size_t i = 0; i < pts.size(); i += step)
        score += std::abs(n.dot(pts[i].p)) < gate_of(sigma_of(pts[i], n)) ? 1 : 0;
      if (score > best) {
        best = score;
        q = Vec2(std::asin(std::clamp(-n.x(), -1.0, 1.0)), std::atan2(n.y(), n.z()));
      }
    }
  }

  // Then weighted Gauss-Newton in (pitch, roll) on the points within the gate.
  Mat2 info = Mat2::Zero();
  int used = 0;
  double chi2 = 0, sq = 0;
  constexpr double kH = 1e-6;
  for (int it = 0; it < options_.max_iterations; ++it) {
    const Vec3 n = ground_normal(q(0), q(1));
    const Vec3 dn_dp = (ground_normal(q(0) + kH, q(1)) - ground_normal(q(0) - kH, q(1))) / (2 * kH);
    const Vec3 dn_dr = (ground_normal(q(0), q(1) + kH) - ground_normal(q(0), q(1) - kH)) / (2 * kH);
    Mat2 H = Mat2::Zero();
    Vec2 g = Vec2::Zero();
    used = 0;
    chi2 = 0;
    sq = 0;
    for (const GroundPoint& gp : pts) {
      const double r = n.dot(gp.p);
      const double sigma = sigma_of(gp, n);
      if (std::abs(r) > gate_of(sigma)) continue;
      const double w = 1.0 / (sigma * sigma + 1e-12);
      const Vec2 J(dn_dp.dot(gp.p), dn_dr.dot(gp.p));
      H += w * J * J.transpose();
      g += w * J * r;
      chi2 += w * r * r;
      sq += r * r;
      ++used;
    }
    if (used < options_.min_points)
      return core::fail("stereo ground: " + std::to_string(used) +
                        " points near the plane, fewer than " +
                        std::to_string(options_.min_points));
    const Eigen::LDLT<Mat2> ldlt(H);
    if (ldlt.info() != Eigen::Success || !(H.determinant() > 0))
      return core::fail("stereo ground: the points do not determine pitch and roll");
    const Vec2 step = -ldlt.solve(g);
    q += step;
    info = H;
    if (!q.allFinite()) return core::fail("stereo ground: the fit diverged");
    if (it > 0 && step.norm() < 1e-7) break;
  }
  if (std::abs(q(0)) > options_.max_tilt_deg * kDeg ||
      std::abs(q(1)) > options_.max_tilt_deg * kDeg)
    return core::fail("stereo ground: tilt beyond " + std::to_string(options_.max_tilt_deg) +
                      " degrees (not one flat ground)");

  GroundPlaneEstimate out;
  out.pitch_rad = q(0);
  out.roll_rad = q(1);
  out.points = used;
  out.rms_m = std::sqrt(sq / used);
  // The formal covariance, scaled by how well the disparity noise model fits, plus the floor
  // for the correlation the per-point model leaves out.
  const double scale = std::max(1.0, chi2 / std::max(1, used - 2));
  const double floor = options_.disparity_sigma_floor_deg * kDeg;
  Mat2 cov = info.inverse() * scale;
  cov(0, 0) += floor * floor;
  cov(1, 1) += floor * floor;
  out.covariance = cov;
  return out;
}

core::Result<GroundPlaneEstimate> GroundPlaneEstimator::estimate(
    const cv::Mat& left, const cv::Mat& right, const cv::Mat& disparity,
    const std::vector<core::Box>& exclude) const {
  auto first = estimate(disparity, exclude);
  if (!first.ok() || !options_.refine_photometric) return first;
  auto refined = refine(left, right, Vec2(first->pitch_rad, first->roll_rad), exclude, disparity);
  if (!refined.ok()) return first;
  GroundPlaneEstimate out = *refined;
  out.points = first->points;
  out.rms_m = first->rms_m;
  return out;
}

core::Result<GroundPlaneEstimate> GroundPlaneEstimator::refine(
    const cv::Mat& left, const cv::Mat& right, const Vec2& start_pitch_roll,
    const std::vector<core::Box>& exclude, const cv::Mat& disparity) const {
  const auto& k = camera_.intrinsics();
  if (left.empty() || right.empty() || left.size() != right.size() || left.cols != k.width ||
      left.rows != k.height || left.depth() != CV_8U || right.type() != left.type())
    return core::fail("stereo ground: the images must be two 8-bit " + std::to_string(k.width) +
                      "x" + std::to_string(k.height) + " images of one type");
  const bool with_disparity = !disparity.empty();
  if (with_disparity && (disparity.type() != CV_32FC1 || disparity.size() != left.size()))
    return core::fail("stereo ground: the disparity map must be CV_32FC1 of the images' size");
  if (!start_pitch_roll.allFinite()) return core::fail("stereo ground: the start is not finite");
  GroundPlaneEstimate out;
  out.pitch_rad = start_pitch_roll(0);
  out.roll_rad = start_pitch_roll(1);

  // The plane's disparity is affine in the normalised pixel (x, y, 1): with the ground
  // n . P = 0 in the vehicle frame, P = c + R_vc X, m = R_vc^T n, 1 / Z = m . (x, y, 1) /
  // (-n . c), so d = f B m . (x, y, 1) / (-n . c).
  const double fb = k.fx * baseline_;
  const Mat3& Rvc = T_vehicle_camera_.linear();
  const Vec3 c = T_vehicle_camera_.translation();
  auto coeffs = [&](double pitch, double roll) -> Vec3 {
    const Vec3 n = ground_normal(pitch, roll);
    return fb * (Rvc.transpose() * n) / (-n.dot(c));
  };

  // Coarse to fine on an image pyramid (scales 4, 2, 1): the SGM plane can be a degree off in
  // roll (1 px of disparity at the image side 10 m ahead), which the coarse levels reach; the
  // finest decides. Each level is band-passed (a difference of Gaussians): the fine blur
  // averages noise, subtracting the coarse one removes what is fixed to the image rather than
  // to the road — vignetting and the sky's shading, which on a weakly textured road pulled the
  // fit towards zero disparity (0.4-0.6 degrees of pitch, seed 55). Per pixel the cost is the
  // same at every level: all 125 000 road pixels at full resolution at every level took 150 ms
  // a frame; the pyramid with every other pixel each way, a few ms (stereo_benchmark).
  cv::Mat grey_l, grey_r;
  auto to_grey = [](const cv::Mat& img, cv::Mat& g) {
    if (img.channels() == 3)
      cv::cvtColor(img, g, cv::COLOR_BGR2GRAY);
    else
      g = img;
    g.convertTo(g, CV_32F);
  };
  to_grey(left, grey_l);
  to_grey(right, grey_r);
  struct Level {
    int scale, stride;
    cv::Mat L, R, R_dx;
  };
  std::vector<Level> levels;
  {
    // Grey pyramids (pyrDown: 5-tap Gaussian, then every other pixel), each level blurred a
    // little and minus a coarse blur that comes from the next level up (blurred there and
    // resized: the same low-pass at a quarter of the cost of blurring the full image).
    std::vector<cv::Mat> pl{grey_l}, pr{grey_r};
    for (int i = 0; i < 4; ++i) {
      cv::Mat l2, r2;
      cv::pyrDown(pl.back(), l2);
      cv::pyrDown(pr.back(), r2);
      pl.push_back(l2);
      pr.push_back(r2);
    }
    // Levels at 1/2, 1/4 and 1/8 of the resolution: the road's texture that matters is coarser
    // than a pixel, and the full-resolution level cost 10 ms more for no gain in the tilt.
    for (int i = 1; i < 4; ++i) {
      const int scale = 1 << i;
      Level lv{scale, i == 1 ? 2 : 1, {}, {}, {}};
      auto band = [&](const std::vector<cv::Mat>& pyr) {
        cv::Mat fine, coarse;
        const double blur = i == 1 ? options_.photometric_blur_px : 1.0;
        if (blur > 0)
          cv::GaussianBlur(pyr[i], fine, cv::Size(0, 0), blur);
        else
          fine = pyr[i].clone();
        // ~10 px of this level's pixels: the next level's 5 px.
        cv::GaussianBlur(pyr[i + 1], coarse, cv::Size(0, 0), 5.0);
        cv::resize(coarse, coarse, pyr[i].size(), 0, 0, cv::INTER_LINEAR);
        return cv::Mat(fine - coarse);
      };
      lv.L = band(pl);
      lv.R = band(pr);
      cv::Sobel(lv.R, lv.R_dx, CV_32F, 1, 0, 3, 1.0 / 8.0);
      levels.push_back(std::move(lv));
    }
  }

  // The ground's pixels of a level: in range on the SGM plane, outside the boxes, and not where
  // SGM sees something clearly nearer than the plane (an object standing on it).
  const Vec3 a0 = coeffs(out.pitch_rad, out.roll_rad);
  const cv::Mat boxed = box_mask(k.width, k.height, exclude);
  auto road_pixels = [&](const Level& lv) {
    std::vector<FitPixel> px;
    const int s = lv.scale;
    for (int vs = 0; vs < lv.L.rows; vs += lv.stride) {
      const int v = std::min(k.height - 1, s * vs + (s - 1) / 2);
      const float* drow = with_disparity ? disparity.ptr<float>(v) : nullptr;
      const float* lrow = lv.L.ptr<float>(vs);
      for (int us = 0; us < lv.L.cols; us += lv.stride) {
        const int u = std::min(k.width - 1, s * us + (s - 1) / 2);
        const Vec3 x((s * us + 0.5 * (s - 1) - k.cx) / k.fx, (s * vs + 0.5 * (s - 1) - k.cy) / k.fy,
                     1.0);
        const double d = a0.dot(x);
        if (!(d > 0)) continue;
        const Vec3 p = c + (fb / d) * (Rvc * x);
        if (p.x() < options_.min_range_m || p.x() > options_.max_range_m) continue;
        if (drow != nullptr && drow[u] >= 0.5 && drow[u] > d + 3.0) continue;
        if (us - d / s - 2 < 0) continue;
        if (boxed.at<std::uint8_t>(v, u)) continue;
        px.push_back({us, vs, x, lrow[us]});
      }
    }
    return px;
  };

  Eigen::Vector3d q(out.pitch_rad, out.roll_rad, 0.0);
  DirectFit fit;
  double texture_rms = 0;
  int stride = 1;
  for (int li = static_cast<int>(levels.size()) - 1; li >= 0; --li) {
    const Level& lv = levels[static_cast<std::size_t>(li)];
    const std::vector<FitPixel> px = road_pixels(lv);
    const bool finest = li == 0;
    if (static_cast<int>(px.size()) < (finest ? options_.min_points : 50))
      return core::fail("stereo ground: " + std::to_string(px.size()) +
                        " road pixels in range, too few for the direct fit");
    double texture = 0;
    for (const FitPixel& p : px) texture += double(p.l) * p.l;
    texture_rms = std::sqrt(texture / px.size());
    stride = lv.stride;
    fit = direct_fit(lv.R, lv.R_dx, px, coeffs, q, 5, finest ? options_.min_points : 50,
                     1.0 / lv.scale);
    if (!fit.ok) return core::fail("stereo ground: the direct fit did not converge");
    q = fit.q;
  }
  const double residual_rms = std::sqrt(fit.sse_w / std::max(1.0, fit.wsum));
  // Too little texture: the fit then leans on what is not the road's (shading, the blur of
  // the noise) and is surer than it is right (seeds 2 and 55: texture 1-2 grey levels against
  // 0.4 of residual, pitch off by 0.1-0.5 degrees at a sigma of 0.05).
  if (texture_rms < options_.min_texture_ratio * residual_rms)
    return core::fail("stereo ground: too little texture on the road (" +
                      std::to_string(texture_rms) + " grey levels against a residual of " +
                      std::to_string(residual_rms) + ")");
  if (std::abs(q(0) - out.pitch_rad) > options_.max_refine_step_deg * kDeg ||
      std::abs(q(1) - out.roll_rad) > options_.max_refine_step_deg * kDeg ||
      std::abs(q(0)) > options_.max_tilt_deg * kDeg ||
      std::abs(q(1)) > options_.max_tilt_deg * kDeg)
    return core::fail("stereo ground: the direct fit ended more than " +
                      std::to_string(options_.max_refine_step_deg) +
                      " degrees from its start or beyond max_tilt_deg");
  // Covariance: the residual variance (Huber-weighted) times the inverse information, times
  // the number of fitted pixels a blur of sigma s makes one independent noise sample of
  // (4 pi s^2 over the stride squared, at least 1), plus the floor for what that leaves out
  // (texture, aliasing, the lens).
  const double s2 = fit.sse_w / std::max(1.0, fit.wsum - 3);
  const double blur_pixels = std::max(1.0, 4 * M_PI * options_.photometric_blur_px *
                                               options_.photometric_blur_px / (stride * stride));
  const Eigen::Matrix3d C = fit.H.inverse() * s2 * blur_pixels;
  out.pitch_rad = q(0);
  out.roll_rad = q(1);
  out.covariance = C.topLeftCorner<2, 2>();
  out.covariance(0, 0) += std::pow(options_.refined_pitch_floor_deg * kDeg, 2);
  out.covariance(1, 1) += std::pow(options_.refined_roll_floor_deg * kDeg, 2);
  out.refined = true;
  out.refine_pixels = fit.used;
  out.refine_rms = residual_rms;
  out.texture_rms = texture_rms;
  return out;
}

std::string ConeGroundOptions::validate() const {
  if (!(min_range_m >= 0)) return "min_range_m: must not be negative";
  if (!(max_range_m > min_range_m)) return "max_range_m: must be above min_range_m";
  if (min_cones < 2) return "min_cones: must be at least 2";
  if (!(offset_sigma_m > 0)) return "offset_sigma_m: must be positive";
  if (!(height_sigma_m > 0)) return "height_sigma_m: must be positive";
  if (!(height_sigma_per_m >= 0)) return "height_sigma_per_m: must not be negative";
  if (!(gate_sigma > 0)) return "gate_sigma: must be positive";
  if (!(max_tilt_deg > 0 && max_tilt_deg < 45)) return "max_tilt_deg: must be in (0, 45)";
  if (!(pitch_floor_deg >= 0)) return "pitch_floor_deg: must not be negative";
  if (!(roll_floor_deg >= 0)) return "roll_floor_deg: must not be negative";
  return "";
}

core::Result<GroundPlaneEstimate> ground_tilt_from_cones(const std::vector<Vec3>& feet_in_vehicle,
                                                         const ConeGroundOptions& options) {
  if (const std::string why = options.validate(); !why.empty())
    return core::fail("stereo cones' ground: options: " + why);
  struct Foot {
    Vec3 p;
    double sigma;
  };
  std::vector<Foot> feet;
  for (const Vec3& p : feet_in_vehicle) {
    if (!p.allFinite()) continue;
    const double range = p.head<2>().norm();
    if (range < options.min_range_m || range > options.max_range_m) continue;
    feet.push_back({p, options.height_sigma_m + options.height_sigma_per_m * range});
  }
  auto too_few = [&](std::size_t n, const char* where) {
    return core::fail("stereo cones' ground: " + std::to_string(n) + " cones " + where +
                      ", fewer than " + std::to_string(options.min_cones));
  };
  if (static_cast<int>(feet.size()) < options.min_cones) return too_few(feet.size(), "in range");

  // z = a x + b y + c; the ground's upward normal is (-a, -b, 1) normalised, and with
  // n = rotation_from_rpy(roll, pitch, 0).row(2) = (-sin p, cos p sin r, cos p cos r):
  // pitch = asin(a / |(a, b, 1)|), roll = atan(-b).
  Eigen::Matrix3d H;
  Eigen::Vector3d q;
  double chi2 = 0;
  for (;;) {
    H.setZero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (const Foot& f : feet) {
      const Eigen::Vector3d x(f.p.x(), f.p.y(), 1.0);
      const double w = 1.0 / (f.sigma * f.sigma);
      H += w * x * x.transpose();
      g += w * x * f.p.z();
    }
    // The offset's prior: zero (the calibrated camera height) within offset_sigma_m.
    H(2, 2) += 1.0 / (options.offset_sigma_m * options.offset_sigma_m);
    // Cones in one line leave the tilt across it free: the tilt's block of H is (nearly)
    // singular, its smaller eigenvalue that of the feet's spread across the line.
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> tilt_info(H.topLeftCorner<2, 2>());
    if (!(tilt_info.eigenvalues()(0) > 1e-9 * tilt_info.eigenvalues()(1)))
      return core::fail("stereo cones' ground: the cones lie in a line, no tilt across it");
    q = H.ldlt().solve(g);
    chi2 = 0;
    std::size_t worst = feet.size();
    double worst_r = options.gate_sigma;
    for (std::size_t i = 0; i < feet.size(); ++i) {
      const double r =
          (feet[i].p.z() - q(0) * feet[i].p.x() - q(1) * feet[i].p.y() - q(2)) / feet[i].sigma;
      chi2 += r * r;
      if (std::abs(r) > worst_r) {
        worst_r = std::abs(r);
        worst = i;
      }
    }
    if (worst == feet.size()) break;
    feet.erase(feet.begin() + static_cast<std::ptrdiff_t>(worst));
    if (static_cast<int>(feet.size()) < options.min_cones)
      return too_few(feet.size(), "left after the gate");
  }
  const double a = q(0), b = q(1);
  const double pitch = std::asin(a / std::sqrt(a * a + b * b + 1));
  const double roll = std::atan(-b);
  if (!(std::abs(pitch) <= options.max_tilt_deg * kDeg &&
        std::abs(roll) <= options.max_tilt_deg * kDeg))
    return core::fail("stereo cones' ground: a tilt beyond " +
                      std::to_string(options.max_tilt_deg) + " degrees");
  // (pitch, roll) from (a, b): d pitch / d(a, b) and d roll / d(a, b).
  const double s2 = a * a + b * b + 1, s = std::sqrt(s2), u = a / s;
  const double dp = 1.0 / std::sqrt(1 - u * u);
  Eigen::Matrix<double, 2, 3> J;
  J << dp * (1 / s - a * a / (s2 * s)), dp * (-a * b / (s2 * s)), 0,  //
      0, -1 / (1 + b * b), 0;
  const int dof = static_cast<int>(feet.size()) - 2;  // three unknowns, the offset's prior
  const double scale = std::max(1.0, dof > 0 ? chi2 / dof : 1.0);
  GroundPlaneEstimate out;
  out.pitch_rad = pitch;
  out.roll_rad = roll;
  out.covariance = J * H.inverse() * J.transpose() * scale;
  out.covariance(0, 0) += std::pow(options.pitch_floor_deg * kDeg, 2);
  out.covariance(1, 1) += std::pow(options.roll_floor_deg * kDeg, 2);
  out.points = static_cast<int>(feet.size());
  double sq = 0;
  for (const Foot& f : feet) sq += std::pow(f.p.z() - a * f.p.x() - b * f.p.y() - q(2), 2);
  out.rms_m = std::sqrt(sq / feet.size());
  return out;
}

}  // namespace conesight::stereo
