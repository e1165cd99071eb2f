#pragma once
/// @file
/// Training datasets from recordings: YOLO detection datasets (Ultralytics / Roboflow layout)
/// and keypoint crops with a RektNet-style CSV. Both are deterministic: the same recording
/// and options give the same bytes. Formats: docs/recording-format.md, "Datasets".

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "conesight/core/labels.h"
#include "conesight/io/recording.h"

namespace conesight::io {

/// Options of export_yolo().
struct YoloExportOptions {
  std::string camera;              ///< camera to export; empty = the rig's mono camera
  double min_box_width_px = 2.0;   ///< boxes narrower than this are left out, pixels
  double min_box_height_px = 4.0;  ///< boxes lower than this are left out, pixels
  double max_occlusion = 0.8;      ///< cones hidden more than this (0..1) are left out
  double max_truncation = 1.0;     ///< cones cut by the image edge more than this are left out
  std::string prefix;              ///< prepended to file names (to merge recordings)
  bool force = false;              ///< clear an existing dataset in the output directory

  /// Empty when valid, otherwise what is wrong.
  std::string validate() const;
};

/// Options of export_keypoints().
struct KeypointExportOptions {
  std::string camera;  ///< camera to export; empty = the rig's mono camera
  /// Smaller cones give no crop, pixels (for a knocked-over cone: its box's longer side).
  double min_box_height_px = 12.0;
  /// Narrower cones give no crop, pixels (for a knocked-over cone: its box's shorter side).
  double min_box_width_px = 6.0;
  double max_occlusion = 0.1;  ///< cones hidden more than this give no crop
  /// Cones with any keypoint outside the image give no crop (the box of a truncated cone does
  /// not hold all its keypoints).
  bool require_keypoints_in_image = true;
  /// Also export knocked-over cones. Their keypoints are ordered along the cone's axis (left
  /// and right as seen with the apex up), the order io::canonical_keypoint_order gives real
  /// crops of lying cones. Off by default: the shipped network trained with them (5-15 % of
  /// the crops) got worse on real upright cones (docs/keypoints.md).
  bool knocked_over = false;
  /// Margin added on each side of the visible box, as a fraction of its width and height
  /// (the box a detector would put around the cone, a little loose).
  double margin = 0.1;
  std::string prefix;  ///< prepended to file names (to merge recordings)
  bool force = false;  ///< clear an existing dataset in the output directory

  /// Empty when valid, otherwise what is wrong.
  std::string validate() const;
};

/// What an export wrote.
struct ExportSummary {
  int images = 0;           ///< images (YOLO) or crops (keypoints) written
  int objects = 0;          ///< boxes (YOLO) or keypoint rows written
  int skipped_objects = 0;  ///< labelled cones left out by the filters
  int skipped_frames = 0;   ///< frames without an image of the camera (not delivered)
};

/// The YOLO line of a box in an image of `width` x `height` pixels: "cls cx cy w h", centre
/// and size normalised to 0..1, six decimals. conesight pixel coordinates put pixel centres at
/// integers, so the image spans [-0.5, width - 0.5]: cx = (x_min + x_max) / 2 + 0.5, divided
/// by width. The box is clipped to the image first; cls is the project's class index.
std::string yolo_box_line(core::ConeClass cone_class, const core::Box& box, int width, int height);

/// yolo_box_line of a ground-truth cone's visible box.
std::string yolo_label_line(const core::ConeLabel& label, int width, int height);

/// The body of a conesight data.yaml: train/val folders, nc and the class names in the
/// project's order.
std::string yolo_data_yaml_body();

/// True when the cone passes the YOLO export filters.
bool keep_for_yolo(const core::ConeLabel& label, const YoloExportOptions& options);

/// The integer pixel window [x0, x0 + width) x [y0, y0 + height) of a keypoint crop: the
/// visible box grown by the margin, clipped to the image. Empty (width 0) when it leaves
/// nothing.
cv::Rect keypoint_crop_rect(const core::ConeLabel& label, double margin, int image_width,
                            int image_height);

/// True when the cone gives a keypoint crop under these options.
bool keep_for_keypoints(const core::ConeLabel& label, const KeypointExportOptions& options);

/// Writes a YOLO dataset of one camera to `out`:
/// images/<prefix><index 6 digits>.png (copied from the recording), labels/<same>.txt,
/// data.yaml (nc: 4, names in core::ConeClass order). Throws RecordingError naming the file
/// for a broken recording, a frame that cannot be read, a recording without labels, an
/// unknown camera or a non-empty output directory (without force).
ExportSummary export_yolo(const RecordingReader& recording, const std::filesystem::path& out,
                          const YoloExportOptions& options);

/// Writes keypoint crops of one camera to `out`: images/<prefix><index>_<cone id>.png,
/// keypoints.csv (file, then the 7 keypoints top, mid_L_top, mid_R_top, mid_L_bot,
/// mid_R_bot, bot_L, bot_R as "[x, y]" in crop pixels) and crops.csv (where each crop came
/// from). Throws RecordingError as export_yolo().
ExportSummary export_keypoints(const RecordingReader& recording, const std::filesystem::path& out,
                               const KeypointExportOptions& options);

}  // namespace conesight::io
