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

std::unique_ptr<Detector::Backend> make_torch_backend(const std::filesystem::path& model);
std::unique_ptr<Detector::Backend> make_dnn_backend(const std::filesystem::path& model);

}  // namespace internal
}  // namespace conesight::detect
