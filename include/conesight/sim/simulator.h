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

struct SimulatorOptions {
  TrackOptions track;
  DriveOptions drive;
  WorldOptions world;
  ClockOptions clock;
  RendererOptions renderer;
  SensorOptions sensor;                  ///< base sensor settings, randomised when world says so
  double camera_height_jitter_m = 0.05;  ///< domain randomisation of the mount, m
  double camera_pitch_jitter_deg = 1.0;  ///< domain randomisation of the mount, degrees
  /// Probability that a recording shows the own car's body in the lower image (domain
  /// randomisation; RendererOptions::car_body is drawn per seed when this is > 0).
  double car_body_probability = 0.5;
  /// Auto-exposure: meter each camera (the stereo pair as one) on the first frame and scale its
  /// exposure so the mean grey level is exposure_target_grey (8-bit), with a log-normal
  /// metering error of exposure_metering_error.
  bool auto_exposure = true;
  double exposure_target_grey = 120.0;
  double exposure_metering_error = 0.15;
  double max_label_distance_m = 60.0;  ///< cones beyond this are not labelled
  int min_visible_pixels = 4;          ///< cones with fewer visible pixels are not labelled
  std::uint64_t seed = 0;
  int frames = 100;          ///< number of triggers in the recording
  bool render_depth = true;  ///< dense depth/disparity for the stereo pair

  std::string validate() const;
};

/// One camera's image at one trigger.
struct CameraFrame {
  std::string camera;  ///< rig camera name
  cv::Mat image;       ///< CV_8UC3 BGR
  core::ImageLabels labels;
  cv::Mat depth;  ///< CV_32FC1 metres (stereo left only, empty otherwise)
  core::Transform T_world_camera = core::Transform::Identity();
};

/// Everything produced at one hardware trigger.
struct SimFrame {
  int index = 0;
  FrameTiming timing;
  VehicleState vehicle;
  std::vector<CameraFrame> cameras;  ///< in rig camera order (map order)
  cv::Mat disparity;                 ///< CV_32FC1 px, stereo left reference; 0 = none
};

/// A running simulation. Frames are produced on demand so that long recordings stream.
class Simulator {
 public:
  /// Throws std::invalid_argument (options) or core::ConfigError (rig) on bad input.
  Simulator(const core::Rig& rig, const SimulatorOptions& options);
  ~Simulator();

  const core::Rig& rig() const;  ///< the rig after mount randomisation
  const Track& track() const;
  const Scene& scene() const;
  const std::vector<FrameTiming>& timing() const;

  /// Renders trigger `index` (0-based). Deterministic: the same index gives the same frame.
  SimFrame frame(int index) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace conesight::sim
