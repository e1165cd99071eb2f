#include "conesight/detect/image_mask.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace conesight::detect {

std::string ImageMaskOptions::validate() const {
  if (!(max_covered_fraction > 0 && max_covered_fraction <= 1)) {
    return "max_covered_fraction: must be in (0, 1]";
  }
  return {};
}

core::Result<ImageMask> ImageMask::load(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) return core::fail(path + ": no such mask file");
  cv::Mat img = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (img.empty()) return core::fail(path + ": not an image OpenCV can read");
  if (img.depth() != CV_8U) img.convertTo(img, CV_8U, img.depth() == CV_16U ? 1.0 / 256 : 255);
  cv::Mat any;
  if (img.channels() == 1) {
    any = img;
  } else {
    // Alpha is ignored: a drawn mask's transparent pixels are usually black anyway.
    std::vector<cv::Mat> ch;
    cv::split(img, ch);
    any = ch[0].clone();
    for (int c = 1; c < std::min(3, img.channels()); ++c) any = cv::max(any, ch[c]);
  }
  if (cv::countNonZero(any) == 0) {
    return core::fail(path + ": masks nothing (every pixel black); white marks what to ignore");
  }
  return ImageMask(any, path);
}

ImageMask::ImageMask(const cv::Mat& mask, std::string name) : name_(std::move(name)) {
  cv::Mat grey = mask;
  if (grey.channels() > 1) cv::cvtColor(mask, grey, cv::COLOR_BGR2GRAY);
  cv::Mat bits = grey > 0;
  bits.convertTo(bits, CV_8U, 1.0 / 255);
  cv::integral(bits, integral_, CV_64F);
}

double ImageMask::masked_fraction() const {
  const cv::Size s = size();
  return integral_.at<double>(s.height, s.width) / std::max(1, s.area());
}

core::Result<double> ImageMask::covered_fraction(const core::Box& box, cv::Size image_size) const {
  const cv::Size m = size();
  if (image_size.width <= 0 || image_size.height <= 0) return core::fail(name_ + ": empty image");
  const double aspect_image = static_cast<double>(image_size.width) / image_size.height;
  const double aspect_mask = static_cast<double>(m.width) / m.height;
  if (std::abs(aspect_image / aspect_mask - 1) > 0.01) {
    return core::fail(name_ + ": mask is " + std::to_string(m.width) + "x" +
                      std::to_string(m.height) + ", the image " + std::to_string(image_size.width) +
                      "x" + std::to_string(image_size.height) + ": not the same aspect ratio");
  }
  if (box.area() <= 0) return 0.0;
  // Box edges (pixel i spans i - 0.5 .. i + 0.5) to mask pixel edges, clipped to the mask;
  // the area outside the image counts as unmasked.
  const double sx = static_cast<double>(m.width) / image_size.width;
  const double sy = static_cast<double>(m.height) / image_size.height;
  auto cell = [](double edge, double s, int n) {
    return std::clamp(static_cast<int>(std::lround((edge + 0.5) * s)), 0, n);
  };
  const int x0 = cell(box.x_min, sx, m.width), x1 = cell(box.x_max, sx, m.width);
  const int y0 = cell(box.y_min, sy, m.height), y1 = cell(box.y_max, sy, m.height);
  const double box_cells = box.area() * sx * sy;
  if (x1 <= x0 || y1 <= y0) return 0.0;
  const double covered = integral_.at<double>(y1, x1) - integral_.at<double>(y0, x1) -
                         integral_.at<double>(y1, x0) + integral_.at<double>(y0, x0);
  return std::clamp(covered / std::max(box_cells, 1e-9), 0.0, 1.0);
}

core::Result<std::vector<Detection>> ImageMask::keep_unmasked(
    const std::vector<Detection>& detections, cv::Size image_size, const ImageMaskOptions& options,
    int* removed, const std::function<core::Box(const core::Box&)>& to_image) const {
  std::vector<Detection> kept;
  kept.reserve(detections.size());
  int gone = 0;
  for (const Detection& d : detections) {
    auto f = covered_fraction(to_image ? to_image(d.box) : d.box, image_size);
    if (!f) return f.error();
    if (*f >= options.max_covered_fraction) {
      ++gone;
    } else {
      kept.push_back(d);
    }
  }
  if (removed != nullptr) *removed = gone;
  return kept;
}

}  // namespace conesight::detect
