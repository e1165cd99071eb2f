#pragma once
/// @file
/// Ground-truth labels of one camera image: what the simulator writes and what a team's own
/// labelled logs can provide. Pixel coordinates are in the image as delivered (after crop and
/// binning) with pixel centres at integer coordinates.

#include <array>
#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/geometry.h"

namespace conesight::core {

/// An axis-aligned box in pixels: [x_min, x_max) x [y_min, y_max).
struct Box {
  /// Pixel edges, not centres: a box over columns 10..19 has x_min 9.5, x_max 19.5.
  double x_min = 0, y_min = 0, x_max = 0, y_max = 0;
  double width() const { return x_max - x_min; }   ///< pixels; <= 0 for an empty box
  double height() const { return y_max - y_min; }  ///< pixels; <= 0 for an empty box
  /// Pixels squared; 0 (never negative) for an empty or inverted box.
  double area() const { return width() > 0 && height() > 0 ? width() * height() : 0.0; }
};

/// Intersection over union of two boxes (0 when either is empty).
double iou(const Box& a, const Box& b);

/// The same box in the image resized by sx (columns) and sy (rows), e.g. by cv::resize to
/// (round(W sx), round(H sy)) with sx, sy the exact ratios of the sizes. Pixel centres are at
/// integers, so edges scale about the image's corner at -0.5: u -> (u + 0.5) s - 0.5.
Box resized_box(const Box& b, double sx, double sy);

/// One keypoint label.
struct KeypointLabel {
  Vec2 pixel{0, 0};       ///< projected position (may be outside the image)
  bool in_image = false;  ///< projection lies inside the image
  bool visible = false;   ///< in the image and not hidden by another object
};

/// One cone as seen by one camera.
struct ConeLabel {
  int cone_id = -1;  ///< id, unique within the recording
  /// True class; kBlue is only the default.
  ConeClass cone_class = ConeClass::kBlue;
  Vec3 p_cone_in_vehicle{0, 0, 0};  ///< base centre, vehicle frame, m
  Vec3 p_cone_in_camera{0, 0, 0};   ///< base centre, optical frame, m
  double distance_m = 0;            ///< |p_cone_in_camera|, m
  Box box;                          ///< tight box of the visible pixels (>= 1% coverage)
  Box full_box;                     ///< box of the whole cone as if unoccluded and untruncated
  int visible_pixels = 0;           ///< pixels where this cone is the nearest surface
  double occlusion = 0;             ///< fraction of the in-image cone hidden by others, 0..1
  double truncation = 0;            ///< fraction of the full cone outside the image, 0..1
  bool upright = true;              ///< false when knocked over
  /// Indexed by Keypoint, in the paper's order.
  std::array<KeypointLabel, kNumKeypoints> keypoints{};
};

/// All labels of one camera image.
struct ImageLabels {
  /// The labelled cones; the simulator leaves out far or barely visible ones, sorts by cone_id.
  std::vector<ConeLabel> cones;
};

}  // namespace conesight::core
