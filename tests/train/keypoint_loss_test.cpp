// Scope: train — the keypoint loss: its geometric terms vanish for keypoints on exact straight
// cone flanks with parallel stripes and grow when a point leaves its edge; the coordinate
// term is the MSE.
#include "train/keypoint_loss.h"

#include <gtest/gtest.h>

namespace conesight::train::internal {
namespace {

// An upright cone's 7 keypoints on exact straight flanks: apex (0.5, 0.1), base corners
// (0.2, 0.9) and (0.8, 0.9); stripe edges at fractions 0.35 and 0.6 of the height.
torch::Tensor exact_cone() {
  auto on = [](double f, double side) {
    return std::array<float, 2>{static_cast<float>(0.5 + side * 0.3 * f),
                                static_cast<float>(0.1 + 0.8 * f)};
  };
  std::vector<float> v;
  for (const auto& p :
       {on(0, 0), on(0.35, -1), on(0.35, 1), on(0.6, -1), on(0.6, 1), on(1, -1), on(1, 1)}) {
    v.push_back(p[0]);
    v.push_back(p[1]);
  }
  return torch::tensor(v).view({1, 7, 2});
}

TEST(KeypointLoss, GeometricTermsVanishOnExactStraightEdges) {
  const torch::Tensor p = exact_cone();
  const KeypointLossTerms t = keypoint_loss(p, p, {});
  EXPECT_NEAR(t.horz.item<double>(), 0.0, 1e-6);
  EXPECT_NEAR(t.vert.item<double>(), 0.0, 1e-6);
  EXPECT_NEAR(t.total.item<double>(), 0.0, 1e-6);
}

TEST(KeypointLoss, APointOffItsEdgeRaisesTheGeometricTermsAndPullsItBack) {
  const torch::Tensor target = exact_cone();
  torch::Tensor p = target.clone();
  p[0][3][1] += 0.05f;  // mid_L_bot pushed down: off the left flank and off its stripe line
  p.set_requires_grad(true);
  const KeypointLossTerms t = keypoint_loss(p, target, {});
  EXPECT_GT(t.vert.item<double>(), 1e-4);
  EXPECT_GT(t.horz.item<double>(), 1e-4);
  EXPECT_NEAR(t.coord.item<double>(), 0.05 * 0.05 / 14, 1e-7);  // one of 14 numbers off
  t.total.backward();
  // Descending the gradient moves the point back up (-y).
  EXPECT_GT(p.grad()[0][3][1].item<double>(), 0.0);
  // With both gains zero only the MSE is left.
  const KeypointLossTerms mse = keypoint_loss(p.detach(), target, {0, 0});
  EXPECT_NEAR(mse.total.item<double>(), mse.coord.item<double>(), 1e-12);
}

}  // namespace
}  // namespace conesight::train::internal
