#pragma once
/// @file
/// Heatmap decoding for the keypoint network (paper V-C): soft-argmax, the expected value of
/// each heatmap's softmax, done in C++ so that every backend (libtorch, OpenCV DNN, which
/// cannot import a soft-argmax from ONNX) shares it; and the mapping between a cone crop and
/// the full image.

#include <opencv2/core.hpp>
#include <vector>

#include "conesight/core/geometry.h"
#include "conesight/core/labels.h"

namespace conesight::keypoints {

/// A keypoint decoded from one heatmap.
struct HeatmapPoint {
  core::Vec2 pixel{0, 0};  ///< in input pixels of the network (centres at integers)
  /// Standard deviation of the softmax distribution around its mean, input pixels: small
  /// when the network is sure. A confidence for PnP weighting.
  double spread_px = 0;
};

/// Soft-argmax of one rows x cols heatmap of logits (row-major). Cell (r, c) covers input
/// pixels [c * stride - 0.5, (c + 1) * stride - 0.5), its centre is at (c + 0.5) * stride -
/// 0.5. Precondition: rows, cols > 0, stride > 0.
HeatmapPoint soft_argmax(const float* logits, int rows, int cols, double stride);

/// Where a crop came from: input pixel p of the network maps to image pixel
/// origin + (p + 0.5) / scale - 0.5 (the crop is the image window starting at `origin`,
/// resized by `scale` in x and y to the network input).
struct CropWindow {
  core::Vec2 origin{0, 0};  ///< image position of the window's top-left edge, px
  core::Vec2 scale{1, 1};   ///< network input px per image px, x and y
  /// Image pixel of a network-input pixel.
  core::Vec2 to_image(const core::Vec2& input_px) const;
  /// Network-input pixel of an image pixel.
  core::Vec2 to_input(const core::Vec2& image_px) const;
};

/// The crop window for a detector box: the box grown by `margin` of its size on each side,
/// resized to input_width x input_height (aspect not kept: the network sees every cone at
/// the same size, as in ReKTNet). Precondition: box has positive size.
CropWindow crop_window(const core::Box& box, double margin, int input_width, int input_height);

/// Cuts the window out of `image` (BGR) at the network input size with bilinear sampling;
/// parts outside the image are grey (127).
cv::Mat cut_crop(const cv::Mat& image, const CropWindow& window, int input_width, int input_height);

/// A crop window turned about its centre, for cones that do not stand upright: network input
/// pixel u maps to image pixel centre + R(angle) * diag(size / input size) * (u - input
/// centre), so the input's "up" (where an upright-trained network looks for the apex) points
/// `angle_deg` clockwise (on screen, y down) from the image's up.
struct TurnedWindow {
  core::Vec2 centre{0, 0};  ///< image pixel (centres at integers) under the input's centre
  double angle_deg = 0;     ///< clockwise on screen, degrees
  core::Vec2 size{1, 1};    ///< image pixels spanned by the input's width and height
  int input_width = 1, input_height = 1;  ///< the network input's size, px
  /// Image pixel of a network-input pixel.
  core::Vec2 to_image(const core::Vec2& input_px) const;
  /// Network-input pixel of an image pixel.
  core::Vec2 to_input(const core::Vec2& image_px) const;
};

/// `window` (of a crop resized to input_width x input_height) turned by angle_deg about its
/// centre. The turned window spans |cos| W + |sin| H by |cos| H + |sin| W image pixels for a
/// W x H window: at 90 degrees exactly the window's own pixels, the cone then upright in it.
TurnedWindow turn_window(const CropWindow& window, double angle_deg, int input_width,
                         int input_height);

/// Cuts a turned window out of `image` (BGR) at its input size, bilinear, area-averaged first
/// when it shrinks; parts outside the image are grey (127), as in cut_crop.
cv::Mat cut_turned_crop(const cv::Mat& image, const TurnedWindow& window);

}  // namespace conesight::keypoints
