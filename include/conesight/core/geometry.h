#pragma once
/// @file
/// Rigid transforms and points. Naming follows docs/conventions.md: `T_a_b` maps points
/// expressed in frame b into frame a (`p_a = T_a_b * p_b`); `p_x_in_a` is point x in frame a.

#include <Eigen/Geometry>

namespace conesight::core {

using Vec2 = Eigen::Vector2d;  ///< e.g. a pixel (u, v) or normalised image coordinates (x/z, y/z)
using Vec3 = Eigen::Vector3d;  ///< a point or direction; metres unless stated, frame in its name
using Mat2 = Eigen::Matrix2d;  ///< e.g. the (pitch, roll) covariance of a ground fit, rad^2
using Mat3 = Eigen::Matrix3d;  ///< a rotation `R_a_b` or a 3x3 covariance
/// A rigid transform (rotation + translation, metres).
using Transform = Eigen::Isometry3d;

/// Rotation from roll, pitch, yaw (radians) about x, y, z: R = Rz(yaw) * Ry(pitch) * Rx(roll).
Mat3 rotation_from_rpy(double roll, double pitch, double yaw);

/// Roll, pitch, yaw (radians) of a rotation made by rotation_from_rpy.
Vec3 rpy_from_rotation(const Mat3& R);

/// The fixed rotation from an optical frame (x right, y down, z forward) to a body frame
/// (x forward, y left, z up): R_body_optical.
Mat3 rotation_body_from_optical();

/// A transform from a translation (metres) and roll/pitch/yaw (radians).
Transform make_transform(const Vec3& translation, double roll, double pitch, double yaw);

}  // namespace conesight::core
