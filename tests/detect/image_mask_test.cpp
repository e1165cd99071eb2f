// Scope: detect — the ignore mask: the share of a box it covers (at the mask's own resolution
// and at another of the same aspect), which detections it drops, and its bad input (a missing,
// unreadable, blank or wrongly shaped mask).
#include "conesight/detect/image_mask.h"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "support/scratch.h"

namespace conesight::detect {
namespace {

// 800x320 with the bottom 100 rows masked (a car's nose) and a 40x40 overlay at the top right.
cv::Mat nose_mask() {
  cv::Mat m(320, 800, CV_8UC1, cv::Scalar(0));
  m.rowRange(220, 320).setTo(255);
  m(cv::Rect(740, 10, 40, 40)).setTo(255);
  return m;
}

TEST(ImageMask, CoveredFractionOfABoxAtTwoResolutions) {
  const ImageMask mask(nose_mask());
  EXPECT_NEAR(mask.masked_fraction(), (100.0 * 800 + 1600) / (800 * 320), 1e-12);
  // Box edges: pixel i spans i - 0.5 .. i + 0.5, so rows 200..239 are the box [199.5, 239.5).
  const core::Box half_on{99.5, 199.5, 119.5, 239.5};
  EXPECT_NEAR(*mask.covered_fraction(half_on, {800, 320}), 0.5, 1e-12);
  EXPECT_NEAR(*mask.covered_fraction({99.5, 9.5, 119.5, 49.5}, {800, 320}), 0.0, 1e-12);
  EXPECT_NEAR(*mask.covered_fraction({739.5, 9.5, 779.5, 49.5}, {800, 320}), 1.0, 1e-12);
  // The same box in the 1600x640 image the mask was not drawn at: the same share.
  const core::Box doubled{199.5, 399.5, 239.5, 479.5};
  EXPECT_NEAR(*mask.covered_fraction(doubled, {1600, 640}), 0.5, 1e-12);
  // Half of a box off the image counts as unmasked: a quarter of the area is on the nose.
  EXPECT_NEAR(*mask.covered_fraction({-20.5, 199.5, 19.5, 239.5}, {800, 320}), 0.25, 1e-12);
  EXPECT_EQ(*mask.covered_fraction({10, 10, 10, 20}, {800, 320}), 0.0);  // empty box
}

TEST(ImageMask, DropsTheBoxesItCoversAndKeepsTheOrder) {
  const ImageMask mask(nose_mask());
  const std::vector<Detection> dets = {
      {core::ConeClass::kBlue, {99.5, 199.5, 119.5, 239.5}, 0.9},     // half on the nose
      {core::ConeClass::kYellow, {300.5, 150.5, 320.5, 210.5}, 0.8},  // above it
      {core::ConeClass::kOrange, {400.5, 250.5, 420.5, 300.5}, 0.7},  // on it
      {core::ConeClass::kBlue, {99.5, 209.5, 119.5, 239.5}, 0.6}};    // two thirds on it
  ImageMaskOptions o;
  int removed = -1;
  const auto kept = mask.keep_unmasked(dets, {800, 320}, o, &removed);
  ASSERT_TRUE(kept.ok()) << kept.error().message;
  ASSERT_EQ(kept->size(), 1u);
  EXPECT_EQ((*kept)[0].score, 0.8);
  EXPECT_EQ(removed, 3);
  o.max_covered_fraction = 0.6;  // the half-covered box stays now, before the other kept one
  const auto kept_more = mask.keep_unmasked(dets, {800, 320}, o);
  ASSERT_EQ(kept_more->size(), 2u);
  EXPECT_EQ((*kept_more)[0].score, 0.9);
  EXPECT_EQ((*kept_more)[1].score, 0.8);
  o.max_covered_fraction = 0;
  EXPECT_NE(o.validate().find("max_covered_fraction"), std::string::npos);
  o.max_covered_fraction = 1;
  EXPECT_EQ(o.validate(), "");
}

TEST(ImageMask, BadMasksAreNamed) {
  const auto missing = ImageMask::load("/nonexistent/nose.png");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("/nonexistent/nose.png"), std::string::npos);
  const std::string garbage = testing::scratch_file("mask_garbage.png").string();
  std::ofstream(garbage) << "not a png";
  const auto unreadable = ImageMask::load(garbage);
  ASSERT_FALSE(unreadable.ok());
  EXPECT_NE(unreadable.error().message.find("not an image"), std::string::npos);
  const std::string blank = testing::scratch_file("mask_blank.png").string();
  cv::imwrite(blank, cv::Mat(320, 800, CV_8UC1, cv::Scalar(0)));
  const auto nothing = ImageMask::load(blank);
  ASSERT_FALSE(nothing.ok());
  EXPECT_NE(nothing.error().message.find("masks nothing"), std::string::npos);
  // A colour mask loads: any channel above 0 is masked.
  const std::string colour = testing::scratch_file("mask_colour.png").string();
  cv::Mat c(320, 800, CV_8UC3, cv::Scalar(0, 0, 0));
  c.rowRange(220, 320).setTo(cv::Scalar(0, 0, 200));
  cv::imwrite(colour, c);
  const auto loaded = ImageMask::load(colour);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  EXPECT_NEAR(loaded->masked_fraction(), 100.0 / 320, 1e-12);
  // An image of another shape than the mask's is an error, not a silent stretch.
  const auto wrong = loaded->covered_fraction({10, 10, 20, 20}, {640, 640});
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.error().message.find("aspect"), std::string::npos);
  EXPECT_NE(wrong.error().message.find(colour), std::string::npos);
}

}  // namespace
}  // namespace conesight::detect
