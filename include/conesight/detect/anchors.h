#pragma once
/// @file
/// YOLO anchor boxes from the training boxes (paper V-B): k-means on (width, height) with the
/// distance 1 - IoU of boxes aligned at a common corner, so large and small boxes weigh alike.

#include <cstdint>
#include <vector>

namespace conesight::detect {

/// A box size in pixels.
struct BoxSize {
  double width = 0, height = 0;  ///< px; anchors are at the network input's scale
};

/// IoU of two boxes of these sizes sharing a corner.
double size_iou(const BoxSize& a, const BoxSize& b);

/// What kmeans_anchors found: the anchors of its best restart and how well they fit.
struct AnchorResult {
  std::vector<BoxSize> anchors;  ///< sorted by area, smallest first
  double mean_best_iou = 0;      ///< mean over the boxes of the IoU with their best anchor
  int iterations = 0;            ///< of the best restart; max_iterations: stopped unconverged
};

/// k-means with 1 - IoU distance, k-means++ initialisation from the seed, and the best of
/// `restarts` runs (highest mean IoU). Precondition: k >= 1; fewer distinct boxes than k gives
/// fewer anchors. Throws std::invalid_argument for k < 1 or no boxes.
AnchorResult kmeans_anchors(const std::vector<BoxSize>& boxes, int k, std::uint64_t seed = 1,
                            int restarts = 5, int max_iterations = 300);

}  // namespace conesight::detect
