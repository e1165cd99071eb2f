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

}  // namespace conesight::keypoints
