// Scope: keypoints — soft-argmax (delta heatmaps give their cell, mixtures their mean, the
// spread reads the uncertainty) and the crop <-> image mapping (round trip, box edges, the
// pixels cut_crop samples).
#include "conesight/keypoints/heatmap.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <vector>

namespace conesight::keypoints {
namespace {

TEST(SoftArgmax, ADeltaHeatmapGivesItsCellCentre) {
  std::vector<float> h(12 * 16, 0.0f);
  h[5 * 16 + 9] = 60.0f;  // row 5, column 9
  const HeatmapPoint p = soft_argmax(h.data(), 12, 16, 4.0);
  EXPECT_NEAR(p.pixel.x(), (9 + 0.5) * 4 - 0.5, 1e-9);
  EXPECT_NEAR(p.pixel.y(), (5 + 0.5) * 4 - 0.5, 1e-9);
  EXPECT_LT(p.spread_px, 1e-6);
}

TEST(SoftArgmax, TwoEqualPeaksGiveTheirMidpointAndTheirDistanceAsSpread) {
  std::vector<float> h(8 * 8, -50.0f);
  h[2 * 8 + 1] = 0.0f;
  h[2 * 8 + 5] = 0.0f;
  const HeatmapPoint p = soft_argmax(h.data(), 8, 8, 2.0);
  EXPECT_NEAR(p.pixel.x(), (3 + 0.5) * 2 - 0.5, 1e-9);
  EXPECT_NEAR(p.pixel.y(), (2 + 0.5) * 2 - 0.5, 1e-9);
  EXPECT_NEAR(p.spread_px, 4.0, 1e-6);  // +- 2 cells of 2 px around the mean
}

TEST(CropWindow, MapsTheBoxEdgesToTheInputEdgesAndRoundTrips) {
  const core::Box box{100.5, 40.5, 140.5, 100.5};  // 40 x 60 px
  const CropWindow w = crop_window(box, 0.0, 64, 64);
  EXPECT_NEAR(w.to_input({box.x_min, box.y_min}).x(), -0.5, 1e-12);
  EXPECT_NEAR(w.to_input({box.x_max, box.y_max}).y(), 63.5, 1e-12);
  const CropWindow m = crop_window(box, 0.1, 80, 80);
  for (const core::Vec2& p : {core::Vec2{0, 0}, core::Vec2{79.5, 12.25}, core::Vec2{-3, 90}}) {
    const core::Vec2 back = m.to_input(m.to_image(p));
    EXPECT_NEAR(back.x(), p.x(), 1e-9);
    EXPECT_NEAR(back.y(), p.y(), 1e-9);
  }
  // With a margin the box sits inside the input, 10 % of 80 / 1.2 from each edge.
  EXPECT_NEAR(m.to_input({box.x_min, box.y_min}).x(), -0.5 + 80 * 0.1 / 1.2, 1e-9);
}

TEST(CropWindow, CutCropSamplesTheMappedPixels) {
  cv::Mat img(200, 300, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::rectangle(img, cv::Rect(120, 60, 4, 4), cv::Scalar(255, 255, 255), cv::FILLED);  // 120..123
  const core::Box box{99.5, 39.5, 159.5, 99.5};        // 60 x 60 px, pixels 100..159
  const CropWindow w = crop_window(box, 0.0, 30, 30);  // 2x down
  const cv::Mat crop = cut_crop(img, w, 30, 30);
  ASSERT_EQ(crop.cols, 30);
  // The square's centre (121.5, 61.5) maps to input (10.5, 10.5): pixels 10 and 11 are lit.
  const core::Vec2 c = w.to_input({121.5, 61.5});
  EXPECT_NEAR(c.x(), 10.5, 1e-9);
  EXPECT_GT(crop.at<cv::Vec3b>(10, 10)[0], 100);
  EXPECT_GT(crop.at<cv::Vec3b>(11, 11)[0], 100);
  EXPECT_LT(crop.at<cv::Vec3b>(14, 14)[0], 20);
  // Outside the image: grey.
  const cv::Mat edge = cut_crop(img, crop_window({-40.5, -40.5, -0.5, -0.5}, 0, 8, 8), 8, 8);
  EXPECT_EQ(edge.at<cv::Vec3b>(2, 2)[1], 127);
}

TEST(CropWindow, CutCropAveragesWhenItShrinks) {
  // A one-pixel checkerboard shrunk 4x must come out as its mean grey; point sampling would
  // return black or white pixels (aliasing, which a network trained on averaged crops never saw).
  cv::Mat img(240, 240, CV_8UC3);
  for (int r = 0; r < img.rows; ++r) {
    for (int c = 0; c < img.cols; ++c) {
      const uchar v = (r + c) % 2 ? 255 : 0;
      img.at<cv::Vec3b>(r, c) = {v, v, v};
    }
  }
  const cv::Mat crop = cut_crop(img, crop_window({39.5, 39.5, 199.5, 199.5}, 0, 40, 40), 40, 40);
  for (int r = 2; r < 38; r += 5) {
    for (int c = 2; c < 38; c += 5) EXPECT_NEAR(crop.at<cv::Vec3b>(r, c)[0], 127.5, 8) << r << c;
  }
}

TEST(TurnedWindow, AQuarterTurnCoversTheWindowTransposedAndRoundTrips) {
  const CropWindow w = crop_window({99.5, 39.5, 159.5, 79.5}, 0.0, 32, 32);  // 60 x 40 px
  const TurnedWindow t = turn_window(w, 90, 32, 32);
  EXPECT_NEAR(t.size.x(), 40, 1e-9);  // the input's width spans the window's height
  EXPECT_NEAR(t.size.y(), 60, 1e-9);
  // Clockwise by 90 degrees: the input's top edge lies on the window's right edge, its
  // top-left corner on the window's top-right corner (pixel-centre coordinates).
  const core::Vec2 top_left = t.to_image({-0.5, -0.5});
  EXPECT_NEAR(top_left.x(), 159.5, 1e-9);
  EXPECT_NEAR(top_left.y(), 39.5, 1e-9);
  const core::Vec2 bottom_right = t.to_image({31.5, 31.5});
  EXPECT_NEAR(bottom_right.x(), 99.5, 1e-9);
  EXPECT_NEAR(bottom_right.y(), 79.5, 1e-9);
  for (double a : {-150.0, -30.0, 45.0, 120.0}) {
    const TurnedWindow r = turn_window(w, a, 32, 32);
    const core::Vec2 u{3.25, 27.5};
    EXPECT_NEAR((r.to_input(r.to_image(u)) - u).norm(), 0, 1e-9) << a;
    EXPECT_NEAR((r.to_image({15.5, 15.5}) - core::Vec2(129.5, 59.5)).norm(), 0, 1e-9) << a;
  }
  // 45 degrees: a square of |cos| W + |sin| H on each side.
  const TurnedWindow d = turn_window(w, 45, 32, 32);
  EXPECT_NEAR(d.size.x(), 100 / std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(d.size.y(), 100 / std::sqrt(2.0), 1e-9);
}

TEST(TurnedWindow, CutTurnedCropSamplesTheMappedPixels) {
  cv::Mat img(200, 300, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::rectangle(img, cv::Rect(140, 50, 4, 4), cv::Scalar(255, 255, 255), cv::FILLED);
  const CropWindow w = crop_window({99.5, 39.5, 159.5, 99.5}, 0.0, 30, 30);
  for (double a : {90.0, -60.0, 30.0, 150.0}) {
    const TurnedWindow t = turn_window(w, a, 30, 30);
    const cv::Mat crop = cut_turned_crop(img, t);
    ASSERT_EQ(crop.cols, 30);
    ASSERT_EQ(crop.rows, 30);
    const core::Vec2 u = t.to_input({141.5, 51.5});  // the square's centre
    const int x = static_cast<int>(std::lround(u.x())), y = static_cast<int>(std::lround(u.y()));
    ASSERT_TRUE(x >= 0 && x < 30 && y >= 0 && y < 30) << a;
    EXPECT_GT(crop.at<cv::Vec3b>(y, x)[0], 60) << a;
    // Far from the square: dark, or grey outside the image.
    const core::Vec2 far = t.to_input({110, 90});
    EXPECT_LT(crop.at<cv::Vec3b>(static_cast<int>(std::lround(far.y())),
                                 static_cast<int>(std::lround(far.x())))[0],
              20)
        << a;
  }
  // A window turned off the image is grey.
  const TurnedWindow off = turn_window(crop_window({-80.5, -80.5, -0.5, -40.5}, 0, 8, 8), 60, 8, 8);
  EXPECT_EQ(cut_turned_crop(img, off).at<cv::Vec3b>(4, 4)[1], 127);
}

}  // namespace
}  // namespace conesight::keypoints
