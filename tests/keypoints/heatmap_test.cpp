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

}  // namespace
}  // namespace conesight::keypoints
