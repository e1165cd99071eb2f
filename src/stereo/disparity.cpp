#include "conesight/stereo/disparity.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "conesight/core/result.h"

namespace conesight::stereo {

std::string DisparityOptions::validate() const {
  if (block_size < 1 || block_size % 2 == 0) return "block_size: must be odd and >= 1";
  if (num_disparities <= 0 || num_disparities % 16 != 0)
    return "num_disparities: must be a positive multiple of 16";
  if (uniqueness_ratio < 0 || uniqueness_ratio > 100) return "uniqueness_ratio: must be 0..100";
  if (speckle_window < 0) return "speckle_window: must not be negative";
  if (speckle_range < 0) return "speckle_range: must not be negative";
  if (pre_filter_cap < 1 || pre_filter_cap > 63) return "pre_filter_cap: must be 1..63";
  return "";
}

StereoRectifier::StereoRectifier(const core::Rig& rig) {
  if (rig.stereo.left.empty())
    throw core::ConfigError(rig.name, "stereo", "the rig has no stereo pair");
  const core::CameraConfig& l = rig.camera(rig.stereo.left);
  const core::CameraConfig& r = rig.camera(rig.stereo.right);
  const core::CameraModel lm = l.model(), rm = r.model();
  const core::Transform T_right_left = r.T_vehicle_camera.inverse() * l.T_vehicle_camera;
  baseline_ = T_right_left.translation().norm();
  const auto& kl = lm.intrinsics();
  const auto& kr = rm.intrinsics();
  const bool same_intrinsics = kl.fx == kr.fx && kl.fy == kr.fy && kl.cx == kr.cx &&
                               kl.cy == kr.cy && kl.width == kr.width && kl.height == kr.height;
  const Eigen::Vector3d t = T_right_left.translation();
  identity_ = same_intrinsics && !lm.has_distortion() && !rm.has_distortion() &&
              T_right_left.linear().isApprox(core::Mat3::Identity(), 1e-12) &&
              std::abs(t.y()) < 1e-9 && std::abs(t.z()) < 1e-9 && t.x() < 0;
  if (identity_) {
    rectified_ = lm;
    T_vehicle_rectified_ = l.T_vehicle_camera;
    return;
  }
  auto K = [](const core::CameraIntrinsics& k) -> cv::Mat {
    return (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  };
  auto D = [](const core::CameraIntrinsics& k) {
    return cv::Mat(std::vector<double>(k.distortion.begin(), k.distortion.end())).clone();
  };
  cv::Mat R, T, R1, R2, P1, P2, Q;
  cv::eigen2cv(core::Mat3(T_right_left.linear()), R);
  cv::eigen2cv(t, T);
  const cv::Size size(kl.width, kl.height);
  cv::stereoRectify(K(kl), D(kl), K(kr), D(kr), size, R, T, R1, R2, P1, P2, Q,
                    cv::CALIB_ZERO_DISPARITY, 0, size);
  cv::initUndistortRectifyMap(K(kl), D(kl), R1, P1, size, CV_32FC1, map_lx_, map_ly_);
  cv::initUndistortRectifyMap(K(kr), D(kr), R2, P2, size, CV_32FC1, map_rx_, map_ry_);
  core::CameraIntrinsics kk;
  kk.width = kl.width;
  kk.height = kl.height;
  kk.fx = P1.at<double>(0, 0);
  kk.fy = P1.at<double>(1, 1);
  kk.cx = P1.at<double>(0, 2);
  kk.cy = P1.at<double>(1, 2);
  rectified_ = core::CameraModel(kk);
  core::Mat3 R1e;
  cv::cv2eigen(R1, R1e);
  core::Transform T_left_rect = core::Transform::Identity();
  T_left_rect.linear() = R1e.transpose();
  T_vehicle_rectified_ = l.T_vehicle_camera * T_left_rect;
}

void StereoRectifier::rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat& left_out,
                              cv::Mat& right_out) const {
  if (identity_) {
    left_out = left;
    right_out = right;
    return;
  }
  cv::remap(left, left_out, map_lx_, map_ly_, cv::INTER_LINEAR);
  cv::remap(right, right_out, map_rx_, map_ry_, cv::INTER_LINEAR);
}

struct DisparityEstimator::Impl {
  DisparityOptions options;
  cv::Ptr<cv::StereoSGBM> matcher;
};

DisparityEstimator::DisparityEstimator(const DisparityOptions& options)
    : impl_(std::make_unique<Impl>()) {
  const std::string why = options.validate();
  if (!why.empty()) throw std::invalid_argument("disparity options: " + why);
  impl_->options = options;
  const int bs = options.block_size;
  int mode = cv::StereoSGBM::MODE_SGBM_3WAY;
  if (options.mode == DisparityOptions::Mode::kSgbm) mode = cv::StereoSGBM::MODE_SGBM;
  if (options.mode == DisparityOptions::Mode::kHh) mode = cv::StereoSGBM::MODE_HH;
  // The usual smoothness penalties for one grey channel: P1 = 8 bs^2, P2 = 32 bs^2.
  impl_->matcher = cv::StereoSGBM::create(options.min_disparity, options.num_disparities, bs,
                                          8 * bs * bs, 32 * bs * bs, options.disp12_max_diff,
                                          options.pre_filter_cap, options.uniqueness_ratio,
                                          options.speckle_window, options.speckle_range, mode);
}

DisparityEstimator::~DisparityEstimator() = default;

core::Result<cv::Mat> DisparityEstimator::compute(const cv::Mat& left, const cv::Mat& right) const {
  if (left.empty() || right.empty()) return core::fail("stereo image is empty");
  if (left.size() != right.size() || left.type() != right.type())
    return core::fail("stereo images differ in size or type");
  if (left.depth() != CV_8U || (left.channels() != 1 && left.channels() != 3))
    return core::fail("stereo images must be 8-bit grey or BGR");
  cv::Mat gl, gr;
  if (left.channels() == 3) {
    cv::cvtColor(left, gl, cv::COLOR_BGR2GRAY);
    cv::cvtColor(right, gr, cv::COLOR_BGR2GRAY);
  } else {
    gl = left;
    gr = right;
  }
  // SGBM leaves the left num_disparities columns without a result; padding both images on
  // the left lets it match the far (small-disparity) cones there, whose partners are inside
  // the right image. The padding is cut off again.
  const int pad = impl_->options.min_disparity + impl_->options.num_disparities;
  cv::Mat pl, pr;
  cv::copyMakeBorder(gl, pl, 0, 0, pad, 0, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::copyMakeBorder(gr, pr, 0, 0, pad, 0, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat fixed;
  impl_->matcher->compute(pl, pr, fixed);
  cv::Mat disparity;
  fixed(cv::Rect(pad, 0, gl.cols, gl.rows)).convertTo(disparity, CV_32F, 1.0 / 16.0);
  // Disparities that would reach into the padding are not real matches.
  for (int v = 0; v < disparity.rows; ++v) {
    float* d = disparity.ptr<float>(v);
    for (int u = 0; u < disparity.cols; ++u)
      if (d[u] > u) d[u] = static_cast<float>(impl_->options.min_disparity - 1);
  }
  return disparity;
}

}  // namespace conesight::stereo
