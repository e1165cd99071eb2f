#pragma once
/// @file
/// What the pipeline hands to the mapper: per frame, time-stamped coloured cones in the
/// vehicle frame with their uncertainty, and how mono and stereo cones are merged into one.

#include <array>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/geometry.h"
#include "conesight/core/labels.h"
#include "conesight/core/time.h"
#include "conesight/pipeline/config.h"

namespace conesight::pipeline {

/// Which pipeline(s) produced a landmark (bit flags).
enum SourceFlags : unsigned { kFromMono = 1u, kFromStereo = 2u };

/// One cone estimate of one pipeline, before merging.
struct ConeMeasurement {
  core::ConeClass cone_class = core::ConeClass::kBlue;  ///< the detector's class for the box
  core::Vec3 p_cone_in_vehicle{0, 0, 0};                ///< base centre, vehicle frame, m
  core::Mat3 covariance_vehicle = core::Mat3::Zero();   ///< of p_cone_in_vehicle, m^2
  double confidence = 0;  ///< detector score (objectness x class probability), 0..1
  double range_m = 0;     ///< distance from the measuring camera, m
  core::Box box;          ///< the detector box in the measuring camera's source image, px
  /// The 7 keypoints in full-resolution mono pixels (mono only; empty for stereo).
  std::vector<core::Vec2> keypoints;
};

/// A landmark of one frame: one cone, from one pipeline or merged from both.
struct Landmark {
  core::ConeClass cone_class = core::ConeClass::kBlue;  ///< merged: the more confident one's class
  core::Vec3 p_cone_in_vehicle{0, 0, 0};                ///< base centre, vehicle frame, m
  core::Mat3 covariance_vehicle = core::Mat3::Zero();   ///< of p_cone_in_vehicle, m^2
  double confidence = 0;            ///< 0..1; merged: 1 - (1 - c_mono)(1 - c_stereo)
  unsigned sources = 0;             ///< SourceFlags
  std::optional<int> mono_index;    ///< index into FrameResult::mono, when mono saw it
  std::optional<int> stereo_index;  ///< index into FrameResult::stereo, when stereo saw it

  /// "small" or "large" (core::is_large).
  std::string size_class() const;
  /// Standard deviations along x, y, z of the vehicle frame, m.
  core::Vec3 sigma_m() const;
};

/// Time treatment of one frame's mono image.
enum class MonoTimeStatus {
  kKept,          ///< translated and re-stamped onto this frame's stereo stamp
  kHostStamped,   ///< the source already stamped it in host time (used as is)
  kWarmUp,        ///< the clock fit has too few pairs yet
  kDropped,       ///< no stereo stamp within max_restamp_ms (the paper's 15 ms rule)
  kOtherTrigger,  ///< re-stamped onto another trigger than this frame's: not paired
  kLost,          ///< not delivered (lost in transfer)
  kAbsent,        ///< the frame has no mono image (or the rig no mono camera)
};
/// "kept", "host_stamped", "warm_up", "dropped", "other_trigger", "lost", "absent".
std::string mono_time_status_name(MonoTimeStatus s);

/// Wall time of each stage of one frame, ms. Stages running in parallel overlap, so they do
/// not add up to `total`.
struct StageTiming {
  double load = 0;       ///< reading/decoding the frame (source), ms
  double prepare = 0;    ///< binning, cropping, rectification, ms
  double detect = 0;     ///< the detector (both images), ms
  double keypoints = 0;  ///< the keypoint network, ms
  double pnp = 0;        ///< PnP of all mono cones, ms
  double disparity = 0;  ///< SGM disparity, ms
  double cluster = 0;    ///< stereo clustering of all boxes, ms
  double ground = 0;     ///< the road's tilt from the stereo pair (stereo.ground), ms
  double merge = 0;      ///< merging, ms
  double total = 0;      ///< process() from the frame in hand to the landmarks out, ms
};

/// Everything the pipeline produced for one frame.
struct FrameResult {
  int index = 0;              ///< trigger index of the source
  core::TimeNs stamp_ns = 0;  ///< host time of the landmarks: the stereo trigger stamp, ns
  /// How the mono image was timed; only a kKept or kHostStamped image is processed.
  MonoTimeStatus mono_time = MonoTimeStatus::kAbsent;
  core::TimeNs mono_shift_ns = 0;       ///< re-stamped minus translated mono stamp, ns
  std::vector<ConeMeasurement> mono;    ///< mono cones (after range and plausibility gates)
  std::vector<ConeMeasurement> stereo;  ///< stereo cones (after the range gate)
  std::vector<Landmark> landmarks;      ///< merged output
  int mono_detections = 0;              ///< detector boxes in the mono image
  int stereo_detections = 0;            ///< detector boxes in the stereo-left image
  /// The mono ground fit of this frame (mono.ground_fit): cones that decided the plane, 0 when
  /// there was no fit; the body's pitch and roll it found (rad, pitch > 0 nose down).
  int ground_cones = 0;
  double ground_pitch_rad = 0, ground_roll_rad = 0;  ///< 0 without a fit
  /// The stereo pair's road tilt went into that fit (mono.stereo_ground, a textured road).
  bool ground_from_stereo = false;
  /// The stereo cones' tilt went into it (mono.stereo_cone_ground, enough stereo cones).
  bool ground_from_stereo_cones = false;
  /// Why mono boxes gave no cone: "small" (below min_box_height_px), "keypoints" (keypoint
  /// stage failed), "pnp" (no pose), "reprojection" (above max_reprojection_px),
  /// "implausible" (tilted or below ground), "range" (beyond outside_stereo_max_range_m),
  /// "stereo_view" (beyond max_range_m where the stereo camera sees), "masked" (on
  /// detect.mono_ignore_mask).
  std::map<std::string, int> mono_rejected;
  /// Why stereo boxes gave no cone: "small", "cluster" (clustering failed), "range", "masked"
  /// (on detect.stereo_ignore_mask).
  std::map<std::string, int> stereo_rejected;
  std::vector<std::string> warnings;  ///< per-frame problems (a stage that failed)
  StageTiming timing;                 ///< `timing_ms` in landmarks.jsonl
};

/// Merges the two pipelines' cones into landmarks. Pairs closer than `gate_m` on the ground
/// plane are associated greedily, nearest first, one-to-one; an associated pair becomes one
/// landmark at the covariance-weighted mean (information form, each covariance floored at
/// min_sigma_m^2), with the class of the more confident measurement. The others pass through.
std::vector<Landmark> merge_measurements(const std::vector<ConeMeasurement>& mono,
                                         const std::vector<ConeMeasurement>& stereo,
                                         const MergeOptions& options);

/// One frame as a JSON object (one line of landmarks.jsonl, docs/pipeline.md).
nlohmann::json frame_to_json(const FrameResult& frame);

}  // namespace conesight::pipeline
