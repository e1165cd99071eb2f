#pragma once
/// @file
/// Accuracy of the 3D stage (paper VI, "depth error vs distance") on a labelled recording with
/// oracle inputs: ground-truth keypoints (mono) and boxes (stereo) with realistic noise
/// injected, so the 3D methods are measured before any network is in the loop.

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "conesight/eval/plot.h"
#include "conesight/io/recording.h"
#include "conesight/keypoints/keypoint_detector.h"
#include "conesight/mono/ground_fit.h"
#include "conesight/mono/pnp.h"
#include "conesight/stereo/cone_cluster.h"
#include "conesight/stereo/disparity.h"
#include "conesight/stereo/ground_plane.h"

namespace conesight::eval {

/// What evaluate_depth_oracle() injects and scores (`conesight eval depth`).
struct DepthEvalOptions {
  /// Keypoint noise, px rms, at 1600 px image width (scaled to the mono camera's width).
  double keypoint_noise_px = 1.0;
  double outlier_fraction = 0.1;  ///< cones with one gross outlier keypoint
  /// Outlier displacement as a fraction of the cone's box height (uniform in this range).
  double outlier_min = 0.15, outlier_max = 0.4;
  double box_jitter = 0.05;      ///< each box edge moves by up to this fraction of its size
  double bin_width_m = 2.0;      ///< width of the report's distance bins, m
  double max_distance_m = 30.0;  ///< cones farther from the camera are not scored, m
  double max_occlusion = 0.25;   ///< cones hidden more than this are not scored
  double max_truncation = 0.0;   ///< cones cut by the image edge more than this are skipped
  int min_box_height_px = 6;     ///< in the camera's own pixels
  /// The non-dimensional constant fits max error = k * distance (the paper's model: max error
  /// linear in distance, through the origin) over the bins up to this distance, m: the mono
  /// pipeline's short range. PnP's error grows with the square of the distance, so the
  /// constant depends on this range; it is written into the report.
  double nondim_max_distance_m = 10.0;
  std::uint64_t seed = 1;  ///< noise draws
  mono::PnpOptions pnp;    ///< its keypoint_sigma_px also weights the ground fit
  /// Fit each frame's mono cones jointly with their ground plane (mono::GroundFitter); the
  /// per-cone results are reported beside it as "without_ground_fit".
  bool ground_fit = true;
  /// Carry the ground's tilt from frame to frame (mono::GroundTracker), as the pipeline does.
  bool ground_tracking = true;
  mono::GroundFitOptions ground;  ///< its keypoint_sigma_px is pnp.keypoint_sigma_px
  /// Sharpen each frame's ground-fit prior with the tilt of the road the stereo pair sees
  /// (stereo::GroundPlaneEstimator::refine from the tracked tilt, the labelled boxes left out),
  /// as the pipeline does with `mono.stereo_ground`; the fit without it is reported beside as
  /// "without_stereo_ground". On by default, as in the pipeline (docs/localization.md).
  bool stereo_ground = true;
  stereo::GroundPlaneOptions ground_plane;  ///< the road's direct fit, for `stereo_ground`
  /// Sharpen it also with the tilt of the plane the stereo cones' feet trace
  /// (stereo::ground_tilt_from_cones over the frame's stereo estimates), as the pipeline does
  /// with `mono.stereo_cone_ground`; also left out of "without_stereo_ground".
  bool stereo_cone_ground = true;
  stereo::ConeGroundOptions cone_ground;  ///< the cones' feet's fit, for `stereo_cone_ground`
  stereo::DisparityOptions disparity;     ///< SGM on the rectified pair
  /// The stereo localiser; "without_bias_correction" runs it with correct_surface_bias off.
  stereo::ClusterOptions cluster;

  /// Empty when valid, otherwise "key: reason" (a nested option's key without its prefix).
  std::string validate() const;
};

/// Errors of cones whose distance falls into [lo, hi).
struct DistanceBin {
  double lo = 0, hi = 0;        ///< true distance from the labelling camera, m
  int n = 0;                    ///< cones localised in the bin (empty bins are left out)
  double mean_abs_error_m = 0;  ///< mean of |p_est - p_true| (3D, base centre), m
  double std_error_m = 0;       ///< standard deviation of |p_est - p_true|, m
  double max_abs_error_m = 0;   ///< largest |p_est - p_true| in the bin, m
};

/// One cone's result, kept for plots and tests.
struct ConeError {
  int frame = 0, cone_id = -1;  ///< the recording's frame index, the label's cone id
  double distance_m = 0;        ///< true distance from the labelling camera, m
  double error_m = 0;           ///< 3D position error
  double range_error_m = 0;     ///< signed error of the distance to the camera
  bool outlier = false;         ///< had an injected outlier keypoint (mono)
};

/// One variant of one pipeline over every scorable cone of the recording.
struct PipelineReport {
  std::vector<DistanceBin> bins;  ///< `cones` binned by distance (bin_errors)
  std::vector<ConeError> cones;   ///< every cone localised
  int attempted = 0;              ///< localisations tried (mono: cones with >= 4 keypoints)
  /// Localisations that failed; for stereo also frames unreadable or without a disparity.
  int failed = 0;
  std::vector<std::string> failure_examples;  ///< first few failure messages
};

/// One frame's estimate of the body's tilt (pitch, roll) against the true attitude (when the
/// recording has it), degrees.
struct TiltRecord {
  int frame = 0;                                   ///< the recording's frame index
  double pitch_deg = 0, roll_deg = 0;              ///< estimated
  double sigma_pitch_deg = 0, sigma_roll_deg = 0;  ///< 1-sigma of the estimate
  bool has_truth = false;                          ///< the frame carries the vehicle's true pose
  double true_pitch_deg = 0, true_roll_deg = 0;    ///< from T_world_vehicle; only with has_truth
};

/// One frame's mono ground fit.
struct GroundFitRecord : TiltRecord {
  int cones = 0;                ///< cones the fit used
  bool prior_rejected = false;  ///< the tracked prior was dropped (`prior_gate_chi2`)
  /// Stereo tilts (the road's, the cones') the frame's cones contradicted and the fit left out.
  int stereo_tilts_rejected = 0;
};

/// One frame's stereo ground (stereo::GroundPlaneEstimator::refine).
using StereoGroundRecord = TiltRecord;

/// What evaluate_depth_oracle() measured; to_json() writes it.
struct DepthEvalReport {
  /// PnP with the leave-one-out retry, then the frame's ground fit (when `ground_fit`).
  PipelineReport mono;
  /// Same noise draws, each cone on its own without the leave-one-out retry (compare with
  /// mono_without_ground_fit for the retry's effect).
  PipelineReport mono_without_retry;
  PipelineReport mono_without_ground_fit;  ///< same draws, each cone on its own (no ground fit)
  /// Same draws, the ground fit's prior without the stereo ground (when `stereo_ground`).
  PipelineReport mono_without_stereo_ground;
  /// The stereo ground of each frame where it was estimated, and its failures.
  std::vector<StereoGroundRecord> stereo_ground_frames;
  int stereo_ground_failed = 0;                             ///< frames whose direct fit failed
  std::vector<std::string> stereo_ground_failure_examples;  ///< the first few messages
  /// The stereo cones' ground (stereo::ground_tilt_from_cones) of each frame, and its failures.
  std::vector<StereoGroundRecord> cone_ground_frames;
  int cone_ground_failed = 0;                             ///< frames whose cones gave no tilt
  std::vector<std::string> cone_ground_failure_examples;  ///< the first few messages
  /// Frames whose ground fit failed (their cones keep their own estimates) and succeeded.
  int ground_fits_failed = 0, ground_fits = 0;
  std::vector<GroundFitRecord> ground_fit_frames;  ///< one per successful fit
  PipelineReport stereo;  ///< the cluster localiser with options.cluster as given
  /// Same boxes and disparity, correct_surface_bias off.
  PipelineReport stereo_without_bias_correction;
  /// f (px) times the slope of the per-bin max abs error against distance (paper: 34.6).
  double mono_nondim_constant = 0;
  double mono_focal_px = 0;             ///< fx of the mono camera, px at its own image size
  double nondim_max_distance_m = 10.0;  ///< range of the fit
  /// Mean |dZ| f B / Z^2 over the stereo cones: the disparity error that explains the depth
  /// error (paper: 0.15 px).
  double stereo_effective_disparity_error_px = 0;
  int frames = 0;  ///< frames of the recording, labelled or not
};

/// Runs both pipelines on every scorable labelled cone. `progress(done, total)` is called after
/// each frame. Throws std::invalid_argument for invalid options, std::runtime_error when the
/// recording has no labels or lacks a mono camera / stereo pair for a pipeline.
/// With `keypoint_model`, the mono keypoints come from that network, run on the mono image in
/// the ground-truth boxes jittered by options.box_jitter (as a detector's), instead of noisy
/// ground-truth keypoints; no outliers are injected then.
DepthEvalReport evaluate_depth_oracle(const io::RecordingReader& recording,
                                      const DepthEvalOptions& options,
                                      const std::function<void(int, int)>& progress = {},
                                      const keypoints::KeypointDetector* keypoint_model = nullptr);

/// The report as JSON: {"mono": {"bins": [...], "nondim_constant": x, ...}, "stereo": {"bins":
/// [...], "effective_disparity_error_px": x, ...}, ...}.
nlohmann::json to_json(const DepthEvalReport& report);

/// The paper's "depth error vs distance" figure (mean and max abs error per bin for each
/// pipeline, with the 0.5 m requirement line).
Plot depth_error_plot(const DepthEvalReport& report);

/// Bins cone errors by distance.
std::vector<DistanceBin> bin_errors(const std::vector<ConeError>& cones, double bin_width_m,
                                    double max_distance_m);

/// Least-squares slope k of max abs error = k * bin centre (through the origin), over bins
/// with n >= min_n that end at or before max_distance_m.
double max_error_slope(const std::vector<DistanceBin>& bins, double max_distance_m, int min_n = 3);

}  // namespace conesight::eval
