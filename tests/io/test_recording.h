#pragma once
// Hand-made recordings for the io tests: a small rig and synthetic frames with known labels.

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>

#include "conesight/core/rig.h"
#include "conesight/io/recording.h"
#include "support/scratch.h"

namespace conesight::io::testing {

namespace fs = std::filesystem;

/// Stamps above 2^53 so that a detour through double would lose nanoseconds.
inline constexpr core::TimeNs kT0 = 1'700'000'000'123'456'789;
inline constexpr core::TimeNs kPeriod = 50'000'001;

/// The paper's rig made small: mono 160x64, stereo 80x32 (160x64 binned 2x).
inline core::Rig small_rig() {
  core::Rig rig = core::default_rig();
  for (auto& [name, cam] : rig.cameras) {
    cam.sensor.width = 160;
    cam.sensor.height = 64;
    cam.sensor.fx = cam.sensor.fy = 100.0;
    cam.sensor.cx = 79.5;
    cam.sensor.cy = 31.5;
    cam.roi = core::Roi{};
    cam.binning = name == rig.mono ? 1 : 2;
  }
  return rig;
}

/// A cone label with a box at column x0 and keypoints inside it; values chosen to have no
/// short decimal form, so exact round trips are really tested.
inline core::ConeLabel make_cone(int id, core::ConeClass cls, double x0, double y0, double w,
                                 double h, int k) {
  core::ConeLabel l;
  l.cone_id = id;
  l.cone_class = cls;
  l.p_cone_in_vehicle = core::Vec3(5.0 + id / 3.0, -1.0 / 7.0 * id, 0.0);
  l.p_cone_in_camera = core::Vec3(1.0 / 3.0 * id, 1.15, 4.2 + k / 9.0);
  l.distance_m = l.p_cone_in_camera.norm();
  l.box = core::Box{x0, y0, x0 + w, y0 + h};
  l.full_box = core::Box{x0 - 0.25, y0, x0 + w + 1.0 / 3.0, y0 + h};
  l.visible_pixels = static_cast<int>(w * h * 0.6);
  l.occlusion = 0.1 * (id % 3);
  l.truncation = 0.0;
  l.upright = true;
  const double cx = x0 + w / 2;
  const double pts[7][2] = {{cx, y0 + 0.5},
                            {cx - w * 0.2, y0 + h * 0.35},
                            {cx + w * 0.2, y0 + h * 0.35},
                            {cx - w * 0.3, y0 + h * 0.6},
                            {cx + w * 0.3, y0 + h * 0.6},
                            {x0 + 0.5, y0 + h - 1.0 / 3.0},
                            {x0 + w - 0.5, y0 + h - 1.0 / 3.0}};
  for (int i = 0; i < 7; ++i) {
    l.keypoints[i].pixel = core::Vec2(pts[i][0] + 0.01 * k, pts[i][1]);
    l.keypoints[i].in_image = true;
    l.keypoints[i].visible = i != 3;
  }
  return l;
}

inline cv::Mat make_image(int w, int h, int seed) {
  cv::Mat img(h, w, CV_8UC3);
  cv::RNG rng(static_cast<std::uint64_t>(seed) + 1);
  rng.fill(img, cv::RNG::UNIFORM, 0, 256);
  return img;
}

/// Frame k of the test recording. The mono frame of trigger 2 is dropped.
inline FrameRecord make_frame(const core::Rig& rig, int k) {
  FrameRecord f;
  f.index = k;
  f.stereo_stamp_ns = kT0 + k * kPeriod;
  f.exposure_true_ns = kT0 + k * kPeriod - 137;
  int cam_i = 0;
  for (const auto& [name, cfg] : rig.cameras) {
    core::CameraModel m = cfg.model();
    CameraRecord c;
    c.camera = name;
    c.exposure_true_ns = f.exposure_true_ns;
    c.T_world_camera =
        core::make_transform(core::Vec3(k * 0.7, 0.1 * cam_i, 1.2), 0.01, -0.02, k / 7.0);
    if (name == rig.mono) {
      c.delivered = k != 2;
      if (c.delivered) {
        c.camera_stamp_ns = 1'234'567'000'000'000 + k * 50'001'750 + 3;
        c.host_receive_ns = f.stereo_stamp_ns + 7'000'123;
      }
    } else {
      c.host_stamp_ns = f.stereo_stamp_ns;
    }
    if (c.delivered) {
      c.image = make_image(m.width(), m.height(), k * 10 + cam_i);
      core::ImageLabels labels;
      const double s = m.width() / 160.0;
      labels.cones.push_back(
          make_cone(1, core::ConeClass::kBlue, 10.5 * s, 8.5 * s, 14 * s, 30 * s, k));
      labels.cones.push_back(
          make_cone(2, core::ConeClass::kYellow, 60.5 * s, 12.5 * s, 12.0 * s, 26.0 * s, k));
      labels.cones.push_back(
          make_cone(3, core::ConeClass::kLargeOrange, 100.5 * s, 2.5 * s, 20.0 * s, 40.0 * s, k));
      // A tiny far cone: left out of datasets by the default filters.
      labels.cones.push_back(
          make_cone(4, core::ConeClass::kOrange, 140.5 * s, 30.5 * s, 2.0 * s, 3.0 * s, k));
      c.labels = labels;
    }
    f.cameras.push_back(std::move(c));
    ++cam_i;
  }
  const core::CameraModel left = rig.camera(rig.stereo.left).model();
  f.depth = cv::Mat(left.height(), left.width(), CV_32FC1);
  f.disparity = cv::Mat(left.height(), left.width(), CV_32FC1);
  for (int v = 0; v < left.height(); ++v) {
    for (int u = 0; u < left.width(); ++u) {
      float z = v < 8 ? std::numeric_limits<float>::infinity() : 2.0f + 0.37f * v + 0.01f * u;
      f.depth.at<float>(v, u) = z;
      f.disparity.at<float>(v, u) = std::isfinite(z) ? 5.0f / z : 0.0f;
    }
  }
  VehiclePose p;
  p.t_ns = f.exposure_true_ns.value();
  p.T_world_vehicle = core::make_transform(core::Vec3(k * 0.7, 0.0, 0.0), 0.001, 0.002, k / 7.0);
  p.speed = 14.0 + k / 3.0;
  p.yaw_rate = 0.1 / 3.0;
  p.velocity_world = core::Vec3(14.0, 0.1, 0.0);
  p.angular_velocity_world = core::Vec3(0.0, 0.0, 0.1 / 3.0);
  f.vehicle = p;
  return f;
}

/// A path for one test's directory in the process's scratch space (tests/support/scratch.h),
/// not yet created: the writers under test create it.
inline fs::path temp_dir(const std::string& name) {
  const fs::path p = conesight::testing::scratch_file("io_" + name);
  fs::remove_all(p);
  return p;
}

/// Writes a complete recording of `frames` frames to `dir`.
inline void write_recording(const fs::path& dir, int frames, bool close = true) {
  core::Rig rig = small_rig();
  RecordingMetadata meta;
  meta.source = "io test";
  meta.seed = 42;
  meta.track = "test";
  meta.frames_planned = frames;
  RecordingWriter w(dir, rig, meta);
  TrackMap t;
  t.name = "test";
  t.cones.push_back(MapCone{1, core::ConeClass::kBlue, core::Vec3(1.0 / 3.0, 2.0, 0.0), false});
  t.cones.push_back(MapCone{2, core::ConeClass::kYellow, core::Vec3(1.0, -2.0, 0.0), true});
  t.centreline = {core::Vec2(0, 0), core::Vec2(1, 0.1)};
  w.write_track(t);
  for (int k = 0; k < frames; ++k) w.write(make_frame(rig, k));
  if (close) w.close();
}

inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void spit(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << s;
}

}  // namespace conesight::io::testing
