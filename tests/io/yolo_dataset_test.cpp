// Scope: io YOLO dataset reader — the real bgracing set, class mapping by name, pixel-edge
// boxes, and clear errors for broken datasets.
#include "conesight/io/yolo_dataset.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "support/scratch.h"

namespace conesight::io {
namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
  const fs::path p = testing::scratch_dir("yolo_" + name);
  fs::create_directories(p / "images");
  fs::create_directories(p / "labels");
  return p;
}

void write(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

TEST(YoloDataset, ReadsTheRealBgracingSetWithItsClassOrder) {
  const char* src = std::getenv("CONESIGHT_SOURCE_DIR");
  const fs::path dir = fs::path(src ? src : ".") / "../shared/data/real/bgracing";
  if (!fs::exists(dir / "data.yaml")) GTEST_SKIP() << "no " << dir;
  const YoloDataset ds = open_yolo_dataset(dir);
  EXPECT_EQ(ds.images.size(), 278u);  // shared/data/real/README.md
  // Its order is blue, large orange, orange, yellow: mapped by name, not by index.
  ASSERT_EQ(ds.class_map.size(), 4u);
  EXPECT_EQ(ds.class_map[0], core::ConeClass::kBlue);
  EXPECT_EQ(ds.class_map[1], core::ConeClass::kLargeOrange);
  EXPECT_EQ(ds.class_map[2], core::ConeClass::kOrange);
  EXPECT_EQ(ds.class_map[3], core::ConeClass::kYellow);
  const auto s = load_yolo_sample(ds, 0);
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_EQ(s->width, 640);
  EXPECT_EQ(s->height, 640);
  ASSERT_FALSE(s->boxes.empty());
  for (const auto& b : s->boxes) {
    EXPECT_GE(b.box.x_min, -0.5 - 1e-9);
    EXPECT_LE(b.box.x_max, 639.5 + 1e-9);
    EXPECT_GT(b.box.height(), 0);
  }
}

TEST(YoloDataset, BoxesAreInPixelEdges) {
  const fs::path dir = scratch("edges");
  write(dir / "data.yaml", "nc: 2\nnames: [yellow_cone, big_orange]\n");
  cv::imwrite((dir / "images/a.png").string(), cv::Mat(100, 200, CV_8UC3, cv::Scalar(1, 2, 3)));
  write(dir / "labels/a.txt", "1 0.5 0.5 0.1 0.2\n\n0 0.05 0.1 0.1 0.2\n");
  const YoloDataset ds = open_yolo_dataset(dir);
  const auto s = load_yolo_sample(ds, 0);
  ASSERT_TRUE(s.ok()) << s.error().message;
  ASSERT_EQ(s->boxes.size(), 2u);
  EXPECT_EQ(s->boxes[0].cone_class, core::ConeClass::kLargeOrange);
  // Centre 0.5 of 200 px is the edge coordinate 100 - 0.5; width 0.1 is 20 px.
  EXPECT_NEAR(s->boxes[0].box.x_min, 89.5, 1e-9);
  EXPECT_NEAR(s->boxes[0].box.x_max, 109.5, 1e-9);
  EXPECT_NEAR(s->boxes[1].box.x_min, -0.5, 1e-9);  // touches the left image edge
  fs::remove_all(dir);
}

TEST(YoloDataset, ImagesLinkedFromElsewhereFindTheirLabels) {
  // A subset made of symbolic links to another set's files, as users make one to score a
  // single run; the paths must stay inside the set, not follow the links out of it.
  const fs::path src = scratch("link_source");
  cv::imwrite((src / "images/run_7.png").string(), cv::Mat(40, 60, CV_8UC3, cv::Scalar(9)));
  write(src / "labels/run_7.txt", "0 0.5 0.5 0.5 0.5\n");
  const fs::path dir = scratch("link_subset");
  write(dir / "data.yaml", "names: [blue_cone]\n");
  fs::create_symlink(fs::absolute(src / "images/run_7.png"), dir / "images/run_7.png");
  fs::create_symlink(fs::absolute(src / "labels/run_7.txt"), dir / "labels/run_7.txt");
  const YoloDataset ds = open_yolo_dataset(dir);
  ASSERT_EQ(ds.images.size(), 1u);
  EXPECT_EQ(ds.images[0], fs::path("images/run_7.png"));
  const auto s = load_yolo_sample(ds, 0);
  ASSERT_TRUE(s.ok()) << s.error().message;
  ASSERT_EQ(s->boxes.size(), 1u);
  EXPECT_EQ(s->boxes[0].cone_class, core::ConeClass::kBlue);
}

TEST(YoloDataset, BrokenDatasetsGiveErrorsNamingTheFile) {
  const fs::path dir = scratch("broken");
  EXPECT_THROW(open_yolo_dataset(dir), std::runtime_error);  // no data.yaml
  write(dir / "data.yaml", "names: [blue_cone, traffic_light]\n");
  try {
    open_yolo_dataset(dir);
    FAIL() << "unknown class accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("traffic_light"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("data.yaml"), std::string::npos);
  }
  write(dir / "data.yaml", "names: [blue_cone, yellow_cone]\n");
  cv::imwrite((dir / "images/a.png").string(), cv::Mat(10, 10, CV_8UC3, cv::Scalar(0)));
  write(dir / "images/b.jpg", "this is not a jpeg");
  cv::imwrite((dir / "images/c.png").string(), cv::Mat(10, 10, CV_8UC3, cv::Scalar(0)));
  write(dir / "labels/a.txt", "0 0.5 0.5 0.2\n");
  write(dir / "labels/b.txt", "0 0.5 0.5 0.2 0.2\n");
  const YoloDataset ds = open_yolo_dataset(dir);
  ASSERT_EQ(ds.images.size(), 3u);
  const auto a = load_yolo_sample(ds, 0);
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.error().message.find("a.txt:1"), std::string::npos) << a.error().message;
  const auto b = load_yolo_sample(ds, 1);
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.error().message.find("b.jpg"), std::string::npos) << b.error().message;
  const auto c = load_yolo_sample(ds, 2);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("missing label"), std::string::npos) << c.error().message;
  write(dir / "labels/a.txt", "7 0.5 0.5 0.2 0.2\n");
  const auto a2 = load_yolo_sample(ds, 0);
  ASSERT_FALSE(a2.ok());
  EXPECT_NE(a2.error().message.find("class 7"), std::string::npos);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace conesight::io
