#include "conesight/pipeline/image_prep.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

namespace conesight::pipeline {

core::Result<cv::Mat> bin_image(const cv::Mat& image, int factor) {
  if (factor < 1) return core::fail("binning factor must be at least 1");
  if (image.empty()) return core::fail("empty image");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    return core::fail("binning needs an 8-bit grey or BGR image");
  if (factor == 1) return image;
  const int w = image.cols / factor, h = image.rows / factor;
  if (w == 0 || h == 0) return core::fail("image smaller than one binning block");
  cv::Mat whole = image(cv::Rect(0, 0, w * factor, h * factor));
  cv::Mat out;
  // INTER_AREA with an integer factor is the exact mean of each block.
  cv::resize(whole, out, cv::Size(w, h), 0, 0, cv::INTER_AREA);
  return out;
}

double horizon_row(const core::CameraModel& camera, const core::Transform& T_vehicle_camera,
                   double margin_deg) {
  const core::Mat3 R_camera_vehicle = T_vehicle_camera.linear().transpose();
  const double el = margin_deg * M_PI / 180.0;
  double top = camera.height();
  bool any = false;
  // Sweep azimuths over the front half-space; keep directions that land in the image columns.
  for (int i = 0; i <= 720; ++i) {
    const double az = -M_PI / 2 + M_PI * i / 720.0;
    const core::Vec3 dir_in_vehicle(std::cos(az) * std::cos(el), std::sin(az) * std::cos(el),
                                    std::sin(el));
    const auto px = camera.project(R_camera_vehicle * dir_in_vehicle * 1000.0);
    if (!px || px->x() < -0.5 || px->x() > camera.width() - 0.5) continue;
    any = true;
    top = std::min(top, px->y());
  }
  if (!any) return 0.0;
  return std::clamp(top, 0.0, static_cast<double>(camera.height()));
}

core::Vec2 DetectorView::to_source(const core::Vec2& p) const {
  const double b = binning;
  return {(p.x() + 0.5) * b - 0.5, (p.y() + y0 + 0.5) * b - 0.5};
}

core::Vec2 DetectorView::from_source(const core::Vec2& p) const {
  const double b = binning;
  return {(p.x() + 0.5) / b - 0.5, (p.y() + 0.5) / b - 0.5 - y0};
}

core::Box DetectorView::to_source(const core::Box& box) const {
  const core::Vec2 a = to_source(core::Vec2(box.x_min, box.y_min));
  const core::Vec2 c = to_source(core::Vec2(box.x_max, box.y_max));
  return {a.x(), a.y(), c.x(), c.y()};
}

core::Box DetectorView::from_source(const core::Box& box) const {
  const core::Vec2 a = from_source(core::Vec2(box.x_min, box.y_min));
  const core::Vec2 c = from_source(core::Vec2(box.x_max, box.y_max));
  return {a.x(), a.y(), c.x(), c.y()};
}

core::CameraModel DetectorView::camera(const core::CameraModel& source) const {
  const core::CameraModel binned = binning > 1 ? source.binned(binning) : source;
  return binned.cropped(0, y0, width, height);
}

DetectorView plan_view(int source_width, int source_height, int binning, double first_row,
                       int row_multiple) {
  DetectorView v;
  v.binning = std::max(1, binning);
  v.width = source_width / v.binning;
  const int full = source_height / v.binning;
  const int want_y0 = std::clamp(static_cast<int>(std::floor(first_row)), 0, full);
  int keep = full - want_y0;
  const int m = std::max(1, row_multiple);
  keep = std::min(full, (keep + m - 1) / m * m);
  if (keep == 0) keep = std::min(full, m);
  v.y0 = full - keep;
  v.height = keep;
  return v;
}

core::Result<cv::Mat> make_detector_input(const cv::Mat& source, const DetectorView& view) {
  if (source.empty()) return core::fail("empty image");
  if (source.cols / view.binning != view.width ||
      source.rows / view.binning < view.y0 + view.height)
    return core::fail("image is " + std::to_string(source.cols) + "x" +
                      std::to_string(source.rows) + ", the rig says " +
                      std::to_string(view.width * view.binning) + "x" +
                      std::to_string((view.y0 + view.height) * view.binning));
  auto binned = bin_image(source, view.binning);
  if (!binned.ok()) return binned;
  return binned.value()(cv::Rect(0, view.y0, view.width, view.height)).clone();
}

}  // namespace conesight::pipeline
