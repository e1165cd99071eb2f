// Scope: pipeline — binning and cropping keep coordinates consistent, the configuration
// file, the time treatment frame by frame (translation, re-stamping, the 15 ms drop rule),
// merging, the JSON Lines output of an interrupted run, frame sources on broken recordings,
// and the whole pipeline on simulated frames with oracle stages.
#include "conesight/pipeline/pipeline.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <thread>

#include "conesight/core/result.h"
#include "conesight/io/recording.h"
#include "conesight/pipeline/config.h"
#include "conesight/pipeline/image_prep.h"
#include "conesight/pipeline/landmark.h"
#include "conesight/pipeline/output.h"
#include "conesight/pipeline/source.h"
#include "conesight/pipeline/time_sync.h"
#include "conesight/sim/camera_clock.h"
#include "conesight/sim/simulator.h"
#include "support/scratch.h"

namespace conesight::pipeline {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) { return testing::scratch_dir("pipeline_" + name); }

// ---------------------------------------------------------------------------------------------
// Binning and cropping

TEST(ImagePrep, BinnedAndCroppedViewMapsPixelsLikeTheBinnedCroppedCamera) {
  const core::Rig rig = core::default_rig();
  const core::CameraConfig& cfg = rig.camera(rig.mono);
  const core::CameraModel full = cfg.model();
  ASSERT_EQ(full.width(), 1600);
  ASSERT_EQ(full.height(), 640);
  const DetectorView view = plan_view(full.width(), full.height(), 2, 37.3, 32);
  EXPECT_EQ(view.width, 800);
  EXPECT_EQ(view.height % 32, 0);
  EXPECT_LE(view.y0, 37);  // never cuts a row below the requested one
  EXPECT_GT(view.y0, 0);
  const core::CameraModel det_cam = view.camera(full);
  EXPECT_EQ(det_cam.width(), view.width);
  EXPECT_EQ(det_cam.height(), view.height);
  // Points in front of the camera project consistently through both cameras.
  for (const core::Vec3& p :
       {core::Vec3(-2.0, 0.9, 6.0), core::Vec3(3.5, 1.1, 14.0), core::Vec3(0.2, 1.2, 4.0)}) {
    const auto in_full = full.project(p);
    const auto in_det = det_cam.project(p);
    ASSERT_TRUE(in_full && in_det);
    const core::Vec2 mapped = view.from_source(*in_full);
    EXPECT_NEAR(mapped.x(), in_det->x(), 1e-6);
    EXPECT_NEAR(mapped.y(), in_det->y(), 1e-6);
    const core::Vec2 back = view.to_source(*in_det);
    EXPECT_NEAR(back.x(), in_full->x(), 1e-6);
    EXPECT_NEAR(back.y(), in_full->y(), 1e-6);
  }
}

TEST(ImagePrep, ImageContentLandsWhereTheViewSaysItDoes) {
  cv::Mat full(640, 1600, CV_8UC3, cv::Scalar(10, 10, 10));
  // A 2x2 block at full-resolution columns 600-601, rows 300-301 = one binned pixel (300, 150).
  full(cv::Rect(600, 300, 2, 2)).setTo(cv::Scalar(250, 250, 250));
  const DetectorView view = plan_view(1600, 640, 2, 40, 32);
  const auto input = make_detector_input(full, view);
  ASSERT_TRUE(input.ok()) << input.error().message;
  ASSERT_EQ(input->cols, 800);
  ASSERT_EQ(input->rows, view.height);
  cv::Point max_loc;
  cv::Mat grey;
  cv::extractChannel(input.value(), grey, 0);
  cv::minMaxLoc(grey, nullptr, nullptr, nullptr, &max_loc);
  EXPECT_EQ(max_loc.x, 300);
  EXPECT_EQ(max_loc.y, 150 - view.y0);
  EXPECT_EQ(grey.at<std::uint8_t>(max_loc), 250);
  // The centre of that binned pixel maps to the centre of the 2x2 block (600.5, 300.5).
  const core::Vec2 c = view.to_source(core::Vec2(max_loc.x, max_loc.y));
  EXPECT_DOUBLE_EQ(c.x(), 600.5);
  EXPECT_DOUBLE_EQ(c.y(), 300.5);
  // A box over the binned pixel's edges covers exactly the block's edges.
  const core::Box b =
      view.to_source(core::Box{max_loc.x - 0.5, max_loc.y - 0.5, max_loc.x + 0.5, max_loc.y + 0.5});
  EXPECT_DOUBLE_EQ(b.x_min, 599.5);
  EXPECT_DOUBLE_EQ(b.x_max, 601.5);
  EXPECT_DOUBLE_EQ(b.y_min, 299.5);
  EXPECT_DOUBLE_EQ(b.y_max, 301.5);
  // A wrong-sized image is an error naming both sizes, not a crash.
  const auto wrong = make_detector_input(cv::Mat(320, 800, CV_8UC3), view);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.error().message.find("800x320"), std::string::npos);
}

TEST(ImagePrep, BinningAveragesBlocks) {
  cv::Mat img(4, 4, CV_8UC1);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c)
      img.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(r * 40 + c * 4);
  const auto b = bin_image(img, 2);
  ASSERT_TRUE(b.ok());
  ASSERT_EQ(b->cols, 2);
  // Block (0,0): 0, 4, 40, 44 -> 22.
  EXPECT_EQ(b->at<std::uint8_t>(0, 0), 22);
  EXPECT_EQ(b->at<std::uint8_t>(1, 1), (88 + 92 + 128 + 132) / 4);
  EXPECT_FALSE(bin_image(cv::Mat(), 2).ok());
  EXPECT_FALSE(bin_image(img, 0).ok());
}

TEST(ImagePrep, HorizonRowSeparatesTheGroundFromTheSky) {
  const core::Rig rig = core::default_rig();
  const core::CameraConfig& cfg = rig.camera(rig.mono);
  const core::CameraModel cam = cfg.model();
  const double row = horizon_row(cam, cfg.T_vehicle_camera, 0.0);
  EXPECT_GT(row, 0.0);
  EXPECT_LT(row, cam.height() / 2.0);
  const core::Transform T_camera_vehicle = cfg.T_vehicle_camera.inverse();
  // The top of a large cone at 60 m (anywhere in view) is below the horizon row.
  for (double y : {-20.0, 0.0, 20.0}) {
    const auto px = cam.project(T_camera_vehicle * core::Vec3(60.0, y, 0.505));
    ASSERT_TRUE(px);
    if (cam.in_image(*px)) {
      EXPECT_GT(px->y(), row);
    }
  }
  // A point 3 degrees above the horizontal, far away, is above it.
  const auto sky =
      cam.project(T_camera_vehicle * core::Vec3(1000.0, 0.0, 1.22 + 1000 * std::tan(0.0524)));
  ASSERT_TRUE(sky);
  EXPECT_LT(sky->y(), row);
  // A margin moves the row up.
  EXPECT_LT(horizon_row(cam, cfg.T_vehicle_camera, 2.0), row);
}

// ---------------------------------------------------------------------------------------------
// Configuration

TEST(PipelineConfig, EmptyFileGivesTheDefaultsAndPrintedConfigReadsBack) {
  const PipelineOptions d = parse_pipeline_config("", "empty.yaml");
  EXPECT_EQ(d.threads, 2);
  EXPECT_DOUBLE_EQ(d.mono.max_range_m, 8.0);
  PipelineOptions o;
  o.mono.max_range_m = 6.5;
  o.stereo.disparity.mode = stereo::DisparityOptions::Mode::kSgbm;
  o.mono.pnp.solver = mono::PnpSolver::kSqpnp;
  o.detect.model = "some/model.pt";
  o.merge.gate_m = 0.3;
  o.output.csv = true;
  const std::string yaml = pipeline_config_to_yaml(o);
  const PipelineOptions back = parse_pipeline_config(yaml, "printed.yaml");
  EXPECT_EQ(pipeline_config_to_yaml(back), yaml);
  EXPECT_DOUBLE_EQ(back.mono.max_range_m, 6.5);
  EXPECT_EQ(back.stereo.disparity.mode, stereo::DisparityOptions::Mode::kSgbm);
  EXPECT_EQ(back.mono.pnp.solver, mono::PnpSolver::kSqpnp);
  EXPECT_EQ(back.detect.model, "some/model.pt");
  EXPECT_TRUE(back.output.csv);
}

void expect_config_error(const std::string& yaml, const std::string& key,
                         const std::string& reason_part) {
  try {
    (void)parse_pipeline_config(yaml, "cfg.yaml");
    ADD_FAILURE() << "no error for: " << yaml;
  } catch (const core::ConfigError& e) {
    EXPECT_EQ(e.file(), "cfg.yaml");
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_NE(e.reason().find(reason_part), std::string::npos) << e.what();
  }
}

TEST(PipelineConfig, BadFilesNameTheFileTheKeyAndTheReason) {
  expect_config_error("mono:\n  max_rnage_m: 3\n", "mono.max_rnage_m", "unknown key");
  expect_config_error("mono:\n  max_range_m: far\n", "mono.max_range_m", "must be a number");
  expect_config_error("mono:\n  max_range_m: -1\n", "mono.max_range_m", "positive");
  expect_config_error("threads: 7\n", "threads", "1 or 2");
  expect_config_error("stereo:\n  disparity:\n    mode: magic\n", "stereo.disparity.mode",
                      "sgbm_3way");
  expect_config_error("stereo:\n  disparity:\n    num_disparities: 100\n",
                      "stereo.disparity.num_disparities", "16");
  expect_config_error("mono: [1, 2\n", "", "not valid YAML");
  EXPECT_THROW((void)load_pipeline_config("/nonexistent/pipeline.yaml"), core::ConfigError);
}

TEST(PipelineConfig, ShippedConfigLoads) {
  const char* src = std::getenv("CONESIGHT_SOURCE_DIR");
  if (src == nullptr) GTEST_SKIP() << "CONESIGHT_SOURCE_DIR not set";
  const PipelineOptions o = load_pipeline_config(fs::path(src) / "configs/pipeline/default.yaml");
  EXPECT_EQ(pipeline_config_to_yaml(o), pipeline_config_to_yaml(PipelineOptions{}));
}

// ---------------------------------------------------------------------------------------------
// Time treatment through the pipeline's per-frame interface

io::FrameRecord timing_frame(const sim::FrameTiming& t) {
  io::FrameRecord f;
  f.index = t.index;
  f.stereo_stamp_ns = t.stereo_stamp_ns;
  f.exposure_true_ns = t.exposure_true_ns;
  io::CameraRecord mono;
  mono.camera = "mono";
  mono.delivered = t.mono_delivered;
  if (t.mono_delivered) {
    mono.camera_stamp_ns = t.mono_camera_stamp_ns;
    mono.host_receive_ns = t.mono_host_receive_ns;
  }
  mono.exposure_true_ns = t.exposure_true_ns;
  f.cameras.push_back(mono);
  return f;
}

TEST(TimeTreatment, RestampsOntoTheOwnTriggerWithinAMicrosecondAfterWarmUp) {
  sim::ClockOptions o;  // the simulator's default drift (35 ppm) and USB jitter
  const auto timing = sim::simulate_timing(o, 600, 23);
  TimeTreatment tt;
  int kept = 0, after_warm_up = 0;
  for (const auto& t : timing) {
    const MonoTime m = tt.process(timing_frame(t), "mono");
    if (!t.mono_delivered) {
      EXPECT_EQ(m.status, MonoTimeStatus::kLost);
      continue;
    }
    if (t.index < 40) continue;  // 2 s warm-up
    ++after_warm_up;
    ASSERT_EQ(m.status, MonoTimeStatus::kKept) << "frame " << t.index;
    EXPECT_EQ(m.stamp_ns, t.stereo_stamp_ns);
    EXPECT_LT(std::abs(static_cast<double>(m.stamp_ns - t.exposure_true_ns)), 1e3);
    ++kept;
  }
  EXPECT_EQ(kept, after_warm_up);
  EXPECT_GT(kept, 500);
  const TimeStatistics& s = tt.statistics();
  EXPECT_GT(s.mono_warm_up, 0);
  EXPECT_EQ(s.mono_dropped, 0);
  EXPECT_NEAR(s.drift_ppm, o.mono_drift_ppm, 3.0);
  const nlohmann::json j = s.to_json();
  EXPECT_LT(j["restamped_minus_true"]["max_abs_us"].get<double>(), 1.0);
}

TEST(TimeTreatment, MonoFramesMovedMoreThan15msAreDropped) {
  sim::ClockOptions o;
  o.mono_drop_probability = 0;
  const auto timing = sim::simulate_timing(o, 120, 4);
  TimeTreatment tt;
  for (const auto& t : timing) {
    io::FrameRecord f = timing_frame(t);
    const bool late = t.index == 100;
    // This frame's camera stamp says it was exposed 20 ms after the trigger, with a receive
    // time to match (a frame of a free-running camera): more than 15 ms from any trigger.
    if (late) {
      f.cameras[0].camera_stamp_ns = *f.cameras[0].camera_stamp_ns + 20'000'000;
      f.cameras[0].host_receive_ns = *f.cameras[0].host_receive_ns + 20'000'000;
    }
    const MonoTime m = tt.process(f, "mono");
    if (late) {
      EXPECT_EQ(m.status, MonoTimeStatus::kDropped);
      EXPECT_GT(std::abs(static_cast<double>(m.shift_ns)), 15e6);
    } else if (t.index > 40) {
      EXPECT_EQ(m.status, MonoTimeStatus::kKept) << t.index;
    }
  }
  EXPECT_EQ(tt.statistics().mono_dropped, 1);
}

TEST(TimeTreatment, AStepInTheCameraClockIsDetectedAndTrackedAgain) {
  sim::ClockOptions o;
  o.mono_drop_probability = 0;
  auto timing = sim::simulate_timing(o, 400, 9);
  for (std::size_t i = 200; i < timing.size(); ++i) timing[i].mono_camera_stamp_ns += 3'000'000'000;
  TimeTreatment tt;
  int wrong = 0;
  for (const auto& t : timing) {
    const MonoTime m = tt.process(timing_frame(t), "mono");
    if (t.index < 40 || (t.index >= 200 && t.index < 240)) continue;
    if (m.status != MonoTimeStatus::kKept || m.stamp_ns != t.stereo_stamp_ns) ++wrong;
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(tt.statistics().clock_steps, 1);
}

TEST(TimeTreatment, HostStampedAndAbsentMonoImages) {
  TimeTreatment tt;
  io::FrameRecord f;
  f.index = 0;
  f.stereo_stamp_ns = 1000;
  EXPECT_EQ(tt.process(f, "mono").status, MonoTimeStatus::kAbsent);
  io::CameraRecord mono;
  mono.camera = "mono";
  mono.host_stamp_ns = 2000;
  f.index = 1;
  f.stereo_stamp_ns = 2000;
  f.cameras.push_back(mono);
  const MonoTime m = tt.process(f, "mono");
  EXPECT_EQ(m.status, MonoTimeStatus::kHostStamped);
  EXPECT_EQ(m.stamp_ns, 2000);
}

// ---------------------------------------------------------------------------------------------
// Merging

ConeMeasurement measurement(double x, double y, double sigma, core::ConeClass c, double conf) {
  ConeMeasurement m;
  m.cone_class = c;
  m.p_cone_in_vehicle = core::Vec3(x, y, 0);
  m.covariance_vehicle = core::Mat3::Identity() * sigma * sigma;
  m.confidence = conf;
  return m;
}

TEST(Merge, ConesSeenByBothBecomeOneLandmarkWeightedByTheirUncertainty) {
  MergeOptions o;
  o.min_sigma_m = 1e-3;
  const std::vector<ConeMeasurement> mono = {
      measurement(6.0, 1.0, 0.30, core::ConeClass::kBlue, 0.6),
      measurement(4.0, -2.0, 0.05, core::ConeClass::kYellow, 0.9)};
  const std::vector<ConeMeasurement> stereo = {
      measurement(6.4, 1.0, 0.10, core::ConeClass::kBlue, 0.8),
      measurement(15.0, 0.0, 0.2, core::ConeClass::kOrange, 0.7)};
  const auto out = merge_measurements(mono, stereo, o);
  ASSERT_EQ(out.size(), 3u);
  int merged = 0;
  for (const Landmark& l : out) {
    if (l.sources != (kFromMono | kFromStereo)) continue;
    ++merged;
    // Information-weighted: 0.1 m stereo outweighs 0.3 m mono 9:1.
    EXPECT_NEAR(l.p_cone_in_vehicle.x(), (6.0 * 1 + 6.4 * 9) / 10, 1e-3);
    EXPECT_LT(l.sigma_m().x(), 0.1);
    EXPECT_NEAR(l.confidence, 1 - 0.4 * 0.2, 1e-12);
    EXPECT_EQ(l.cone_class, core::ConeClass::kBlue);
  }
  EXPECT_EQ(merged, 1);
  // Sorted by distance: the yellow mono cone at 4.5 m first.
  EXPECT_EQ(out[0].sources, kFromMono);
  EXPECT_EQ(out[2].sources, kFromStereo);
}

TEST(Merge, ConesOutsideTheGateStaySeparateAndPairingIsOneToOne) {
  MergeOptions o;
  o.gate_m = 0.5;
  const std::vector<ConeMeasurement> mono = {
      measurement(5.0, 0.0, 0.1, core::ConeClass::kBlue, 0.5),
      measurement(5.3, 0.0, 0.1, core::ConeClass::kBlue, 0.5)};
  const std::vector<ConeMeasurement> stereo = {
      measurement(5.25, 0.0, 0.1, core::ConeClass::kBlue, 0.5),
      measurement(9.0, 0.0, 0.1, core::ConeClass::kBlue, 0.5)};
  const auto out = merge_measurements(mono, stereo, o);
  ASSERT_EQ(out.size(), 3u);  // (5.3 + 5.25) merged, 5.0 mono alone, 9.0 stereo alone
  int both = 0;
  for (const auto& l : out) both += l.sources == (kFromMono | kFromStereo);
  EXPECT_EQ(both, 1);
}

// ---------------------------------------------------------------------------------------------
// Output

FrameResult sample_frame(int index) {
  FrameResult f;
  f.index = index;
  f.stamp_ns = 1'700'000'000'000'000'123 + index * 50'000'000LL;
  f.stereo.push_back(measurement(7.0 + index, 1.5, 0.1, core::ConeClass::kYellow, 0.8));
  f.landmarks = merge_measurements(f.mono, f.stereo, MergeOptions{});
  return f;
}

TEST(LandmarkOutput, JsonLinesRoundTripAndCsv) {
  const fs::path dir = temp_dir("jsonl");
  {
    LandmarkWriter w(dir, true, false);
    for (int i = 0; i < 3; ++i) w.write(sample_frame(i));
    EXPECT_EQ(w.frames(), 3);
  }
  const auto back = read_landmarks(dir / kLandmarksFile);
  EXPECT_FALSE(back.truncated_last_line);
  ASSERT_EQ(back.frames.size(), 3u);
  EXPECT_EQ(back.frames[2]["stamp_ns"].get<core::TimeNs>(), sample_frame(2).stamp_ns);
  const auto& l = back.frames[1]["landmarks"][0];
  EXPECT_EQ(l["class"], "yellow_cone");
  EXPECT_EQ(l["size"], "small");
  EXPECT_DOUBLE_EQ(l["p_cone_in_vehicle"][0].get<double>(), 8.0);
  EXPECT_EQ(l["sources"][0], "stereo");
  std::ifstream csv(dir / kLandmarksCsvFile);
  std::string header, row;
  std::getline(csv, header);
  EXPECT_EQ(header.rfind("index,stamp_ns,class", 0), 0u);
  int rows = 0;
  while (std::getline(csv, row)) ++rows;
  EXPECT_EQ(rows, 3);
  fs::remove_all(dir);
}

TEST(LandmarkOutput, AKilledRunLeavesValidJsonLinesUpToItsLastFrame) {
  const fs::path dir = temp_dir("killed");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // The "run": writes frames until it is killed.
    LandmarkWriter w(dir, false, false);
    for (int i = 0;; ++i) w.write(sample_frame(i));
  }
  // Wait until a few frames are on disk, then kill -9 without warning.
  const fs::path file = dir / kLandmarksFile;
  for (int tries = 0; tries < 2000; ++tries) {
    std::error_code ec;
    if (fs::exists(file, ec) && fs::file_size(file, ec) > 20000) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  const auto back = read_landmarks(file);
  ASSERT_GT(back.frames.size(), 5u);
  for (std::size_t i = 0; i < back.frames.size(); ++i)
    EXPECT_EQ(back.frames[i]["index"].get<int>(), static_cast<int>(i));
  // Simulate a kill in the middle of a line: the cut line is dropped, the rest stays valid.
  {
    std::ofstream out(file, std::ios::app);
    out << R"({"index": 99999, "stamp_ns": 12, "landm)";
  }
  const auto cut = read_landmarks(file);
  EXPECT_TRUE(cut.truncated_last_line);
  EXPECT_GE(cut.frames.size(), back.frames.size());
  fs::remove_all(dir);
}

// ---------------------------------------------------------------------------------------------
// Sources on broken recordings (docs/recording-format.md, "Reader checks")

/// A 3-frame simulated recording (default rig, acceleration track).
fs::path write_sim_recording(const std::string& name, int frames, bool close = true) {
  const fs::path dir = temp_dir(name);
  fs::remove_all(dir);
  sim::SimulatorOptions so;
  so.track.kind = sim::TrackKind::kAcceleration;
  so.frames = frames;
  so.seed = 5;
  so.render_depth = false;
  sim::Simulator sim(core::default_rig(), so);
  io::WriterOptions wo;
  wo.write_depth = false;
  io::RecordingWriter w(dir, sim.rig(), io::RecordingMetadata{}, wo);
  for (int i = 0; i < frames; ++i) w.write(sim.frame(i));
  if (close) w.close();
  return dir;
}

TEST(RecordingSource, AMissingImageIsACorruptFrameAndTheOthersStillCome) {
  const fs::path dir = write_sim_recording("missing", 3);
  fs::remove(dir / "stereo_left" / "000001.png");
  auto src = open_recording(dir);
  std::vector<SourceStatus> seen;
  std::string corrupt_message;
  for (int i = 0; i < 6; ++i) {
    SourceEvent e = src->next();
    seen.push_back(e.status);
    if (e.status == SourceStatus::kCorrupt) corrupt_message = e.message;
  }
  ASSERT_EQ(seen.size(), 6u);
  EXPECT_EQ(seen[0], SourceStatus::kFrame);
  EXPECT_EQ(seen[1], SourceStatus::kCorrupt);
  EXPECT_EQ(seen[2], SourceStatus::kFrame);
  EXPECT_EQ(seen[3], SourceStatus::kEnd);
  EXPECT_EQ(seen[5], SourceStatus::kEnd);
  EXPECT_NE(corrupt_message.find("000001.png"), std::string::npos) << corrupt_message;
  fs::remove_all(dir);
}

TEST(RecordingSource, ATruncatedIndexOfAnInterruptedRecordingEndsAtItsLastWholeFrame) {
  const fs::path dir = write_sim_recording("truncated", 3, /*close=*/false);
  // Cut the last index line in half, as a kill during the write would.
  const fs::path index = dir / io::kIndexFile;
  std::string text = io::read_file(index);
  text.resize(text.size() - 200);
  {
    std::ofstream out(index, std::ios::trunc | std::ios::binary);
    out << text;
  }
  auto src = open_recording(dir);
  EXPECT_FALSE(src->warnings().empty());
  int frames = 0;
  for (SourceEvent e = src->next(); e.status != SourceStatus::kEnd; e = src->next())
    frames += e.status == SourceStatus::kFrame;
  EXPECT_EQ(frames, 2);
  fs::remove_all(dir);
}

TEST(RecordingSource, OutOfOrderStampsAreRefusedAtOpenNamingTheIndex) {
  const fs::path dir = write_sim_recording("order", 3);
  const fs::path index = dir / io::kIndexFile;
  std::ifstream in(index);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  in.close();
  ASSERT_EQ(lines.size(), 3u);
  // Give frame 2 a stamp before frame 1's.
  auto j = nlohmann::json::parse(lines[2]);
  j["stereo_stamp_ns"] = 1;
  lines[2] = j.dump();
  {
    std::ofstream out(index, std::ios::trunc);
    for (const auto& l : lines) out << l << "\n";
  }
  try {
    (void)open_recording(dir);
    ADD_FAILURE() << "out-of-order stamps accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("frames.jsonl"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST(RecordingSource, FollowingAnIncompleteRecordingReportsStallsThenEnds) {
  const fs::path dir = write_sim_recording("follow", 2, /*close=*/false);
  RecordingSourceOptions o;
  o.follow = true;
  o.poll_ms = 5;
  o.stall_timeout_ms = 20;
  o.max_stalls = 2;
  auto src = open_recording(dir, o);
  std::vector<SourceStatus> st;
  for (SourceEvent e = src->next(); e.status != SourceStatus::kEnd; e = src->next())
    st.push_back(e.status);
  // Two frames, then the writer never writes again: one stall, then it gives up.
  const std::vector<SourceStatus> want = {SourceStatus::kFrame, SourceStatus::kFrame,
                                          SourceStatus::kStall};
  EXPECT_EQ(st, want);
  fs::remove_all(dir);
}

TEST(VideoSource, ReadsFramesAndEndsAtTheEndOfTheFile) {
  const fs::path dir = temp_dir("video");
  const core::Rig rig = core::default_rig();
  const core::CameraModel mono = rig.camera(rig.mono).model();
  const fs::path file = dir / "drive.avi";
  {
    cv::VideoWriter w(file.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 20.0,
                      cv::Size(mono.width(), mono.height()));
    if (!w.isOpened()) GTEST_SKIP() << "this OpenCV cannot write MJPG/AVI";
    for (int i = 0; i < 3; ++i)
      w.write(cv::Mat(mono.height(), mono.width(), CV_8UC3, cv::Scalar(40 * i, 80, 120)));
  }
  std::unique_ptr<FrameSource> src;
  try {
    src = open_video(file);
  } catch (const std::runtime_error& e) {
    GTEST_SKIP() << e.what();
  }
  int frames = 0;
  core::TimeNs last = -1;
  for (SourceEvent e = src->next(); e.status != SourceStatus::kEnd; e = src->next()) {
    ASSERT_EQ(e.status, SourceStatus::kFrame) << e.message;
    EXPECT_GT(e.frame.stereo_stamp_ns, last);
    last = e.frame.stereo_stamp_ns;
    ++frames;
  }
  EXPECT_EQ(frames, 3);
  EXPECT_THROW((void)open_video(dir / "missing.avi"), std::runtime_error);
  fs::remove_all(dir);
}

TEST(ImageFolderSource, StampsImagesAndReportsBrokenOnes) {
  const fs::path dir = temp_dir("folder");
  const core::Rig rig = core::default_rig();
  const core::CameraModel mono = rig.camera(rig.mono).model();
  cv::imwrite((dir / "a.png").string(),
              cv::Mat(mono.height(), mono.width(), CV_8UC3, cv::Scalar(1, 2, 3)));
  cv::imwrite((dir / "small.png").string(), cv::Mat(10, 10, CV_8UC3));
  {
    std::ofstream s(dir / "stamps.txt");
    s << "# file stamp\n"
      << "a.png 1000\nmissing.png 2000\nsmall.png 3000\na.png 2500\na.png 4000\n";
  }
  auto src = open_image_folder(dir);
  std::vector<SourceStatus> st;
  for (SourceEvent e = src->next(); e.status != SourceStatus::kEnd; e = src->next()) {
    st.push_back(e.status);
    if (e.status == SourceStatus::kFrame) {
      ASSERT_EQ(e.frame.cameras.size(), 1u);
      EXPECT_EQ(e.frame.cameras[0].camera, rig.mono);
      EXPECT_EQ(*e.frame.cameras[0].host_stamp_ns, e.frame.stereo_stamp_ns);
    }
  }
  // a: frame; missing: corrupt; small: corrupt (size); a at 2500: frame; a at 4000: frame.
  const std::vector<SourceStatus> want = {SourceStatus::kFrame, SourceStatus::kCorrupt,
                                          SourceStatus::kCorrupt, SourceStatus::kFrame,
                                          SourceStatus::kFrame};
  EXPECT_EQ(st, want);
  {
    std::ofstream s(dir / "stamps.txt");
    s << "a.png 12.5\n";
  }
  EXPECT_THROW((void)open_image_folder(dir), std::runtime_error);
  fs::remove_all(dir);
}

// ---------------------------------------------------------------------------------------------
// The whole pipeline on simulated frames, with oracle stages (ground-truth boxes and
// keypoints): checks the plumbing, the coordinate maps and the time treatment end to end.

// Oracle stages for a simulated frame: the detector gives the labelled boxes of the upright,
// unoccluded cones of each image, the keypoint stage their labelled keypoints.
struct OracleStages {
  core::Rig rig;
  io::FrameRecord current;
  const Pipeline* pipe = nullptr;  // for its detector views

  const core::ImageLabels* labels_of(const std::string& cam) const {
    const io::CameraRecord* r = current.camera(cam);
    return r && r->labels ? &*r->labels : nullptr;
  }

  PipelineStages make() {
    PipelineStages stages;
    stages.detect = [this](const std::vector<cv::Mat>& images) {
      std::vector<core::Result<std::vector<detect::Detection>>> out;
      for (std::size_t i = 0; i < images.size(); ++i) {
        // Which image is which: the stereo input is a crop of the (identity-rectified) left.
        const cv::Mat& left = current.camera(rig.stereo.left)->image;
        const DetectorView& sv = pipe->stereo_view();
        const bool is_stereo =
            images[i].rows == sv.height &&
            cv::norm(images[i], left.rowRange(sv.y0, sv.y0 + sv.height), cv::NORM_INF) == 0;
        const DetectorView& view = is_stereo ? sv : pipe->mono_view();
        const core::ImageLabels* labels = labels_of(is_stereo ? rig.stereo.left : rig.mono);
        std::vector<detect::Detection> dets;
        if (labels)
          for (const auto& l : labels->cones) {
            if (l.occlusion > 0.2 || l.truncation > 0 || !l.upright) continue;
            dets.push_back({l.cone_class, view.from_source(l.box), 0.9});
          }
        out.emplace_back(std::move(dets));
      }
      return out;
    };
    stages.keypoints = [this](const cv::Mat& image, const std::vector<core::Box>& boxes) {
      EXPECT_EQ(image.cols, 1600);  // full resolution
      std::vector<core::Result<keypoints::ConeKeypoints>> out;
      for (const core::Box& b : boxes) {
        const core::ConeLabel* best = nullptr;
        for (const auto& l : labels_of(rig.mono)->cones)
          if (core::iou(l.box, b) > 0.99) best = &l;
        if (best == nullptr) {
          out.emplace_back(core::fail("no label for this box"));
          continue;
        }
        keypoints::ConeKeypoints k;
        for (int i = 0; i < core::kNumKeypoints; ++i) k.points[i] = best->keypoints[i].pixel;
        out.emplace_back(k);
      }
      return out;
    };
    return stages;
  }
};

// Four frames of an autocross from standstill, without depth.
sim::SimulatorOptions four_frames(std::uint64_t seed) {
  sim::SimulatorOptions so;
  so.track.kind = sim::TrackKind::kAutocross;
  so.seed = seed;
  so.frames = 4;
  so.render_depth = false;
  return so;
}

TEST(Pipeline, OracleStagesGiveLandmarksAtTheTrueConesWithTimeTreatment) {
  const sim::SimulatorOptions so = four_frames(11);
  sim::Simulator sim(core::default_rig(), so);
  const core::Rig& rig = sim.rig();
  OracleStages oracle{rig, {}, nullptr};
  const io::FrameRecord& current = oracle.current;
  auto labels_of = [&](const std::string& cam) { return oracle.labels_of(cam); };
  const PipelineStages stages = oracle.make();
  PipelineOptions o;
  o.time.clock.min_samples = 2;  // four frames only: translate from the second on
  // Exact keypoints: the stereo cones' feet (~2 cm each) would pull the fit by their own noise
  // (TheStereoPairsTiltsGoIntoTheGroundFitWhereTheConesAgree).
  o.mono.stereo_cone_ground = false;
  Pipeline p(rig, o, stages);
  oracle.pipe = &p;
  EXPECT_TRUE(p.mono_enabled());
  EXPECT_TRUE(p.stereo_enabled());
  EXPECT_EQ(p.mono_view().binning, 2);
  EXPECT_EQ(p.mono_view().height, p.stereo_view().height);  // one batch

  int mono_cones = 0, stereo_cones = 0, both = 0, checked = 0, mono_far = 0, ground_frames = 0;
  for (int i = 0; i < so.frames; ++i) {
    oracle.current = io::frame_record_from_sim(sim.frame(i), rig);
    const auto r = p.process(current);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ(r->stamp_ns, current.stereo_stamp_ns);
    EXPECT_TRUE(r->warnings.empty()) << r->warnings.front();
    if (i == 0) {
      EXPECT_NE(r->mono_time, MonoTimeStatus::kKept);  // warm-up
    }
    mono_cones += static_cast<int>(r->mono.size());
    stereo_cones += static_cast<int>(r->stereo.size());
    // The frame's ground fit: exact keypoints give the body's true attitude (the tilt prior,
    // weighed against 1 px of assumed noise, pulls it by a few percent at most).
    if (r->mono.size() >= 2) {
      EXPECT_GE(r->ground_cones, 2);
      ASSERT_TRUE(current.vehicle.has_value());
      const core::Vec3 rpy = core::rpy_from_rotation(current.vehicle->T_world_vehicle.linear());
      EXPECT_NEAR(r->ground_pitch_rad, rpy(1), 0.3 * M_PI / 180);
      EXPECT_NEAR(r->ground_roll_rad, rpy(0), 0.3 * M_PI / 180);
      ++ground_frames;
      EXPECT_TRUE(frame_to_json(*r).contains("ground"));
      // Where the road's tilt from the stereo pair went in, the pitch stays pinned. Here a
      // large block stands beside the road and puts the road's roll 1.4-1.9 degrees off, 6-8
      // of its sigmas: the exact cones contradict it and the fit leaves it out — were it fused,
      // the roll check above would fail (it did, 0.37 degrees off, before the gate).
      if (r->ground_from_stereo) {
        EXPECT_NEAR(r->ground_pitch_rad, rpy(1), 0.1 * M_PI / 180);
        EXPECT_TRUE(frame_to_json(*r)["ground"]["from_stereo"].get<bool>());
      }
    } else if (r->ground_cones == 0) {
      EXPECT_FALSE(frame_to_json(*r).contains("ground"));
    }
    // Range policy: beyond mono.max_range_m a mono-only cone lies outside the stereo view.
    const core::CameraConfig& left_cfg = rig.camera(rig.stereo.left);
    const core::CameraModel left_cam = left_cfg.model();
    for (const ConeMeasurement& mc : r->mono) {
      EXPECT_LE(mc.range_m, o.mono.outside_stereo_max_range_m);
      if (mc.range_m <= o.mono.max_range_m) continue;
      ++mono_far;
      const auto px = left_cam.project(left_cfg.T_vehicle_camera.inverse() *
                                       (mc.p_cone_in_vehicle + core::Vec3(0, 0, 0.16)));
      EXPECT_FALSE(px && left_cam.in_image(*px, -o.mono.stereo_view_margin_px))
          << "far mono cone inside the stereo view at " << mc.p_cone_in_vehicle.transpose();
    }
    for (const Landmark& l : r->landmarks) {
      both += l.sources == (kFromMono | kFromStereo);
      // Nearest labelled cone of either camera.
      double best = 1e9, dist = 0;
      for (const std::string& cam : {rig.mono, rig.stereo.left})
        if (const auto* labels = labels_of(cam))
          for (const auto& c : labels->cones) {
            const double d = (c.p_cone_in_vehicle - l.p_cone_in_vehicle).head<2>().norm();
            if (d < best) {
              best = d;
              dist = c.distance_m;
            }
          }
      if (dist < 15) {
        EXPECT_LT(best, 0.35) << "landmark at " << l.p_cone_in_vehicle.transpose();
        ++checked;
      }
    }
  }
  EXPECT_GT(mono_cones, 0);
  EXPECT_GT(stereo_cones, 0);
  EXPECT_GT(both, 0);
  EXPECT_GT(checked, 5);
  EXPECT_GT(p.time_statistics().mono_kept, 0);
  EXPECT_GT(mono_far, 0);  // the range rule was exercised
  EXPECT_GT(ground_frames, 0);
}

TEST(Pipeline, TheStereoPairsTiltsGoIntoTheGroundFitWhereTheConesAgree) {
  // A textured road with cones on both sides (seed 17): the road's tilt and the stereo cones'
  // feet both go into the ground fit (defaults). A foot's height is good to ~2 cm and the
  // cones span ~10 m ahead and a few metres across, so their tilt is good to ~0.1 degree of
  // pitch and ~0.4 of roll; the road's to 0.05 / 0.2; the exact mono cones, weighed at 1 px of
  // assumed noise, to ~0.1 / 0.15. The fit lies within 0.2 / 0.5 degrees of the truth.
  const sim::SimulatorOptions so = four_frames(17);
  sim::Simulator sim(core::default_rig(), so);
  OracleStages oracle{sim.rig(), {}, nullptr};
  PipelineOptions o;
  o.time.clock.min_samples = 2;
  Pipeline p(sim.rig(), o, oracle.make());
  oracle.pipe = &p;
  int road = 0, feet = 0;
  for (int i = 0; i < so.frames; ++i) {
    oracle.current = io::frame_record_from_sim(sim.frame(i), sim.rig());
    const auto r = p.process(oracle.current);
    ASSERT_TRUE(r.ok()) << r.error().message;
    if (r->ground_cones == 0) continue;
    const core::Vec3 rpy =
        core::rpy_from_rotation(oracle.current.vehicle->T_world_vehicle.linear());
    EXPECT_NEAR(r->ground_pitch_rad, rpy(1), 0.2 * M_PI / 180) << "frame " << i;
    EXPECT_NEAR(r->ground_roll_rad, rpy(0), 0.5 * M_PI / 180) << "frame " << i;
    const nlohmann::json j = frame_to_json(*r);
    EXPECT_EQ(j["ground"]["from_stereo"].get<bool>(), r->ground_from_stereo);
    EXPECT_EQ(j["ground"]["from_stereo_cones"].get<bool>(), r->ground_from_stereo_cones);
    road += r->ground_from_stereo;
    feet += r->ground_from_stereo_cones;
    // The fit waited for the stereo cones: they are in the frame's result.
    if (r->ground_from_stereo_cones) {
      EXPECT_GE(r->stereo.size(), 3u);
    }
  }
  EXPECT_GT(road, 0);
  EXPECT_GT(feet, 0);
}

TEST(Pipeline, IgnoreMasksDropTheBoxesTheyCoverBeforeThe3DStages) {
  const sim::SimulatorOptions so = four_frames(11);
  sim::Simulator sim(core::default_rig(), so);
  const core::Rig& rig = sim.rig();
  OracleStages oracle{rig, {}, nullptr};
  PipelineOptions o;
  o.time.clock.min_samples = 2;
  o.mono.stereo_cone_ground = false;
  // Masks over the left half of each camera's image, drawn at half the mono resolution (the
  // mask's own size need not be the image's, only its shape).
  const std::string mono_mask = testing::scratch_file("mono_mask.png").string();
  const std::string stereo_mask = testing::scratch_file("stereo_mask.png").string();
  const core::CameraModel mono_cam = rig.camera(rig.mono).model();
  const core::CameraModel left_cam = rig.camera(rig.stereo.left).model();
  cv::Mat half(mono_cam.height() / 2, mono_cam.width() / 2, CV_8UC1, cv::Scalar(0));
  half.colRange(0, half.cols / 2).setTo(255);
  cv::imwrite(mono_mask, half);
  cv::Mat left(left_cam.height(), left_cam.width(), CV_8UC1, cv::Scalar(0));
  left.colRange(0, left.cols / 2).setTo(255);
  cv::imwrite(stereo_mask, left);
  o.detect.mono_ignore_mask = mono_mask;
  o.detect.stereo_ignore_mask = stereo_mask;
  Pipeline p(rig, o, oracle.make());
  oracle.pipe = &p;
  // What the masks should take: the oracle's boxes with at least half their area left of the
  // middle column (box edges: the middle is at width / 2 - 0.5).
  auto expected = [&](const std::string& cam, int width) {
    int n = 0;
    for (const auto& l : oracle.labels_of(cam)->cones) {
      if (l.occlusion > 0.2 || l.truncation > 0 || !l.upright) continue;
      const double left_part = std::clamp(width / 2.0 - 0.5 - l.box.x_min, 0.0, l.box.width());
      n += left_part >= 0.5 * l.box.width();
    }
    return n;
  };
  int mono_masked = 0, stereo_masked = 0;
  for (int i = 0; i < so.frames; ++i) {
    oracle.current = io::frame_record_from_sim(sim.frame(i), rig);
    const auto r = p.process(oracle.current);
    ASSERT_TRUE(r.ok()) << r.error().message;
    const auto count = [](const std::map<std::string, int>& m) {
      const auto it = m.find("masked");
      return it == m.end() ? 0 : it->second;
    };
    if (r->mono_detections > 0) {
      EXPECT_EQ(count(r->mono_rejected), expected(rig.mono, mono_cam.width())) << "frame " << i;
      mono_masked += count(r->mono_rejected);
    }
    EXPECT_EQ(count(r->stereo_rejected), expected(rig.stereo.left, left_cam.width()))
        << "frame " << i;
    stereo_masked += count(r->stereo_rejected);
    // Nothing measured stands where the masks are: every cone left is right of the middle.
    for (const ConeMeasurement& c : r->stereo) {
      const auto px = left_cam.project(rig.camera(rig.stereo.left).T_vehicle_camera.inverse() *
                                       c.p_cone_in_vehicle);
      ASSERT_TRUE(px.has_value());
      EXPECT_GT((*px)(0), left_cam.width() / 2.0 - 15) << "frame " << i;
    }
  }
  EXPECT_GT(mono_masked, 0);
  EXPECT_GT(stereo_masked, 0);
  // A mask of another shape than its camera's image fails at load time, naming its key.
  cv::imwrite(mono_mask, cv::Mat(100, 100, CV_8UC1, cv::Scalar(255)));
  try {
    Pipeline bad(rig, o, oracle.make());
    ADD_FAILURE() << "a square mask for a 1600x640 camera was accepted";
  } catch (const core::ConfigError& e) {
    EXPECT_EQ(e.key(), "detect.mono_ignore_mask");
    EXPECT_NE(e.reason().find("aspect"), std::string::npos) << e.what();
  }
  o.detect.mono_ignore_mask = "/nonexistent/mask.png";
  EXPECT_THROW(Pipeline(rig, o, oracle.make()), core::ConfigError);
}

TEST(Pipeline, WithoutAKeypointModelTheMonoPipelineIsOffAndSaysSo) {
  PipelineOptions o;
  o.mono.keypoint_model = "";
  PipelineStages stages;
  stages.detect = [](const std::vector<cv::Mat>& images) {
    return std::vector<core::Result<std::vector<detect::Detection>>>(
        images.size(), std::vector<detect::Detection>{});
  };
  Pipeline p(core::default_rig(), o, stages);
  EXPECT_FALSE(p.mono_enabled());
  EXPECT_TRUE(p.stereo_enabled());
  bool said = false;
  for (const auto& n : p.notes()) said |= n.find("mono pipeline off") != std::string::npos;
  EXPECT_TRUE(said);
  o.mono.keypoint_model = "/nonexistent/kp.pt";
  EXPECT_THROW(Pipeline(core::default_rig(), o, stages), std::runtime_error);
}

TEST(Pipeline, AFrameWithoutImagesFailsWithAMessage) {
  PipelineOptions o;
  o.mono.keypoint_model = "";
  PipelineStages stages;
  stages.detect = [](const std::vector<cv::Mat>& images) {
    return std::vector<core::Result<std::vector<detect::Detection>>>(
        images.size(), std::vector<detect::Detection>{});
  };
  Pipeline p(core::default_rig(), o, stages);
  io::FrameRecord f;
  f.index = 3;
  f.stereo_stamp_ns = 5;
  const auto r = p.process(f);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("frame 3"), std::string::npos);
  // Wrong-sized stereo images: a warning, not a crash.
  io::CameraRecord l, rr;
  l.camera = "stereo_left";
  l.image = cv::Mat(10, 10, CV_8UC3, cv::Scalar(0));
  rr = l;
  rr.camera = "stereo_right";
  f.cameras = {l, rr};
  const auto w = p.process(f);
  ASSERT_TRUE(w.ok());
  ASSERT_FALSE(w->warnings.empty());
  EXPECT_NE(w->warnings[0].find("800x320"), std::string::npos) << w->warnings[0];
}

}  // namespace
}  // namespace conesight::pipeline
