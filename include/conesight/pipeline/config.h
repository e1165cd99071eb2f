#pragma once
/// @file
/// Configuration of the perception pipeline: one YAML file (docs/pipeline.md) whose keys map
/// onto the Options structs below. Every struct has defaults and validate(); the file is
/// validated as a whole when it is loaded and errors are thrown as core::ConfigError naming the
/// file, the key and the reason.

#include <filesystem>
#include <string>

#include "conesight/detect/detector.h"
#include "conesight/keypoints/keypoint_detector.h"
#include "conesight/mono/ground_fit.h"
#include "conesight/mono/pnp.h"
#include "conesight/stereo/cone_cluster.h"
#include "conesight/stereo/disparity.h"
#include "conesight/stereo/ground_plane.h"
#include "conesight/sync/clock_sync.h"

namespace conesight::pipeline {

/// Time treatment of the mono camera (paper III): clock translation and re-stamping.
struct TimeOptions {
  sync::ClockSyncOptions clock;  ///< translator window, warm-up, 15 ms drop rule, step detection
  /// Stereo stamps remembered for re-stamping (the most recent ones), triggers.
  int stereo_history = 64;
  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// Software binning and horizon cropping of the detector inputs (paper V-A).
struct PreprocessOptions {
  /// Binning factor of the mono image for the detector (2: 1600x640 -> 800x320); the
  /// keypoints use the full resolution. 1 = none.
  int mono_binning = 2;
  /// Cut the rows above the horizon (plus `horizon_margin_deg`) from the detector inputs. The
  /// horizon is computed from the rig (each camera's intrinsics and T_vehicle_camera).
  bool crop_above_horizon = true;
  /// Rows up to this angle above the vehicle's horizontal plane are kept (body pitch, mount
  /// tolerance), degrees.
  double horizon_margin_deg = 2.0;
  /// The kept height is rounded up to a multiple of this many rows (the detector pads to its
  /// largest stride anyway, so cutting fewer rows than a stride gains nothing), rows.
  int crop_row_multiple = 32;
  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// The cone detector shared by both pipelines.
struct DetectOptions {
  /// Model file (`.pt`, Darknet `.cfg` or `.onnx`). A relative path is looked up from the
  /// working directory, then from the conesight source tree.
  std::string model = "models/detector/compact.pt";
  /// Its YAML keys sit directly under `detect.` (`detect.score_threshold`; no `detector.` level).
  detect::DetectorOptions detector;
  /// Run the mono and stereo detector inputs as one batch (they have the same size after
  /// binning and cropping); otherwise one call each.
  bool batch = true;
  /// Ignore masks (detect::ImageMask): PNG files, white where no cone can be (the car's own
  /// nose, wheels or mirrors in view), black elsewhere; detections whose boxes a mask covers by
  /// at least `ignore_mask_max_covered` go before the 3D stages. The mono mask is in the pixels
  /// of the mono camera's raw image, the stereo mask in those of the rectified left image (any
  /// resolution of the same aspect ratio). Empty = none. A relative path is looked up as
  /// `model` is. A missing, unreadable, blank or wrongly shaped mask fails at load time.
  std::string mono_ignore_mask, stereo_ignore_mask;
  double ignore_mask_max_covered = 0.5;  ///< share of a box's area, (0, 1]
  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// The mono pipeline: detect on the binned image, keypoints on the full-resolution one, PnP.
struct MonoPipelineOptions {
  /// False: mono off. A rig without a mono camera turns it off too (Pipeline::notes()).
  bool enabled = true;
  /// Keypoint model (`.pt`). Empty: the mono pipeline is off (reported once at start).
  std::string keypoint_model = "models/keypoints/keypoints.pt";
  /// libtorch runs on one thread (`keypoint_threads: 1`; the setting is process-wide and so
  /// also the detector's): the disparity has the other core, and two libtorch threads beside
  /// it spin-wait against it (measured: detector 62 ms instead of 26 ms a frame).
  keypoints::KeypointOptions keypoints = [] {
    keypoints::KeypointOptions k;
    k.threads = 1;
    return k;
  }();
  mono::PnpOptions pnp;  ///< `mono.pnp.*`; its keypoint_sigma_px also weights the ground fit
  /// Fit each frame's mono cones jointly with their ground plane and the body's pitch and roll
  /// (mono::GroundFitter, carried between frames by mono::GroundTracker): a cone's foot on
  /// the plane is far more precise than its size (docs/localization.md). With fewer than
  /// `ground.min_cones` cones, or a failed fit, each cone keeps its own solution.
  bool ground_fit = true;
  mono::GroundFitOptions ground;  ///< its keypoint_sigma_px is pnp.keypoint_sigma_px
  /// Lean the ground fit on the tilt of the road the stereo pair sees (`stereo.ground`, where
  /// the road has texture for its direct fit, run on the stereo thread after the clustering):
  /// on the rendered recordings it pinned the pitch to 0.02-0.06 degrees against the cones'
  /// 0.09-0.13 and halved the mono error at 8-10 m where the road is textured; weakly textured
  /// roads are refused (`stereo.ground.min_texture_ratio`) and keep the cones' own fit
  /// (docs/localization.md).
  bool stereo_ground = true;
  /// Lean it also on the tilt of the plane the frame's stereo cones' feet trace
  /// (`stereo.cone_ground`; on every road, textured or not): the ground fit then waits for the
  /// stereo cones, which run beside it on the other core. On twelve rendered recordings it
  /// pinned the tilt where the road could not (docs/localization.md).
  bool stereo_cone_ground = true;
  /// Where the stereo camera sees a cone, mono serves it up to this distance from the mono
  /// camera (fused with stereo there) and stereo alone beyond: measured, mono is worse than
  /// stereo everywhere and above 0.3 m mean error beyond 8 m with oracle keypoints
  /// (docs/localization.md), m.
  double max_range_m = 8.0;
  /// Outside the stereo camera's view (its image plus `stereo_view_margin_px`), mono serves
  /// cones up to this distance from the mono camera: nothing else sees them. 22 m to serve
  /// cones out to 20 m, whose estimates overshoot by up to ~2 sigma (0.25-0.5 m mean error at
  /// 18-20 m with the ground fit): with it at 22 m instead of 20 m the demo lap found 153
  /// instead of 138 of its 171 mono-only cones at 18-20 m (docs/pipeline.md), m.
  double outside_stereo_max_range_m = 22.0;
  /// A mono cone counts as seen by the stereo camera when the middle of its body projects
  /// into the stereo-left image at least this far from its edges (cones cut by the edge are
  /// often missed by the stereo pipeline), stereo-left pixels.
  double stereo_view_margin_px = 10.0;
  /// Boxes lower than this (full-resolution mono pixels) are not sent to the keypoint network.
  double min_box_height_px = 10.0;
  /// PnP results with a larger RMS reprojection error are discarded, px.
  double max_reprojection_px = 6.0;
  /// Discard PnP results flagged implausible (tilted, below ground). Off by default: the flags
  /// come from the free 6-DoF solve, whose tilt is noisy for small cones, while the position
  /// comes from the upright solve; on a simulated recording (seed 7, 30 frames) the flagged
  /// cones within range were as accurate as the others.
  bool reject_implausible = false;
  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// The stereo pipeline: detect on the rectified left image, SGM disparity, clustering.
struct StereoPipelineOptions {
  /// False: stereo off. A rig without a stereo pair turns it off too (Pipeline::notes()).
  bool enabled = true;
  /// 64 disparities, not the stereo component's 128: the pair sees depth down to f B / 64 =
  /// 2.1 m, and mono serves everything nearer than 8 m; SGM costs half (50 -> 31 ms a frame
  /// on one core) and the demo lap's recall and errors were unchanged.
  stereo::DisparityOptions disparity = [] {
    stereo::DisparityOptions d;
    d.num_disparities = 64;
    return d;
  }();
  /// The cone localiser (`stereo.cluster.*`): colour filter, k-means, surface-bias correction.
  stereo::ClusterOptions cluster;
  stereo::GroundPlaneOptions ground;      ///< the road's tilt, for mono.stereo_ground
  stereo::ConeGroundOptions cone_ground;  ///< the cones' feet's tilt, for mono.stereo_cone_ground
  double max_range_m = 30.0;              ///< stereo landmarks beyond this are discarded, m
  double min_box_height_px = 5.0;         ///< smaller boxes are not clustered, stereo-left pixels
  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// Fusion of cones seen by both pipelines.
struct MergeOptions {
  /// A mono and a stereo landmark closer than this on the ground plane are one cone, m.
  double gate_m = 0.8;
  /// Standard deviation floor added to every covariance before weighting (a PnP or cluster
  /// covariance can be overconfident), m.
  double min_sigma_m = 0.03;
  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// Output files of `conesight run`.
struct OutputOptions {
  bool csv = false;    ///< also write landmarks.csv
  bool fsync = false;  ///< fsync the JSON Lines file after each frame (power-loss safety)
  /// Write an annotated mono image (boxes, keypoints, distances) every this many frames into
  /// annotated/; 0 = none.
  int annotate_every = 0;
  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// Everything the pipeline is configured by.
struct PipelineOptions {
  TimeOptions time;              ///< YAML `time.*`, the clock's keys flat in it (`time.window`)
  PreprocessOptions preprocess;  ///< `preprocess.*`
  DetectOptions detect;          ///< `detect.*`
  MonoPipelineOptions mono;      ///< `mono.*`
  StereoPipelineOptions stereo;  ///< `stereo.*`
  MergeOptions merge;            ///< `merge.*`
  OutputOptions output;          ///< `output.*`
  /// Worker threads: 2 runs the stereo disparity beside the detector and the mono stages
  /// (the paper's two cores); 1 runs everything in sequence.
  int threads = 2;
  /// OpenCV's worker threads for the whole process (cv::setNumThreads), set when the pipeline
  /// is constructed; 0 leaves OpenCV's setting alone. With `threads: 2` the disparity already
  /// has a core of its own, so 1 (the default) avoids OpenCV and libtorch competing for the
  /// same two cores.
  int opencv_threads = 1;
  /// Empty when valid, otherwise "key: reason" (key as in the YAML, e.g. "mono.max_range_m").
  std::string validate() const;
};

/// Loads a pipeline YAML over the defaults. Keys absent from the file keep their defaults.
/// Throws core::ConfigError naming the file, the key and the reason (unreadable file, invalid
/// YAML, unknown key, wrong type, invalid value).
PipelineOptions load_pipeline_config(const std::filesystem::path& file);

/// Parses pipeline YAML text; `source` names it in errors. Throws core::ConfigError.
PipelineOptions parse_pipeline_config(const std::string& yaml_text, const std::string& source);

/// The resolved configuration as YAML, every key written (what `--print-config` shows);
/// parse_pipeline_config reads it back to the same values.
std::string pipeline_config_to_yaml(const PipelineOptions& options);

/// A model path as the pipeline opens it: absolute or existing relative to the working
/// directory as given, else relative to the conesight source tree when it exists there, else
/// unchanged (the loader then names it in its error).
std::filesystem::path resolve_model_path(const std::string& path);

}  // namespace conesight::pipeline
