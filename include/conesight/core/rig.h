#pragma once
/// @file
/// The camera rig of a car: each camera's sensor, lens, binning, crop and mounting, loaded from
/// a rig YAML (see docs/rig-format.md) and validated on load.

#include <map>
#include <string>

#include "conesight/core/camera_model.h"
#include "conesight/core/geometry.h"

namespace conesight::core {

/// A window of the sensor read-out in full-resolution pixels (ROS camera_info `roi`).
/// width/height 0 means the rest of the sensor from the offset (docs/rig-format.md).
struct Roi {
  int x_offset = 0;  ///< first sensor column read out, full-res pixels (>= 0)
  int y_offset = 0;  ///< first sensor row read out, full-res pixels (>= 0)
  int width = 0;     ///< columns read out; 0: the rest of the sensor from x_offset
  int height = 0;    ///< rows read out; 0: the rest of the sensor from y_offset
};

/// One camera of the rig.
struct CameraConfig {
  /// Its key in Rig::cameras (the YAML `cameras:` map), as the stereo and mono roles name it.
  std::string name;
  /// Intrinsics at full sensor resolution, before crop and binning (as in ROS camera_info).
  CameraIntrinsics sensor;
  double pixel_size_um = 0.0;    ///< physical pixel pitch before binning (for noise/info)
  double focal_length_mm = 0.0;  ///< lens focal length, informational (0 if unknown)
  int binning = 1;               ///< binning factor in x and y (1 = none)
  Roi roi;                       ///< crop applied before binning (full-res pixels)
  Transform T_vehicle_camera = Transform::Identity();  ///< optical frame -> vehicle frame

  /// The camera as its images are delivered: crop, then bin.
  CameraModel model() const;
};

/// A stereo pair; `left` is the reference camera of disparity.
struct StereoPair {
  std::string left;   ///< key in Rig::cameras; empty: the rig has no stereo pair
  std::string right;  ///< key in Rig::cameras; empty exactly when `left` is
};

/// All cameras of a car and which one plays which role.
struct Rig {
  std::string name;  ///< YAML `name`; only labels the rig in messages (may be empty)
  /// Keyed by camera name (CameraConfig::name); a loaded rig has at least one.
  std::map<std::string, CameraConfig> cameras;
  StereoPair stereo;              ///< names of the stereo cameras (empty if none)
  std::string mono;               ///< name of the mono camera (empty if none)
  double trigger_rate_hz = 20.0;  ///< hardware trigger rate for all cameras

  /// The camera with that name. Throws std::out_of_range naming it when missing.
  const CameraConfig& camera(const std::string& name) const;
  /// Stereo baseline in metres (distance between the left and right optical centres).
  double stereo_baseline() const;
  /// Empty when consistent, otherwise what is wrong.
  std::string validate() const;
};

/// The paper's rig: 10 cm stereo pair (12 mm, 4.5 um pixels, 1600x640 read-out binned 2x to
/// 800x320) and a 3.5 mm mono camera on 5.86 um pixels at 1600x640, high on the roll hoop.
Rig default_rig();

/// Loads and validates a rig YAML. Throws ConfigError naming the file, the key and the reason
/// (unknown key, wrong type, negative focal length, missing camera, ...).
Rig load_rig(const std::string& path);

/// Parses a rig from YAML text; `source` names it in error messages.
Rig parse_rig(const std::string& yaml_text, const std::string& source);

/// Writes a rig as YAML that load_rig reads back to the same values.
std::string rig_to_yaml(const Rig& rig);

}  // namespace conesight::core
