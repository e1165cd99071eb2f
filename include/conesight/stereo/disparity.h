#pragma once
/// @file
/// Stereo rectification from the rig and dense disparity with OpenCV's semi-global matcher
/// (paper V-D; the paper computed SGM on an FPGA).

#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "conesight/core/result.h"
#include "conesight/core/rig.h"

namespace conesight::stereo {

/// Semi-global matching settings. Defaults chosen by measurement on rendered frames of the
/// synthetic world (docs/localization.md, "Stereo"): on cone pixels the median disparity error
/// falls from 0.35 px (block 3) to 0.21 px (block 9); full SGBM is 5% more accurate than SGBM_3WAY
/// but 1.3-1.6x slower; the uniqueness ratio barely matters.
struct DisparityOptions {
  /// OpenCV's MODE_SGBM, MODE_SGBM_3WAY, MODE_HH; `stereo.disparity.mode`: sgbm, sgbm_3way, hh.
  enum class Mode { kSgbm, kSgbm3Way, kHh };
  /// 3-way: 1.3-1.6x faster than full SGBM for 5% less accuracy (see above).
  Mode mode = Mode::kSgbm3Way;
  int block_size = 9;         ///< odd, >= 1
  int min_disparity = 0;      ///< px
  int num_disparities = 128;  ///< > 0, multiple of 16; max disparity = min + num - 1
  int uniqueness_ratio = 5;   ///< percent margin of the best cost over the second
  int speckle_window = 100;   ///< px, 0 = off
  int speckle_range = 2;      ///< disparity levels (x16 internally)
  int disp12_max_diff = 1;    ///< left-right consistency, px (-1 = off)
  /// Clip of OpenCV's x-derivative prefilter (preFilterCap), 1..63.
  int pre_filter_cap = 31;

  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// Rectifies the rig's stereo pair. For a rig whose cameras are already parallel and
/// undistorted with equal intrinsics (the simulator's), rectification is the identity and is
/// skipped.
class StereoRectifier {
 public:
  /// Throws core::ConfigError when the rig has no stereo pair.
  explicit StereoRectifier(const core::Rig& rig);

  /// The rectified left camera (no distortion): the frame disparity is measured in.
  const core::CameraModel& rectified_camera() const { return rectified_; }
  /// Vehicle from rectified left optical frame.
  const core::Transform& T_vehicle_rectified() const { return T_vehicle_rectified_; }
  /// Distance between the two cameras' optical centres, m (from the rig's T_vehicle_camera).
  double baseline_m() const { return baseline_; }
  /// True when rectification is skipped: rectify() hands the images back unchanged.
  bool is_identity() const { return identity_; }

  /// Rectifies a pair of images of the rig's stereo cameras (sizes must match the rig).
  void rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat& left_out,
               cv::Mat& right_out) const;

 private:
  core::CameraModel rectified_;
  core::Transform T_vehicle_rectified_ = core::Transform::Identity();
  double baseline_ = 0;
  bool identity_ = false;
  cv::Mat map_lx_, map_ly_, map_rx_, map_ry_;
};

/// Dense disparity of a rectified pair. Not thread-safe (the matcher keeps buffers).
class DisparityEstimator {
 public:
  /// Throws std::invalid_argument when options.validate() is not empty.
  explicit DisparityEstimator(const DisparityOptions& options = {});
  /// Defined in the .cpp, where Impl (the OpenCV matcher) is complete.
  ~DisparityEstimator();

  /// Disparity in pixels of the left image (CV_32FC1); invalid pixels are < min_disparity
  /// (OpenCV marks them with min_disparity - 1). Inputs: 8-bit, grey or BGR, same size; fails
  /// with a message otherwise.
  core::Result<cv::Mat> compute(const cv::Mat& left, const cv::Mat& right) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace conesight::stereo
