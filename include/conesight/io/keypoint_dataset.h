#pragma once
/// @file
/// Keypoint crop datasets (paper V-C): one cone crop per image with its 7 keypoints in the
/// order top, mid_L_top, mid_R_top, mid_L_bot, mid_R_bot, bot_L, bot_R. Two formats are read:
/// - RektNet CSV (what `dataset export --format keypoints` writes): `keypoints.csv` with a
///   header, one row per crop: file name, then the 7 points as "[x, y]" in crop pixels;
/// - Label Studio keypoint exports (as ../shared/data/real/aueb-keypoints/): `ann.json`, a
///   list of {"img": NAME, "kp-1": [7 points with x, y in PERCENT of original_width/height]}
///   in click order, which is put into canonical order (canonical_keypoint_order).
/// Points are returned in conesight pixel coordinates of the crop (pixel centres at integers,
/// docs/conventions.md): Label Studio's percentages measure from the image edge, so they are
/// shifted by -0.5 px. CSV points are taken as conesight coordinates, as the export writes
/// them.

#include <array>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/geometry.h"
#include "conesight/core/result.h"

namespace conesight::io {

/// One crop's labels.
struct KeypointEntry {
  std::string image;  ///< relative to the dataset's image folder
  /// Crop pixels in Keypoint order: CSV rows as written, Label Studio clicks reordered.
  std::array<core::Vec2, core::kNumKeypoints> points;
  /// Label Studio only: the click-order points could not be ordered by height (a cone lying
  /// on its side, crop wider than tall); they were ordered along the cone's axis instead.
  bool axis_ordered = false;
};

/// An opened dataset: where its images are and its label rows.
struct KeypointDataset {
  /// `images/` beside the label file when it exists, else the label file's own folder.
  std::filesystem::path image_dir;
  std::string format;                  ///< "rektnet-csv" or "label-studio"
  std::vector<KeypointEntry> entries;  ///< in the label file's order
};

/// Opens `path`: a directory holding keypoints.csv (+ images/) or ann.json (+ images/), or
/// the CSV / JSON file itself. Throws std::runtime_error naming the file (and row) for a
/// missing file, a row without 7 points, a malformed point, or a Label Studio entry without
/// 7 points.
KeypointDataset open_keypoint_dataset(const std::filesystem::path& path);

/// One crop with its labels.
struct KeypointSample {
  cv::Mat image;        ///< CV_8UC3 BGR
  KeypointEntry entry;  ///< a copy of the dataset's entry
};

/// Reads crop `index` (precondition: < entries.size()). Fails naming the file for a missing,
/// corrupt or empty image.
core::Result<KeypointSample> load_keypoint_sample(const KeypointDataset& dataset,
                                                  std::size_t index);

/// Canonical (ReKTNet) order of 7 unordered points, the rule of the AUEB set's README: the
/// point with the smallest y is the apex; the other six sorted by y form three pairs (upper,
/// middle, base), each split by x into left and right. When the crop is wider than tall
/// (`width > height`: a knocked-over cone) that rule fails; then the points are sorted along
/// their principal axis, the apex is the end point with the wider gap to its neighbour (the
/// base's two points lie side by side), and the pairs follow the axis from the apex, left and
/// right as seen with the cone stood up; `axis_ordered` says which rule was used.
std::array<core::Vec2, core::kNumKeypoints> canonical_keypoint_order(
    const std::array<core::Vec2, core::kNumKeypoints>& points, double width, double height,
    bool* axis_ordered = nullptr);

}  // namespace conesight::io
