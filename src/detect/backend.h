#pragma once
// The backends behind detect::Detector. Each turns a batch of same-sized BGR images into raw
// detections (before NMS); decoding is shared (decode_heads), so backends differ only in
// how they run the network.

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "conesight/detect/detector.h"

namespace conesight::detect {

class Detector::Backend {
 public:
  virtual ~Backend() = default;
  /// Detections per image with score >= score_threshold, clipped to the image.
  virtual std::vector<std::vector<Detection>> run(const std::vector<cv::Mat>& images,
                                                  double score_threshold) = 0;
  virtual const NetworkConfig& network() const = 0;
  virtual std::string name() const = 0;
};

namespace internal {

/// The network input of a batch of BGR 8-bit images of one size: padded at the right and
/// bottom with grey to multiples of `multiple`, RGB, 0..1, NCHW float (one pass through
/// OpenCV's blob conversion). Throws std::invalid_argument for mixed sizes or types.
cv::Mat input_blob(const std::vector<cv::Mat>& images, int multiple);

std::unique_ptr<Detector::Backend> make_torch_backend(const std::filesystem::path& model);
std::unique_ptr<Detector::Backend> make_dnn_backend(const std::filesystem::path& model);

}  // namespace internal
}  // namespace conesight::detect
