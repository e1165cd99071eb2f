#include "keypoint_loss.h"

namespace conesight::train::internal {
namespace {

// Unit vectors from keypoint i to keypoint j, [B, 2].
torch::Tensor unit(const torch::Tensor& p, int i, int j) {
  const torch::Tensor v = p.select(1, j) - p.select(1, i);
  // The epsilon keeps the gradient finite when two predicted points coincide.
  return v / (v.norm(2, 1, true) + 1e-9);
}

torch::Tensor rowwise_dot(const torch::Tensor& a, const torch::Tensor& b) { return (a * b).sum(1); }

}  // namespace

KeypointLossTerms keypoint_loss(const torch::Tensor& pred, const torch::Tensor& target,
                                const KeypointLossGains& g) {
  KeypointLossTerms t;
  t.coord = torch::mse_loss(pred, target);
  const torch::Tensor v12 = unit(pred, 1, 2), v34 = unit(pred, 3, 4), v56 = unit(pred, 5, 6);
  t.horz = (2 - rowwise_dot(v12, v34) - rowwise_dot(v34, v56)).mean();
  const torch::Tensor v01 = unit(pred, 0, 1), v13 = unit(pred, 1, 3), v35 = unit(pred, 3, 5);
  const torch::Tensor v02 = unit(pred, 0, 2), v24 = unit(pred, 2, 4), v46 = unit(pred, 4, 6);
  t.vert = (4 - rowwise_dot(v01, v13) - rowwise_dot(v13, v35) - rowwise_dot(v02, v24) -
            rowwise_dot(v24, v46))
               .mean();
  t.total = t.coord + g.horz * t.horz + g.vert * t.vert;
  return t;
}

}  // namespace conesight::train::internal
