#pragma once
/// @file
/// The simulator: drives the car around a track and renders every camera of the rig at each
/// hardware trigger, with exact ground truth.

#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/core/labels.h"
#include "conesight/core/rig.h"
#include "conesight/sim/camera_clock.h"
#include "conesight/sim/renderer.h"
#include "conesight/sim/track.h"
#include "conesight/sim/trajectory.h"
#include "conesight/sim/world.h"

namespace conesight::sim {

/// A recording's settings besides the rig; the same rig and options give the same frames.
struct SimulatorOptions {
  TrackOptions track;        ///< layout (simulate --track)
  DriveOptions drive;        ///< speed profile (--speed, --start-speed)
  WorldOptions world;        ///< cones, clutter, light; whether light and sensor are randomised
  ClockOptions clock;        ///< trigger and clocks; trigger_rate_hz is taken from the rig
  RendererOptions renderer;  ///< car_body is drawn per seed when car_body_probability > 0
  SensorOptions sensor;      ///< base sensor settings, randomised when world says so
  double camera_height_jitter_m = 0.05;  ///< domain randomisation of the mount, m
  double camera_pitch_jitter_deg = 1.0;  ///< domain randomisation of the mount, degrees
  /// Probability that a recording shows the own car's body in the lower image (domain
  /// randomisation; RendererOptions::car_body is drawn per seed when this is > 0).
  double car_body_probability = 0.5;
  /// Auto-exposure: meter each camera (the stereo pair as one) on the first frame and scale its
  /// exposure so the mean grey level is exposure_target_grey (8-bit), with a log-normal
  /// metering error of exposure_metering_error.
  bool auto_exposure = true;
  double exposure_target_grey = 120.0;    ///< 8-bit mean grey aimed at, in (0, 255)
  double exposure_metering_error = 0.15;  ///< sigma of the target's log-normal error, in [0, 1]
  double max_label_distance_m = 60.0;     ///< cones beyond this are not labelled
  int min_visible_pixels = 4;             ///< cones with fewer visible pixels are not labelled
  std::uint64_t seed = 0;    ///< of all randomness (simulate --seed); each part its own stream
  int frames = 100;          ///< number of triggers in the recording
  bool render_depth = true;  ///< dense depth/disparity for the stereo pair

  /// Empty when valid, otherwise the first problem (sub-options' messages as they give them).
  std::string validate() const;
};

/// One camera's image at one trigger.
struct CameraFrame {
  std::string camera;        ///< rig camera name
  cv::Mat image;             ///< CV_8UC3 BGR
  core::ImageLabels labels;  ///< the cones seen in `image`, by cone id
  cv::Mat depth;             ///< CV_32FC1 metres (stereo left only, empty otherwise)
  /// Optical frame to world at the true exposure time (rig after mount randomisation).
  core::Transform T_world_camera = core::Transform::Identity();
};

/// Everything produced at one hardware trigger.
struct SimFrame {
  int index = 0;                     ///< trigger number, from 0
  FrameTiming timing;                ///< stamps and true exposure time of this trigger
  VehicleState vehicle;              ///< at the true exposure time
  std::vector<CameraFrame> cameras;  ///< in rig camera order (map order)
  cv::Mat disparity;                 ///< CV_32FC1 px, stereo left reference; 0 = none
};

/// A running simulation. Frames are produced on demand so that long recordings stream.
class Simulator {
 public:
  /// Throws std::invalid_argument (options) or core::ConfigError (rig) on bad input.
  Simulator(const core::Rig& rig, const SimulatorOptions& options);
  ~Simulator();  ///< out of line, where Impl is complete

  const core::Rig& rig() const;  ///< the rig after mount randomisation
  const Track& track() const;    ///< the generated map (cone positions before jitter)
  const Scene& scene() const;    ///< the dressed world every frame is rendered from
  const std::vector<FrameTiming>& timing() const;  ///< of every frame, by index

  /// Renders trigger `index` (0-based). Deterministic: the same index gives the same frame.
  SimFrame frame(int index) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace conesight::sim
