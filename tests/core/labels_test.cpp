// Scope: core label boxes — IoU and the box of a resized image.
#include "conesight/core/labels.h"

#include <gtest/gtest.h>

namespace conesight::core {
namespace {

TEST(Box, ResizedBoxCoversTheSamePixelsOfTheResizedImage) {
  // Columns 10..19 (edges 9.5, 19.5) of an image doubled are columns 20..39 (19.5, 39.5);
  // the whole image [-0.5, W - 0.5) maps onto the whole resized image.
  const Box b = resized_box({9.5, 4.5, 19.5, 9.5}, 2, 3);
  EXPECT_DOUBLE_EQ(b.x_min, 19.5);
  EXPECT_DOUBLE_EQ(b.x_max, 39.5);
  EXPECT_DOUBLE_EQ(b.y_min, 14.5);
  EXPECT_DOUBLE_EQ(b.y_max, 29.5);
  const Box whole = resized_box({-0.5, -0.5, 99.5, 49.5}, 0.5, 0.5);
  EXPECT_DOUBLE_EQ(whole.x_min, -0.5);
  EXPECT_DOUBLE_EQ(whole.x_max, 49.5);
  EXPECT_DOUBLE_EQ(whole.y_max, 24.5);
  // And back.
  const Box back = resized_box(b, 0.5, 1.0 / 3);
  EXPECT_NEAR(back.x_min, 9.5, 1e-12);
  EXPECT_NEAR(back.y_max, 9.5, 1e-12);
}

TEST(Box, IouOfOverlappingAndDisjointBoxes) {
  EXPECT_DOUBLE_EQ(iou({0, 0, 10, 10}, {0, 0, 10, 10}), 1.0);
  EXPECT_DOUBLE_EQ(iou({0, 0, 10, 10}, {5, 0, 15, 10}), 50.0 / 150.0);
  EXPECT_DOUBLE_EQ(iou({0, 0, 10, 10}, {20, 0, 30, 10}), 0.0);
}

}  // namespace
}  // namespace conesight::core
