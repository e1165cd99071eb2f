#pragma once
// The paper's five-term YOLO loss (internal: libtorch types).
//   g_cls*CE(class) + g_BG*BCE(background conf) + g_FG*BCE(foreground conf)
//   + g_xy*(MSE x + MSE y) + g_wh*(MSE w + MSE h)
// Each term is a mean over its own elements: x, y, w, h, class and foreground over the
// anchors that hold a cone (the best anchor by shape, at the cell of the cone's centre),
// background over all other anchors except those whose predicted box already overlaps a cone
// by ignore_iou (YOLOv3's ignore rule). The paper's gains were tuned for these means.

#include <torch/torch.h>

#include <vector>

#include "conesight/detect/network.h"
#include "conesight/io/yolo_dataset.h"
#include "conesight/train/detector_training.h"

namespace conesight::train::internal {

struct LossTerms {
  torch::Tensor total, xy, wh, cls, fg, bg;  // scalars; the terms before their gains
};

/// heads: the network's raw outputs (finest first); truth: the boxes of each image of the
/// batch, in input pixels.
LossTerms yolo_loss(const std::vector<torch::Tensor>& heads,
                    const std::vector<std::vector<io::YoloBox>>& truth,
                    const detect::NetworkConfig& config, const LossGains& gains);

}  // namespace conesight::train::internal
