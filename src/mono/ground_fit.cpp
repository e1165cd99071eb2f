#include "conesight/mono/ground_fit.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "upright_model.h"

namespace conesight::mono {
namespace {

using core::Mat2;
using core::Mat3;
using core::Vec2;
using core::Vec3;
using Mat32 = Eigen::Matrix<double, 3, 2>;
using Vec4 = Eigen::Vector4d;

constexpr double kDegToRad = M_PI / 180.0;

// Vehicle from ground frame: the ground frame is the vehicle's yaw frame on the ground, so a
// point (x, y, 0) in it lies on the ground and its z axis is the ground's normal.
Mat3 R_vehicle_ground(double pitch, double roll) {
  return core::rotation_from_rpy(roll, pitch, 0).transpose();
}

// One cone prepared for the fit: its keypoints in normalised image coordinates (undistorted).
struct FitCone {
  int index = -1;  // into the inputs
  std::vector<cv::Point3d> model;
  const core::ConeGeometry* shape = nullptr;
  std::vector<Vec2> image;  // normalised
  bool decides = false;     // takes part in the plane
  // Normal-equation blocks at the last linearisation.
  Mat2 Hss = Mat2::Zero(), Hsg = Mat2::Zero();
  Vec2 bs = Vec2::Zero();
};

struct Problem {
  Eigen::Isometry3d T_camera_vehicle;
  double fx = 1;
  double sigma = 1;
  double huber = 2;  // in units of sigma
};

// Whitened residuals (pixels / sigma) of one cone at (x, y) on the ground tilted by (pitch,
// roll); false when a point falls behind the camera.
bool residuals(const Problem& P, const FitCone& c, const Vec4& q, Eigen::VectorXd& r,
               std::vector<Vec3>& pts) {
  const Mat3 Rvg = R_vehicle_ground(q(2), q(3));
  const Vec3 p_c = P.T_camera_vehicle * (Rvg * Vec3(q(0), q(1), 0));
  const Vec3 up_c = P.T_camera_vehicle.linear() * Rvg.col(2);
  detail::upright_points(c.model, p_c, up_c, pts, c.shape);
  const int n = static_cast<int>(c.image.size());
  r.resize(2 * n);
  for (int i = 0; i < n; ++i) {
    if (pts[i].z() < 1e-3) return false;
    r(2 * i) = (pts[i].x() / pts[i].z() - c.image[i].x()) * P.fx / P.sigma;
    r(2 * i + 1) = (pts[i].y() / pts[i].z() - c.image[i].y()) * P.fx / P.sigma;
  }
  return true;
}

// Huber weights per keypoint (both coordinates share one) and the robust cost.
double robust_weights(const Eigen::VectorXd& r, double k, Eigen::VectorXd* w) {
  double cost = 0;
  if (w) w->resize(r.size());
  for (int i = 0; i + 1 < r.size(); i += 2) {
    const double e = std::hypot(r(i), r(i + 1));
    const double wi = e <= k ? 1.0 : k / e;
    cost += e <= k ? 0.5 * e * e : k * (e - 0.5 * k);
    if (w) (*w)(i) = (*w)(i + 1) = wi;
  }
  return cost;
}

}  // namespace

std::string GroundFitOptions::validate() const {
  if (!(prior_sigma_deg > 0)) return "prior_sigma_deg: must be positive";
  if (!(max_tilt_deg > 0 && max_tilt_deg < 45)) return "max_tilt_deg: must be in (0, 45)";
  if (min_cones < 1) return "min_cones: must be at least 1";
  if (!(keypoint_sigma_px > 0)) return "keypoint_sigma_px: must be positive";
  if (!(huber_px > 0)) return "huber_px: must be positive";
  if (!(max_fit_range_m > 0)) return "max_fit_range_m: must be positive";
  if (!(cone_misfit_px > 0)) return "cone_misfit_px: must be positive";
  if (max_iterations < 1) return "max_iterations: must be at least 1";
  if (!(prior_gate_chi2 >= 0)) return "prior_gate_chi2: must not be negative (0 = off)";
  if (!(tilt_walk_deg_per_sqrt_s >= 0)) return "tilt_walk_deg_per_sqrt_s: must not be negative";
  if (!(tilt_rate_walk_deg_per_s_per_sqrt_s >= 0))
    return "tilt_rate_walk_deg_per_s_per_sqrt_s: must not be negative (0 = off)";
  if (!(tilt_rate_sigma_deg_per_s > 0)) return "tilt_rate_sigma_deg_per_s: must be positive";
  return "";
}

Vec3 GroundFit::ground_normal_in_vehicle() const {
  return R_vehicle_ground(pitch_rad, roll_rad).col(2);
}

GroundFitter::GroundFitter(core::CameraModel camera, core::Transform T_vehicle_camera,
                           GroundFitOptions options)
    : camera_(std::move(camera)), T_vehicle_camera_(T_vehicle_camera), options_(options) {
  const std::string why = options_.validate();
  if (!why.empty()) throw std::invalid_argument("ground fit options: " + why);
}

core::Result<GroundFit> GroundFitter::fit(const std::vector<ConeObservation>& observations,
                                          const std::vector<ConeEstimate>& estimates,
                                          const GroundPrior& tracked,
                                          const std::vector<GroundPrior>& measured) const {
  if (observations.size() != estimates.size())
    return core::fail("ground fit: " + std::to_string(observations.size()) + " observations but " +
                      std::to_string(estimates.size()) + " estimates");
  Problem P;
  P.T_camera_vehicle = T_vehicle_camera_.inverse();
  P.fx = camera_.intrinsics().fx;
  P.sigma = options_.keypoint_sigma_px;
  P.huber = options_.huber_px / options_.keypoint_sigma_px;
  GroundPrior belief = tracked;
  for (const GroundPrior& m : measured)
    belief = fuse_tilt(belief, m.pitch_roll, m.covariance, options_);
  const Vec2 prior = belief.pitch_roll;
  const Mat2 prior_info =
      belief.covariance.isZero()
          ? Mat2(Mat2::Identity() / std::pow(options_.prior_sigma_deg * kDegToRad, 2))
          : Mat2(belief.covariance.inverse());
  if (!prior.allFinite() || !prior_info.allFinite())
    return core::fail("ground fit: the prior is not finite");

  Vec2 g = prior;  // (pitch, roll)
  const Mat3 Rgv0 = R_vehicle_ground(g(0), g(1)).transpose();
  std::vector<FitCone> cones;
  std::vector<Vec2> s;  // each cone's position on the ground, m
  for (std::size_t i = 0; i < observations.size(); ++i) {
    const ConeObservation& obs = observations[i];
    const ConeEstimate& est = estimates[i];
    if (!est.p_cone_in_vehicle.allFinite()) continue;
    FitCone c;
    c.index = static_cast<int>(i);
    const auto model = core::cone_keypoints(obs.cone_class);
    c.shape = &core::cone_geometry(obs.cone_class);
    for (int k = 0; k < core::kNumKeypoints; ++k) {
      const Vec2& p = obs.keypoints[k];
      if (!obs.valid[k] || !p.allFinite()) continue;
      c.model.emplace_back(model[k].x(), model[k].y(), model[k].z());
      const Vec3 ray = camera_.backproject(p);
      c.image.push_back(ray.head<2>() / ray.z());
    }
    if (c.image.size() < 3) continue;
    s.push_back((Rgv0 * est.p_cone_in_vehicle).head<2>());  // start: its own solution
    c.decides = est.p_cone_in_camera.norm() <= options_.max_fit_range_m;
    cones.push_back(std::move(c));
  }
  const int deciding = static_cast<int>(
      std::count_if(cones.begin(), cones.end(), [](const FitCone& c) { return c.decides; }));
  if (deciding < options_.min_cones)
    return core::fail("ground fit: " + std::to_string(deciding) + " usable cones, need " +
                      std::to_string(options_.min_cones));

  Eigen::VectorXd r, rp, rm, w;
  std::vector<Vec3> pts;
  // The robust cost of the cones that decide the plane, plus the prior.
  auto total_cost = [&](const Vec2& gg, const std::vector<Vec2>& ss, double& cost) {
    cost = 0.5 * (gg - prior).dot(prior_info * (gg - prior));
    for (std::size_t i = 0; i < cones.size(); ++i) {
      if (!cones[i].decides) continue;
      if (!residuals(P, cones[i], Vec4(ss[i](0), ss[i](1), gg(0), gg(1)), r, pts)) return false;
      cost += robust_weights(r, P.huber, nullptr);
    }
    return true;
  };
  // Linearises cone i at (s_i, g): fills its normal-equation blocks; the plane's block and
  // gradient go to Hgg, bg.
  auto linearise = [&](std::size_t i, const std::vector<Vec2>& ss, Mat2& Hgg, Vec2& bg) {
    FitCone& c = cones[i];
    const Vec4 q(ss[i](0), ss[i](1), g(0), g(1));
    if (!residuals(P, c, q, r, pts)) return false;
    robust_weights(r, P.huber, &w);
    Eigen::MatrixXd J(r.size(), 4);
    for (int k = 0; k < 4; ++k) {
      const double h = k < 2 ? 1e-6 * std::max(1.0, ss[i].norm()) : 1e-7;
      Vec4 d = Vec4::Zero();
      d(k) = h;
      if (!residuals(P, c, q + d, rp, pts) || !residuals(P, c, q - d, rm, pts)) return false;
      J.col(k) = (rp - rm) / (2 * h);
    }
    const Eigen::MatrixXd WJ = w.asDiagonal() * J;
    const Eigen::Matrix4d H = J.transpose() * WJ;
    const Vec4 b = WJ.transpose() * r;
    c.Hss = H.block<2, 2>(0, 0) + 1e-6 * Mat2::Identity();
    c.Hsg = H.block<2, 2>(0, 2);
    c.bs = b.head<2>();
    Hgg = H.block<2, 2>(2, 2);
    bg = b.tail<2>();
    return true;
  };
  const std::string behind = "ground fit: a cone lies behind the camera";

  // Gauss-Newton on (pitch, roll, x_1, y_1, ..., x_n, y_n) with the cones eliminated by the
  // Schur complement (each cone couples only to itself and the plane), damped by halving.
  Mat2 S = Mat2::Identity();
  auto solve = [&]() -> std::string {
    double cost = 0;
    if (!total_cost(g, s, cost)) return behind;
    for (int it = 0; it < options_.max_iterations; ++it) {
      S = prior_info;
      Vec2 rhs = prior_info * (g - prior);
      for (std::size_t i = 0; i < cones.size(); ++i) {
        if (!cones[i].decides) continue;  // placed on the plane afterwards; does not move it
        Mat2 Hgg;
        Vec2 bg;
        if (!linearise(i, s, Hgg, bg)) return behind;
        const FitCone& c = cones[i];
        const Mat2 Hss_inv = c.Hss.inverse();
        S += Hgg - c.Hsg.transpose() * Hss_inv * c.Hsg;
        rhs += bg - c.Hsg.transpose() * Hss_inv * c.bs;
      }
      const Vec2 dg = -S.ldlt().solve(rhs);
      std::vector<Vec2> ds(cones.size(), Vec2::Zero());
      for (std::size_t i = 0; i < cones.size(); ++i)
        if (cones[i].decides) ds[i] = -cones[i].Hss.ldlt().solve(cones[i].bs + cones[i].Hsg * dg);
      // Halve the step until the robust cost does not grow (IRLS weights change between steps).
      double step = 1.0, new_cost = 0;
      bool accepted = false;
      std::vector<Vec2> s_new(cones.size());
      for (int tries = 0; tries < 8; ++tries, step *= 0.5) {
        for (std::size_t i = 0; i < cones.size(); ++i) s_new[i] = s[i] + step * ds[i];
        if (total_cost(g + step * dg, s_new, new_cost) && std::isfinite(new_cost) &&
            new_cost <= cost + 1e-12) {
          accepted = true;
          break;
        }
      }
      if (!accepted) break;
      g += step * dg;
      s = s_new;
      cost = new_cost;
      if ((step * dg).norm() < 1e-7) break;  // 0.00001 deg
    }
    return "";
  };

  // A cone whose keypoints disagree with any standing cone on this plane (knocked over, on a
  // kerb, a wrong keypoint set) would still pull on it through the Huber loss: after each solve
  // the worst such cone stops deciding the plane, then the plane is solved again. Judged on
  // the best 6 of 7 keypoints, as a single outlier keypoint is the Huber loss's job.
  auto misfit_px = [&](std::size_t i) {
    if (!residuals(P, cones[i], Vec4(s[i](0), s[i](1), g(0), g(1)), r, pts)) return 1e9;
    std::vector<double> e;
    for (int k = 0; k + 1 < r.size(); k += 2) e.push_back(std::hypot(r(k), r(k + 1)));
    std::sort(e.begin(), e.end());
    if (e.size() > 4) e.pop_back();
    double sq = 0;
    for (double v : e) sq += v * v;
    return std::sqrt(sq / e.size()) * P.sigma;
  };
  constexpr int kRounds = 4;
  for (int round = 0; round < kRounds; ++round) {
    if (std::string why = solve(); !why.empty()) return core::fail(why);
    if (round + 1 == kRounds) break;
    int worst = -1;
    double worst_px = options_.cone_misfit_px;
    for (std::size_t i = 0; i < cones.size(); ++i) {
      if (!cones[i].decides) continue;
      const double m = misfit_px(i);
      if (m > worst_px) {
        worst_px = m;
        worst = static_cast<int>(i);
      }
    }
    if (worst < 0) break;
    cones[worst].decides = false;
    if (std::count_if(cones.begin(), cones.end(), [](const FitCone& c) { return c.decides; }) <
        options_.min_cones)
      return core::fail("ground fit: fewer than " + std::to_string(options_.min_cones) +
                        " cones agree on one ground");
  }
  if (!g.allFinite()) return core::fail("ground fit diverged");
  // Before the other cones are placed, as a rejected prior means a fresh fit. The cones' own
  // information is S less the prior's, their own tilt one Gauss-Newton step from the solution
  // without the prior. Each of this frame's measurements is compared with it, then the tracked
  // prior with it and the measurements kept, each through the sum of the covariances; what
  // fails goes and the frame is fitted again without it.
  if (options_.prior_gate_chi2 > 0 && (!tracked.covariance.isZero() || !measured.empty())) {
    const Mat2 H_cones = S - prior_info;
    const Eigen::LDLT<Mat2> ldlt(H_cones);
    if (ldlt.info() == Eigen::Success && ldlt.isPositive()) {
      const Vec2 own = g + ldlt.solve(prior_info * (g - prior));
      const Mat2 C_own = ldlt.solve(Mat2::Identity());
      auto d2 = [](const Vec2& d, const Mat2& C) { return d.dot(C.ldlt().solve(d)); };
      auto contradicts = [&](double v) { return std::isfinite(v) && v > options_.prior_gate_chi2; };
      std::vector<GroundPrior> kept;
      std::vector<std::size_t> kept_index;
      Mat2 H_frame = H_cones;
      Vec2 b_frame = H_cones * own;
      for (std::size_t k = 0; k < measured.size(); ++k) {
        const GroundPrior& m = measured[k];
        if (contradicts(d2(own - m.pitch_roll, C_own + m.covariance))) continue;
        kept.push_back(m);
        kept_index.push_back(k);
        const Mat2 I_m = m.covariance.inverse();
        H_frame += I_m;
        b_frame += I_m * m.pitch_roll;
      }
      const bool drop_tracked = !tracked.covariance.isZero() &&
                                contradicts(d2(H_frame.ldlt().solve(b_frame) - tracked.pitch_roll,
                                               H_frame.inverse() + tracked.covariance));
      if (drop_tracked || kept.size() < measured.size()) {
        auto refit = fit(observations, estimates, drop_tracked ? GroundPrior{} : tracked, kept);
        if (refit.ok()) {
          GroundFit& f = refit.value();
          f.prior_rejected = f.prior_rejected || drop_tracked;
          std::vector<bool> used(measured.size(), false);
          for (std::size_t j = 0; j < kept_index.size() && j < f.measurements_used.size(); ++j)
            used[kept_index[j]] = f.measurements_used[j];
          f.measurements_used = std::move(used);
        }
        return refit;
      }
    }
  }
  // Cones that do not decide the plane are placed on it: Gauss-Newton on their own position.
  for (std::size_t i = 0; i < cones.size(); ++i) {
    if (cones[i].decides) continue;
    for (int it = 0; it < options_.max_iterations; ++it) {
      Mat2 Hgg;
      Vec2 bg;
      if (!linearise(i, s, Hgg, bg)) break;
      const Vec2 ds = -cones[i].Hss.ldlt().solve(cones[i].bs);
      if (!ds.allFinite()) break;
      s[i] += ds;
      if (ds.norm() < 1e-6) break;
    }
  }
  const double tilt_deg = g.norm() / kDegToRad;
  if (tilt_deg > options_.max_tilt_deg)
    return core::fail("ground fit: tilt " + std::to_string(tilt_deg) + " deg, over " +
                      std::to_string(options_.max_tilt_deg));

  // Covariances at the solution (the last linearisation is one damped step away: close enough
  // for an uncertainty). All in whitened units, so the inverses are covariances directly.
  const Mat2 cov_g = S.inverse();
  GroundFit out;
  out.measurements_used.assign(measured.size(), true);
  out.pitch_rad = g(0);
  out.roll_rad = g(1);
  out.covariance = cov_g;
  out.cones = estimates;
  out.on_ground.assign(estimates.size(), false);
  const Mat3 Rvg = R_vehicle_ground(g(0), g(1));
  const Mat3 R_camera_vehicle = P.T_camera_vehicle.linear();
  double sq = 0;
  int nres = 0;
  for (std::size_t i = 0; i < cones.size(); ++i) {
    FitCone& c = cones[i];
    Mat2 Hgg;
    Vec2 bg;
    if (!linearise(i, s, Hgg, bg)) continue;
    const Vec4 q(s[i](0), s[i](1), g(0), g(1));
    if (!residuals(P, c, q, r, pts)) continue;
    if (c.decides) {
      ++out.cones_used;
      sq += r.squaredNorm();
      nres += static_cast<int>(r.size() / 2);
    }
    ConeEstimate& e = out.cones[c.index];
    e.p_cone_in_vehicle = Rvg * Vec3(s[i](0), s[i](1), 0);
    e.p_cone_in_camera = P.T_camera_vehicle * e.p_cone_in_vehicle;
    e.reprojection_error_px = std::sqrt(r.squaredNorm() / (r.size() / 2)) * P.sigma;
    e.below_ground = false;
    // Position covariance from the cone's own block and the plane's uncertainty.
    const Mat2 Hss_inv = c.Hss.inverse();
    const Mat2 cov_sg = -Hss_inv * c.Hsg * cov_g;
    const Mat2 cov_ss = Hss_inv + Hss_inv * c.Hsg * cov_g * c.Hsg.transpose() * Hss_inv;
    Eigen::Matrix4d cov = Eigen::Matrix4d::Zero();
    cov.block<2, 2>(0, 0) = cov_ss;
    cov.block<2, 2>(0, 2) = cov_sg;
    cov.block<2, 2>(2, 0) = cov_sg.transpose();
    cov.block<2, 2>(2, 2) = cov_g;
    Eigen::Matrix<double, 3, 4> Jp;
    Jp.leftCols<2>() = Rvg.leftCols<2>();
    for (int k = 0; k < 2; ++k) {
      const double h = 1e-7;
      Vec2 d = Vec2::Zero();
      d(k) = h;
      const Vec3 plus = R_vehicle_ground(g(0) + d(0), g(1) + d(1)) * Vec3(s[i](0), s[i](1), 0);
      const Vec3 minus = R_vehicle_ground(g(0) - d(0), g(1) - d(1)) * Vec3(s[i](0), s[i](1), 0);
      Jp.col(2 + k) = (plus - minus) / (2 * h);
    }
    e.covariance_vehicle = Jp * cov * Jp.transpose();
    e.covariance_camera = R_camera_vehicle * e.covariance_vehicle * R_camera_vehicle.transpose();
    out.on_ground[c.index] = true;
  }
  out.rms_px = nres > 0 ? std::sqrt(sq / nres) * P.sigma : 0.0;
  return out;
}

GroundTracker::GroundTracker(GroundFitOptions options) : options_(options) {
  const std::string why = options_.validate();
  if (!why.empty()) throw std::invalid_argument("ground fit options: " + why);
}

GroundPrior fuse_tilt(const GroundPrior& prior, const Vec2& pitch_roll, const Mat2& covariance,
                      const GroundFitOptions& options) {
  const Eigen::LDLT<Mat2> m(covariance);
  if (!pitch_roll.allFinite() || !covariance.allFinite() || m.info() != Eigen::Success ||
      !m.isPositive() || !(covariance.determinant() > 0))
    return prior;
  const Mat2 prior_cov =
      prior.covariance.isZero()
          ? Mat2(Mat2::Identity() * std::pow(options.prior_sigma_deg * kDegToRad, 2))
          : prior.covariance;
  const Mat2 info_prior = prior_cov.inverse(), info_meas = covariance.inverse();
  GroundPrior out;
  out.covariance = (info_prior + info_meas).inverse();
  out.pitch_roll = out.covariance * (info_prior * prior.pitch_roll + info_meas * pitch_roll);
  return out;
}

GroundTracker::State GroundTracker::predict(core::TimeNs stamp_ns) const {
  const double dt = static_cast<double>(stamp_ns - last_->stamp_ns) / core::kNsPerSecond;
  const double walk = std::pow(options_.tilt_walk_deg_per_sqrt_s * kDegToRad, 2);
  const double rate_walk = std::pow(options_.tilt_rate_walk_deg_per_s_per_sqrt_s * kDegToRad, 2);
  Eigen::Matrix4d F = Eigen::Matrix4d::Identity();
  F.topRightCorner<2, 2>() = dt * Mat2::Identity();
  // The angle's own random walk plus a random walk of its rate, integrated over dt.
  Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
  Q.topLeftCorner<2, 2>() = (walk * dt + rate_walk * dt * dt * dt / 3) * Mat2::Identity();
  Q.topRightCorner<2, 2>() = rate_walk * dt * dt / 2 * Mat2::Identity();
  Q.bottomLeftCorner<2, 2>() = Q.topRightCorner<2, 2>();
  Q.bottomRightCorner<2, 2>() = rate_walk * dt * Mat2::Identity();
  State s;
  s.x = F * last_->x;
  s.P = F * last_->P * F.transpose() + Q;
  s.stamp_ns = stamp_ns;
  return s;
}

GroundPrior GroundTracker::prior(core::TimeNs stamp_ns) const {
  const double static_var = std::pow(options_.prior_sigma_deg * kDegToRad, 2);
  GroundPrior p;
  p.covariance = static_var * Mat2::Identity();
  if (!last_ || stamp_ns < last_->stamp_ns) return p;
  const State s = predict(stamp_ns);
  const Mat2 cov = s.P.topLeftCorner<2, 2>();
  if (cov.trace() >= 2 * static_var) return p;  // the old fit says no more than the static prior
  p.pitch_roll = s.x.head<2>();
  p.covariance = cov;
  return p;
}

void GroundTracker::restart(const GroundFit& fit, core::TimeNs stamp_ns) {
  State s;
  s.x.head<2>() = Vec2(fit.pitch_rad, fit.roll_rad);
  s.P.topLeftCorner<2, 2>() = fit.covariance;
  if (options_.tilt_rate_walk_deg_per_s_per_sqrt_s > 0)
    s.P.bottomRightCorner<2, 2>() =
        std::pow(options_.tilt_rate_sigma_deg_per_s * kDegToRad, 2) * Mat2::Identity();
  s.stamp_ns = stamp_ns;
  last_ = s;
}

void GroundTracker::update(const GroundFit& fit, core::TimeNs stamp_ns) {
  if (last_ && stamp_ns < last_->stamp_ns) reset();
  const bool carries_rate = options_.tilt_rate_walk_deg_per_s_per_sqrt_s > 0;
  if (!carries_rate || !last_ || fit.prior_rejected) return restart(fit, stamp_ns);
  // The fit is the product of the prior this tracker gave and the frame's own information (its
  // cones and stereo measurements); that information alone is what updates the rate.
  const State pred = predict(stamp_ns);
  const Mat2 prior_cov = pred.P.topLeftCorner<2, 2>();
  // prior() gave the static prior then: the fit did not start from this state.
  if (prior_cov.trace() >= 2 * std::pow(options_.prior_sigma_deg * kDegToRad, 2))
    return restart(fit, stamp_ns);
  const Eigen::LDLT<Mat2> post(fit.covariance);
  if (post.info() != Eigen::Success || !post.isPositive()) return restart(fit, stamp_ns);
  const Mat2 info_post = fit.covariance.inverse(), info_prior = prior_cov.inverse();
  Mat2 info_frame = info_post - info_prior;
  info_frame = 0.5 * (info_frame + info_frame.transpose()).eval();
  const Eigen::SelfAdjointEigenSolver<Mat2> eig(info_frame);
  if (eig.info() != Eigen::Success || !(eig.eigenvalues().minCoeff() > 0))
    return restart(fit, stamp_ns);  // the fit says nothing beyond its prior: nothing to learn
  const Mat2 R = info_frame.inverse();
  const Vec2 z =
      R * (info_post * Vec2(fit.pitch_rad, fit.roll_rad) - info_prior * pred.x.head<2>());
  // Kalman update with the frame's tilt z (covariance R) observing the state's first two.
  const Eigen::Matrix<double, 4, 2> PHt = pred.P.leftCols<2>();
  const Mat2 S = prior_cov + R;
  const Eigen::Matrix<double, 4, 2> K = PHt * S.inverse();
  State s = pred;
  s.x = pred.x + K * (z - pred.x.head<2>());
  s.P = pred.P - K * PHt.transpose();
  s.P = 0.5 * (s.P + s.P.transpose()).eval();
  last_ = s;
}

}  // namespace conesight::mono
