#pragma once
/// @file
/// `dataset prepare` (paper V-B): bring a group of images from one sensor, lens and
/// perspective to the target car's cone sizes by one uniform scale, then pad images smaller
/// than the detector input and cut larger ones into input-sized tiles, clipping boxes and
/// dropping slivers. Run it once per group (e.g. per source dataset).

#include <filesystem>
#include <string>

#include "conesight/io/yolo_dataset.h"

namespace conesight::io {

/// What `conesight dataset prepare` does (its flags --tile, --scale, --target-height, ...).
struct PrepareOptions {
  int tile_width = 800;  ///< detector input, px (the binned mono image)
  /// Detector input height, px; tiles are at least 16 x 16.
  int tile_height = 320;
  /// Scale: explicit (> 0), or from the target's median box height (> 0), else 1.
  double scale = 0;
  /// Median box height (px) the dataset should have after scaling (--target-height, or the
  /// median of --reference); used only when `scale` is 0.
  double target_median_height_px = 0;
  /// A further horizontal factor on top of the scale, for a set whose export stretched its
  /// frames (e.g. 16:9 frames squeezed to 640x640: 1.78), so that cones get their true
  /// shape back; box heights, and so the scale from a target height, are not affected.
  double stretch_x = 1;
  /// Each box grown (or shrunk) about its centre by these factors, and clipped to the image,
  /// before the tiling: gives a dataset the box style of another that it is trained beside.
  /// The simulator's boxes are tight to the cone's outline; bgracing's labellers drew theirs
  /// about 19 % taller (measured with the synthetic-only model on its training runs,
  /// docs/detector.md), so the synthetic sets mixed into a fine-tuning on it get 1 x 1.19 and
  /// the model is not taught two styles at once. 1, 1 = as labelled.
  double box_scale_x = 1, box_scale_y = 1;
  /// A clipped box is kept when at least this fraction of its area lies in the tile.
  double min_visible_fraction = 0.5;
  double min_box_height_px = 3;  ///< smaller boxes (after scaling and clipping) are dropped
  bool force = false;            ///< replace an earlier prepared dataset in the output
  std::string prefix;            ///< prefix of the written file names

  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// What prepare_yolo_dataset did, for its report line.
struct PrepareSummary {
  int images = 0, tiles = 0;        ///< images read, tiles written
  int boxes_in = 0, boxes_out = 0;  ///< boxes_out counts boxes over all tiles
  /// The scale applied (from the options' rule; 1 = none).
  double scale = 1;
  /// Median box height before and after, px; out is over the kept boxes, 0 when none is kept.
  double median_height_in_px = 0, median_height_out_px = 0;
  int skipped_images = 0;  ///< samples that failed to load (unreadable image or labels)
};

/// Median box height (px) of a dataset. Throws std::runtime_error when it has no boxes.
double median_box_height(const YoloDataset& dataset);

/// Writes the prepared dataset (PNG tiles, labels, data.yaml with conesight's class order) to
/// `out`. Throws std::invalid_argument for invalid options and RecordingError naming the
/// directory or file when writing fails. Unreadable samples are skipped and counted.
PrepareSummary prepare_yolo_dataset(const YoloDataset& dataset, const std::filesystem::path& out,
                                    const PrepareOptions& options);

}  // namespace conesight::io
