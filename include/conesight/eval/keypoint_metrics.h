#pragma once
/// @file
/// Scoring of the keypoint network on labelled crops (paper V-C): point errors in pixels of
/// the original crop and normalised by the crop's height, per keypoint and overall, PCK@5%
/// (fraction of points within 5 % of the crop height), and a constant baseline (the mean
/// keypoint layout of the training crops placed in every crop) that a model must beat.

#include <array>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/geometry.h"
#include "conesight/eval/plot.h"
#include "conesight/io/keypoint_dataset.h"
#include "conesight/keypoints/keypoint_detector.h"

namespace conesight::eval {

/// One cone's 7 points in the keypoint order (docs/conventions.md): crop pixels, or crop
/// fractions for a baseline layout.
using KeypointArray = std::array<core::Vec2, core::kNumKeypoints>;

/// The scores of a set of crops.
struct KeypointMetrics {
  int n_crops = 0;  ///< crops scored; means, medians and PCK are 0 without any
  double mean_error_px = 0, median_error_px = 0;      ///< original crop pixels
  double mean_error_norm = 0, median_error_norm = 0;  ///< / crop height
  double pck05 = 0;                                   ///< fraction within 0.05 crop heights
  std::array<double, core::kNumKeypoints> per_keypoint_mean_error_norm{};  ///< / crop height
  /// The constant baseline on the same crops; -1 when no layout was given.
  double baseline_mean_error_norm = -1, baseline_pck05 = -1;
};

/// Accumulates crops one by one.
class KeypointEvaluator {
 public:
  /// `baseline_layout`: points as fractions of the crop (edges at 0 and 1); empty = none.
  explicit KeypointEvaluator(std::optional<KeypointArray> baseline_layout = std::nullopt);
  /// One crop of `width` x `height` pixels with predicted and true points (crop pixels).
  /// Precondition: width, height > 0.
  void add(const KeypointArray& predicted, const KeypointArray& truth, int width, int height);
  /// The scores over the crops added so far; more may be added after.
  KeypointMetrics compute() const;

 private:
  std::optional<KeypointArray> baseline_;
  std::vector<double> err_px_, err_norm_, base_norm_;
  std::array<double, core::kNumKeypoints> per_kp_sum_{};
  int crops_ = 0;
};

/// JSON with the keys "mean_error_px", "median_error_px", "mean_error_norm",
/// "median_error_norm", "pck05", "per_keypoint" (7 x {"name", "mean_error_norm"}), "n_crops",
/// "baseline_mean_error_norm", "baseline_pck05" (null without a baseline).
nlohmann::json to_json(const KeypointMetrics& m);

/// What evaluate_keypoints() ran over.
struct KeypointEvalReport {
  KeypointMetrics metrics;  ///< over every crop read
  /// The same over the crops whose labels were ordered by height alone: knocked-over cones
  /// (Label Studio crops wider than tall, io::KeypointEntry::axis_ordered) left out.
  KeypointMetrics upright;
  int skipped = 0;     ///< crops that could not be read (named through `log`)
  double seconds = 0;  ///< wall time of the whole run (reading, the network, drawing), s
};

/// Runs `detector` over every crop of the datasets (each whole crop resized to the input, as
/// the crop was cut) in batches and scores it. `draw`, when given, gets each crop with its
/// truth and prediction.
KeypointEvalReport evaluate_keypoints(
    const keypoints::KeypointDetector& detector, const std::vector<io::KeypointDataset>& datasets,
    std::optional<KeypointArray> baseline_layout,
    const std::function<void(const std::string&)>& log,
    const std::function<void(const cv::Mat&, const KeypointArray& truth,
                             const KeypointArray& predicted)>& draw = nullptr);

/// Mean error per keypoint (bars as points), normalised by the crop height.
Plot keypoint_error_plot(const KeypointMetrics& m, const std::string& title);

/// The crop enlarged to `size` px high with true (white rings) and predicted (filled, one
/// colour per keypoint) points.
cv::Mat draw_keypoints(const cv::Mat& crop, const KeypointArray& truth,
                       const KeypointArray& predicted, int size = 200);

}  // namespace conesight::eval
