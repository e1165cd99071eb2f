#include "conesight/io/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "conesight/core/cone.h"
#include "recording_internal.h"

namespace conesight::io {

namespace fs = std::filesystem;

namespace {

std::string check_fraction(const char* name, double v) {
  if (!(v >= 0.0 && v <= 1.0)) return std::string(name) + " must be in [0, 1]";
  return "";
}

std::string check_prefix(const std::string& prefix) {
  for (char c : prefix) {
    if (c == '/' || c == '\\' || c == '\0') return "prefix must not contain path separators";
  }
  return "";
}

// The camera to export: the option, else the rig's mono camera.
std::string choose_camera(const RecordingReader& rec, const std::string& wanted) {
  const core::Rig& rig = rec.rig();
  std::string cam = wanted.empty() ? rig.mono : wanted;
  const std::string rig_file = (rec.directory() / kRigFile).string();
  if (cam.empty()) {
    throw RecordingError(rig_file, "the rig names no mono camera; choose one with --camera");
  }
  if (!rig.cameras.count(cam)) {
    std::string names;
    for (const auto& [n, c] : rig.cameras) {
      (void)c;
      names += (names.empty() ? "" : ", ") + n;
    }
    throw RecordingError(rig_file, "no camera '" + cam + "' (cameras: " + names + ")");
  }
  return cam;
}

void require_labels(const RecordingReader& rec) {
  for (int i = 0; i < rec.size(); ++i) {
    if (!rec.labels_path(i).empty()) return;
  }
  throw RecordingError(rec.directory().string(),
                       "the recording has no ground-truth labels to export");
}

void make_dir(const fs::path& p) {
  std::error_code ec;
  fs::create_directories(p, ec);
  if (ec) throw RecordingError(p.string(), "cannot create: " + ec.message());
}

FrameRecord load_or_throw(const RecordingReader& rec, int i, const LoadOptions& load) {
  core::Result<FrameRecord> r = rec.frame(i, load);
  if (!r.ok()) {
    // The message already names the file; keep it whole.
    const std::string& m = r.error().message;
    auto colon = m.find(": ");
    throw RecordingError(colon == std::string::npos ? rec.directory().string() : m.substr(0, colon),
                         colon == std::string::npos ? m : m.substr(colon + 2));
  }
  return std::move(r).value();
}

std::string fmt(const char* f, double a, double b) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), f, a, b);
  return buf;
}

}  // namespace

std::string YoloExportOptions::validate() const {
  if (!(min_box_width_px >= 0)) return "min_box_width_px must be >= 0";
  if (!(min_box_height_px >= 0)) return "min_box_height_px must be >= 0";
  if (auto e = check_fraction("max_occlusion", max_occlusion); !e.empty()) return e;
  if (auto e = check_fraction("max_truncation", max_truncation); !e.empty()) return e;
  return check_prefix(prefix);
}

std::string KeypointExportOptions::validate() const {
  if (!(min_box_width_px >= 1)) return "min_box_width_px must be >= 1";
  if (!(min_box_height_px >= 1)) return "min_box_height_px must be >= 1";
  if (auto e = check_fraction("max_occlusion", max_occlusion); !e.empty()) return e;
  if (!(margin >= 0 && margin <= 2)) return "margin must be in [0, 2]";
  return check_prefix(prefix);
}

std::string yolo_box_line(core::ConeClass cone_class, const core::Box& box, int width, int height) {
  // Image extent in conesight pixel coordinates (pixel centres at integers).
  const double x_lo = -0.5, y_lo = -0.5, x_hi = width - 0.5, y_hi = height - 0.5;
  const double x0 = std::clamp(box.x_min, x_lo, x_hi);
  const double x1 = std::clamp(box.x_max, x_lo, x_hi);
  const double y0 = std::clamp(box.y_min, y_lo, y_hi);
  const double y1 = std::clamp(box.y_max, y_lo, y_hi);
  char buf[96];
  std::snprintf(buf, sizeof(buf), "%d %.6f %.6f %.6f %.6f", static_cast<int>(cone_class),
                ((x0 + x1) / 2.0 + 0.5) / width, ((y0 + y1) / 2.0 + 0.5) / height,
                (x1 - x0) / width, (y1 - y0) / height);
  return buf;
}

std::string yolo_label_line(const core::ConeLabel& label, int width, int height) {
  return yolo_box_line(label.cone_class, label.box, width, height);
}

std::string yolo_data_yaml_body() {
  std::string s =
      "train: images\nval: images\nnc: " + std::to_string(core::kNumConeClasses) + "\nnames: [";
  for (int k = 0; k < core::kNumConeClasses; ++k)
    s += (k ? ", " : "") + std::string(core::cone_class_name(static_cast<core::ConeClass>(k)));
  return s + "]\n";
}

bool keep_for_yolo(const core::ConeLabel& label, const YoloExportOptions& o) {
  return label.box.width() >= o.min_box_width_px && label.box.height() >= o.min_box_height_px &&
         label.box.area() > 0 && label.occlusion <= o.max_occlusion &&
         label.truncation <= o.max_truncation;
}

cv::Rect keypoint_crop_rect(const core::ConeLabel& label, double margin, int image_width,
                            int image_height) {
  const double mx = margin * label.box.width();
  const double my = margin * label.box.height();
  // Pixel i covers [i - 0.5, i + 0.5): keep the pixels whose centres lie in the grown box.
  int x0 = static_cast<int>(std::ceil(label.box.x_min - mx));
  int x1 = static_cast<int>(std::ceil(label.box.x_max + mx));
  int y0 = static_cast<int>(std::ceil(label.box.y_min - my));
  int y1 = static_cast<int>(std::ceil(label.box.y_max + my));
  x0 = std::clamp(x0, 0, image_width);
  x1 = std::clamp(x1, 0, image_width);
  y0 = std::clamp(y0, 0, image_height);
  y1 = std::clamp(y1, 0, image_height);
  if (x1 <= x0 || y1 <= y0) return cv::Rect(0, 0, 0, 0);
  return cv::Rect(x0, y0, x1 - x0, y1 - y0);
}

bool keep_for_keypoints(const core::ConeLabel& label, const KeypointExportOptions& o) {
  if (!label.upright && !o.knocked_over) return false;
  if (label.occlusion > o.max_occlusion) return false;
  // A lying cone's box is as low as its base is wide: its length is along the longer side.
  const double length =
      label.upright ? label.box.height() : std::max(label.box.width(), label.box.height());
  const double breadth =
      label.upright ? label.box.width() : std::min(label.box.width(), label.box.height());
  if (breadth < o.min_box_width_px || length < o.min_box_height_px) return false;
  if (o.require_keypoints_in_image) {
    for (const auto& kp : label.keypoints) {
      if (!kp.in_image) return false;
    }
  }
  return true;
}

ExportSummary export_yolo(const RecordingReader& rec, const fs::path& out,
                          const YoloExportOptions& options) {
  if (std::string e = options.validate(); !e.empty()) {
    throw std::invalid_argument("yolo export: " + e);
  }
  const std::string cam = choose_camera(rec, options.camera);
  require_labels(rec);
  prepare_output_directory(out, options.force, "data.yaml");
  // The marker first, so that an interrupted export can be replaced with --force.
  write_file_atomic(out / "data.yaml", "# conesight YOLO dataset (export in progress)\n");
  make_dir(out / "images");
  make_dir(out / "labels");
  const core::CameraModel model = rec.rig().camera(cam).model();
  ExportSummary summary;
  LoadOptions load;
  load.images = false;
  load.depth = false;
  for (int i = 0; i < rec.size(); ++i) {
    const FrameRecord& e = rec.entry(i);
    const CameraRecord* ce = e.camera(cam);
    if (ce == nullptr || !ce->delivered || ce->image_path.empty()) {
      ++summary.skipped_frames;
      continue;
    }
    FrameRecord f = load_or_throw(rec, i, load);
    const CameraRecord* c = f.camera(cam);
    if (!c->labels) {
      ++summary.skipped_frames;
      continue;
    }
    const std::string stem = options.prefix + detail::frame_file_name(f.index, "");
    const fs::path src = rec.directory() / c->image_path;
    std::error_code ec;
    if (!fs::exists(src, ec)) {
      throw RecordingError(src.string(),
                           "missing image (listed in " + std::string(kIndexFile) + ")");
    }
    write_file_atomic(out / "images" / (stem + ".png"), read_file(src));
    std::string text;
    for (const auto& label : c->labels->cones) {
      if (!keep_for_yolo(label, options)) {
        ++summary.skipped_objects;
        continue;
      }
      text += yolo_label_line(label, model.width(), model.height()) + "\n";
      ++summary.objects;
    }
    write_file_atomic(out / "labels" / (stem + ".txt"), text);
    ++summary.images;
  }
  std::ostringstream yaml;
  yaml << "# conesight YOLO dataset: camera " << cam << ", " << summary.images << " images, "
       << summary.objects << " boxes\n";
  yaml << "# source: " << rec.metadata().source << ", track " << rec.metadata().track;
  if (rec.metadata().seed) yaml << ", seed " << *rec.metadata().seed;
  yaml << "\n";
  yaml << yolo_data_yaml_body();
  write_file_atomic(out / "data.yaml", yaml.str());
  return summary;
}

ExportSummary export_keypoints(const RecordingReader& rec, const fs::path& out,
                               const KeypointExportOptions& options) {
  if (std::string e = options.validate(); !e.empty()) {
    throw std::invalid_argument("keypoint export: " + e);
  }
  const std::string cam = choose_camera(rec, options.camera);
  require_labels(rec);
  prepare_output_directory(out, options.force, "keypoints.csv");
  make_dir(out / "images");
  std::string csv = "file";
  for (int k = 0; k < core::kNumKeypoints; ++k) {
    csv += ',';
    csv += core::keypoint_name(k);
  }
  csv += "\n";
  std::string crops =
      "file,frame_index,camera,cone_id,class,x0,y0,width,height,distance_m,occlusion,"
      "truncation\n";
  write_file_atomic(out / "keypoints.csv", csv);  // marker first, see export_yolo()
  ExportSummary summary;
  LoadOptions load;
  load.depth = false;
  for (int i = 0; i < rec.size(); ++i) {
    const FrameRecord& e = rec.entry(i);
    const CameraRecord* ce = e.camera(cam);
    if (ce == nullptr || !ce->delivered || ce->image_path.empty()) {
      ++summary.skipped_frames;
      continue;
    }
    // Only decode the image when a cone of this frame qualifies.
    LoadOptions labels_only = load;
    labels_only.images = false;
    FrameRecord lf = load_or_throw(rec, i, labels_only);
    const CameraRecord* lc = lf.camera(cam);
    if (!lc->labels) {
      ++summary.skipped_frames;
      continue;
    }
    bool any = false;
    for (const auto& l : lc->labels->cones) any = any || keep_for_keypoints(l, options);
    if (!any) {
      summary.skipped_objects += static_cast<int>(lc->labels->cones.size());
      continue;
    }
    FrameRecord f = load_or_throw(rec, i, load);
    const CameraRecord* c = f.camera(cam);
    for (const auto& label : c->labels->cones) {
      if (!keep_for_keypoints(label, options)) {
        ++summary.skipped_objects;
        continue;
      }
      cv::Rect r = keypoint_crop_rect(label, options.margin, c->image.cols, c->image.rows);
      if (r.width <= 0 || r.height <= 0) {
        ++summary.skipped_objects;
        continue;
      }
      char name[64];
      std::snprintf(name, sizeof(name), "%06d_%d.png", f.index, label.cone_id);
      const std::string file = options.prefix + name;
      write_png_atomic(out / "images" / file, c->image(r).clone());
      csv += file;
      for (const auto& kp : label.keypoints) {
        csv += ",\"" + fmt("[%.2f, %.2f]", kp.pixel.x() - r.x, kp.pixel.y() - r.y) + "\"";
      }
      csv += "\n";
      char row[256];
      std::snprintf(row, sizeof(row), ",%d,%s,%d,%s,%d,%d,%d,%d,%.3f,%.4f,%.4f\n", f.index,
                    cam.c_str(), label.cone_id,
                    std::string(core::cone_class_name(label.cone_class)).c_str(), r.x, r.y, r.width,
                    r.height, label.distance_m, label.occlusion, label.truncation);
      crops += file + row;
      ++summary.images;
      ++summary.objects;
    }
  }
  write_file_atomic(out / "crops.csv", crops);
  write_file_atomic(out / "keypoints.csv", csv);
  return summary;
}

}  // namespace conesight::io
