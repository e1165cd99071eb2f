#include "conesight/io/dataset.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <regex>

#include "test_recording.h"

namespace conesight::io {
namespace {

using namespace conesight::io::testing;

std::vector<std::string> lines_of(const fs::path& p) {
  std::vector<std::string> out;
  std::istringstream in(slurp(p));
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

TEST(Yolo, LineIsNormalisedCentreAndSize) {
  core::ConeLabel l;
  l.cone_class = core::ConeClass::kOrange;
  // Pixels 10..19 x 0..9: edges at 9.5 / 19.5 and -0.5 / 9.5 (pixel centres at integers).
  l.box = core::Box{9.5, -0.5, 19.5, 9.5};
  EXPECT_EQ(yolo_label_line(l, 160, 64), "2 0.093750 0.078125 0.062500 0.156250");
  // Boxes are clipped to the image.
  l.box = core::Box{-3.0, 60.0, 4.5, 70.0};
  EXPECT_EQ(yolo_label_line(l, 160, 64), "2 0.015625 0.972656 0.031250 0.054688");
}

TEST(Yolo, ExportMatchesLabels) {
  const fs::path rec_dir = temp_dir("yolo_rec");
  const fs::path out = temp_dir("yolo_out");
  write_recording(rec_dir, 4);
  RecordingReader rec(rec_dir);
  YoloExportOptions opts;
  ExportSummary s = export_yolo(rec, out, opts);
  EXPECT_EQ(s.images, 3);  // the mono frame of trigger 2 was dropped
  EXPECT_EQ(s.skipped_frames, 1);
  EXPECT_EQ(s.objects, 3 * 3);
  EXPECT_EQ(s.skipped_objects, 3);  // the tiny cone, 2 x 3 px
  EXPECT_FALSE(fs::exists(out / "images" / "000002.png"));

  const std::string yaml = slurp(out / "data.yaml");
  EXPECT_NE(yaml.find("nc: 4\n"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("names: [blue_cone, yellow_cone, orange_cone, large_orange_cone]\n"),
            std::string::npos)
      << yaml;

  const int W = 160, H = 64;
  for (int k : {0, 1, 3}) {
    const std::string stem = "00000" + std::to_string(k);
    // The image is the recording's PNG, byte for byte.
    EXPECT_EQ(slurp(out / "images" / (stem + ".png")), slurp(rec_dir / "mono" / (stem + ".png")));
    auto lines = lines_of(out / "labels" / (stem + ".txt"));
    const auto want = make_frame(small_rig(), k).camera("mono")->labels->cones;
    ASSERT_EQ(lines.size(), 3u);
    for (std::size_t i = 0; i < lines.size(); ++i) {
      int cls = -1;
      double cx, cy, w, h;
      ASSERT_EQ(std::sscanf(lines[i].c_str(), "%d %lf %lf %lf %lf", &cls, &cx, &cy, &w, &h), 5);
      const core::ConeLabel& l = want[i];
      EXPECT_EQ(cls, static_cast<int>(l.cone_class));
      EXPECT_NEAR(cx * W - 0.5, (l.box.x_min + l.box.x_max) / 2, 1e-6 * W);
      EXPECT_NEAR(cy * H - 0.5, (l.box.y_min + l.box.y_max) / 2, 1e-6 * H);
      EXPECT_NEAR(w * W, l.box.width(), 1e-6 * W);
      EXPECT_NEAR(h * H, l.box.height(), 1e-6 * H);
      EXPECT_GT(cx, 0);
      EXPECT_LT(cx + w / 2, 1.0 + 1e-9);
    }
  }
  // Filters are options: without a minimum size the tiny cone is kept.
  opts.min_box_height_px = 0;
  opts.min_box_width_px = 0;
  opts.force = true;
  s = export_yolo(rec, out, opts);
  EXPECT_EQ(s.objects, 3 * 4);
  // Occlusion filter: cone 2 (occlusion 0.2) is dropped at max_occlusion 0.15.
  opts.max_occlusion = 0.15;
  s = export_yolo(rec, out, opts);
  EXPECT_EQ(s.objects, 3 * 3);
  // Another camera.
  opts = YoloExportOptions{};
  opts.force = true;
  opts.camera = "stereo_left";
  s = export_yolo(rec, out, opts);
  EXPECT_EQ(s.images, 4);
  opts.camera = "rear";
  EXPECT_THROW(export_yolo(rec, out, opts), RecordingError);
  fs::remove_all(rec_dir);
  fs::remove_all(out);
}

TEST(Yolo, RefusesNonEmptyOutputWithoutForce) {
  const fs::path rec_dir = temp_dir("yolo_force_rec");
  const fs::path out = temp_dir("yolo_force_out");
  write_recording(rec_dir, 1);
  RecordingReader rec(rec_dir);
  fs::create_directories(out);
  spit(out / "precious.txt", "x");
  YoloExportOptions opts;
  EXPECT_THROW(export_yolo(rec, out, opts), RecordingError);
  opts.force = true;  // force does not delete a directory that is not a dataset
  EXPECT_THROW(export_yolo(rec, out, opts), RecordingError);
  EXPECT_TRUE(fs::exists(out / "precious.txt"));
  fs::remove_all(rec_dir);
  fs::remove_all(out);
}

TEST(Keypoints, CropRectGrowsTheBoxByTheMargin) {
  core::ConeLabel l;
  l.box = core::Box{9.5, 19.5, 19.5, 39.5};  // pixels 10..19 x 20..39
  EXPECT_EQ(keypoint_crop_rect(l, 0.0, 160, 64), cv::Rect(10, 20, 10, 20));
  EXPECT_EQ(keypoint_crop_rect(l, 0.1, 160, 64), cv::Rect(9, 18, 12, 24));
  EXPECT_EQ(keypoint_crop_rect(l, 1.0, 160, 64), cv::Rect(0, 0, 30, 60));  // clipped
}

TEST(Keypoints, CsvPointsMapBackToImageKeypoints) {
  const fs::path rec_dir = temp_dir("kp_rec");
  const fs::path out = temp_dir("kp_out");
  write_recording(rec_dir, 4);
  RecordingReader rec(rec_dir);
  KeypointExportOptions opts;
  opts.max_occlusion = 0.25;  // keeps ids 1, 2, 3 (occlusion 0.1, 0.2, 0.0)
  ExportSummary s = export_keypoints(rec, out, opts);
  EXPECT_EQ(s.images, 3 * 3);

  auto kp = lines_of(out / "keypoints.csv");
  auto crops = lines_of(out / "crops.csv");
  ASSERT_EQ(kp.size(), 1u + 9u);
  ASSERT_EQ(crops.size(), kp.size());
  EXPECT_EQ(kp[0], "file,top,mid_L_top,mid_R_top,mid_L_bot,mid_R_bot,bot_L,bot_R");
  EXPECT_EQ(crops[0],
            "file,frame_index,camera,cone_id,class,x0,y0,width,height,distance_m,occlusion,"
            "truncation");
  const std::regex point(R"re("\[(-?[0-9.]+), (-?[0-9.]+)\]")re");
  for (std::size_t r = 1; r < kp.size(); ++r) {
    std::string file = kp[r].substr(0, kp[r].find(','));
    int frame = -1, id = -1, x0 = -1, y0 = -1, w = -1, h = -1;
    char cam[32], cls[32];
    ASSERT_EQ(std::sscanf(crops[r].c_str() + file.size(), ",%d,%31[^,],%d,%31[^,],%d,%d,%d,%d",
                          &frame, cam, &id, cls, &x0, &y0, &w, &h),
              8)
        << crops[r];
    EXPECT_EQ(crops[r].substr(0, file.size()), file);
    const FrameRecord f = make_frame(small_rig(), frame);
    const CameraRecord* mono = f.camera("mono");
    const core::ConeLabel* label = nullptr;
    for (const auto& c : mono->labels->cones) {
      if (c.cone_id == id) label = &c;
    }
    ASSERT_NE(label, nullptr);
    EXPECT_EQ(cls, std::string(core::cone_class_name(label->cone_class)));
    int k = 0;
    for (auto it = std::sregex_iterator(kp[r].begin(), kp[r].end(), point);
         it != std::sregex_iterator(); ++it, ++k) {
      ASSERT_LT(k, 7);
      const double x = std::stod((*it)[1]) + x0;
      const double y = std::stod((*it)[2]) + y0;
      EXPECT_NEAR(x, label->keypoints[k].pixel.x(), 0.005 + 1e-9) << file << " kp " << k;
      EXPECT_NEAR(y, label->keypoints[k].pixel.y(), 0.005 + 1e-9) << file << " kp " << k;
    }
    EXPECT_EQ(k, 7);
    // The crop is the image window.
    cv::Mat crop = cv::imread((out / "images" / file).string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(crop.cols, w);
    ASSERT_EQ(crop.rows, h);
    cv::Mat diff;
    cv::absdiff(crop, mono->image(cv::Rect(x0, y0, w, h)), diff);
    EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);
  }
  fs::remove_all(rec_dir);
  fs::remove_all(out);
}

TEST(Keypoints, FiltersKnockedOverOnRequestAndInImage) {
  core::ConeLabel l = make_cone(1, core::ConeClass::kBlue, 10.5, 8.5, 14, 30, 0);
  KeypointExportOptions o;
  EXPECT_TRUE(keep_for_keypoints(l, o));
  l.upright = false;
  EXPECT_FALSE(keep_for_keypoints(l, o));
  o.knocked_over = true;
  EXPECT_TRUE(keep_for_keypoints(l, o));
  // Lying: 30 px long and 10 px high is a crop; an upright cone of that box is too low.
  const core::Box standing_box = l.box;
  l.box.y_max = l.box.y_min + 10;
  l.box.x_max = l.box.x_min + 30;
  EXPECT_TRUE(keep_for_keypoints(l, o));
  l.upright = true;
  EXPECT_FALSE(keep_for_keypoints(l, o));
  l.box = standing_box;
  l.keypoints[5].in_image = false;
  EXPECT_FALSE(keep_for_keypoints(l, o));
  o.require_keypoints_in_image = false;
  EXPECT_TRUE(keep_for_keypoints(l, o));
  l.occlusion = 0.5;
  EXPECT_FALSE(keep_for_keypoints(l, o));
  o.margin = -1;
  EXPECT_FALSE(o.validate().empty());
}

TEST(Datasets, SameInputSameBytes) {
  const fs::path rec_dir = temp_dir("ds_bytes_rec");
  write_recording(rec_dir, 3);
  RecordingReader rec(rec_dir);
  for (const char* format : {"yolo", "keypoints"}) {
    const fs::path a = temp_dir(std::string("ds_bytes_a_") + format);
    const fs::path b = temp_dir(std::string("ds_bytes_b_") + format);
    if (std::string(format) == "yolo") {
      export_yolo(rec, a, {});
      export_yolo(rec, b, {});
    } else {
      export_keypoints(rec, a, {});
      export_keypoints(rec, b, {});
    }
    int files = 0;
    for (const auto& e : fs::recursive_directory_iterator(a)) {
      if (!e.is_regular_file()) continue;
      const fs::path rel = fs::relative(e.path(), a);
      EXPECT_EQ(slurp(e.path()), slurp(b / rel)) << rel;
      ++files;
    }
    EXPECT_GT(files, 3) << format;
    fs::remove_all(a);
    fs::remove_all(b);
  }
  fs::remove_all(rec_dir);
}

TEST(Datasets, BrokenFrameNamesTheFile) {
  const fs::path rec_dir = temp_dir("ds_broken_rec");
  const fs::path out = temp_dir("ds_broken_out");
  write_recording(rec_dir, 2);
  fs::remove(rec_dir / "mono" / "000001.png");
  RecordingReader rec(rec_dir);
  try {
    export_keypoints(rec, out, {});
    FAIL() << "no error";
  } catch (const RecordingError& e) {
    EXPECT_NE(std::string(e.what()).find("mono/000001.png"), std::string::npos) << e.what();
  }
  fs::remove_all(rec_dir);
  fs::remove_all(out);
}

}  // namespace
}  // namespace conesight::io
