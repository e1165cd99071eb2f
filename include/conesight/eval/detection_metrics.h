#pragma once
/// @file
/// Detection accuracy (paper VI): mAP@0.5 with all-point interpolation, per-class AP,
/// precision and recall at an operating threshold, and the median IoU of matched boxes by box
/// height (the paper's IoU-by-size figure).

#include <array>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/labels.h"
#include "conesight/detect/boxes.h"
#include "conesight/detect/detector.h"
#include "conesight/detect/image_mask.h"
#include "conesight/eval/plot.h"
#include "conesight/io/yolo_dataset.h"

namespace conesight::eval {

/// A ground-truth box of one image.
struct TruthBox {
  core::ConeClass cone_class = core::ConeClass::kBlue;  ///< the labelled class
  core::Box box;  ///< pixel edges, in the same image pixels as the detections
};

/// How detections are matched to truth, and the operating point the counts are taken at.
struct DetectionMetricsOptions {
  double iou_threshold = 0.5;    ///< a detection matches a truth box of its class at this IoU
  double score_threshold = 0.5;  ///< operating point for precision and recall
  /// Truth boxes lower than this are not counted; detections matching them, or lower than
  /// this themselves, are ignored rather than false positives.
  double min_height_px = 0;
  /// When > 0: a truth box that overlaps another truth box by at least this IoU, that other
  /// box's bottom edge lower in the image (a cone nearer on the ground, in front of it), is
  /// ignored like a box below min_height_px. The detector's non-maximum suppression at this
  /// IoU drops such a cone by design (the paper suppresses overlapping cones for the depth
  /// stages); set it to the NMS threshold to score what the detector is meant to find.
  /// 0 = count every box.
  double ignore_overlapped_iou = 0;
  std::vector<double> height_bin_edges{0, 10, 20, 30, 50, 80, 120, 1e9};  ///< px
};

/// One range [lo_px, hi_px) of truth-box heights (of detection heights for false positives).
struct HeightBin {
  double lo_px = 0, hi_px = 0;  ///< from height_bin_edges, px of the image as stored
  int n = 0;                    ///< truth boxes of the bin matched at the operating score
  double median_iou = 0;        ///< of those matches; 0 when n is 0
  /// Truth boxes of the bin (at least min_height_px, not ignored as overlapped), and the share
  /// of them matched at the operating score (n / truth; 0 for an empty bin): which sizes a
  /// detector misses, e.g. near cones larger than any in its training.
  int truth = 0;
  double recall = 0;  ///< n / truth
  /// Signed medians of detection minus truth over the bin's matched boxes, px of the image as
  /// stored: the centre's x and y (y down) and the width and height. A systematic offset here
  /// (a label style the detector was not trained on, a half-pixel slip in a resize) costs IoU
  /// on small boxes that no NMS setting recovers; noise around zero is the network's.
  double median_dx_px = 0, median_dy_px = 0, median_dw_px = 0, median_dh_px = 0;
  /// False positives at the operating score whose own box height falls in the bin, and how
  /// many of those lie on nothing labelled (DetectionMetrics::FalsePositives::background).
  /// Small ones on nothing may be far cones a real set's labels miss; large ones are things
  /// the detector takes for cones.
  int false_positives = 0, false_positives_background = 0;
};

/// The scores over every image given to a DetectionEvaluator; per-class arrays by core::ConeClass.
struct DetectionMetrics {
  double map50 = 0;                                ///< mean AP over classes with truth
  std::array<double, core::kNumConeClasses> ap{};  ///< per class; 0 for a class without truth
  /// Truth boxes counted per class (at least min_height_px, not ignored as overlapped).
  std::array<int, core::kNumConeClasses> truth_count{};
  int ignored_overlapped = 0;                   ///< truth boxes left out by ignore_overlapped_iou
  double precision = 0, recall = 0;             ///< at score_threshold
  std::vector<HeightBin> median_iou_by_height;  ///< matched boxes at score_threshold
  std::vector<double> pr_recall, pr_precision;  ///< all-class PR curve (by score)
  /// At score_threshold, each truth box of class t that no detection of its class matched:
  /// confused[t][d] counts those that a detection of class d != t covers at the matching IoU
  /// (found, but given the wrong colour), missed[t] the rest (not found, or not tightly).
  std::array<std::array<int, core::kNumConeClasses>, core::kNumConeClasses> confused{};
  std::array<int, core::kNumConeClasses> missed{};  ///< by truth class
  /// The false positives at score_threshold, by what they lie on: a second box on a cone
  /// already matched (duplicate), a cone of another class (wrong_class), a cone of their own
  /// class but below the matching IoU and at least 0.1 (poorly_placed: box size or label
  /// style), nothing labelled (background: a hallucination, or a cone nobody labelled).
  struct FalsePositives {
    /// Each false positive is counted in exactly one of these.
    int duplicate = 0, wrong_class = 0, poorly_placed = 0, background = 0;
  } false_positives;
};

/// Accumulates images, then computes the metrics. Matching per image and class is greedy by
/// descending score, each truth box matched at most once (the usual VOC/COCO rule).
class DetectionEvaluator {
 public:
  /// The options hold for every image added; they are not validated.
  explicit DetectionEvaluator(DetectionMetricsOptions options = {});

  /// One image's detections at every score (order free) and its truth, both in the image's
  /// own pixels.
  void add_image(const std::vector<detect::Detection>& detections,
                 const std::vector<TruthBox>& truth);

  /// The metrics over the images added so far (all zero for none); more may be added after.
  DetectionMetrics compute() const;

 private:
  struct Scored {
    double score;
    bool true_positive;
    int cls;
  };
  DetectionMetricsOptions options_;
  std::vector<Scored> scored_;
  std::array<int, core::kNumConeClasses> truth_count_{};
  int ignored_overlapped_ = 0;
  struct Matched {
    double height, iou, dx, dy, dw, dh;  // truth height; detection minus truth, px
  };
  std::vector<Matched> matched_;       // at the operating threshold
  std::vector<double> truth_heights_;  // every counted truth box, px
  struct FalsePositive {
    double height;  // px, the detection's
    bool background;
  };
  std::vector<FalsePositive> false_positives_by_height_;  // at the operating threshold
  int detections_at_threshold_ = 0, true_positives_at_threshold_ = 0;
  std::array<std::array<int, core::kNumConeClasses>, core::kNumConeClasses> confused_{};
  std::array<int, core::kNumConeClasses> missed_{};
  DetectionMetrics::FalsePositives false_positives_;
};

/// Average precision with all-point interpolation (VOC 2010+): the area under the precision
/// envelope over recall. Inputs sorted by descending score.
double average_precision(const std::vector<bool>& true_positive_by_score, int truth_count);

/// The metrics as JSON: "map50", "precision", "recall", "per_class" (name -> AP),
/// "median_iou_by_height" (list of {"lo_px","hi_px","n","median_iou"}), and
/// "median_box_error_by_height" (list of {"lo_px","hi_px","n","dx_px","dy_px","dw_px","dh_px"}:
/// the signed median offsets of HeightBin), "confusion" (truth class name -> {"missed": n,
/// detected class name -> n}: DetectionMetrics::confused and missed), "false_positives"
/// ({"duplicate","wrong_class","poorly_placed","background"}), "recall_by_height" (list of
/// {"lo_px","hi_px","truth","found","recall"}: HeightBin::truth, n and recall),
/// "false_positives_by_height" (list of {"lo_px","hi_px","false_positives","background"}:
/// HeightBin::false_positives and false_positives_background, by the detection's height).
nlohmann::json to_json(const DetectionMetrics& m);

/// How evaluate_detector() feeds the images to the detector.
struct DetectorInputOptions {
  /// Each image is resized by these factors before the detector sees it, and the detections
  /// are mapped back to the image's own pixels, where they are scored against its labels.
  /// For a set exported stretched (e.g. 16:9 frames squeezed to 640x640: x 1.78, y 1) this
  /// shows the detector its cones at their true shape. 1, 1 = as stored.
  double scale_x = 1, scale_y = 1;
  /// When set, detections and truth boxes the mask covers (ignore_mask_options) are left out
  /// of the score on both sides, as boxes below min_height_px are: the car's own body or a
  /// burnt-in overlay, where a camera's frames hold no cone to find (detect::ImageMask). The
  /// mask is in the pixels of the images as stored, any resolution of their aspect ratio.
  std::optional<detect::ImageMask> ignore_mask;
  detect::ImageMaskOptions ignore_mask_options;  ///< how much of a box the mask must cover
  /// Empty when valid, else what is wrong (factors must lie in (0, 8]; the mask's options).
  std::string validate() const;
};

/// What evaluate_detector() ran over.
struct DetectorEvalReport {
  DetectionMetrics metrics;   ///< over the images scored, masked boxes left out
  int images = 0;             ///< images scored
  int skipped = 0;            ///< images that could not be read or run (named through `log`)
  int masked_truth = 0;       ///< truth boxes left out under DetectorInputOptions::ignore_mask
  int masked_detections = 0;  ///< detections left out so, at any score
  double seconds = 0;         ///< wall time of the whole run (reading, detecting, drawing), s
};

/// Runs `detector` over every image of the datasets and scores it. The detector's own score
/// threshold should be low (e.g. 0.01) so that the PR curve is complete; precision and recall
/// are taken at options.score_threshold. `log` gets skipped images and progress.
/// `draw`, when given, is called for each image with its truth and detections (for
/// pictures), both in the image's own pixels. Throws std::invalid_argument when `input` is
/// invalid.
DetectorEvalReport evaluate_detector(
    detect::Detector& detector, const std::vector<io::YoloDataset>& datasets,
    const DetectionMetricsOptions& options, const std::function<void(const std::string&)>& log,
    const std::function<void(const io::YoloSample&, const std::vector<detect::Detection>&)>& draw =
        nullptr,
    const DetectorInputOptions& input = {});

/// The image with its truth boxes (thin, white) and the detections at or above
/// `score_threshold` (thick, in the class's colour, with the score).
cv::Mat draw_detections(const cv::Mat& image, const std::vector<io::YoloBox>& truth,
                        const std::vector<detect::Detection>& detections, double score_threshold);

/// The all-class precision-recall curve.
Plot pr_curve_plot(const DetectionMetrics& m, const std::string& title);
/// Median IoU of matched boxes by box height (the paper's IoU-by-size figure).
Plot iou_by_height_plot(const DetectionMetrics& m, const std::string& title);

}  // namespace conesight::eval
