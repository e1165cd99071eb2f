#include "conesight/eval/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace conesight::eval {
namespace {

// A "nice" tick step (1, 2 or 5 times a power of ten) for about `count` ticks.
double nice_step(double range, int count) {
  if (!(range > 0)) return 1.0;
  const double raw = range / count;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (raw <= m * p) return m * p;
  return 10 * p;
}

std::string format_tick(double v, double step) {
  char buf[32];
  const int decimals = step >= 1 ? 0 : static_cast<int>(std::ceil(-std::log10(step)));
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

}  // namespace

cv::Mat Plot::render() const {
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  double x0 = x_min, x1 = x_max, y0 = y_min, y1 = y_max;
  if (x0 == 0 && x1 == 0) {
    x0 = std::numeric_limits<double>::max();
    x1 = std::numeric_limits<double>::lowest();
    for (const auto& s : series)
      for (double v : s.x) {
        x0 = std::min(x0, v);
        x1 = std::max(x1, v);
      }
    if (x0 > x1) x0 = 0, x1 = 1;
  }
  if (y0 == 0 && y1 == 0) {
    y1 = std::numeric_limits<double>::lowest();
    for (const auto& s : series)
      for (double v : s.y) y1 = std::max(y1, v);
    for (const auto& r : references) y1 = std::max(y1, r.y);
    y0 = 0;
    if (!(y1 > y0)) y1 = 1;
    y1 *= 1.1;
  }
  if (x1 <= x0) x1 = x0 + 1;
  if (y1 <= y0) y1 = y0 + 1;
  const int left = 80, right = 30, top = 50, bottom = 60;
  const int pw = width - left - right, ph = height - top - bottom;
  auto px = [&](double x, double y) {
    return cv::Point(static_cast<int>(left + (x - x0) / (x1 - x0) * pw),
                     static_cast<int>(top + ph - (y - y0) / (y1 - y0) * ph));
  };
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  const cv::Scalar grey(200, 200, 200), black(0, 0, 0);
  // Grid and ticks.
  const double xs = nice_step(x1 - x0, 8), ys = nice_step(y1 - y0, 6);
  for (double x = std::ceil(x0 / xs) * xs; x <= x1 + 1e-9; x += xs) {
    cv::line(img, px(x, y0), px(x, y1), grey, 1);
    cv::putText(img, format_tick(x, xs), px(x, y0) + cv::Point(-10, 20), font, 0.45, black, 1,
                cv::LINE_AA);
  }
  for (double y = std::ceil(y0 / ys) * ys; y <= y1 + 1e-9; y += ys) {
    cv::line(img, px(x0, y), px(x1, y), grey, 1);
    cv::putText(img, format_tick(y, ys), px(x0, y) + cv::Point(-55, 5), font, 0.45, black, 1,
                cv::LINE_AA);
  }
  cv::rectangle(img, px(x0, y1), px(x1, y0), black, 1);
  int baseline = 0;
  const cv::Size title_size = cv::getTextSize(title, font, 0.65, 1, &baseline);
  cv::putText(img, title, {left + (pw - title_size.width) / 2, 28}, font, 0.65, black, 1,
              cv::LINE_AA);
  cv::putText(img, x_label, {left + pw / 2 - 60, height - 15}, font, 0.5, black, 1, cv::LINE_AA);
  cv::putText(img, y_label, {5, top - 10}, font, 0.5, black, 1, cv::LINE_AA);

  cv::Mat clip = img(cv::Rect(left, top, pw + 1, ph + 1));
  const cv::Point offset(-left, -top);
  for (const auto& r : references)
    cv::line(clip, px(x0, r.y) + offset, px(x1, r.y) + offset, r.colour, 2, cv::LINE_AA);
  for (const auto& s : series) {
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      const cv::Point p = px(s.x[i], s.y[i]) + offset;
      if (s.markers) cv::circle(clip, p, 4, s.colour, cv::FILLED, cv::LINE_AA);
      if (s.line && i > 0)
        cv::line(clip, px(s.x[i - 1], s.y[i - 1]) + offset, p, s.colour, 2, cv::LINE_AA);
    }
  }
  // Legend.
  int ly = top + 20;
  auto legend = [&](const std::string& text, const cv::Scalar& colour) {
    cv::line(img, {left + 15, ly - 5}, {left + 45, ly - 5}, colour, 3, cv::LINE_AA);
    cv::putText(img, text, {left + 52, ly}, font, 0.5, black, 1, cv::LINE_AA);
    ly += 22;
  };
  for (const auto& s : series)
    if (!s.label.empty()) legend(s.label, s.colour);
  for (const auto& r : references)
    if (!r.label.empty()) legend(r.label, r.colour);
  return img;
}

std::string write_plot(const Plot& plot, const std::string& path) {
  try {
    if (!cv::imwrite(path, plot.render())) return "cannot write " + path;
  } catch (const cv::Exception& e) {
    return "cannot write " + path + ": " + e.what();
  }
  return "";
}

}  // namespace conesight::eval
