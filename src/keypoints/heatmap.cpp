#include "conesight/keypoints/heatmap.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace conesight::keypoints {

HeatmapPoint soft_argmax(const float* logits, int rows, int cols, double stride) {
  const int n = rows * cols;
  const float m = *std::max_element(logits, logits + n);
  double sum = 0, sx = 0, sy = 0, sxx = 0, syy = 0;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const double w = std::exp(static_cast<double>(logits[r * cols + c] - m));
      const double x = (c + 0.5) * stride - 0.5, y = (r + 0.5) * stride - 0.5;
      sum += w;
      sx += w * x;
      sy += w * y;
      sxx += w * x * x;
      syy += w * y * y;
    }
  }
  HeatmapPoint p;
  p.pixel = {sx / sum, sy / sum};
  const double var =
      (sxx / sum - p.pixel.x() * p.pixel.x()) + (syy / sum - p.pixel.y() * p.pixel.y());
  p.spread_px = std::sqrt(std::max(0.0, var));
  return p;
}

core::Vec2 CropWindow::to_image(const core::Vec2& p) const {
  return {origin.x() + (p.x() + 0.5) / scale.x() - 0.5,
          origin.y() + (p.y() + 0.5) / scale.y() - 0.5};
}

core::Vec2 CropWindow::to_input(const core::Vec2& q) const {
  return {(q.x() + 0.5 - origin.x()) * scale.x() - 0.5,
          (q.y() + 0.5 - origin.y()) * scale.y() - 0.5};
}

CropWindow crop_window(const core::Box& box, double margin, int w, int h) {
  CropWindow win;
  const double bw = box.width() * (1 + 2 * margin), bh = box.height() * (1 + 2 * margin);
  // Box edges are at pixel-centre coordinates - 0.5; the window's origin is an edge position
  // in the same frame shifted by +0.5 (so that origin 0 is the image's left edge).
  win.origin = {box.x_min - box.width() * margin + 0.5, box.y_min - box.height() * margin + 0.5};
  win.scale = {w / bw, h / bh};
  return win;
}

namespace {

const cv::Scalar kGrey(127, 127, 127);  // outside the image

// Work on a window's neighbourhood only: warpAffine over a view of the whole 1600x640 image
// costs ~0.1 ms a crop, on the neighbourhood a few microseconds. The pixels around
// [x0, x1] x [y0, y1] inside the image, or an empty rectangle when (almost) none are.
cv::Rect neighbourhood(const cv::Mat& image, double x0, double y0, double x1, double y1) {
  const int rx0 = std::clamp(static_cast<int>(std::floor(x0)) - 2, 0, image.cols);
  const int ry0 = std::clamp(static_cast<int>(std::floor(y0)) - 2, 0, image.rows);
  const int rx1 = std::clamp(static_cast<int>(std::ceil(x1)) + 3, 0, image.cols);
  const int ry1 = std::clamp(static_cast<int>(std::ceil(y1)) + 3, 0, image.rows);
  if (rx1 - rx0 < 2 || ry1 - ry0 < 2) return {};
  return {rx0, ry0, rx1 - rx0, ry1 - ry0};
}

// Shrinking by bilinear sampling aliases (a 200 px cone onto a 64 px input skips pixels):
// the neighbourhood area-averaged by about (sx, sy) <= 1 first. Returns the factors really
// applied (whole pixels), 1 when neither is below 0.8 (nothing done).
cv::Vec2d area_shrink(cv::Mat& from, double sx, double sy) {
  if (!(sx < 0.8 || sy < 0.8)) return {1.0, 1.0};
  const int sw = std::max(1, static_cast<int>(std::lround(from.cols * std::min(1.0, sx))));
  const int sh = std::max(1, static_cast<int>(std::lround(from.rows * std::min(1.0, sy))));
  cv::Mat small;
  cv::resize(from, small, cv::Size(sw, sh), 0, 0, cv::INTER_AREA);
  const cv::Vec2d f(static_cast<double>(sw) / from.cols, static_cast<double>(sh) / from.rows);
  from = small;
  return f;
}

}  // namespace

cv::Mat cut_crop(const cv::Mat& image, const CropWindow& win, int w, int h) {
  const double x0 = win.origin.x(), y0 = win.origin.y();
  const cv::Rect roi = neighbourhood(image, x0, y0, x0 + w / win.scale.x(), y0 + h / win.scale.y());
  if (roi.empty()) return cv::Mat(h, w, image.type(), kGrey);
  const int rx0 = roi.x, ry0 = roi.y;
  cv::Mat from = image(roi);
  // `origin` counts from pixel edges (pixel i spans [i, i + 1)): shifting and scaling it
  // moves the window into the neighbourhood's (and a resized neighbourhood's) pixels.
  CropWindow src;
  src.origin = {x0 - rx0, y0 - ry0};
  src.scale = win.scale;
  if (const cv::Vec2d f = area_shrink(from, win.scale.x(), win.scale.y()); f != cv::Vec2d(1, 1)) {
    src.origin = {src.origin.x() * f[0], src.origin.y() * f[1]};
    src.scale = {win.scale.x() / f[0], win.scale.y() / f[1]};
  }
  // input (u, v) <- source (origin + (u + 0.5) / s - 0.5): an affine map for warpAffine.
  const double ax = 1.0 / src.scale.x(), ay = 1.0 / src.scale.y();
  cv::Mat map = (cv::Mat_<double>(2, 3) << ax, 0, src.origin.x() + 0.5 * ax - 0.5, 0, ay,
                 src.origin.y() + 0.5 * ay - 0.5);
  cv::Mat out;
  cv::warpAffine(from, out, map, cv::Size(w, h), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_CONSTANT, kGrey);
  return out;
}

namespace {

// Input pixel -> image pixel of a turned window as an affine map q = a * u + b.
cv::Matx23d turned_map(const TurnedWindow& w) {
  const double t = w.angle_deg * M_PI / 180.0, c = std::cos(t), s = std::sin(t);
  const double dx = w.size.x() / w.input_width, dy = w.size.y() / w.input_height;
  const double a00 = c * dx, a01 = -s * dy, a10 = s * dx, a11 = c * dy;
  const double ux = (w.input_width - 1) / 2.0, uy = (w.input_height - 1) / 2.0;
  return {a00, a01, w.centre.x() - a00 * ux - a01 * uy,
          a10, a11, w.centre.y() - a10 * ux - a11 * uy};
}

}  // namespace

core::Vec2 TurnedWindow::to_image(const core::Vec2& p) const {
  const cv::Matx23d m = turned_map(*this);
  return {m(0, 0) * p.x() + m(0, 1) * p.y() + m(0, 2), m(1, 0) * p.x() + m(1, 1) * p.y() + m(1, 2)};
}

core::Vec2 TurnedWindow::to_input(const core::Vec2& q) const {
  const cv::Matx23d m = turned_map(*this);
  const double det = m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0);
  const double x = q.x() - m(0, 2), y = q.y() - m(1, 2);
  return {(m(1, 1) * x - m(0, 1) * y) / det, (-m(1, 0) * x + m(0, 0) * y) / det};
}

TurnedWindow turn_window(const CropWindow& window, double angle_deg, int w, int h) {
  TurnedWindow t;
  t.centre = window.to_image({(w - 1) / 2.0, (h - 1) / 2.0});
  t.angle_deg = angle_deg;
  const double rad = angle_deg * M_PI / 180.0;
  const double c = std::abs(std::cos(rad)), s = std::abs(std::sin(rad));
  const double ww = w / window.scale.x(), wh = h / window.scale.y();
  t.size = {c * ww + s * wh, c * wh + s * ww};
  t.input_width = w;
  t.input_height = h;
  return t;
}

cv::Mat cut_turned_crop(const cv::Mat& image, const TurnedWindow& win) {
  const int w = win.input_width, h = win.input_height;
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const core::Vec2& u : {core::Vec2(-0.5, -0.5), core::Vec2(w - 0.5, -0.5),
                              core::Vec2(-0.5, h - 0.5), core::Vec2(w - 0.5, h - 0.5)}) {
    const core::Vec2 q = win.to_image(u);
    x0 = std::min(x0, q.x());
    y0 = std::min(y0, q.y());
    x1 = std::max(x1, q.x());
    y1 = std::max(y1, q.y());
  }
  const cv::Rect roi = neighbourhood(image, x0, y0, x1, y1);
  if (roi.empty()) return cv::Mat(h, w, image.type(), kGrey);
  cv::Mat from = image(roi);
  cv::Matx23d m = turned_map(win);
  m(0, 2) -= roi.x;
  m(1, 2) -= roi.y;
  // Image pixels per input pixel along the input's axes (a turn keeps lengths).
  const double per_x = win.size.x() / w, per_y = win.size.y() / h;
  const double shrink = std::min(1.0, 1.0 / std::max(per_x, per_y));
  if (const cv::Vec2d f = area_shrink(from, shrink, shrink); f != cv::Vec2d(1, 1)) {
    // Pixel centre j of the shrunk image is roi position (j + 0.5) / f - 0.5.
    for (int c = 0; c < 3; ++c) {
      m(0, c) *= f[0];
      m(1, c) *= f[1];
    }
    m(0, 2) += 0.5 * f[0] - 0.5;
    m(1, 2) += 0.5 * f[1] - 0.5;
  }
  cv::Mat out;
  cv::warpAffine(from, out, cv::Mat(m), cv::Size(w, h), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_CONSTANT, kGrey);
  return out;
}

}  // namespace conesight::keypoints
