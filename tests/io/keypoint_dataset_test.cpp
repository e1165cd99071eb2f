// Scope: io — keypoint crop datasets: RektNet CSV and Label Studio (the real AUEB set), the
// canonical ordering of click-order points (upright and knocked-over cones), bad input.
#include "conesight/io/keypoint_dataset.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "conesight/core/cone.h"
#include "conesight/core/rig.h"
#include "conesight/sim/simulator.h"
#include "support/scratch.h"

namespace conesight::io {
namespace {

namespace fs = std::filesystem;
using Points = std::array<core::Vec2, core::kNumKeypoints>;

fs::path scratch(const std::string& name) { return testing::scratch_dir("kp/" + name); }

// A cone's 7 keypoints in canonical order, upright, apex at (50, 10).
Points upright() {
  return {core::Vec2{50, 10}, {44, 35}, {56, 35}, {38, 60}, {62, 60}, {30, 90}, {70, 90}};
}

TEST(KeypointOrder, ShuffledUprightPointsComeBackCanonical) {
  const Points truth = upright();
  Points shuffled = {truth[5], truth[2], truth[0], truth[6], truth[3], truth[1], truth[4]};
  bool axis = true;
  const Points got = canonical_keypoint_order(shuffled, 100, 120, &axis);
  EXPECT_FALSE(axis);
  for (int k = 0; k < 7; ++k) EXPECT_EQ(got[k], truth[k]) << core::keypoint_name(k);
}

TEST(KeypointOrder, AKnockedOverConeIsOrderedAlongItsAxis) {
  // The upright cone turned by -90 degrees (lying, apex to the left): (x, y) -> (y, -x).
  const Points truth = upright();
  Points lying;
  for (int k = 0; k < 7; ++k) lying[k] = {truth[k].y(), 100 - truth[k].x()};
  Points shuffled = {lying[3], lying[6], lying[1], lying[0], lying[5], lying[2], lying[4]};
  bool axis = false;
  const Points got = canonical_keypoint_order(shuffled, 120, 100, &axis);
  EXPECT_TRUE(axis);
  for (int k = 0; k < 7; ++k) EXPECT_EQ(got[k], lying[k]) << core::keypoint_name(k);
}

TEST(KeypointOrder, SimulatorLabelsOfLyingConesFollowTheRealDataAxisRule) {
  // The keypoint export trains on the simulator's knocked-over cones; the real crops' labels
  // are put in order by the axis rule. Both must agree, or the network learns a different
  // order than the one it is scored against.
  sim::SimulatorOptions o;
  o.seed = 5;
  o.frames = 12;
  o.world.lean_probability = 0.0;
  o.world.knocked_probability = 1.0;
  o.render_depth = false;
  const sim::Simulator sim(core::default_rig(), o);
  int checked = 0;
  for (int i = 0; i < o.frames; i += 3) {
    for (const auto& cf : sim.frame(i).cameras) {
      if (cf.camera != "mono") continue;
      for (const auto& l : cf.labels.cones) {
        ASSERT_FALSE(l.upright);
        // Lying across the view (the rule's case: wider than tall), big enough to order.
        if (l.box.width() < 1.5 * l.box.height() || l.box.height() < 12) continue;
        Points truth;
        bool in_image = true;
        for (int k = 0; k < 7; ++k) {
          truth[k] = l.keypoints[k].pixel;
          in_image = in_image && l.keypoints[k].in_image;
        }
        if (!in_image) continue;
        const Points shuffled = {truth[4], truth[0], truth[6], truth[2],
                                 truth[5], truth[1], truth[3]};
        bool axis = false;
        const Points got = canonical_keypoint_order(shuffled, l.box.width(), l.box.height(), &axis);
        EXPECT_TRUE(axis);
        for (int k = 0; k < 7; ++k) {
          EXPECT_EQ(got[k], truth[k])
              << "frame " << i << " cone " << l.cone_id << " " << core::keypoint_name(k);
        }
        ++checked;
      }
    }
  }
  EXPECT_GE(checked, 5);
}

TEST(KeypointDataset, ReadsTheRealAuebSetInCanonicalOrder) {
  const char* src = std::getenv("CONESIGHT_SOURCE_DIR");
  const fs::path dir = fs::path(src ? src : ".") / "../shared/data/real/aueb-keypoints";
  if (!fs::exists(dir)) GTEST_SKIP() << "no " << dir;
  const KeypointDataset d = open_keypoint_dataset(dir);
  EXPECT_EQ(d.format, "label-studio");
  ASSERT_EQ(d.entries.size(), 217u);
  int axis = 0;
  for (const auto& e : d.entries) {
    if (e.axis_ordered) {
      ++axis;
      continue;
    }
    // Upright: apex highest, pairs side by side (left first), rows going down.
    for (int k = 1; k < 7; ++k) EXPECT_LE(e.points[0].y(), e.points[k].y()) << e.image;
    for (int pair = 0; pair < 3; ++pair) {
      EXPECT_LT(e.points[1 + 2 * pair].x(), e.points[2 + 2 * pair].x()) << e.image;
    }
    EXPECT_LT(e.points[1].y() + e.points[2].y(), e.points[5].y() + e.points[6].y()) << e.image;
  }
  // The README: about 12 crops wider than tall show knocked-over cones.
  EXPECT_GE(axis, 6);
  EXPECT_LE(axis, 20);
  auto s = load_keypoint_sample(d, 0);
  ASSERT_TRUE(s.ok()) << s.error().message;
  // Label Studio percentages are from the image edge: points lie inside the crop.
  for (const auto& p : s->entry.points) {
    EXPECT_GE(p.x(), -0.5);
    EXPECT_LE(p.x(), s->image.cols - 0.5);
  }
}

TEST(KeypointDataset, ReadsRektNetCsvAndNamesBadRows) {
  const fs::path dir = scratch("csv");
  fs::create_directories(dir / "images");
  cv::imwrite((dir / "images" / "a.png").string(), cv::Mat(40, 30, CV_8UC3, cv::Scalar(1, 2, 3)));
  std::ofstream(dir / "keypoints.csv")
      << "file,top,mid_L_top,mid_R_top,mid_L_bot,mid_R_bot,bot_L,bot_R\n"
      << "a.png,\"[15, 2]\",\"[12, 12]\",\"[18, 12]\",\"[10, 22]\",\"[20, 22]\",\"[6.5, 37]\","
         "\"[23.5, 37]\"\n"
      << "missing.png,\"[15, 2]\",\"[12, 12]\",\"[18, 12]\",\"[10, 22]\",\"[20, 22]\","
         "\"[6, 37]\",\"[23, 37]\"\n";
  const KeypointDataset d = open_keypoint_dataset(dir);
  ASSERT_EQ(d.entries.size(), 2u);
  EXPECT_EQ(d.entries[0].points[5], core::Vec2(6.5, 37));
  EXPECT_TRUE(load_keypoint_sample(d, 0).ok());
  const auto missing = load_keypoint_sample(d, 1);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("missing.png: missing image"), std::string::npos);
  // Six points on a row.
  std::ofstream(dir / "keypoints.csv", std::ios::app)
      << "b.png,\"[1, 2]\",\"[1, 2]\",\"[1, 2]\",\"[1, 2]\",\"[1, 2]\",\"[1, 2]\"\n";
  try {
    open_keypoint_dataset(dir);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("keypoints.csv: row 4: 6 keypoints, expected 7"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(open_keypoint_dataset(scratch("empty")), std::runtime_error);
}

}  // namespace
}  // namespace conesight::io
