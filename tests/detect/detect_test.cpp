// Scope: detect — anchors by k-means on a known set, YOLO box encoding round trip, NMS.
#include <gtest/gtest.h>

#include <cmath>

#include "conesight/core/random.h"
#include "conesight/detect/anchors.h"
#include "conesight/detect/boxes.h"

namespace conesight::detect {
namespace {

TEST(Anchors, KMeansFindsTheSizesOfAKnownSet) {
  // Three tight groups of box sizes: the anchors must land on the groups' centres.
  const std::vector<BoxSize> centres = {{6, 9}, {20, 30}, {60, 95}};
  std::vector<BoxSize> boxes;
  core::Rng rng(3);
  for (const auto& c : centres)
    for (int i = 0; i < 50; ++i)
      boxes.push_back({c.width * rng.uniform(0.95, 1.05), c.height * rng.uniform(0.95, 1.05)});
  const AnchorResult r = kmeans_anchors(boxes, 3, 7);
  ASSERT_EQ(r.anchors.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.anchors[i].width, centres[i].width, 0.05 * centres[i].width);
    EXPECT_NEAR(r.anchors[i].height, centres[i].height, 0.05 * centres[i].height);
  }
  // Within +-5 % in each side the worst IoU with the right anchor is 0.9^2/1 ~ 0.82.
  EXPECT_GT(r.mean_best_iou, 0.85);
  EXPECT_THROW(kmeans_anchors({}, 3), std::invalid_argument);
  EXPECT_THROW(kmeans_anchors(boxes, 0), std::invalid_argument);
  // Same seed, same anchors.
  const AnchorResult again = kmeans_anchors(boxes, 3, 7);
  EXPECT_EQ(again.anchors[1].width, r.anchors[1].width);
}

TEST(Anchors, SizeIou) {
  EXPECT_DOUBLE_EQ(size_iou({10, 10}, {10, 10}), 1.0);
  EXPECT_DOUBLE_EQ(size_iou({10, 10}, {5, 10}), 0.5);
}

TEST(Boxes, DecodingInvertsEncoding) {
  const BoxSize anchor{12, 20};
  for (double stride : {8.0, 16.0, 32.0}) {
    const core::Box box{101.3, 57.9, 117.0, 84.2};
    const BoxEncoding e = encode_box(box, anchor, stride);
    const core::Box back = decode_box(e, anchor, stride);
    EXPECT_NEAR(back.x_min, box.x_min, 1e-9);
    EXPECT_NEAR(back.y_min, box.y_min, 1e-9);
    EXPECT_NEAR(back.x_max, box.x_max, 1e-9);
    EXPECT_NEAR(back.y_max, box.y_max, 1e-9);
    // The cell holds the centre.
    const double cx = (box.x_min + box.x_max) / 2 + 0.5;
    EXPECT_LE(e.cell_x * stride, cx);
    EXPECT_GT((e.cell_x + 1) * stride, cx);
  }
}

NmsOptions nms(double iou, bool class_agnostic = true, int max_detections = 300,
               double fusion_iou = 0) {
  NmsOptions o;
  o.iou_threshold = iou;
  o.class_agnostic = class_agnostic;
  o.max_detections = max_detections;
  o.fusion_iou = fusion_iou;
  return o;
}

TEST(Boxes, NmsKeepsTheHigherBoxAndRespectsTheThreshold) {
  std::vector<Detection> d = {
      {core::ConeClass::kBlue, {0, 0, 10, 20}, 0.6},
      {core::ConeClass::kBlue, {1, 0, 11, 20}, 0.9},     // IoU 0.82 with the first
      {core::ConeClass::kYellow, {30, 0, 40, 20}, 0.5},  // elsewhere
      {core::ConeClass::kYellow, {5, 0, 15, 20}, 0.7},   // IoU 0.43 with the best blue
  };
  const auto kept = non_max_suppression(d, nms(0.5));
  ASSERT_EQ(kept.size(), 3u);
  EXPECT_DOUBLE_EQ(kept[0].score, 0.9);  // the higher of the overlapping pair
  EXPECT_DOUBLE_EQ(kept[1].score, 0.7);
  // Aggressive threshold: the 0.43-overlap box goes too.
  EXPECT_EQ(non_max_suppression(d, nms(0.3)).size(), 2u);
  // Per class: a yellow box does not suppress a blue one.
  EXPECT_EQ(non_max_suppression(d, nms(0.3, false)).size(), 3u);
  EXPECT_EQ(non_max_suppression(d, nms(0.5, true, 1)).size(), 1u);
}

TEST(Boxes, WeightedNmsAveragesTheBoxesItSuppresses) {
  std::vector<Detection> d = {
      {core::ConeClass::kBlue, {0, 0, 10, 20}, 0.3},     // IoU 0.82 with the best
      {core::ConeClass::kBlue, {1, 0, 11, 20}, 0.6},     // the best
      {core::ConeClass::kYellow, {5, 0, 15, 20}, 0.5},   // IoU 0.43: suppressed, not fused
      {core::ConeClass::kYellow, {30, 0, 40, 20}, 0.4},  // elsewhere: alone
  };
  // Plain NMS keeps the best box as it is.
  const auto plain = non_max_suppression(d, nms(0.3, true, 300, 0));
  ASSERT_EQ(plain.size(), 2u);
  EXPECT_DOUBLE_EQ(plain[0].box.x_min, 1);
  const auto fused = non_max_suppression(d, nms(0.3, true, 300, 0.6));
  ASSERT_EQ(fused.size(), 2u);
  // (0.6 * 1 + 0.3 * 0) / 0.9 and (0.6 * 11 + 0.3 * 10) / 0.9; score and class stay.
  EXPECT_NEAR(fused[0].box.x_min, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(fused[0].box.x_max, 32.0 / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(fused[0].box.y_max, 20);
  EXPECT_DOUBLE_EQ(fused[0].score, 0.6);
  EXPECT_EQ(fused[0].cone_class, core::ConeClass::kBlue);
  EXPECT_DOUBLE_EQ(fused[1].box.x_min, 30);
  // A fusion threshold above their overlap fuses nothing.
  EXPECT_DOUBLE_EQ(non_max_suppression(d, nms(0.3, true, 300, 0.9))[0].box.x_min, 1);
}

TEST(Boxes, SoftNmsKeepsAnOverlappedBoxDownWeightedAndDropsDuplicates) {
  std::vector<Detection> d = {
      {core::ConeClass::kBlue, {0, 0, 10, 20}, 0.9},
      {core::ConeClass::kBlue, {5, 0, 15, 20}, 0.8},   // IoU 1/3: a cone half behind it
      {core::ConeClass::kBlue, {1, 0, 11, 20}, 0.85},  // IoU 0.82: the same cone again
      {core::ConeClass::kBlue, {40, 0, 50, 20}, 0.3},  // elsewhere
  };
  NmsOptions o = nms(0.3);
  ASSERT_EQ(non_max_suppression(d, o).size(), 2u);  // hard: the half-hidden cone goes
  o.soft_sigma = 0.1;
  o.soft_max_iou = 0.7;
  const auto soft = non_max_suppression(d, o);
  ASSERT_EQ(soft.size(), 3u);  // the duplicate still goes
  EXPECT_DOUBLE_EQ(soft[0].score, 0.9);
  EXPECT_DOUBLE_EQ(soft[1].score, 0.3);
  EXPECT_NEAR(soft[2].score, 0.8 * std::exp(-(1.0 / 9.0) / 0.1), 1e-12);
  EXPECT_DOUBLE_EQ(soft[2].box.x_min, 5);
  // Below min_score it goes after all.
  o.min_score = 0.5;
  EXPECT_EQ(non_max_suppression(d, o).size(), 1u);
}

TEST(Boxes, SoftNmsFusesTheDuplicatesAsWeightedNmsDoes) {
  std::vector<Detection> d = {
      {core::ConeClass::kBlue, {1, 0, 11, 20}, 0.6},
      {core::ConeClass::kBlue, {0, 0, 10, 20}, 0.3},  // IoU 0.82: fused and dropped
  };
  NmsOptions o = nms(0.3, true, 300, 0.6);
  o.soft_sigma = 0.1;
  o.soft_max_iou = 0.7;
  const auto fused = non_max_suppression(d, o);
  ASSERT_EQ(fused.size(), 1u);
  EXPECT_NEAR(fused[0].box.x_min, 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(fused[0].box.x_max, 32.0 / 3.0, 1e-12);
}

// With sigma 0.1 and the NMS at 0.3 a down-weighted box keeps at most exp(-0.9) = 0.41 of its
// score, so at an operating score of 0.5 soft NMS keeps exactly what hard NMS keeps, and fuses
// the same boxes into them.
TEST(Boxes, AtTheOperatingScoreSoftNmsKeepsWhatHardNmsKeeps) {
  core::Rng rng(7);
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<Detection> d;
    for (int i = 0; i < 150; ++i) {
      const double x = rng.uniform(0, 200), y = rng.uniform(0, 200);
      const double w = rng.uniform(5, 40), h = rng.uniform(5, 40);
      d.push_back({core::ConeClass::kBlue, {x, y, x + w, y + h}, rng.uniform(0.01, 1)});
    }
    NmsOptions o = nms(0.3, true, 300, trial % 2 == 0 ? 0.0 : 0.4);
    o.min_score = 0.5;
    const auto hard = non_max_suppression(d, o);
    o.soft_sigma = 0.1;
    o.soft_max_iou = 0.7;
    const auto soft = non_max_suppression(d, o);
    ASSERT_EQ(hard.size(), soft.size());
    for (std::size_t k = 0; k < hard.size(); ++k) {
      EXPECT_DOUBLE_EQ(hard[k].score, soft[k].score);
      EXPECT_NEAR(hard[k].box.x_min, soft[k].box.x_min, 1e-9);
      EXPECT_NEAR(hard[k].box.y_max, soft[k].box.y_max, 1e-9);
    }
    // Without the floor soft NMS keeps more, none of them at 0.41 of their score or more.
    o.min_score = 0;
    EXPECT_GT(non_max_suppression(d, o).size(), hard.size());
  }
}

}  // namespace
}  // namespace conesight::detect
