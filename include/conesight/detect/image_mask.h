#pragma once
/// @file
/// An ignore mask for one camera: the image regions where nothing the detector finds is a cone,
/// such as the car's own body (nose, wheels, cockpit) or an overlay burnt into a recording.
/// A camera fixed to the car sees those in the same pixels in every frame, so a team draws the
/// mask once per camera and mount.

#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/core/labels.h"
#include "conesight/core/result.h"
#include "conesight/detect/boxes.h"

namespace conesight::detect {

/// How much of a box the mask must cover for the box to go.
struct ImageMaskOptions {
  /// A box goes when at least this share of its area lies on masked pixels, in (0, 1]. A half:
  /// a cone standing in front of the car's nose keeps its box (its lower part is on the nose
  /// at most), a box on the cockpit goes.
  double max_covered_fraction = 0.5;
  /// Empty when valid, otherwise what is wrong.
  std::string validate() const;
};

/// A binary mask in the pixels of one camera's image (any resolution of the same aspect ratio:
/// a mask drawn on the full 1600x640 mono image serves the 800x320 binned one).
class ImageMask {
 public:
  /// Loads a mask image: any pixel not black (grey or colour above 0 in any channel) is masked.
  /// Fails, naming the file, when it is missing, not an image or masks nothing at all (most
  /// likely a mask saved inverted or blank).
  static core::Result<ImageMask> load(const std::string& path);

  /// From an 8-bit image, non-zero = masked. Precondition: not empty.
  explicit ImageMask(const cv::Mat& mask, std::string name = "mask");

  /// The share of `box`'s area (pixel edges, core::Box's convention, in an image of
  /// `image_size`) that lies on masked pixels, 0..1; 0 for an empty box. Fails when the image's
  /// aspect ratio differs from the mask's by more than 1 %.
  core::Result<double> covered_fraction(const core::Box& box, cv::Size image_size) const;

  /// The detections of one image of `image_size` whose boxes the mask covers less than
  /// options.max_covered_fraction, in their order; `removed` (optional) counts the others.
  /// `to_image` (optional) maps a detection's box into that image first (e.g. from a cropped,
  /// binned detector view). Fails as covered_fraction() does.
  core::Result<std::vector<Detection>> keep_unmasked(
      const std::vector<Detection>& detections, cv::Size image_size,
      const ImageMaskOptions& options, int* removed = nullptr,
      const std::function<core::Box(const core::Box&)>& to_image = nullptr) const;

  cv::Size size() const { return {integral_.cols - 1, integral_.rows - 1}; }  ///< mask pixels
  const std::string& name() const { return name_; }  ///< file name, for messages
  /// Masked share of the whole image, 0..1.
  double masked_fraction() const;

 private:
  cv::Mat integral_;  // CV_64F (rows + 1) x (cols + 1) sums of the 0/1 mask
  std::string name_;
};

}  // namespace conesight::detect
