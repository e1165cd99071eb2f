// Scope: io dataset prepare — uniform rescale to a target box size, tiling with boxes carried
// into tile coordinates, sliver dropping, padding of small images.
#include "conesight/io/dataset_prepare.h"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "support/scratch.h"

namespace conesight::io {
namespace {

namespace fs = std::filesystem;

fs::path make_dataset(const std::string& name, const cv::Mat& image, const std::string& labels) {
  const fs::path p = testing::scratch_dir("prepare_" + name);
  fs::create_directories(p / "images");
  fs::create_directories(p / "labels");
  std::ofstream(p / "data.yaml")
      << "names: [blue_cone, yellow_cone, orange_cone, large_orange_cone]\n";
  cv::imwrite((p / "images/f.png").string(), image);
  std::ofstream(p / "labels/f.txt") << labels;
  return p;
}

std::string line(int cls, const core::Box& b, int w, int h) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "%d %.9f %.9f %.9f %.9f\n", cls,
                ((b.x_min + b.x_max) / 2 + 0.5) / w, ((b.y_min + b.y_max) / 2 + 0.5) / h,
                b.width() / w, b.height() / h);
  return buf;
}

TEST(DatasetPrepare, TilesCarryBoxesAndDropSlivers) {
  const int W = 1700, H = 500;
  const core::Box inside{100, 50, 120, 90};      // only in the tiles at x0 = 0
  const core::Box straddle{780, 100, 820, 140};  // x0 = 450 tile holds it whole
  const fs::path in = make_dataset("tiles", cv::Mat(H, W, CV_8UC3, cv::Scalar(10, 20, 30)),
                                   line(0, inside, W, H) + line(1, straddle, W, H));
  const fs::path out = in.string() + "_out";
  fs::remove_all(out);
  PrepareOptions o;
  const PrepareSummary s = prepare_yolo_dataset(open_yolo_dataset(in), out, o);
  // x origins 0, 450, 900 (3 tiles cover 1700 px); y origins 0, 180.
  EXPECT_EQ(s.tiles, 6);
  const YoloDataset ds = open_yolo_dataset(out);
  ASSERT_EQ(ds.images.size(), 6u);
  bool found_inside = false, found_straddle_whole = false;
  int straddle_pieces = 0;
  for (std::size_t i = 0; i < ds.images.size(); ++i) {
    const auto t = load_yolo_sample(ds, i);
    ASSERT_TRUE(t.ok()) << t.error().message;
    EXPECT_EQ(t->width, 800);
    EXPECT_EQ(t->height, 320);
    for (const auto& b : t->boxes) {
      if (b.cone_class == core::ConeClass::kBlue) {
        EXPECT_NEAR(b.box.x_min, inside.x_min, 1e-3);
        found_inside |= std::abs(b.box.y_min - inside.y_min) < 1e-3;
      } else {
        ++straddle_pieces;
        // Whole in the tile at x0 = 450; clipped to 20 of 40 px (50 %) in the one at x0 = 0.
        if (std::abs(b.box.x_min - (straddle.x_min - 450)) < 1e-3) found_straddle_whole = true;
      }
    }
  }
  EXPECT_TRUE(found_inside);
  EXPECT_TRUE(found_straddle_whole);
  // x0 = 0 tile: 19.5 of 40 px inside (< 50 %): a sliver, dropped; the tiles at y0 = 180 start
  // below the box. So it appears once, whole.
  EXPECT_EQ(straddle_pieces, 1);
  fs::remove_all(in);
  fs::remove_all(out);
}

TEST(DatasetPrepare, ScalesToTheTargetHeightAndPadsSmallImages) {
  const int W = 400, H = 200;
  const fs::path in = make_dataset("scale", cv::Mat(H, W, CV_8UC3, cv::Scalar(200, 200, 200)),
                                   line(2, {10, 10, 30, 50}, W, H));
  const fs::path out = in.string() + "_out";
  fs::remove_all(out);
  PrepareOptions o;
  o.target_median_height_px = 60;  // 40 px boxes -> 1.5x
  const PrepareSummary s = prepare_yolo_dataset(open_yolo_dataset(in), out, o);
  EXPECT_NEAR(s.scale, 1.5, 1e-9);
  EXPECT_NEAR(s.median_height_out_px, 60, 1e-3);
  EXPECT_EQ(s.tiles, 1);  // 600x300 fits one 800x320 tile
  const auto t = load_yolo_sample(open_yolo_dataset(out), 0);
  ASSERT_TRUE(t.ok());
  // Padding is grey 114 beyond the scaled image; the image itself keeps its colour.
  EXPECT_EQ(t->image.at<cv::Vec3b>(310, 700), cv::Vec3b(114, 114, 114));
  EXPECT_EQ(t->image.at<cv::Vec3b>(100, 100), cv::Vec3b(200, 200, 200));
  ASSERT_EQ(t->boxes.size(), 1u);
  EXPECT_NEAR(t->boxes[0].box.x_min, (10 + 0.5) * 1.5 - 0.5, 1e-3);
  PrepareOptions bad;
  bad.min_visible_fraction = 0;
  EXPECT_THROW(prepare_yolo_dataset(open_yolo_dataset(in), out, bad), std::invalid_argument);
  fs::remove_all(in);
  fs::remove_all(out);
}

TEST(DatasetPrepare, StretchUndoesASqueezedExport) {
  // A 16:9 frame stored squeezed to 320x320: stretched back by 1.78 the box is as wide again,
  // as tall as before, and the scale from a target height ignores the stretch.
  const int W = 320, H = 320;
  const core::Box squeezed{100, 100, 109, 140};  // 9 x 40 px
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(200, 200, 200));
  img(cv::Rect(100, 100, 9, 40)).setTo(cv::Scalar(0, 0, 255));
  const fs::path in = make_dataset("stretch", img, line(2, squeezed, W, H));
  const fs::path out = in.string() + "_out";
  fs::remove_all(out);
  PrepareOptions o;
  o.stretch_x = 1.78;
  o.target_median_height_px = 40;  // = the box height: scale 1
  const PrepareSummary s = prepare_yolo_dataset(open_yolo_dataset(in), out, o);
  EXPECT_NEAR(s.scale, 1.0, 1e-9);
  EXPECT_EQ(s.tiles, 1);  // 570x320 fits one 800x320 tile
  const auto t = load_yolo_sample(open_yolo_dataset(out), 0);
  ASSERT_TRUE(t.ok());
  ASSERT_EQ(t->boxes.size(), 1u);
  const core::Box& b = t->boxes[0].box;
  const double sx = 570.0 / W;  // the image is 570 px wide: labels follow its true factor
  EXPECT_NEAR(b.x_min, (squeezed.x_min + 0.5) * sx - 0.5, 1e-3);
  EXPECT_NEAR(b.width(), 9 * sx, 1e-3);
  EXPECT_NEAR(b.height(), 40, 1e-3);
  // The painted box still fills its label: red inside, grey beyond, in the stretched image.
  EXPECT_EQ(t->image.at<cv::Vec3b>(120, static_cast<int>((b.x_min + b.x_max) / 2)),
            cv::Vec3b(0, 0, 255));
  EXPECT_EQ(t->image.at<cv::Vec3b>(120, static_cast<int>(b.x_max) + 2), cv::Vec3b(200, 200, 200));
  EXPECT_EQ(t->image.at<cv::Vec3b>(120, 600), cv::Vec3b(114, 114, 114));  // padding
  PrepareOptions bad;
  bad.stretch_x = 0;
  EXPECT_THROW(prepare_yolo_dataset(open_yolo_dataset(in), out, bad), std::invalid_argument);
  fs::remove_all(in);
  fs::remove_all(out);
}

TEST(DatasetPrepare, BoxScaleGrowsEachBoxAboutItsCentreWithinTheImage) {
  // Two 10 x 40 px boxes, one near the bottom edge: grown 1 x 1.2 about their centres, the
  // first is 48 px tall around the same centre; the second is cut at the image's last row.
  const int W = 800, H = 320;
  const core::Box mid{100, 100, 110, 140};
  const core::Box low{300, 270, 310, 310};   // grown: 266..314, inside the image
  const core::Box edge{500, 290, 510, 318};  // 28 px: grown 287.2..320.8, clipped at 319.5
  const fs::path in = make_dataset("boxscale", cv::Mat(H, W, CV_8UC3, cv::Scalar(50, 50, 50)),
                                   line(0, mid, W, H) + line(1, low, W, H) + line(2, edge, W, H));
  const fs::path out = in.string() + "_out";
  fs::remove_all(out);
  PrepareOptions o;
  o.box_scale_y = 1.2;
  prepare_yolo_dataset(open_yolo_dataset(in), out, o);
  const auto t = load_yolo_sample(open_yolo_dataset(out), 0);
  ASSERT_TRUE(t.ok()) << t.error().message;
  ASSERT_EQ(t->boxes.size(), 3u);
  for (const auto& b : t->boxes) {
    EXPECT_NEAR(b.box.width(), 10, 1e-3);  // x factor 1
    if (b.cone_class == core::ConeClass::kBlue) {
      EXPECT_NEAR(b.box.height(), 48, 1e-3);
      EXPECT_NEAR((b.box.y_min + b.box.y_max) / 2, 120, 1e-3);
    } else if (b.cone_class == core::ConeClass::kYellow) {
      EXPECT_NEAR(b.box.y_min, 266, 1e-3);
      EXPECT_NEAR(b.box.y_max, 314, 1e-3);
    } else {
      EXPECT_NEAR(b.box.y_min, 304 - 28 * 0.6, 1e-3);
      EXPECT_NEAR(b.box.y_max, H - 0.5, 1e-3);  // the image's edge
    }
  }
  PrepareOptions bad;
  bad.box_scale_x = 3;
  EXPECT_THROW(prepare_yolo_dataset(open_yolo_dataset(in), out, bad), std::invalid_argument);
  fs::remove_all(in);
  fs::remove_all(out);
}

}  // namespace
}  // namespace conesight::io
