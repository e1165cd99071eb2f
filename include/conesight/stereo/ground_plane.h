#pragma once
/// @file
/// The ground's tilt against the vehicle (body pitch and roll) from the stereo disparity of the
/// road in front of the car.
///
/// Why: the mono ground fit (`mono::GroundFitter`) gets the body's pitch from the frame's cones
/// alone, about 0.3 degrees with 1 px keypoint noise and ~12 cones, and 0.3 degrees moves a
/// cone's foot by 5 cm at 9 m. The stereo pair sees thousands of ground pixels: a pixel's height
/// error from a disparity error sigma_d is h Z sigma_d / (f B) at range Z, so the pitch it gives,
/// that divided by Z, is h sigma_d / (f B) whatever the range (0.1 degrees for 0.2 px on the
/// paper's rig: h 1.15 m, f 1333 px, B 0.1 m), and many pixels pin it much further. Their errors
/// are correlated (SGM's block and paths), so the covariance has a floor measured on the
/// simulator's recordings (docs/localization.md).

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/core/camera_model.h"
#include "conesight/core/geometry.h"
#include "conesight/core/labels.h"
#include "conesight/core/result.h"

namespace conesight::stereo {

/// Options of GroundPlaneEstimator; most mirror the pipeline YAML's `stereo.ground.*`.
struct GroundPlaneOptions {
  /// Only ground points this far ahead of the vehicle origin decide the plane, m: nearer the
  /// stereo pair sees no ground (the paper's rig: from ~5.5 m), farther the disparity of a few
  /// pixels says little and the ground need not be flat.
  double min_range_m = 4.0;
  double max_range_m = 20.0;  ///< farther ground points (vehicle x, m) are left out
  int stride_px = 2;  ///< every stride-th pixel in each direction (neighbours are correlated)
  /// Disparity noise of ground pixels, px: weights and the formal covariance.
  double disparity_sigma_px = 0.3;
  /// Points farther from the plane than this many of their own sigmas (plus `gate_floor_m`)
  /// are left out: the bottoms of cones, kerbs, objects on the ground, mismatches.
  double gate_sigma = 3.0;
  double gate_floor_m = 0.03;  ///< m, added to every point's gate (see gate_sigma)
  /// Tilts beyond this from the calibrated ground are rejected (not one flat ground), degrees;
  /// it also bounds the first pass (points up to this slope from z = 0 count as ground).
  double max_tilt_deg = 5.0;
  int min_points = 300;  ///< fewer ground points than this: no estimate
  /// Added to the formal standard deviations of pitch and roll (in quadrature), degrees:
  /// neighbouring pixels' errors are correlated, so the formal covariance of thousands of
  /// points is too small by far. SGM's plane alone: its drift on weak texture put the tilt off
  /// by up to 1.3 degrees in pitch and 1.5 in roll on rendered frames (seeds 2, 5, 77); after
  /// the direct fit (`refine_photometric`) the rms error was 0.02-0.04 degrees in pitch and
  /// 0.1-0.35 in roll on seven recordings (docs/localization.md).
  double disparity_sigma_floor_deg = 1.0;
  /// The floor of the pitch, degrees, when the direct fit was kept (`refined`); replaces
  /// disparity_sigma_floor_deg then.
  double refined_pitch_floor_deg = 0.05;
  double refined_roll_floor_deg = 0.2;  ///< the same for the roll, degrees
  int max_iterations = 8;               ///< Gauss-Newton steps of the disparity plane, >= 1
  /// Two-point plane hypotheses tried for the start (RANSAC, deterministic).
  int ransac_trials = 200;
  /// With the images given, refine the plane by matching the ground's pixels between the two
  /// images directly (the disparity of a plane is an affine function of the pixel; Gauss-
  /// Newton on pitch, roll and a brightness offset, Huber weights). Why: SGM on the road's
  /// weak texture drifts by 0.5-1.5 px over regions of a hundred pixels (measured against
  /// the simulator's true disparity), which biases the plane by tenths of a degree; the
  /// direct fit uses every pixel's gradient at once.
  bool refine_photometric = true;
  /// Gaussian blur of both images at the direct fit's finest pyramid level (half the
  /// resolution), in that level's pixels (sigma; the coarser levels blur 1): averages the
  /// sensor's noise.
  double photometric_blur_px = 1.0;
  /// The direct fit is dropped (the SGM plane stands) when it moves the tilt by more than
  /// this from its start (SGM's plane, or the caller's), degrees: it converged onto something
  /// else.
  double max_refine_step_deg = 2.0;
  /// The direct fit is kept only where the road has texture: the band-passed image's RMS at
  /// least this many times the fit's residual RMS (the noise). Rendered roads: 15-30 on
  /// textured asphalt, where the fit was within 0.03 degrees of pitch; 2-5 on the smooth grey
  /// ones and 8-12 on faintly textured ones, where it was off by 0.1-0.5 degrees of pitch and
  /// up to 1.3 of roll — a large object beside such a road pulls it further than its
  /// covariance says (seed 4242, docs/localization.md).
  double min_texture_ratio = 12.0;

  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// The ground's tilt in the vehicle frame.
struct GroundPlaneEstimate {
  /// As `mono::GroundFit`: `core::rotation_from_rpy(roll, pitch, 0)` is the body's attitude
  /// over the ground, radians (pitch > 0: nose down); the ground is the plane through the
  /// vehicle origin with normal `rotation_from_rpy(roll, pitch, 0).row(2)` in the vehicle frame.
  double pitch_rad = 0, roll_rad = 0;
  core::Mat2 covariance = core::Mat2::Zero();  ///< of (pitch, roll), rad^2, floor included
  int points = 0;                              ///< SGM ground points of the last pass
  double rms_m = 0;                            ///< their distance from the plane, RMS, m
  bool refined = false;                        ///< the direct fit ran and was kept
  int refine_pixels = 0;                       ///< pixels of the direct fit
  double refine_rms = 0;                       ///< its grey-level residual, RMS (0..255 scale)
  /// The band-passed left image over the fit's pixels, RMS: the texture the fit had.
  double texture_rms = 0;
};

/// Fits the ground plane to a disparity map. Immutable; thread-safe.
class GroundPlaneEstimator {
 public:
  /// `camera`: the rectified left camera the disparity is measured in; `baseline_m` > 0;
  /// `T_vehicle_camera`: vehicle from that camera's optical frame. Throws
  /// std::invalid_argument on invalid options or a baseline <= 0.
  GroundPlaneEstimator(core::CameraModel camera, double baseline_m,
                       core::Transform T_vehicle_camera, GroundPlaneOptions options = {});

  /// `disparity`: CV_32FC1 of the camera's size (invalid pixels <= 0). Pixels inside
  /// `exclude` (the frame's cone boxes, pixels) are not ground. Fails with a message for a
  /// map of the wrong size or type, too few ground points, or a tilt beyond `max_tilt_deg`.
  core::Result<GroundPlaneEstimate> estimate(const cv::Mat& disparity,
                                             const std::vector<core::Box>& exclude = {}) const;

  /// As above, then refined on the rectified images (8-bit BGR or grey, the camera's size;
  /// `refine_photometric`). When the refinement cannot run or is implausible, the result is
  /// the disparity's plane with `refined` false.
  core::Result<GroundPlaneEstimate> estimate(const cv::Mat& left, const cv::Mat& right,
                                             const cv::Mat& disparity,
                                             const std::vector<core::Box>& exclude = {}) const;

  /// The direct fit alone, from `start_pitch_roll` (rad; e.g. the tilt tracked from the last
  /// frames), so that it need not wait for the disparity: it reaches about a degree. The
  /// rectified images are 8-bit BGR or grey of the camera's size; `disparity`, when given,
  /// also leaves out pixels that SGM sees clearly nearer than the plane. Fails with a message
  /// for bad images, too few road pixels, too little texture on the road
  /// (`min_texture_ratio`), no convergence, or an end more than `max_refine_step_deg` from the
  /// start; `points` and `rms_m` are 0 (no SGM plane was fitted).
  core::Result<GroundPlaneEstimate> refine(const cv::Mat& left, const cv::Mat& right,
                                           const core::Vec2& start_pitch_roll,
                                           const std::vector<core::Box>& exclude = {},
                                           const cv::Mat& disparity = {}) const;

  /// As given to the constructor (valid).
  const GroundPlaneOptions& options() const { return options_; }

 private:
  core::CameraModel camera_;
  double baseline_;
  core::Transform T_vehicle_camera_;
  GroundPlaneOptions options_;
};

/// Options of `ground_tilt_from_cones`.
struct ConeGroundOptions {
  /// Only cones this far ahead decide the tilt, m (as the mono ground fit: the ground is flat
  /// near the car, and far cones' feet are the least certain).
  double min_range_m = 3.0;
  /// Farther feet are left out, m; both ranges are horizontal distances from the origin.
  double max_range_m = 25.0;
  int min_cones = 3;  ///< fewer cones in range than this (after the gate): no tilt
  /// A foot's height error, m: `height_sigma_m + height_sigma_per_m * range`. Measured on
  /// rendered recordings with 5 % box jitter (seeds 77, 6262): 1-1.5 cm at 4-12 m, 2-3 cm at
  /// 14-24 m around a common offset of about -2 cm, which the fit's free offset takes.
  double height_sigma_m = 0.01;
  double height_sigma_per_m = 0.001;  ///< m of height error per m of range
  /// The feet's common offset from the calibrated ground (the boxes' bottom edges, the camera
  /// height's calibration): zero within this, m. It lets few cones say something and keeps
  /// many from being pulled by it.
  double offset_sigma_m = 0.05;
  /// Feet farther from the plane than this many of their sigmas are left out, worst first
  /// (a cone on a kerb, a stack, a wrong cluster).
  double gate_sigma = 3.0;
  double max_tilt_deg = 5.0;  ///< tilts beyond this are rejected
  /// Added to the standard deviations in quadrature, degrees: what the feet share and the
  /// fit cannot see (the boxes' bottom edges, the rig's calibration).
  double pitch_floor_deg = 0.02;
  double roll_floor_deg = 0.05;  ///< the same for the roll, degrees

  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// The ground's tilt (pitch, roll; the convention of `GroundPlaneEstimate`) from the feet of the
/// cones the stereo pair localised (`StereoConeEstimate::p_cone_in_vehicle`, vehicle frame, m).
/// Why: the cones stand on the road, so their feet trace its plane wherever the road itself is
/// too smooth for `GroundPlaneEstimator::refine`; a foot's height error is ~2 cm at 10 m
/// (the box's bottom edge and the cluster's lowest points), against the mono fit's ~5 cm.
/// Weighted least squares of z = a x + b y + c with c free (the feet share an offset: the
/// boxes' bottom edges, the calibrated camera height), gated at `gate_sigma`; the covariance
/// is the formal one, scaled up by the reduced chi-square when that is above 1, plus the
/// floors. `points` is the number of cones used, `rms_m` their heights' RMS residual. Fails
/// with a message for fewer than `min_cones` cones in range (or left after the gate), cones all
/// in a line (no tilt across it), or a tilt beyond `max_tilt_deg`.
core::Result<GroundPlaneEstimate> ground_tilt_from_cones(
    const std::vector<core::Vec3>& feet_in_vehicle, const ConeGroundOptions& options = {});

}  // namespace conesight::stereo
