// Scope: train — the distractor augmentation: it draws on the image but never on a cone's box,
// repeats with the seed, is off by default without changing the random stream, and its
// options are validated; the haze: more at the top than at the bottom, hue kept, off by default;
// the mosaic: each of its four rectangles holds its own image's pixels and boxes, boxes cut off
// by a rectangle's edge go, it repeats with the seed, its probability is validated; another
// camera's response keeps each cone colour apart from the others; the motion blur smears
// sideways without moving anything.
#include "conesight/train/augment.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "conesight/core/random.h"

namespace conesight::train {
namespace {

// An 800x320 grey road with four cone-sized boxes painted in the cones' colours.
cv::Mat scene(std::vector<io::YoloBox>& boxes) {
  cv::Mat img(320, 800, CV_8UC3, cv::Scalar(110, 110, 110));
  const core::Box b[] = {
      {100, 150, 120, 180}, {300, 140, 330, 190}, {500, 200, 560, 290}, {700, 120, 708, 133}};
  for (const auto& x : b) {
    boxes.push_back({core::ConeClass::kBlue, x});
    cv::rectangle(img, cv::Point(static_cast<int>(x.x_min), static_cast<int>(x.y_min)),
                  cv::Point(static_cast<int>(x.x_max), static_cast<int>(x.y_max)),
                  cv::Scalar(200, 80, 20), cv::FILLED);
  }
  return img;
}

cv::Mat box_mask(const cv::Mat& img, const std::vector<io::YoloBox>& boxes) {
  cv::Mat m(img.size(), CV_8UC1, cv::Scalar(0));
  for (const auto& b : boxes) {
    m(cv::Rect(cv::Point(static_cast<int>(b.box.x_min), static_cast<int>(b.box.y_min)),
               cv::Point(static_cast<int>(b.box.x_max) + 1, static_cast<int>(b.box.y_max) + 1)))
        .setTo(255);
  }
  return m;
}

int changed_pixels(const cv::Mat& a, const cv::Mat& b, const cv::Mat& where) {
  cv::Mat diff, any;
  cv::absdiff(a, b, diff);
  cv::cvtColor(diff, any, cv::COLOR_BGR2GRAY);
  cv::Mat changed = any > 0;
  changed &= where;
  return cv::countNonZero(changed);
}

TEST(Distractors, DrawOnTheSceneButNeverOnAConeBox) {
  std::vector<io::YoloBox> boxes;
  const cv::Mat original = scene(boxes);
  const cv::Mat in_boxes = box_mask(original, boxes);
  const cv::Mat outside = ~in_boxes;
  AugmentOptions o;
  o.max_distractors = 12;
  int drawn_on = 0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    cv::Mat img = original.clone();
    core::Rng rng(seed);
    add_distractors(img, boxes, o, rng);
    EXPECT_EQ(changed_pixels(img, original, in_boxes), 0) << "seed " << seed;
    if (changed_pixels(img, original, outside) > 0) ++drawn_on;
    if (seed == 1 && std::getenv("CONESIGHT_TEST_DUMP")) {
      cv::imwrite(std::string(std::getenv("CONESIGHT_TEST_DUMP")) + "/distractors.png", img);
    }
  }
  // Everything drawn may fall off the image or on a box now and then, not most of the time.
  EXPECT_GE(drawn_on, 36);
}

TEST(Distractors, RepeatWithTheSeedAndAreOffByDefault) {
  std::vector<io::YoloBox> boxes;
  const cv::Mat original = scene(boxes);
  AugmentOptions o;
  EXPECT_EQ(o.distractor_probability, 0);
  auto run = [&](const AugmentOptions& opt, std::uint64_t seed) {
    core::Rng rng(seed);
    return augment(original, boxes, 800, 320, opt, rng);
  };
  // Off: the same image and boxes as before the option existed, draw for draw; on: another
  // image, the same boxes (nothing moved), and the same one again for the same seed.
  const AugmentedSample off = run(o, 7);
  AugmentOptions on = o;
  on.distractor_probability = 1;
  const AugmentedSample a = run(on, 7), b = run(on, 7);
  ASSERT_EQ(a.boxes.size(), off.boxes.size());
  for (size_t i = 0; i < a.boxes.size(); ++i) {
    EXPECT_DOUBLE_EQ(a.boxes[i].box.x_min, off.boxes[i].box.x_min);
    EXPECT_DOUBLE_EQ(a.boxes[i].box.y_max, off.boxes[i].box.y_max);
  }
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_L1), 0);
  EXPECT_GT(cv::norm(a.image, off.image, cv::NORM_L1), 0);
  // Off draws nothing, so a seed's run is what it was before the option existed. A share so
  // small that it never fires still draws its coin, which shifts every later draw (the
  // colour jitter): the image differs from the one at 0. Were the coin drawn at 0 too, the
  // two would be the same.
  AugmentOptions tiny = o;
  tiny.distractor_probability = 1e-12;
  const AugmentedSample shifted = run(tiny, 7);
  EXPECT_GT(cv::norm(shifted.image, off.image, cv::NORM_L1), 0);
}

TEST(Distractors, BadOptionsAreNamed) {
  AugmentOptions o;
  o.distractor_probability = 1.5;
  EXPECT_NE(o.validate().find("probabilities"), std::string::npos);
  o.distractor_probability = 0.5;
  o.max_distractors = 0;
  EXPECT_NE(o.validate().find("max_distractors"), std::string::npos);
  o.max_distractors = 6;
  EXPECT_EQ(o.validate(), "");
}

// Chroma (largest minus smallest channel of the mean colour) and contrast against the road
// of the painted cone in `box`.
std::pair<double, double> saturation_and_contrast(const cv::Mat& img, const core::Box& box) {
  const cv::Rect r(cv::Point(static_cast<int>(box.x_min) + 1, static_cast<int>(box.y_min) + 1),
                   cv::Point(static_cast<int>(box.x_max), static_cast<int>(box.y_max)));
  const cv::Scalar cone = cv::mean(img(r)), road = img.at<cv::Vec3b>(r.y, r.x - 5);
  const double hi = std::max({cone[0], cone[1], cone[2]}),
               lo = std::min({cone[0], cone[1], cone[2]});
  return {hi - lo, cv::norm(cone - road)};
}

TEST(Haze, TakesContrastFromTheTopRowsAndKeepsTheBottomAndTheHue) {
  std::vector<io::YoloBox> boxes;
  const cv::Mat original = scene(boxes);
  AugmentOptions o;
  EXPECT_EQ(o.haze_probability, 0);
  o.haze_strength = 0.6;
  // boxes[3] is the far cone (rows 120..133), boxes[2] the near one (rows 200..290).
  const auto [far_s0, far_c0] = saturation_and_contrast(original, boxes[3].box);
  const auto [near_s0, near_c0] = saturation_and_contrast(original, boxes[2].box);
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    cv::Mat img = original.clone();
    core::Rng rng(seed);
    add_haze(img, o, rng);
    const auto [far_s, far_c] = saturation_and_contrast(img, boxes[3].box);
    const auto [near_s, near_c] = saturation_and_contrast(img, boxes[2].box);
    // w(y) = s (1 - y / 320) with s >= 0.4 * 0.6: at row ~127 at least 0.14 of the pixel is
    // airlight, so contrast and chroma keep at most 0.86 of theirs (chroma plus the airlight's
    // own +-6 tint); at row ~245 (the near box's middle) under a quarter as much goes.
    EXPECT_LT(far_c, 0.9 * far_c0) << "seed " << seed;
    EXPECT_LT(far_s, 0.9 * far_s0) << "seed " << seed;
    EXPECT_GT(near_c / near_c0, far_c / far_c0) << "seed " << seed;
    EXPECT_EQ(img.at<cv::Vec3b>(319, 0), original.at<cv::Vec3b>(319, 0));
    // A near-neutral airlight moves the cone's hue by a few degrees at most.
    cv::Mat a, b;
    cv::cvtColor(original(cv::Rect(101, 151, 18, 28)), a, cv::COLOR_BGR2HSV);
    cv::cvtColor(img(cv::Rect(101, 151, 18, 28)), b, cv::COLOR_BGR2HSV);
    EXPECT_NEAR(cv::mean(a)[0], cv::mean(b)[0], 3) << "seed " << seed;
  }
  o.haze_strength = 1;
  EXPECT_NE(o.validate().find("haze_strength"), std::string::npos);
  o.haze_strength = 0.45;
  o.haze_probability = -0.1;
  EXPECT_NE(o.validate().find("probabilities"), std::string::npos);
}

// A uniformly coloured 800x320 image with a cone box of `cls` at (20, 20)-(50, 70), which fits
// in every mosaic rectangle, and one at x 700..740, beyond every top-left crop a rectangle
// (at most 600 px wide) can show.
cv::Mat plain(core::ConeClass cls, const cv::Scalar& colour, std::vector<io::YoloBox>& boxes) {
  boxes = {{cls, {20, 20, 50, 70}}, {cls, {700, 100, 740, 160}}};
  return cv::Mat(320, 800, CV_8UC3, colour);
}

TEST(Mosaic, EachRectangleHoldsItsOwnImageAndBoxes) {
  const core::ConeClass cls[4] = {core::ConeClass::kBlue, core::ConeClass::kYellow,
                                  core::ConeClass::kOrange, core::ConeClass::kLargeOrange};
  const cv::Scalar colour[4] = {{200, 0, 0}, {0, 200, 200}, {0, 100, 250}, {50, 50, 50}};
  std::array<cv::Mat, 4> images;
  std::array<std::vector<io::YoloBox>, 4> boxes;
  for (int k = 0; k < 4; ++k) images[k] = plain(cls[k], colour[k], boxes[k]);
  AugmentOptions o;
  EXPECT_EQ(o.mosaic_probability, 0);
  o.enabled = false;  // each rectangle then shows its image's top-left corner, unchanged
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    core::Rng rng(seed);
    const AugmentedSample m = augment_mosaic(images, boxes, 800, 320, o, rng);
    ASSERT_EQ(m.image.size(), cv::Size(800, 320));
    ASSERT_EQ(m.boxes.size(), 4u) << "seed " << seed;  // the far-right boxes are cut off
    // The rectangles' origins, read back from the pixels: where image 3's colour starts.
    int cx = 0, cy = 0;
    while (cx < 800 && m.image.at<cv::Vec3b>(319, cx) != cv::Vec3b(50, 50, 50)) ++cx;
    while (cy < 320 && m.image.at<cv::Vec3b>(cy, 799) != cv::Vec3b(50, 50, 50)) ++cy;
    EXPECT_GE(cx, 200);
    EXPECT_LE(cx, 600);
    EXPECT_GE(cy, 80);
    EXPECT_LE(cy, 240);
    const cv::Point origin[4] = {{0, 0}, {cx, 0}, {0, cy}, {cx, cy}};
    for (int k = 0; k < 4; ++k) {
      const io::YoloBox& b = m.boxes[k];
      EXPECT_EQ(b.cone_class, cls[k]) << "seed " << seed;
      EXPECT_DOUBLE_EQ(b.box.x_min, origin[k].x + 20.0);
      EXPECT_DOUBLE_EQ(b.box.y_min, origin[k].y + 20.0);
      EXPECT_DOUBLE_EQ(b.box.x_max, origin[k].x + 50.0);
      EXPECT_DOUBLE_EQ(b.box.y_max, origin[k].y + 70.0);
      const cv::Vec3b c = m.image.at<cv::Vec3b>(origin[k].y + 45, origin[k].x + 35);
      EXPECT_EQ(cv::Scalar(c[0], c[1], c[2]), colour[k]) << "seed " << seed << " part " << k;
    }
  }
}

TEST(Mosaic, RepeatsWithTheSeedAndKeepsBoxesInTheImage) {
  std::array<cv::Mat, 4> images;
  std::array<std::vector<io::YoloBox>, 4> boxes;
  for (int k = 0; k < 4; ++k) images[k] = scene(boxes[k]);
  const AugmentOptions o;
  auto run = [&](std::uint64_t seed) {
    core::Rng rng(seed);
    return augment_mosaic(images, boxes, 800, 320, o, rng);
  };
  const AugmentedSample a = run(3), b = run(3), c = run(4);
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_L1), 0);
  ASSERT_EQ(a.boxes.size(), b.boxes.size());
  for (std::size_t i = 0; i < a.boxes.size(); ++i) {
    EXPECT_EQ(a.boxes[i].box.x_min, b.boxes[i].box.x_min);
    EXPECT_EQ(a.boxes[i].box.y_max, b.boxes[i].box.y_max);
  }
  EXPECT_GT(cv::norm(a.image, c.image, cv::NORM_L1), 0);
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    for (const auto& x : run(seed).boxes) {
      EXPECT_GE(x.box.x_min, -0.5);
      EXPECT_GE(x.box.y_min, -0.5);
      EXPECT_LE(x.box.x_max, 799.5);
      EXPECT_LE(x.box.y_max, 319.5);
      EXPECT_GE(x.box.height(), o.min_box_height_px);
    }
  }
  AugmentOptions bad;
  bad.mosaic_probability = 1.5;
  EXPECT_NE(bad.validate().find("probabilities"), std::string::npos);
}

// Mean OpenCV hue (0..180) of a uniformly painted patch.
double patch_hue(const cv::Mat& img, const cv::Rect& r) {
  cv::Mat hsv;
  cv::cvtColor(img(r), hsv, cv::COLOR_BGR2HSV);
  return cv::mean(hsv)[0];
}

TEST(CameraResponse, KeepsBlueYellowAndOrangeApartAndChangesTheTone) {
  // The simulator's blue, yellow and orange cone paint (BGR) on the grey road.
  cv::Mat original(320, 800, CV_8UC3, cv::Scalar(110, 110, 110));
  const cv::Rect blue(100, 100, 40, 60), yellow(300, 100, 40, 60), orange(500, 100, 40, 60);
  original(blue).setTo(cv::Scalar(200, 80, 20));
  original(yellow).setTo(cv::Scalar(20, 210, 240));
  original(orange).setTo(cv::Scalar(20, 110, 240));
  AugmentOptions o;
  EXPECT_EQ(o.camera_response_probability, 0);
  const double blue0 = patch_hue(original, blue);
  int changed = 0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    cv::Mat img = original.clone();
    core::Rng rng(seed);
    add_camera_response(img, o, rng);
    if (cv::norm(img, original, cv::NORM_L1) > 0) ++changed;
    // Gains within 5 % and a gamma within 1.4 move a two-channel colour's ratio G / R by at
    // most a factor 1.1^1.4, so orange (G / R 0.46) stays redder than yellow (0.88) under
    // the same draw, and blue keeps its hue within a few units.
    const double y = patch_hue(img, yellow), r = patch_hue(img, orange);
    EXPECT_LT(r + 3, y) << "seed " << seed;
    EXPECT_GT(y, 20) << "seed " << seed;
    EXPECT_NEAR(patch_hue(img, blue), blue0, 6) << "seed " << seed;
  }
  EXPECT_GE(changed, 38);
  o.white_balance = 0.3;
  EXPECT_NE(o.validate().find("white_balance"), std::string::npos);
  o.white_balance = 0.05;
  o.max_gamma = 0.5;
  EXPECT_NE(o.validate().find("max_gamma"), std::string::npos);
  o.max_gamma = 1.4;
  o.camera_response_probability = 2;
  EXPECT_NE(o.validate().find("probabilities"), std::string::npos);
}

TEST(MotionBlur, SmearsSidewaysAndMovesNothing) {
  AugmentOptions o;
  EXPECT_EQ(o.motion_blur_probability, 0);
  o.max_motion_blur_px = 9;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    cv::Mat img(320, 800, CV_8UC3, cv::Scalar(0, 0, 0));
    img.at<cv::Vec3b>(160, 400) = {255, 255, 255};
    core::Rng rng(seed);
    add_motion_blur(img, o, rng);
    cv::Mat grey, f;
    cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
    grey.convertTo(f, CV_64F);
    const cv::Moments m = cv::moments(f);
    ASSERT_GT(m.m00, 0) << "seed " << seed;
    // The kernel is a centred line of an odd length: the spot's centroid stays put (an even
    // line would move it by half a pixel).
    EXPECT_NEAR(m.m10 / m.m00, 400, 0.1) << "seed " << seed;
    EXPECT_NEAR(m.m01 / m.m00, 160, 0.1) << "seed " << seed;
    // Within 20 degrees of the horizontal: tan^2(20) = 0.13 of the sideways spread, at most.
    EXPECT_GT(m.mu20, 2 * m.mu02) << "seed " << seed;
    cv::Mat lit = grey > 0;
    const cv::Rect extent = cv::boundingRect(lit);
    EXPECT_GE(extent.width, 3) << "seed " << seed;
    EXPECT_LE(extent.width, o.max_motion_blur_px + 2) << "seed " << seed;
  }
  o.max_motion_blur_px = 2;
  EXPECT_NE(o.validate().find("max_motion_blur_px"), std::string::npos);
}

}  // namespace
}  // namespace conesight::train
