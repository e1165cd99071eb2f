// Scope: keypoints — the network configuration (validation, cost), model files (round trip,
// wrong files named), and the detector's crop/batch/mapping behaviour with an untrained
// network (points come back inside each box's crop window, bad boxes fail one by one).
#include "conesight/keypoints/keypoint_detector.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "conesight/keypoints/heatmap.h"
#include "support/scratch.h"

namespace conesight::keypoints {
namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) { return testing::scratch_dir("keypoints/" + name); }

TEST(KeypointNetworkConfig, ValidatesAndCountsItsCost) {
  KeypointNetworkConfig c;
  EXPECT_EQ(c.validate(), "");
  EXPECT_EQ(c.max_stride(), 8);
  // The budget: 20 crops in 5 ms on 2 threads at ~150-200 GFLOP/s is ~40 MFLOP a crop.
  EXPECT_GT(c.mflops(), 10);
  EXPECT_LT(c.mflops(), 40);
  // Doubling the stem's channels doubles the stem and the first downsampling conv.
  KeypointNetworkConfig wide = c;
  wide.stem_channels *= 2;
  EXPECT_GT(wide.mflops(), c.mflops());
  KeypointNetworkConfig bad = c;
  bad.input_width = 60;  // not a multiple of 8
  EXPECT_NE(bad.validate().find("multiples of the network's stride 8"), std::string::npos);
  bad = c;
  bad.heatmap_stride = 3;
  EXPECT_NE(bad.validate().find("heatmap_stride"), std::string::npos);
  bad = c;
  bad.stage_channels.clear();
  EXPECT_NE(bad.validate(), "");
  EXPECT_EQ(keypoint_network_preset("rektnet").input_width, 80);
  EXPECT_THROW(keypoint_network_preset("huge"), std::invalid_argument);
}

// An untrained network with a 32x32 input: fast, and enough for the crop/batch/mapping logic.
void write_small_model(std::uint64_t seed, const fs::path& path) {
  KeypointNetworkConfig c;
  c.input_width = c.input_height = 32;
  c.stem_channels = 8;
  c.stage_channels = {8, 16};
  write_untrained_keypoint_model(c, seed, path);
}

TEST(KeypointDetector, PointsComeBackInsideEachBoxWindowAndBadBoxesFailAlone) {
  const fs::path dir = scratch("detect");
  write_small_model(3, dir / "m.pt");
  const KeypointDetector det = KeypointDetector::load(dir / "m.pt");
  EXPECT_EQ(det.config().input_width, 32);
  EXPECT_FALSE(det.mean_layout().has_value());  // untrained: no training layout stored

  cv::Mat image(640, 1600, CV_8UC3, cv::Scalar(90, 120, 60));
  const std::vector<core::Box> boxes = {{100.5, 200.5, 140.5, 260.5},
                                        {1000, 300, 1000, 340},  // zero width
                                        {-90, 10, -50, 40},      // outside the image
                                        {1500.5, 500.5, 1590.5, 630.5}};
  const auto out = det.detect(image, boxes);
  ASSERT_EQ(out.size(), boxes.size());
  EXPECT_FALSE(out[1].ok());
  EXPECT_FALSE(out[2].ok());
  EXPECT_NE(out[1].error().message.find("box 1"), std::string::npos);
  for (int i : {0, 3}) {
    ASSERT_TRUE(out[i].ok()) << out[i].error().message;
    const core::Box& b = boxes[i];
    const double mx = det.options().margin * b.width(), my = det.options().margin * b.height();
    for (int k = 0; k < core::kNumKeypoints; ++k) {
      const core::Vec2& p = out[i]->points[k];
      EXPECT_GE(p.x(), b.x_min - mx - 1e-6);
      EXPECT_LE(p.x(), b.x_max + mx + 1e-6);
      EXPECT_GE(p.y(), b.y_min - my - 1e-6);
      EXPECT_LE(p.y(), b.y_max + my + 1e-6);
      EXPECT_GT(out[i]->spread_px[k], 0);
    }
  }
  // The same crop cut by hand gives the same points through detect_crops (batching and the
  // window mapping agree).
  const CropWindow w = crop_window(boxes[0], det.options().margin, 32, 32);
  const auto direct = det.detect_crops({cut_crop(image, w, 32, 32)});
  ASSERT_EQ(direct.size(), 1u);
  for (int k = 0; k < core::kNumKeypoints; ++k) {
    const core::Vec2 p = w.to_image(direct[0].points[k]);
    EXPECT_NEAR(p.x(), out[0]->points[k].x(), 1e-3);
    EXPECT_NEAR(p.y(), out[0]->points[k].y(), 1e-3);
  }
  const auto none = det.detect(cv::Mat(), boxes);
  ASSERT_EQ(none.size(), boxes.size());
  EXPECT_FALSE(none[0].ok());
  EXPECT_TRUE(det.detect(image, {}).empty());
}

TEST(KeypointDetector, AWideCropAlsoRunsTurnedAndTheSharpestVersionWins) {
  const fs::path dir = scratch("turn");
  write_small_model(5, dir / "m.pt");
  KeypointOptions options;
  options.turn_step_deg = 45;  // turns at +-45, +-90, +-135 degrees
  options.turn_min_gain = 0;   // the sharpest version, however little sharper
  const KeypointDetector det = KeypointDetector::load(dir / "m.pt", options);
  options.turn_min_gain = 0.15;  // a turn must be 15 % sharper than the plain crop
  const KeypointDetector margin = KeypointDetector::load(dir / "m.pt", options);
  KeypointOptions plain_options;
  plain_options.turn_wide_crops = false;
  const KeypointDetector plain = KeypointDetector::load(dir / "m.pt", plain_options);
  const int n = det.config().input_width;

  auto spread = [](const ConeKeypoints& k) {
    double s = 0;
    for (double v : k.spread_px) s += v;
    return s;
  };
  int turned_wins = 0;
  for (int seed = 1; seed <= 8; ++seed) {
    cv::Mat crop(40, 60, CV_8UC3);  // wider than tall: a cone may lie in it
    cv::RNG rng(seed);
    rng.fill(crop, cv::RNG::UNIFORM, 0, 255);
    // Every version on its own (the turned crops are square: not turned again), its points
    // mapped back into the crop's pixels through its turned window.
    CropWindow whole;
    whole.scale = {static_cast<double>(n) / crop.cols, static_cast<double>(n) / crop.rows};
    // Sharpness is compared in network-input pixels (sharp[v]).
    std::vector<ConeKeypoints> cand = {plain.detect_crops({crop})[0]};
    std::vector<double> sharp = {spread(cand[0]) * std::sqrt(whole.scale.x() * whole.scale.y())};
    for (double a : {45.0, -45.0, 90.0, -90.0, 135.0, -135.0}) {
      const TurnedWindow t = turn_window(whole, a, n, n);
      ConeKeypoints k = det.detect_crops({cut_turned_crop(crop, t)})[0];
      sharp.push_back(spread(k));
      const double s = std::sqrt(n * n / (t.size.x() * t.size.y()));
      for (int j = 0; j < core::kNumKeypoints; ++j) {
        k.points[j] = t.to_image(k.points[j]);
        k.spread_px[j] /= s;
      }
      cand.push_back(k);
    }
    std::size_t best = 1;
    for (std::size_t v = 2; v < cand.size(); ++v)
      if (sharp[v] < sharp[best]) best = v;
    for (const double gain : {0.0, 0.15}) {
      const std::size_t want = sharp[best] < (1 - gain) * sharp[0] ? best : 0;
      if (gain == 0) turned_wins += want != 0;
      const ConeKeypoints got = (gain == 0 ? det : margin).detect_crops({crop})[0];
      for (int k = 0; k < core::kNumKeypoints; ++k) {
        EXPECT_NEAR(got.points[k].x(), cand[want].points[k].x(), 1e-3) << want << " " << gain;
        EXPECT_NEAR(got.points[k].y(), cand[want].points[k].y(), 1e-3) << want << " " << gain;
        EXPECT_NEAR(got.spread_px[k], cand[want].spread_px[k], 1e-6);
      }
    }
    // A tall crop is never turned.
    cv::Mat tall;
    cv::rotate(crop, tall, cv::ROTATE_90_CLOCKWISE);
    const ConeKeypoints t0 = det.detect_crops({tall})[0], t1 = plain.detect_crops({tall})[0];
    for (int k = 0; k < core::kNumKeypoints; ++k)
      EXPECT_NEAR((t0.points[k] - t1.points[k]).norm(), 0, 1e-9);
  }
  EXPECT_GE(turned_wins, 1);  // the turned-back mapping was exercised
}

TEST(KeypointDetector, WrongModelFilesAreNamed) {
  const fs::path dir = scratch("bad");
  auto message = [](const fs::path& p) {
    try {
      KeypointDetector::load(p);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(dir / "none.pt").find("none.pt: no such model file"), std::string::npos);
  std::ofstream(dir / "text.pt") << "not a model";
  EXPECT_NE(message(dir / "text.pt").find("text.pt: not a conesight keypoint model"),
            std::string::npos);
  KeypointOptions bad;
  bad.margin = -1;
  write_untrained_keypoint_model({}, 1, dir / "ok.pt");
  EXPECT_THROW(KeypointDetector::load(dir / "ok.pt", bad), std::invalid_argument);
  KeypointOptions bad_turn;
  bad_turn.turn_step_deg = 0;
  EXPECT_NE(bad_turn.validate().find("turn_step_deg"), std::string::npos);
  bad_turn = {};
  bad_turn.turn_min_gain = 1;
  EXPECT_NE(bad_turn.validate().find("turn_min_gain"), std::string::npos);
}

}  // namespace
}  // namespace conesight::keypoints
