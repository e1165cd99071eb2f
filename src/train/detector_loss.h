#pragma once
// The paper's five-term YOLO loss (internal: libtorch types), and an optional sixth term.
//   g_cls*CE(class) + g_BG*BCE(background conf) + g_FG*BCE(foreground conf)
//   + g_xy*(MSE x + MSE y) + g_wh*(MSE w + MSE h)
// Each term is a mean over its own elements: x, y, w, h, class and foreground over the
// anchors that hold a cone (assign_positives),
// background over all other anchors except those whose predicted box already overlaps a cone
// by ignore_iou (YOLOv3's ignore rule). The paper's gains were tuned for these means.

#include <torch/torch.h>

#include <vector>

#include "conesight/detect/network.h"
#include "conesight/io/yolo_dataset.h"
#include "conesight/train/detector_training.h"

namespace conesight::train::internal {

/// One anchor slot that holds a cone: its targets (x, y as the centre's offsets from the
/// cell's corner, in cells: in [0, 1] at the centre's own cell, (-0.5, 1.5) at a neighbour;
/// w, h as log ratios to the anchor) and class.
struct Positive {
  int head = 0;
  long index = 0;  ///< into the head's [B, A, H, W] cells
  float tx = 0, ty = 0, tw = 0, th = 0;
  float anchor_w = 0, anchor_h = 0;  ///< the anchor's size in cells of its head
  long cls = 0;
};

/// Which anchor slots train on which cone: each cone its best-fitting anchor by shape (size
/// IoU) at the cell of its centre, the next best one when that slot is already another cone's,
/// and every further anchor whose size IoU is at least gains.extra_anchor_iou (0: none, the
/// YOLOv3 rule); with gains.neighbour_cells each of those anchors also at the nearer
/// horizontal and the nearer vertical neighbour cell of the centre (needs config.xy_scale >= 2
/// to reach their offsets; ignored below). head_sizes: (H, W) of each head.
std::vector<Positive> assign_positives(const std::vector<std::vector<io::YoloBox>>& truth,
                                       const detect::NetworkConfig& config,
                                       const std::vector<std::pair<long, long>>& head_sizes,
                                       const LossGains& gains);

struct LossTerms {
  torch::Tensor total, xy, wh, cls, fg, bg;  // scalars; the terms before their gains
  torch::Tensor iou;  // mean 1 - CIoU over the positives (in total only when its gain is > 0)
};

/// Complete IoU (Zheng et al. 2020) of each row's boxes, [N, 4] as (centre x, centre y, width,
/// height) in one unit: IoU - (centre distance / enclosing diagonal)^2 - alpha * v, where v
/// measures the aspects' mismatch and alpha = v / (1 - IoU + v) is held constant (no gradient).
/// In (-1.5, 1]; 1 only for equal boxes. Widths and heights must be > 0.
torch::Tensor complete_iou(const torch::Tensor& pred, const torch::Tensor& truth);

/// IoU of each row's boxes, [N, 4] as (centre x, centre y, width, height) in one unit.
torch::Tensor box_iou(const torch::Tensor& a, const torch::Tensor& b);

/// The centre offsets in cells that raw x / y outputs decode to: xy_scale * sigmoid(t) -
/// (xy_scale - 1) / 2 (detect::decode_box).
torch::Tensor decode_offset(const torch::Tensor& t, double xy_scale);

/// heads: the network's raw outputs (finest first); truth: the boxes of each image of the
/// batch, in input pixels.
LossTerms yolo_loss(const std::vector<torch::Tensor>& heads,
                    const std::vector<std::vector<io::YoloBox>>& truth,
                    const detect::NetworkConfig& config, const LossGains& gains);

}  // namespace conesight::train::internal
