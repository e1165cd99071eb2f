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

/// Greedy non-maximum suppression: boxes by descending score; a box is dropped when its IoU
/// with a kept box reaches `iou_threshold` (the paper drops overlapping, occluded cones on
/// purpose, so a low threshold is right). `class_agnostic` suppresses across classes (a cone
/// has one colour). Keeps at most `max_detections`.
/// With `fusion_iou` > 0 each kept box becomes the score-weighted mean (pixel edges) of itself
/// and the boxes it suppresses at IoU >= `fusion_iou` (weighted NMS): the network predicts a
/// cone from several anchors and cells, and their mean places the box better than the best
/// one alone. A suppressed box fuses into the kept box it overlaps most. Scores and classes
/// stay the kept box's. 0 = plain NMS.
std::vector<Detection> non_max_suppression(std::vector<Detection> detections, double iou_threshold,
                                           bool class_agnostic = true, int max_detections = 300,
                                           double fusion_iou = 0);

}  // namespace conesight::detect
