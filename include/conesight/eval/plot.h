#pragma once
/// @file
/// Small line/scatter plots drawn with OpenCV, for the evaluation reports (no plotting
/// library is packaged for C++ on Debian; this keeps the reports dependency-free).

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace conesight::eval {

/// One data series.
struct Series {
  std::string label;               ///< legend text; empty = not in the legend
  std::vector<double> x, y;        ///< in axis units, point i at (x[i], y[i])
  cv::Scalar colour{200, 80, 30};  ///< BGR
  bool line = true;                ///< connect the points
  bool markers = true;             ///< a filled dot on each point
};

/// A horizontal reference line (e.g. a requirement).
struct ReferenceLine {
  std::string label;               ///< legend text; empty = not in the legend
  double y = 0;                    ///< in y-axis units
  cv::Scalar colour{40, 40, 220};  ///< BGR
};

/// A plot: axes with ticks, series, reference lines and a legend.
struct Plot {
  std::string title, x_label, y_label;    ///< drawn as given (OpenCV Hershey font: ASCII only)
  std::vector<Series> series;             ///< drawn in order, later ones on top
  std::vector<ReferenceLine> references;  ///< drawn under the series
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;  ///< 0,0 = automatic from the data
  int width = 900, height = 560;                      ///< of the rendered image, px

  /// Renders the plot (CV_8UC3).
  cv::Mat render() const;
};

/// Renders and writes a plot as PNG. Returns an empty string on success, else the reason.
std::string write_plot(const Plot& plot, const std::string& path);

}  // namespace conesight::eval
