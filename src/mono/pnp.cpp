#include "conesight/mono/pnp.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "upright_model.h"

namespace conesight::mono {
namespace {

using core::Mat3;
using core::Vec2;
using core::Vec3;

constexpr double kRadToDeg = 180.0 / M_PI;

struct Pose {
  cv::Mat rvec, tvec;  // CV_64F 3x1, model -> camera
  double rms_px = 0;
};

int solver_flag(PnpSolver s) {
  switch (s) {
    case PnpSolver::kIppe:
      return cv::SOLVEPNP_IPPE;
    case PnpSolver::kSqpnp:
      return cv::SOLVEPNP_SQPNP;
    case PnpSolver::kIterative:
      return cv::SOLVEPNP_ITERATIVE;
  }
  return cv::SOLVEPNP_IPPE;
}

using detail::upright_points;

struct UprightFit {
  Vec3 t = Vec3::Zero();
  double rms_px = 0;
  Eigen::MatrixXd J;  // 2N x 3, pixels per metre
};

// Gauss-Newton on the 3 coordinates of the base centre (normalised image coordinates, residuals
// scaled to pixels by fx). Converges in a few iterations from the free PnP's position.
std::optional<UprightFit> fit_upright(const std::vector<cv::Point3d>& model,
                                      const core::ConeGeometry* shape,
                                      const std::vector<cv::Point2d>& image, const Vec3& up_c,
                                      Vec3 t, double fx) {
  const int n = static_cast<int>(model.size());
  std::vector<Vec3> pts;
  auto residuals = [&](const Vec3& tt, Eigen::VectorXd& r) {
    upright_points(model, tt, up_c, pts, shape);
    r.resize(2 * n);
    for (int i = 0; i < n; ++i) {
      if (pts[i].z() < 1e-3) return false;
      r(2 * i) = (pts[i].x() / pts[i].z() - image[i].x) * fx;
      r(2 * i + 1) = (pts[i].y() / pts[i].z() - image[i].y) * fx;
    }
    return true;
  };
  Eigen::VectorXd r, rp, rm;
  Eigen::MatrixXd J(2 * n, 3);
  for (int it = 0; it < 15; ++it) {
    if (!residuals(t, r)) return std::nullopt;
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-6 * std::max(1.0, t.norm());
      Vec3 d = Vec3::Zero();
      d(k) = h;
      if (!residuals(t + d, rp) || !residuals(t - d, rm)) return std::nullopt;
      J.col(k) = (rp - rm) / (2 * h);
    }
    const Vec3 step = (J.transpose() * J).ldlt().solve(-J.transpose() * r);
    if (!step.allFinite()) return std::nullopt;
    t += step;
    if (step.norm() < 1e-7 * std::max(1.0, t.norm())) break;  // 1 µm at 10 m
  }
  if (!residuals(t, r) || t.z() <= 0.05) return std::nullopt;
  UprightFit fit;
  fit.t = t;
  fit.rms_px = std::sqrt(r.squaredNorm() / n);
  fit.J = J;
  return fit;
}

// A first position of a standing cone from its keypoints alone: the distance from the ratio of
// the model's and the image's spread (normalised coordinates), along the ray through the
// keypoints' centroid, moved down from the model's centroid height to its base.
Vec3 scale_init(const std::vector<cv::Point3d>& model, const std::vector<cv::Point2d>& image,
                const Vec3& up_c) {
  const std::size_t n = model.size();
  cv::Point2d ci(0, 0);
  double zc = 0, xc = 0;
  for (std::size_t i = 0; i < n; ++i) {
    ci += image[i];
    zc += model[i].z;
    xc += model[i].x;
  }
  ci *= 1.0 / n;
  zc /= n;
  xc /= n;
  double spread_model = 0, spread_image = 0;
  for (std::size_t i = 0; i < n; ++i) {
    spread_model += std::hypot(model[i].x - xc, model[i].z - zc);
    spread_image += std::hypot(image[i].x - ci.x, image[i].y - ci.y);
  }
  const double distance = spread_image > 1e-12 ? spread_model / spread_image : 10.0;
  return Vec3(ci.x, ci.y, 1.0).normalized() * distance - up_c * zc;
}

// The paper's retry: one keypoint is often a gross outlier. When the fit of all points is
// missing or worse than `threshold_px`, fit each leave-one-out subset and keep the one that
// explains its points best. `fit(object, image)` returns std::optional<T> with `rms_px`.
// Sets `dropped` to the index (into the inputs) of the point left out, or leaves it.
template <typename Fit>
auto fit_with_retry(const std::vector<cv::Point3d>& object, const std::vector<cv::Point2d>& image,
                    double threshold_px, const Fit& fit, int& dropped) {
  auto best = fit(object, image);
  if ((best && best->rms_px <= threshold_px) || object.size() < 5) return best;
  for (std::size_t leave = 0; leave < object.size(); ++leave) {
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    for (std::size_t i = 0; i < object.size(); ++i) {
      if (i == leave) continue;
      obj.push_back(object[i]);
      img.push_back(image[i]);
    }
    auto candidate = fit(obj, img);
    if (candidate && (!best || candidate->rms_px < best->rms_px)) {
      best = candidate;
      dropped = static_cast<int>(leave);
    }
  }
  return best;
}

}  // namespace

std::string PnpOptions::validate() const {
  if (!(retry_threshold_px > 0)) return "retry_threshold_px: must be positive";
  if (!(keypoint_sigma_px > 0)) return "keypoint_sigma_px: must be positive";
  if (!(max_tilt_deg > 0 && max_tilt_deg <= 180)) return "max_tilt_deg: must be in (0, 180]";
  if (ground_tolerance_m < 0) return "ground_tolerance_m: must not be negative";
  if (!(max_range_m > 0)) return "max_range_m: must be positive";
  return "";
}

PnpLocalizer::PnpLocalizer(core::CameraModel camera, core::Transform T_vehicle_camera,
                           PnpOptions options)
    : camera_(std::move(camera)), T_vehicle_camera_(T_vehicle_camera), options_(options) {
  const std::string why = options_.validate();
  if (!why.empty()) throw std::invalid_argument("PnP options: " + why);
}

core::Result<ConeEstimate> PnpLocalizer::localize(const ConeObservation& obs) const {
  const auto model = core::cone_keypoints(obs.cone_class);
  const double fx = camera_.intrinsics().fx;
  // Points are undistorted to normalised coordinates once, so that PnP runs on an ideal
  // pinhole (K = I) and any lens model works the same.
  std::vector<int> used;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  const double margin = 0.5 * std::max(camera_.width(), camera_.height());
  for (int i = 0; i < core::kNumKeypoints; ++i) {
    if (!obs.valid[i]) continue;
    const Vec2& p = obs.keypoints[i];
    if (!std::isfinite(p.x()) || !std::isfinite(p.y()))
      return core::fail("keypoint " + std::string(core::keypoint_name(i)) + " is not finite");
    if (!camera_.in_image(p, margin))
      return core::fail("keypoint " + std::string(core::keypoint_name(i)) +
                        " lies far outside the image");
    const Vec2 xn =
        camera_.undistort_normalized({(p.x() - camera_.intrinsics().cx) / fx,
                                      (p.y() - camera_.intrinsics().cy) / camera_.intrinsics().fy});
    used.push_back(i);
    object.emplace_back(model[i].x(), model[i].y(), model[i].z());
    image.emplace_back(xn.x(), xn.y());
  }
  if (used.size() < 4)
    return core::fail("PnP needs at least 4 valid keypoints (got " + std::to_string(used.size()) +
                      ")");

  const cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
  const Mat3 R_vehicle_camera = T_vehicle_camera_.linear();

  auto tilt_of = [&](const cv::Mat& rvec) {
    cv::Mat Rcv;
    cv::Rodrigues(rvec, Rcv);
    Mat3 R;
    cv::cv2eigen(Rcv, R);
    const Vec3 axis = R_vehicle_camera * R * Vec3::UnitZ();
    return std::acos(std::clamp(axis.z(), -1.0, 1.0)) * kRadToDeg;
  };
  auto rms_of = [&](const std::vector<cv::Point3d>& obj, const std::vector<cv::Point2d>& img,
                    const cv::Mat& rvec, const cv::Mat& tvec) {
    std::vector<cv::Point2d> proj;
    cv::projectPoints(obj, rvec, tvec, K, cv::noArray(), proj);
    double s = 0;
    for (std::size_t i = 0; i < img.size(); ++i) {
      const cv::Point2d d = proj[i] - img[i];
      s += d.dot(d);
    }
    return std::sqrt(s / img.size()) * fx;
  };

  // Solves one subset; among the solver's candidates (IPPE returns both planar solutions) the
  // world decides near-ties: cones stand upright, so a much more upright pose wins when its
  // error is close.
  auto solve_with = [&](const std::vector<cv::Point3d>& obj, const std::vector<cv::Point2d>& img,
                        bool refine) -> std::optional<Pose> {
    // IPPE can return NaN on exact, symmetric input; fall back to the other solvers so that a
    // degenerate case of one method is not a failure.
    std::vector<cv::Mat> rvecs, tvecs;
    std::vector<PnpSolver> order = {options_.solver};
    for (PnpSolver alt : {PnpSolver::kIppe, PnpSolver::kSqpnp, PnpSolver::kIterative})
      if (alt != options_.solver) order.push_back(alt);
    for (PnpSolver solver : order) {
      rvecs.clear();
      tvecs.clear();
      try {
        cv::solvePnPGeneric(obj, img, K, cv::noArray(), rvecs, tvecs, false,
                            static_cast<cv::SolvePnPMethod>(solver_flag(solver)));
      } catch (const cv::Exception&) {
        continue;
      }
      const bool finite = std::any_of(rvecs.begin(), rvecs.end(),
                                      [&](const cv::Mat& r) { return cv::checkRange(r); });
      if (finite) break;
    }
    std::optional<Pose> best;
    double best_tilt = 0;
    for (std::size_t k = 0; k < rvecs.size(); ++k) {
      if (!cv::checkRange(rvecs[k]) || !cv::checkRange(tvecs[k])) continue;
      Pose p{rvecs[k].clone(), tvecs[k].clone(), 0};
      p.rms_px = rms_of(obj, img, p.rvec, p.tvec);
      if (refine && p.rms_px > 1e-6) {
        // LM can return NaN on (near) perfect data; keep the solver's pose unless LM improves.
        Pose r{p.rvec.clone(), p.tvec.clone(), 0};
        try {
          cv::solvePnPRefineLM(obj, img, K, cv::noArray(), r.rvec, r.tvec);
          r.rms_px = rms_of(obj, img, r.rvec, r.tvec);
          if (cv::checkRange(r.rvec) && cv::checkRange(r.tvec) && r.rms_px < p.rms_px) p = r;
        } catch (const cv::Exception&) {
        }
      }
      if (!(p.tvec.at<double>(2) > 0.05) || !std::isfinite(p.rms_px)) continue;  // behind camera
      const double tilt = tilt_of(p.rvec);
      if (!best) {
        best = p;
        best_tilt = tilt;
        continue;
      }
      const bool clearly_better = p.rms_px < 0.5 * best->rms_px - 0.25;
      const bool close_and_upright = p.rms_px < 2.0 * best->rms_px + 0.5 && tilt < best_tilt - 10;
      const bool worse_upright = best->rms_px < 2.0 * p.rms_px + 0.5 && best_tilt < tilt - 10;
      if (clearly_better || (close_and_upright) || (!worse_upright && p.rms_px < best->rms_px)) {
        best = p;
        best_tilt = tilt;
      }
    }
    return best;
  };

  auto solve = [&](const std::vector<cv::Point3d>& obj, const std::vector<cv::Point2d>& img) {
    return solve_with(obj, img, options_.refine);
  };
  ConeEstimate est;
  const double sigma2 = options_.keypoint_sigma_px * options_.keypoint_sigma_px;
  auto set_tilt = [&](const Pose& p) {
    est.tilt_deg = tilt_of(p.rvec);
    est.tilted = est.tilt_deg > options_.max_tilt_deg;
  };

  std::optional<UprightFit> upright;
  if (options_.assume_upright) {
    // Start from the scale of the cone: its keypoints span a known height, so the distance
    // follows from their spread in the image; this needs no 6-DoF solve.
    const Vec3 up_c = R_vehicle_camera.transpose() * Vec3::UnitZ();
    const Vec3 t0 = scale_init(object, image, up_c);
    const core::ConeGeometry* shape =
        options_.silhouette_model ? &core::cone_geometry(obs.cone_class) : nullptr;
    int upright_at = -1;
    upright = fit_with_retry(
        object, image, options_.retry_threshold_px,
        [&](const auto& obj, const auto& img) {
          return fit_upright(obj, shape, img, up_c, t0, fx);
        },
        upright_at);
    const int upright_dropped = upright_at >= 0 ? used[upright_at] : -1;
    if (upright) {
      est.upright_model = true;
      est.p_cone_in_camera = upright->t;
      est.reprojection_error_px = upright->rms_px;
      est.dropped_keypoint = upright_dropped;
      est.keypoints_used = static_cast<int>(used.size()) - (upright_dropped >= 0 ? 1 : 0);
      const Mat3 info = upright->J.transpose() * upright->J;
      est.covariance_camera = sigma2 * info.completeOrthogonalDecomposition().pseudoInverse();
      // The free solve only judges plausibility (tilt), on the points the upright fit kept.
      std::vector<cv::Point3d> obj;
      std::vector<cv::Point2d> img;
      for (std::size_t i = 0; i < used.size(); ++i) {
        if (static_cast<int>(i) == upright_at) continue;
        obj.push_back(object[i]);
        img.push_back(image[i]);
      }
      if (const auto free_pose = solve_with(obj, img, false)) set_tilt(*free_pose);
    }
  }
  int dropped_at = -1;
  std::optional<Pose> pose;
  if (!upright) {
    pose = fit_with_retry(object, image, options_.retry_threshold_px, solve, dropped_at);
    if (!pose) return core::fail("PnP found no pose in front of the camera");
    set_tilt(*pose);
  }
  const int dropped = dropped_at >= 0 ? used[dropped_at] : -1;
  if (!upright) {
    // Covariance from the Jacobian of the reprojection (pixels) at the free solution.
    std::vector<cv::Point3d> obj_used;
    for (std::size_t i = 0; i < used.size(); ++i)
      if (used[i] != dropped) obj_used.push_back(object[i]);
    std::vector<cv::Point2d> proj;
    cv::Mat J;
    cv::projectPoints(obj_used, pose->rvec, pose->tvec, K, cv::noArray(), proj, J);
    Eigen::MatrixXd Je;
    cv::cv2eigen(J.colRange(0, 6), Je);
    Je *= fx;
    const Eigen::Matrix<double, 6, 6> info = Je.transpose() * Je;
    const Eigen::Matrix<double, 6, 6> cov6 =
        sigma2 * info.completeOrthogonalDecomposition().pseudoInverse();
    est.p_cone_in_camera =
        Vec3(pose->tvec.at<double>(0), pose->tvec.at<double>(1), pose->tvec.at<double>(2));
    est.covariance_camera = cov6.block<3, 3>(3, 3);
    est.reprojection_error_px = pose->rms_px;
    est.dropped_keypoint = dropped;
    est.keypoints_used = static_cast<int>(obj_used.size());
  }
  if (const double range = est.p_cone_in_camera.norm();
      !std::isfinite(range) || range > options_.max_range_m) {
    std::ostringstream why;
    why << "PnP's solution lies " << std::setprecision(3) << range << " m away, beyond max_range_m "
        << options_.max_range_m << ": the keypoints fit no standing cone";
    return core::fail(why.str());
  }
  est.p_cone_in_vehicle = T_vehicle_camera_ * est.p_cone_in_camera;
  est.covariance_vehicle = R_vehicle_camera * est.covariance_camera * R_vehicle_camera.transpose();
  est.below_ground = est.p_cone_in_vehicle.z() < -options_.ground_tolerance_m;
  return est;
}

}  // namespace conesight::mono
