#pragma once
/// @file
/// Detector outputs: YOLOv3 box encoding/decoding on a grid with anchors, and non-maximum
/// suppression. Shared by every backend so that they decode and suppress alike.

#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/labels.h"
#include "conesight/detect/anchors.h"

namespace conesight::detect {

/// One detected cone, in pixels of the detector's input image (box edges).
struct Detection {
  core::ConeClass cone_class = core::ConeClass::kBlue;  ///< the most probable class
  core::Box box;                                        ///< pixel edges, clipped to the image
  double score = 0;                                     ///< objectness x class probability, 0..1
};

/// YOLOv3 regression targets of one box for one anchor at one grid cell:
/// centre = (s * sigmoid(tx) - (s - 1) / 2 + cell) * stride, size = anchor * exp(tw), with s
/// the network's `xy_scale` (1 = YOLOv3).
struct BoxEncoding {
  double tx = 0, ty = 0, tw = 0, th = 0;  ///< tx, ty before the sigmoid; tw, th log size ratios
  int cell_x = 0, cell_y = 0;  ///< grid column and row, not checked against the grid's size
};

/// Encodes a box (pixel edges) for an anchor on a grid of `stride` px. The cell is the one that
/// holds the box centre. Precondition: box and anchor sizes > 0, xy_scale >= 1.
BoxEncoding encode_box(const core::Box& box, const BoxSize& anchor, double stride,
                       double xy_scale = 1.0);

/// Inverse of encode_box (any cell: with xy_scale > 1 a cell reaches past its own edges).
core::Box decode_box(const BoxEncoding& e, const BoxSize& anchor, double stride,
                     double xy_scale = 1.0);

/// How non_max_suppression keeps boxes.
struct NmsOptions {
  /// A box overlapping a kept, higher-scored one by this IoU or more is dropped (or, with
  /// `soft_sigma` > 0, down-weighted). Low on purpose: the paper drops overlapping, occluded
  /// cones, whose 3D estimate would be poor anyway.
  double iou_threshold = 0.3;
  bool class_agnostic = true;  ///< suppress across classes (a cone has one colour)
  int max_detections = 300;    ///< at most this many boxes are kept
  /// Weighted NMS: with `fusion_iou` > 0 each kept box becomes the score-weighted mean (pixel
  /// edges) of itself and the boxes it overlaps at IoU >= `fusion_iou`: the network predicts a
  /// cone from several anchors and cells, and their mean places the box better than the best
  /// one alone. A suppressed box fuses into the kept box it overlaps most. Scores and classes
  /// stay the kept box's. 0 = plain NMS.
  double fusion_iou = 0;
  /// Soft NMS (Bodla et al. 2017, Gaussian): with `soft_sigma` > 0 a box overlapping a kept
  /// one by IoU in [`iou_threshold`, `soft_max_iou`) is not dropped but its score multiplied
  /// by exp(-IoU^2 / `soft_sigma`); at `soft_max_iou` (or `iou_threshold`, if higher) or more
  /// it is dropped as a duplicate of the same cone. A cone half hidden behind a nearer one then
  /// stays in the ranked list at a low score instead of vanishing. 0 = hard NMS.
  double soft_sigma = 0;
  double soft_max_iou = 1;  ///< see `soft_sigma`; in (0, 1]
  /// Boxes whose score (after soft NMS's down-weighting) is below this are dropped.
  double min_score = 0;
};

/// Greedy non-maximum suppression: boxes by descending score, each kept box suppressing (or,
/// soft, down-weighting) the boxes it overlaps; see NmsOptions. Returns the kept boxes, highest
/// score first.
std::vector<Detection> non_max_suppression(std::vector<Detection> detections,
                                           const NmsOptions& options = {});

}  // namespace conesight::detect
