// Scope: train — the keypoint trainer: a tiny network overfits a few drawn cones (the points
// it finds are within a small fraction of the crop height), same seed same run, resume,
// configuration errors naming the key; and eval's keypoint metrics on known errors.
#include "conesight/train/keypoint_training.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "conesight/core/random.h"
#include "conesight/core/result.h"
#include "conesight/eval/keypoint_metrics.h"
#include "support/scratch.h"

namespace conesight::train {
namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) { return testing::scratch_dir("kptrain/" + name); }

/// Writes `n` crops of a drawn cone (a yellow trapezoid with a black stripe, at a random place
/// and size) and their 7 keypoints as a RektNet CSV dataset.
void write_cones(const fs::path& dir, int n, std::uint64_t seed) {
  fs::create_directories(dir / "images");
  std::ofstream csv(dir / "keypoints.csv");
  csv << "file,top,mid_L_top,mid_R_top,mid_L_bot,mid_R_bot,bot_L,bot_R\n";
  core::Rng rng(seed);
  for (int i = 0; i < n; ++i) {
    const int w = rng.uniform_int(40, 70), h = rng.uniform_int(60, 90);
    cv::Mat img(h, w, CV_8UC3, cv::Scalar(70 + rng.uniform_int(0, 40), 90, 80));
    const double cx = w / 2.0 + rng.uniform(-4, 4), top = h * rng.uniform(0.08, 0.16);
    const double base = h * rng.uniform(0.84, 0.92), half = w * rng.uniform(0.3, 0.4);
    auto flank = [&](double t, int side) {  // t: 0 at the apex, 1 at the base
      return core::Vec2{cx + side * half * t, top + (base - top) * t};
    };
    std::vector<cv::Point> poly = {cv::Point(cx, top), cv::Point(cx + half, base),
                                   cv::Point(cx - half, base)};
    cv::fillConvexPoly(img, poly, cv::Scalar(0, 210, 240), cv::LINE_AA);
    const std::array<core::Vec2, 7> kp = {flank(0, 0),     flank(0.35, -1), flank(0.35, 1),
                                          flank(0.65, -1), flank(0.65, 1),  flank(1, -1),
                                          flank(1, 1)};
    // Appended, not "c" + to_string(i): GCC 12 at -O3 warns falsely (-Wrestrict) on that.
    std::string name = std::to_string(i);
    name.insert(0, 1, 'c');
    name += ".png";
    cv::imwrite((dir / "images" / name).string(), img);
    csv << name;
    for (const auto& p : kp) csv << ",\"[" << p.x() << ", " << p.y() << "]\"";
    csv << "\n";
  }
}

KeypointTrainOptions tiny_options(const fs::path& data, const fs::path& out) {
  KeypointTrainOptions o;
  o.train_data = {data};
  o.val_data = {data};
  o.out = out;
  o.network.input_width = o.network.input_height = 32;
  o.network.stem_channels = 8;
  o.network.stage_channels = {16, 16};
  o.epochs = 150;
  o.batch_size = 8;
  o.warmup_steps = 10;
  o.learning_rate = 5e-3;
  o.log_every = 100;
  o.threads = 1;
  o.augment.enabled = false;
  return o;
}

TEST(KeypointTraining, ATinyNetworkOverfitsAFewCrops) {
  const fs::path dir = scratch("overfit");
  write_cones(dir / "data", 16, 7);
  const KeypointTrainResult r =
      train_keypoints(tiny_options(dir / "data", dir / "out"), [](const std::string& l) {
        if (std::getenv("CONESIGHT_TEST_VERBOSE")) std::cerr << l << "\n";
      });
  ASSERT_FALSE(r.epochs.empty());
  // Untrained, soft-argmax sits near the crop centre: ~0.3 crop heights from the points.
  // Learnt (300 steps), the points are within a few percent of the crop height.
  EXPECT_LT(r.epochs.back().val_mean_error_norm, 0.05);
  EXPECT_LT(r.epochs.back().val_mean_error_norm, 0.3 * r.epochs.front().val_mean_error_norm);
  // The written model runs through the public detector and scores the same way.
  const keypoints::KeypointDetector det = keypoints::KeypointDetector::load(r.model);
  ASSERT_TRUE(det.mean_layout().has_value());
  const auto report = eval::evaluate_keypoints(det, {io::open_keypoint_dataset(dir / "data")},
                                               det.mean_layout(), [](const std::string&) {});
  EXPECT_EQ(report.metrics.n_crops, 16);
  EXPECT_NEAR(report.metrics.mean_error_norm, r.epochs.back().val_mean_error_norm, 0.01);
  EXPECT_LT(report.metrics.mean_error_norm, report.metrics.baseline_mean_error_norm);
  EXPECT_TRUE(fs::exists(dir / "out" / "log.csv"));
}

TEST(KeypointTraining, SameSeedSameRunAndResumeContinuesExactly) {
  const fs::path dir = scratch("resume");
  write_cones(dir / "data", 8, 11);
  KeypointTrainOptions o = tiny_options(dir / "data", dir / "a");
  o.epochs = 3;
  o.augment.enabled = true;
  o.checkpoint_every = 2;
  const auto a = train_keypoints(o, [](const std::string&) {});
  o.out = dir / "b";
  o.stop_after_steps = 2;  // mid-epoch (4 steps per epoch)
  const auto stopped = train_keypoints(o, [](const std::string&) {});
  EXPECT_TRUE(stopped.model.empty());
  o.stop_after_steps = 0;
  o.resume = true;
  const auto b = train_keypoints(o, [](const std::string&) {});
  ASSERT_EQ(a.epochs.size(), b.epochs.size());
  for (std::size_t e = 0; e < a.epochs.size(); ++e) {
    EXPECT_EQ(a.epochs[e].val_mean_error_norm, b.epochs[e].val_mean_error_norm) << e;
  }
  EXPECT_EQ(a.epochs.back().loss, b.epochs.back().loss);
  o.out = dir / "none";
  EXPECT_THROW(train_keypoints(o, [](const std::string&) {}), std::runtime_error);
}

TEST(KeypointTraining, ConfigAndOptionErrorsNameTheKey) {
  const fs::path dir = scratch("config");
  auto message = [&](const std::string& yaml) {
    std::ofstream(dir / "c.yaml") << yaml;
    KeypointTrainOptions o;
    try {
      load_keypoint_train_config(dir / "c.yaml", o);
    } catch (const core::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("epochs: 3\nbogus: 1\n").find("'bogus': unknown key"), std::string::npos);
  EXPECT_NE(message("network: {stem_channels: 2}\n").find("stem_channels"), std::string::npos);
  EXPECT_NE(message("augment: {crop_shrink: 0.5}\n").find("crop_shrink"), std::string::npos);
  EXPECT_NE(message("loss: {horz: -1}\n").find("loss.horz"), std::string::npos);
  EXPECT_EQ(message("epochs: 3\nnetwork: {preset: rektnet}\n"), "no error");
  KeypointTrainOptions o;
  EXPECT_NE(o.validate().find("train_data"), std::string::npos);
  o.train_data = {dir / "missing"};
  o.out = dir / "out";
  EXPECT_THROW(train_keypoints(o, [](const std::string&) {}), std::runtime_error);
}

TEST(KeypointMetrics, KnownErrorsAndTheBaseline) {
  eval::KeypointArray truth;
  for (int k = 0; k < 7; ++k) truth[k] = {10.0 + k, 20.0 + 5 * k};
  // The baseline layout is exactly the truth of a 40 x 80 crop: zero baseline error there.
  eval::KeypointArray layout;
  for (int k = 0; k < 7; ++k) layout[k] = {(truth[k].x() + 0.5) / 40, (truth[k].y() + 0.5) / 80};
  eval::KeypointEvaluator ev(layout);
  eval::KeypointArray shifted = truth;
  for (auto& p : shifted) p.y() += 3;  // 3 px = 3.75 % of 80 px
  ev.add(shifted, truth, 40, 80);
  shifted[0].x() += 8;  // one point 8.54 px off (> 5 % of 80)
  ev.add(shifted, truth, 40, 80);
  const eval::KeypointMetrics m = ev.compute();
  EXPECT_EQ(m.n_crops, 2);
  EXPECT_NEAR(m.median_error_px, 3.0, 1e-9);
  EXPECT_NEAR(m.mean_error_px, (13 * 3.0 + std::hypot(8.0, 3.0)) / 14, 1e-9);
  EXPECT_NEAR(m.mean_error_norm, m.mean_error_px / 80, 1e-12);
  EXPECT_NEAR(m.pck05, 13.0 / 14, 1e-12);
  EXPECT_NEAR(m.per_keypoint_mean_error_norm[1], 3.0 / 80, 1e-12);
  EXPECT_NEAR(m.baseline_mean_error_norm, 0, 1e-12);
  EXPECT_DOUBLE_EQ(m.baseline_pck05, 1.0);
  const nlohmann::json j = eval::to_json(m);
  for (const char* key : {"mean_error_px", "median_error_px", "mean_error_norm", "pck05",
                          "per_keypoint", "n_crops", "baseline_mean_error_norm"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["per_keypoint"].size(), 7u);
  EXPECT_EQ(j["per_keypoint"][0]["name"], "top");
}

}  // namespace
}  // namespace conesight::train
