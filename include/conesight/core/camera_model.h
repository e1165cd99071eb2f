#pragma once
/// @file
/// The pinhole camera with radial-tangential ("plumb_bob") distortion, as in OpenCV and ROS
/// camera_info. Pixel centres are at integer coordinates; (0, 0) is the centre of the top-left
/// pixel. Points are in the camera's optical frame (x right, y down, z forward), metres.

#include <array>
#include <optional>
#include <string>

#include "conesight/core/geometry.h"

namespace conesight::core {

/// Intrinsics and image size of one camera as its images are delivered.
struct CameraIntrinsics {
  int width = 0;    ///< image width in pixels
  int height = 0;   ///< image height in pixels
  double fx = 0.0;  ///< focal length in pixels (x)
  double fy = 0.0;  ///< focal length in pixels (y)
  double cx = 0.0;  ///< principal point, pixels (x)
  double cy = 0.0;  ///< principal point, pixels (y)
  /// OpenCV order k1, k2, p1, p2, k3 (plumb_bob).
  std::array<double, 5> distortion{0, 0, 0, 0, 0};

  /// Empty when valid, otherwise what is wrong (for error messages).
  std::string validate() const;
};

/// A pinhole camera with plumb_bob distortion. Immutable value type; cheap to copy.
class CameraModel {
 public:
  /// Placeholder with all-zero intrinsics (fails validate()); assign a real model before use.
  CameraModel() = default;
  /// Precondition: intrinsics.validate() is empty (throws std::invalid_argument otherwise).
  explicit CameraModel(const CameraIntrinsics& intrinsics);

  /// The intrinsics this model was built from, unchanged.
  const CameraIntrinsics& intrinsics() const { return k_; }
  int width() const { return k_.width; }    ///< image width in pixels
  int height() const { return k_.height; }  ///< image height in pixels
  /// False when all five distortion coefficients are exactly 0 (an ideal pinhole).
  bool has_distortion() const;

  /// Projects a point in the optical frame to distorted pixel coordinates. Empty when the
  /// point is not in front of the camera (z <= 1 mm). The pixel may lie outside the image.
  std::optional<Vec2> project(const Vec3& p_in_camera) const;

  /// Applies distortion to normalised undistorted coordinates (x/z, y/z).
  Vec2 distort_normalized(const Vec2& xn) const;
  /// Inverts distortion iteratively; returns normalised undistorted coordinates.
  Vec2 undistort_normalized(const Vec2& xd) const;

  /// Unit ray (optical frame) through a distorted pixel.
  Vec3 backproject(const Vec2& pixel) const;

  /// True when the pixel lies within the image (with an optional margin, pixels).
  bool in_image(const Vec2& pixel, double margin = 0.0) const;

  /// The camera after keeping a window of the image: pixel (x0, y0) of this camera becomes
  /// (0, 0). Precondition: the window lies inside the image.
  CameraModel cropped(int x0, int y0, int width, int height) const;

  /// The camera after binning by an integer factor (sums of factor x factor blocks): a
  /// binned camera is a camera of its own with f/b and c' = (c + 0.5) / b - 0.5.
  /// Precondition: factor >= 1; width and height are truncated to whole blocks.
  CameraModel binned(int factor) const;

  /// The camera after scaling the image by s (resizing), same convention as binned().
  CameraModel scaled(double s) const;

  /// Horizontal field of view in radians, measured through the distorted image edges at
  /// the principal row.
  double horizontal_fov() const;
  /// Vertical field of view in radians, through the image edges at the principal column.
  double vertical_fov() const;

 private:
  CameraIntrinsics k_{};
};

}  // namespace conesight::core
