#pragma once
/// @file
/// Reading detection datasets in the Ultralytics / Roboflow YOLO layout: `data.yaml` (class
/// names), `images/` and `labels/` (one `cls cx cy w h` line per box, normalised to 0..1). Class
/// names are mapped to conesight's classes by name (`blue_cone`, `big_orange`, ... see
/// core::parse_cone_class), so datasets with another class order read correctly.

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/labels.h"
#include "conesight/core/result.h"

namespace conesight::io {

/// One box of a sample, in pixels of its image (edges, docs/conventions.md).
struct YoloBox {
  core::ConeClass cone_class = core::ConeClass::kBlue;  ///< mapped by name via class_map
  core::Box box;  ///< from the normalised `cx cy w h`, pixel edges
};

/// One image with its boxes.
struct YoloSample {
  std::string image_path;      ///< relative to the dataset root
  cv::Mat image;               ///< CV_8UC3 BGR; empty when only labels were asked for
  int width = 0, height = 0;   ///< image size, px; read even without load_image
  std::vector<YoloBox> boxes;  ///< in the label file's order; empty for an empty label file
};

/// An opened dataset: the class mapping and the list of images (labels are read lazily).
struct YoloDataset {
  std::filesystem::path root;                 ///< the directory given to open_yolo_dataset
  std::vector<std::string> class_names;       ///< as data.yaml lists them
  std::vector<core::ConeClass> class_map;     ///< dataset class index -> conesight class
  std::vector<std::filesystem::path> images;  ///< relative to root, sorted
};

/// Opens `dir` (with data.yaml, images/, labels/). Throws std::runtime_error naming the file and
/// the problem: no data.yaml, no `names`, a class name that is not a cone class, `nc` not
/// matching, no images/ folder.
YoloDataset open_yolo_dataset(const std::filesystem::path& dir);

/// Reads sample `index` (precondition: < images.size()). With `load_image` false only the image
/// size is read. Fails naming the file (and line) for a corrupt or unreadable image, a missing
/// label file, a malformed line or a class index outside data.yaml's names.
core::Result<YoloSample> load_yolo_sample(const YoloDataset& dataset, std::size_t index,
                                          bool load_image = true);

}  // namespace conesight::io
