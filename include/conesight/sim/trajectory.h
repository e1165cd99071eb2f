#pragma once
/// @file
/// The car driving a track's centreline: speed profile from curvature and acceleration
/// limits, with body pitch under braking/acceleration and roll in corners.

#include <string>
#include <vector>

#include "conesight/core/geometry.h"
#include "conesight/core/time.h"
#include "conesight/sim/track.h"

namespace conesight::sim {

/// Limits of the speed profile and the body's response (docs/sim-world.md, "The drive").
struct DriveOptions {
  double max_speed = 15.0;                ///< m/s
  double start_speed = 0.0;               ///< m/s at t = 0 (0 = from standstill)
  double max_lateral_accel = 12.0;        ///< m/s^2 (FS cars: ~1.5 g)
  double max_accel = 8.0;                 ///< m/s^2
  double max_brake = 12.0;                ///< m/s^2
  double pitch_per_accel = 0.0025;        ///< rad per m/s^2 (nose down when braking)
  double roll_per_lateral_accel = 0.003;  ///< rad per m/s^2 (roll out of the corner)
  /// Pitch and roll follow the mean accelerations over this window (suspension response), s;
  /// 0 = instantaneous.
  double body_response_s = 0.2;

  /// Empty when valid, otherwise "key: reason" with the allowed range.
  std::string validate() const;
};

/// Vehicle state at one instant. The vehicle frame: x forward, y left, z up, origin on the
/// ground under the rear axle centre (docs/conventions.md).
struct VehicleState {
  core::TimeNs t = 0;  ///< the time asked for, ns from the start of the drive
  /// Vehicle to world: position on the centreline at z = 0, yaw with the body's roll and pitch.
  core::Transform T_world_vehicle = core::Transform::Identity();
  double speed = 0;                    ///< m/s along x
  double yaw_rate = 0;                 ///< rad/s
  double longitudinal_accel = 0;       ///< m/s^2
  double lateral_accel = 0;            ///< m/s^2
  core::Vec3 velocity_world{0, 0, 0};  ///< of the vehicle origin, world frame, m/s; horizontal
  /// World frame, rad/s: the yaw rate about z plus the body's roll and pitch rates.
  core::Vec3 angular_velocity_world{0, 0, 0};
};

/// A drive along the centreline, sampled at any time.
class Trajectory {
 public:
  /// Throws std::invalid_argument for invalid options or a track with < 3 centreline points.
  Trajectory(const Track& track, const DriveOptions& options);

  /// State at time t (ns from the start). Open tracks stop at their end; loops go on.
  VehicleState at(core::TimeNs t) const;
  /// Time to drive the first lap from start_speed (or to the end of an open track), s.
  /// Loops then continue on a periodic flying-lap profile.
  double lap_time_s() const;

 private:
  // Position within the profile at one time: segment i, fraction u along it.
  struct Sample {
    int i = 0;
    double u = 0;
    double speed = 0;
    double accel = 0;
  };
  Sample sample(const std::vector<double>& v, const std::vector<double>& t, double time) const;

  std::vector<core::Vec2> points_;  // one lap; loops repeat the first point at the end
  std::vector<double> s_;           // arc length at each point
  std::vector<double> v_;           // speed profile at each point (first lap / whole open drive)
  std::vector<double> t_;           // time at each point
  std::vector<double> kappa_;       // signed curvature at each point, 1/m
  std::vector<double> heading_;     // unwrapped heading at each point, rad
  std::vector<double> steady_v_;    // loops: flying-lap speed profile after the first lap
  std::vector<double> steady_t_;    // loops: time at each point within a flying lap
  bool closed_ = true;
  DriveOptions options_;
};

}  // namespace conesight::sim
