#pragma once
// The keypoint network's loss (paper V-C; internal: libtorch types).
//   MSE(coordinates) + g_horz * (2 - V12.V34 - V34.V56)
//                    + g_vert * (4 - V01.V13 - V13.V35 - V02.V24 - V24.V46)
// Vij is the unit vector from keypoint i to keypoint j (order top, mid_L_top, mid_R_top,
// mid_L_bot, mid_R_bot, bot_L, bot_R): the horizontal term rewards parallel stripe edges,
// the vertical one straight cone flanks. Both vanish for points on exact straight edges.

#include <torch/torch.h>

#include "conesight/train/keypoint_training.h"

namespace conesight::train::internal {

struct KeypointLossTerms {
  torch::Tensor total, coord, horz, vert;  // scalars, means over the batch
};

/// pred, target: [B, 7, 2] keypoints (any consistent unit, e.g. fractions of the crop).
KeypointLossTerms keypoint_loss(const torch::Tensor& pred, const torch::Tensor& target,
                                const KeypointLossGains& gains);

}  // namespace conesight::train::internal
