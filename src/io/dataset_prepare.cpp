#include "conesight/io/dataset_prepare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "conesight/core/statistics.h"
#include "conesight/io/dataset.h"
#include "conesight/io/files.h"

namespace conesight::io {
namespace {

namespace fs = std::filesystem;

// Tile origins along one axis: one when the image fits, else evenly spread tiles that cover
// it with the least overlap.
std::vector<int> tile_origins(int size, int tile) {
  if (size <= tile) return {0};
  const int n = (size + tile - 1) / tile;
  std::vector<int> o;
  for (int i = 0; i < n; ++i)
    o.push_back(static_cast<int>(std::lround(static_cast<double>(i) * (size - tile) / (n - 1))));
  return o;
}

}  // namespace

std::string PrepareOptions::validate() const {
  if (tile_width < 16 || tile_height < 16) return "tile: must be at least 16x16 px";
  if (scale < 0) return "scale: must not be negative";
  if (target_median_height_px < 0) return "target_median_height_px: must not be negative";
  if (!(stretch_x > 0 && stretch_x <= 8)) return "stretch_x: must lie in (0, 8]";
  if (!(box_scale_x >= 0.5 && box_scale_x <= 2) || !(box_scale_y >= 0.5 && box_scale_y <= 2))
    return "box_scale: must lie in [0.5, 2] (a box grown or shrunk about its centre)";
  if (!(min_visible_fraction > 0 && min_visible_fraction <= 1))
    return "min_visible_fraction: must be in (0, 1]";
  if (min_box_height_px < 0) return "min_box_height_px: must not be negative";
  return "";
}

double median_box_height(const YoloDataset& ds) {
  std::vector<double> h;
  for (std::size_t i = 0; i < ds.images.size(); ++i) {
    const auto s = load_yolo_sample(ds, i, false);
    if (!s.ok()) continue;
    for (const auto& b : s->boxes) h.push_back(b.box.height());
  }
  if (h.empty()) throw std::runtime_error(ds.root.string() + ": no boxes");
  return core::upper_median(std::move(h));
}

PrepareSummary prepare_yolo_dataset(const YoloDataset& ds, const fs::path& out,
                                    const PrepareOptions& o) {
  const std::string why = o.validate();
  if (!why.empty()) throw std::invalid_argument("dataset prepare: " + why);
  PrepareSummary sum;
  sum.median_height_in_px = median_box_height(ds);
  sum.scale = o.scale > 0                     ? o.scale
              : o.target_median_height_px > 0 ? o.target_median_height_px / sum.median_height_in_px
                                              : 1.0;
  prepare_output_directory(out, o.force, "data.yaml");
  fs::create_directories(out / "images");
  fs::create_directories(out / "labels");
  std::vector<double> heights_out;
  for (std::size_t i = 0; i < ds.images.size(); ++i) {
    auto loaded = load_yolo_sample(ds, i, true);
    if (!loaded.ok()) {
      ++sum.skipped_images;
      continue;
    }
    YoloSample sample = std::move(loaded).value();
    ++sum.images;
    sum.boxes_in += static_cast<int>(sample.boxes.size());
    cv::Mat img = sample.image;
    if (sum.scale != 1.0 || o.stretch_x != 1.0) {
      const double fx = sum.scale * o.stretch_x;
      cv::resize(img, img, cv::Size(), fx, sum.scale,
                 fx * sum.scale < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
    }
    const double sx = static_cast<double>(img.cols) / sample.width;
    const double sy = static_cast<double>(img.rows) / sample.height;
    for (auto& b : sample.boxes) b.box = core::resized_box(b.box, sx, sy);
    if (o.box_scale_x != 1.0 || o.box_scale_y != 1.0) {
      for (auto& b : sample.boxes) {
        const double cx = (b.box.x_min + b.box.x_max) / 2, cy = (b.box.y_min + b.box.y_max) / 2;
        const double hw = b.box.width() * o.box_scale_x / 2,
                     hh = b.box.height() * o.box_scale_y / 2;
        b.box = {std::max(cx - hw, -0.5), std::max(cy - hh, -0.5),
                 std::min(cx + hw, img.cols - 0.5), std::min(cy + hh, img.rows - 0.5)};
      }
    }
    const std::string stem = o.prefix + fs::path(sample.image_path).stem().string();
    int t = 0;
    for (int y0 : tile_origins(img.rows, o.tile_height)) {
      for (int x0 : tile_origins(img.cols, o.tile_width)) {
        // Pad what the image lacks (grey, as YOLO letterboxing does).
        cv::Mat tile(o.tile_height, o.tile_width, CV_8UC3, cv::Scalar(114, 114, 114));
        const cv::Rect src(x0, y0, std::min(o.tile_width, img.cols - x0),
                           std::min(o.tile_height, img.rows - y0));
        img(src).copyTo(tile(cv::Rect(0, 0, src.width, src.height)));
        std::ostringstream labels;
        for (const auto& b : sample.boxes) {
          YoloBox c = b;
          c.box = {b.box.x_min - x0, b.box.y_min - y0, b.box.x_max - x0, b.box.y_max - y0};
          const double area = c.box.area();
          c.box.x_min = std::max(c.box.x_min, -0.5);
          c.box.y_min = std::max(c.box.y_min, -0.5);
          c.box.x_max = std::min(c.box.x_max, src.width - 0.5);
          c.box.y_max = std::min(c.box.y_max, src.height - 0.5);
          if (c.box.area() <= 0 || c.box.area() < o.min_visible_fraction * area ||
              c.box.height() < o.min_box_height_px)
            continue;
          labels << yolo_box_line(c.cone_class, c.box, o.tile_width, o.tile_height) << "\n";
          heights_out.push_back(c.box.height());
          ++sum.boxes_out;
        }
        char name[32];
        std::snprintf(name, sizeof name, "_t%02d", t++);
        write_png_atomic(out / "images" / (stem + name + ".png"), tile);
        write_file_atomic(out / "labels" / (stem + name + ".txt"), labels.str());
        ++sum.tiles;
      }
    }
  }
  sum.median_height_out_px = heights_out.empty() ? 0.0 : core::upper_median(std::move(heights_out));
  std::ostringstream yaml;
  yaml << "# conesight dataset prepare of " << ds.root.string() << ": scale " << sum.scale;
  if (o.stretch_x != 1.0) yaml << ", horizontal stretch " << o.stretch_x;
  if (o.box_scale_x != 1.0 || o.box_scale_y != 1.0)
    yaml << ", boxes scaled " << o.box_scale_x << " x " << o.box_scale_y;
  yaml << ", tiles " << o.tile_width << "x" << o.tile_height << "\n" << yolo_data_yaml_body();
  write_file_atomic(out / "data.yaml", yaml.str());
  return sum;
}

}  // namespace conesight::io
