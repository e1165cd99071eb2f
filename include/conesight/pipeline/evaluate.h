#pragma once
/// @file
/// Scoring the pipeline's landmarks against a recording's ground truth (the demo's report):
/// detection recall, false positives per frame, position error by distance for each
/// pipeline, latency per stage, and the report's plots.

#include <array>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "conesight/eval/plot.h"
#include "conesight/io/recording.h"
#include "conesight/pipeline/landmark.h"

namespace conesight::pipeline {

/// How landmarks are matched to the labelled cones.
struct EvaluationOptions {
  /// A landmark within this ground-plane distance of a labelled cone can be matched to it
  /// (greedy, nearest first, one-to-one), m.
  double match_gate_m = 1.0;
  /// Cones up to this far from the camera that labels them count for recall, m.
  double max_distance_m = 20.0;
  double bin_width_m = 2.0;            ///< error bins, m
  double max_error_distance_m = 30.0;  ///< errors are binned up to here, m
  /// A labelled cone must be seen well enough in at least one camera to count for recall:
  /// upright, occlusion and truncation at most these, box at least `min_box_height_px` high
  /// in that camera's pixels. Other labelled cones are "don't care": a landmark on them is
  /// neither a hit nor a false positive.
  double max_occlusion = 0.5;      ///< fraction of the in-image cone hidden, 0..1
  double max_truncation = 0.3;     ///< fraction of the cone outside the image, 0..1
  double min_box_height_px = 8.0;  ///< in that camera's own pixels
  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// Errors of matched landmarks with the true distance in [lo, hi).
struct ErrorBin {
  double lo = 0, hi = 0;        ///< true distance from the labelling camera (mono first), m
  int n = 0;                    ///< matched landmarks in the bin (empty bins are left out)
  double mean_abs_error_m = 0;  ///< mean |p_est - p_true| (3D, base centre), m
  double max_abs_error_m = 0;   ///< largest |p_est - p_true|, m
};

/// Summary of a run against ground truth.
struct EvaluationSummary {
  int frames = 0;           ///< frames scored (with labels)
  int cones_to_find = 0;    ///< labelled, well-visible cones within max_distance_m, summed
  int cones_found = 0;      ///< of those, matched by a landmark
  int false_positives = 0;  ///< landmarks matched to no labelled cone
  int landmarks = 0;        ///< landmarks of the scored frames, matched or not
  double recall = 0;        ///< cones_found / cones_to_find
  double false_positives_per_frame = 0;  ///< false_positives / frames
  /// Error bins per source: "all", "mono" (mono only), "stereo" (stereo only), "fused" (both).
  std::map<std::string, std::vector<ErrorBin>> bins;
  /// Mean absolute error of all matched landmarks within these ranges, m (key "10", "20").
  std::map<std::string, double> mean_abs_error_within_m;
  /// Recall per distance bin (bin_width_m) of the cones to find, split by which camera saw
  /// them well: "mono_only" (only the mono camera) and "stereo" (the stereo-left camera, maybe
  /// also the mono one). Each bin: lo, hi, cones to find, found.
  std::map<std::string, std::vector<std::array<double, 4>>> recall_by_distance;
};

/// Accumulates frames. Not thread-safe.
class LandmarkEvaluator {
 public:
  /// Throws std::invalid_argument for invalid options.
  LandmarkEvaluator(const core::Rig& rig, const EvaluationOptions& options = {});
  /// Scores one frame's landmarks against the labels of `frame` (its mono and stereo-left
  /// labels, matched by cone id). Frames without labels are skipped. Also keeps the landmarks
  /// and the cones in the world frame for the map plot when the frame has a vehicle pose.
  void add(const FrameResult& result, const io::FrameRecord& frame);
  /// The scores over the frames added so far (zeros before any); more may be added after.
  EvaluationSummary summary() const;
  /// The paper's "error vs distance" figure for each pipeline, with the 0.5 m requirement.
  eval::Plot error_plot() const;
  /// Bird's-eye view in the world frame of all landmarks (by source) over the true cones.
  eval::Plot map_plot() const;

 private:
  struct Matched {
    double distance_m, error_m;
    unsigned sources;
  };
  struct Wanted {
    double distance_m;
    bool stereo_saw;
    bool found;
  };
  std::vector<Wanted> wanted_;
  core::Rig rig_;
  EvaluationOptions options_;
  std::vector<Matched> matched_;
  int frames_ = 0, to_find_ = 0, found_ = 0, false_positives_ = 0, landmarks_ = 0;
  std::vector<core::Vec2> truth_world_;
  std::vector<std::pair<core::Vec2, unsigned>> landmarks_world_;
  std::vector<int> truth_ids_;
};

/// Distribution of per-frame latencies.
struct LatencyStats {
  double p50 = 0, p90 = 0, p99 = 0, max = 0, mean = 0;  ///< ms; all 0 when n is 0
  int n = 0;                                            ///< values (frames) summarised
};
/// Percentiles (nearest rank) of `values_ms`.
LatencyStats latency_stats(std::vector<double> values_ms);

/// The summary as JSON in the form of summary.json (docs/pipeline.md):
/// "recall", "false_positives_per_frame", "mean_abs_error_m_by_distance" (2 m bins, per
/// source), counts.
nlohmann::json to_json(const EvaluationSummary& summary, const EvaluationOptions& options);

/// Per-stage medians and whole-frame percentiles of a run, as JSON:
/// {"latency_ms": {"p50", "p90", "p99", "max", "mean"}, "stage_median_ms": {stage: ms}}.
nlohmann::json timing_json(const std::vector<StageTiming>& timings);

}  // namespace conesight::pipeline
