// `conesight dataset export`: training datasets from a recording.

#include "conesight/io/dataset.h"

#include <iostream>
#include <memory>
#include <sstream>

#include "commands.h"
#include "conesight/io/dataset_prepare.h"
#include "conesight/io/recording.h"
#include "conesight/io/yolo_dataset.h"

namespace conesight::cli {
namespace {

struct ExportFlags {
  std::string recording;
  std::string format;
  std::string out;
  std::string camera;
  std::string prefix;
  bool force = false;
  std::optional<double> min_height;
  std::optional<double> min_width;
  std::optional<double> max_occlusion;
  std::optional<double> max_truncation;
  std::optional<double> margin;
  bool knocked_over = false;
};

io::YoloExportOptions yolo_options(const ExportFlags& f) {
  io::YoloExportOptions o;
  o.camera = f.camera;
  o.prefix = f.prefix;
  o.force = f.force;
  if (f.min_height) o.min_box_height_px = *f.min_height;
  if (f.min_width) o.min_box_width_px = *f.min_width;
  if (f.max_occlusion) o.max_occlusion = *f.max_occlusion;
  if (f.max_truncation) o.max_truncation = *f.max_truncation;
  if (f.margin) throw UserError("--margin: only for --format keypoints");
  if (f.knocked_over) throw UserError("--knocked-over: only for --format keypoints");
  if (std::string e = o.validate(); !e.empty()) throw UserError("dataset export: " + e);
  return o;
}

io::KeypointExportOptions keypoint_options(const ExportFlags& f) {
  io::KeypointExportOptions o;
  o.camera = f.camera;
  o.prefix = f.prefix;
  o.force = f.force;
  if (f.min_height) o.min_box_height_px = *f.min_height;
  if (f.min_width) o.min_box_width_px = *f.min_width;
  if (f.max_occlusion) o.max_occlusion = *f.max_occlusion;
  if (f.max_truncation) throw UserError("--max-truncation: only for --format yolo");
  if (f.margin) o.margin = *f.margin;
  o.knocked_over = f.knocked_over;
  if (std::string e = o.validate(); !e.empty()) throw UserError("dataset export: " + e);
  return o;
}

void run_export(const ExportFlags& f) {
  io::ExportSummary s;
  if (f.format == "yolo") {
    const io::YoloExportOptions o = yolo_options(f);
    io::RecordingReader rec(f.recording);
    s = io::export_yolo(rec, f.out, o);
    std::cerr << "dataset export: " << s.images << " images, " << s.objects << " boxes ("
              << s.skipped_objects << " left out by the filters, " << s.skipped_frames
              << " frames without an image) in " << f.out << "\n";
  } else {
    const io::KeypointExportOptions o = keypoint_options(f);
    io::RecordingReader rec(f.recording);
    const auto& notes = rec.metadata().notes;
    if (auto share = positive_share_note(notes, "traffic_cone_probability")) {
      // Their pictures have broad bands, their labels the rule bands' corners.
      throw UserError(f.recording + ": simulated with --traffic-cone-probability " + *share +
                      ": its traffic cones' keypoint labels do not match their bands; export "
                      "keypoints from a recording simulated without it");
    }
    if (auto share = positive_share_note(notes, "cone_variety_probability")) {
      throw UserError(f.recording + ": simulated with --cone-variety-probability " + *share +
                      ": its cones of other makers' shapes have the rule shape's keypoint "
                      "labels; export keypoints from a recording simulated without it");
    }
    s = io::export_keypoints(rec, f.out, o);
    std::cerr << "dataset export: " << s.images << " keypoint crops (" << s.skipped_objects
              << " cones left out by the filters) in " << f.out << "\n";
  }
}

struct PrepareFlags {
  std::string data, out, reference, prefix;
  std::optional<double> scale, target_height;
  double stretch_x = 1;
  std::vector<double> box_scale;
  std::string tile = "800x320";
  bool force = false;
};

void run_prepare(const PrepareFlags& f) {
  io::PrepareOptions o;
  int w = 0, h = 0;
  char x = 0;
  std::istringstream ts(f.tile);
  if (!(ts >> w >> x >> h) || x != 'x') throw UserError("--tile: expected WxH, e.g. 800x320");
  o.tile_width = w;
  o.tile_height = h;
  o.force = f.force;
  o.prefix = f.prefix;
  const int given = (f.scale ? 1 : 0) + (f.target_height ? 1 : 0) + (f.reference.empty() ? 0 : 1);
  if (given > 1)
    throw UserError("dataset prepare: give one of --scale, --target-height, --reference");
  if (f.scale) o.scale = *f.scale;
  if (f.target_height) o.target_median_height_px = *f.target_height;
  o.stretch_x = f.stretch_x;
  if (!f.box_scale.empty()) {
    o.box_scale_x = f.box_scale[0];
    o.box_scale_y = f.box_scale.size() > 1 ? f.box_scale[1] : f.box_scale[0];
  }
  if (!f.reference.empty()) {
    o.target_median_height_px = io::median_box_height(io::open_yolo_dataset(f.reference));
    std::cerr << "dataset prepare: target median box height " << o.target_median_height_px
              << " px (from " << f.reference << ")\n";
  }
  if (std::string e = o.validate(); !e.empty()) throw UserError("dataset prepare: " + e);
  const io::YoloDataset ds = io::open_yolo_dataset(f.data);
  const io::PrepareSummary s = io::prepare_yolo_dataset(ds, f.out, o);
  std::cerr << "dataset prepare: " << s.images << " images (" << s.skipped_images
            << " unreadable, skipped) scaled by " << s.scale << " (median box height "
            << s.median_height_in_px << " -> " << s.median_height_out_px << " px) into " << s.tiles
            << " tiles of " << f.tile << " with " << s.boxes_out << " boxes in " << f.out << "\n";
}

}  // namespace

void add_dataset_command(CLI::App& app) {
  CLI::App* dataset = app.add_subcommand("dataset", "Training datasets from recordings.");
  dataset->require_subcommand(1);
  auto flags = std::make_shared<ExportFlags>();
  CLI::App* ex = dataset->add_subcommand(
      "export", "Write a YOLO detection dataset or keypoint crops from a recording.");
  ex->add_option("--recording", flags->recording, "Recording directory")
      ->required()
      ->check(CLI::ExistingDirectory);
  ex->add_option("--format", flags->format,
                 "yolo: images/, labels/ (cls cx cy w h), data.yaml; keypoints: crops and "
                 "keypoints.csv (7 points in crop pixels)")
      ->required()
      ->check(CLI::IsMember({"yolo", "keypoints"}));
  ex->add_option("--out", flags->out, "Dataset directory (missing or empty)")->required();
  ex->add_option("--camera", flags->camera, "Camera to export (default: the rig's mono camera)");
  ex->add_option("--prefix", flags->prefix, "Prefix of the file names (to merge recordings)");
  ex->add_option("--min-height", flags->min_height,
                 "Leave out boxes lower than this, pixels (yolo 4, keypoints 12)");
  ex->add_option("--min-width", flags->min_width,
                 "Leave out boxes narrower than this, pixels (yolo 2, keypoints 6)");
  ex->add_option("--max-occlusion", flags->max_occlusion,
                 "Leave out cones hidden more than this, 0..1 (yolo 0.8, keypoints 0.1)");
  ex->add_option("--max-truncation", flags->max_truncation,
                 "yolo: leave out cones cut by the image edge more than this, 0..1 (1)");
  ex->add_option("--margin", flags->margin,
                 "keypoints: margin around the box, fraction of its size (0.1)");
  ex->add_flag("--knocked-over", flags->knocked_over,
               "keypoints: also export knocked-over cones, their points ordered along the cone's "
               "axis (the rule of io::canonical_keypoint_order for real crops)");
  ex->add_flag("--force", flags->force, "Replace an existing dataset in --out");
  ex->callback([flags] { run_export(*flags); });

  auto pf = std::make_shared<PrepareFlags>();
  CLI::App* prep = dataset->add_subcommand(
      "prepare",
      "Rescale a YOLO dataset (one sensor/lens/perspective) so its cone sizes match the target "
      "car's, then pad or tile it to the detector input, clipping boxes and dropping slivers.");
  prep->add_option("--data", pf->data, "Input YOLO dataset (data.yaml, images/, labels/)")
      ->required()
      ->check(CLI::ExistingDirectory);
  prep->add_option("--out", pf->out, "Prepared dataset directory (missing or empty)")->required();
  prep->add_option("--reference", pf->reference,
                   "A YOLO dataset of the target car (e.g. exported from the simulator with its "
                   "rig): its median box height is the target");
  prep->add_option("--target-height", pf->target_height, "Target median box height, px");
  prep->add_option("--scale", pf->scale, "Explicit scale factor");
  prep->add_option("--stretch-x", pf->stretch_x,
                   "Further horizontal factor, to undo an export that squeezed its frames "
                   "(bgracing: 16:9 frames stored as 640x640, --stretch-x 1.78); default 1");
  prep->add_option("--box-scale", pf->box_scale,
                   "Grow every box about its centre by SX (and SY), clipped to the image: gives "
                   "this set the box style of another it is trained beside (bgracing's labels "
                   "are about 19 % taller than the simulator's tight boxes: --box-scale 1 1.19); "
                   "default 1 1")
      ->expected(1, 2);
  prep->add_option("--tile", pf->tile, "Detector input WxH (default 800x320)");
  prep->add_option("--prefix", pf->prefix, "Prefix of the written file names");
  prep->add_flag("--force", pf->force, "Replace an earlier prepared dataset in --out");
  prep->callback([pf] { run_prepare(*pf); });
}

}  // namespace conesight::cli
