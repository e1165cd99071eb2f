// `conesight eval detector`: mAP, PR and IoU by size of a detector on YOLO datasets.

#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <opencv2/imgcodecs.hpp>

#include "commands.h"
#include "conesight/eval/detection_metrics.h"

namespace conesight::cli {
namespace {

struct EvalDetectorFlags {
  std::string model, json, plots, draw;
  int draw_count = 20;
  std::vector<std::string> data;
  double min_height = 0, match_iou = 0.5, ignore_overlapped = 0;
  std::optional<double> threshold, nms, box_fusion, soft_nms, soft_nms_max_iou, near_pass,
      near_pass_min_height;
  std::optional<int> near_pass_min_image_height;
  std::vector<double> input_scale;
  std::string ignore_mask;
  double ignore_mask_covered = 0.5;
};

void run_eval_detector(const EvalDetectorFlags& f) {
  eval::DetectorInputOptions input;
  if (!f.input_scale.empty()) {
    input.scale_x = f.input_scale[0];
    input.scale_y = f.input_scale.size() > 1 ? f.input_scale[1] : f.input_scale[0];
  }
  if (std::string err = input.validate(); !err.empty()) {
    throw UserError("eval detector: --input-scale: " + err);
  }
  input.ignore_mask_options.max_covered_fraction = f.ignore_mask_covered;
  if (!f.ignore_mask.empty()) {
    auto mask = detect::ImageMask::load(f.ignore_mask);
    if (!mask) throw UserError("eval detector: --ignore-mask: " + mask.error().message);
    input.ignore_mask = std::move(mask).value();
  }
  detect::DetectorOptions dopt;
  // The detector keeps nearly everything, so the PR curve and mAP are complete; precision and
  // recall are read at the operating threshold.
  const double operating = f.threshold.value_or(dopt.score_threshold);
  dopt.score_threshold = 0.01;
  if (f.nms) dopt.nms_iou_threshold = *f.nms;
  if (f.box_fusion) dopt.box_fusion_iou = *f.box_fusion;
  if (f.soft_nms) dopt.soft_nms_sigma = *f.soft_nms;
  if (f.soft_nms_max_iou) dopt.soft_nms_max_iou = *f.soft_nms_max_iou;
  if (f.near_pass) dopt.near_pass_scale = *f.near_pass;
  if (f.near_pass_min_height) dopt.near_pass_min_height_px = *f.near_pass_min_height;
  if (f.near_pass_min_image_height) {
    dopt.near_pass_min_image_height_px = *f.near_pass_min_image_height;
  }
  detect::Detector det = detect::Detector::load(f.model, dopt);
  std::vector<io::YoloDataset> sets;
  for (const auto& d : f.data) sets.push_back(io::open_yolo_dataset(d));
  eval::DetectionMetricsOptions mo;
  mo.min_height_px = f.min_height;
  mo.iou_threshold = f.match_iou;
  mo.ignore_overlapped_iou = f.ignore_overlapped;
  mo.score_threshold = operating;
  int drawn = 0;
  if (!f.draw.empty()) std::filesystem::create_directories(f.draw);
  const auto r = eval::evaluate_detector(
      det, sets, mo,
      [](const std::string& line) { std::cerr << "eval detector: " << line << "\n"; },
      [&](const io::YoloSample& s, const std::vector<detect::Detection>& dets) {
        if (f.draw.empty() || drawn >= f.draw_count) return;
        const std::string name = std::to_string(drawn++) + "_" +
                                 std::filesystem::path(s.image_path).stem().string() + ".png";
        cv::imwrite((std::filesystem::path(f.draw) / name).string(),
                    eval::draw_detections(s.image, s.boxes, dets, operating));
      },
      input);
  const auto& m = r.metrics;
  std::cerr << std::fixed << std::setprecision(3) << "eval detector: " << r.images << " images ("
            << r.skipped << " skipped), " << det.backend() << " backend, "
            << r.seconds * 1000 / std::max(1, r.images) << " ms per image\n"
            << "  mAP@" << std::defaultfloat << f.match_iou << std::fixed << " " << m.map50
            << "   at score " << operating << ": precision " << m.precision << ", recall "
            << m.recall << "\n";
  {
    const auto& fp = m.false_positives;
    std::cerr << "  false positives at score " << operating << ": " << fp.background
              << " on nothing labelled, " << fp.poorly_placed << " poorly placed on a cone, "
              << fp.wrong_class << " in the wrong colour, " << fp.duplicate << " duplicates\n";
  }
  if (input.ignore_mask) {
    std::cerr << "  ignore mask " << f.ignore_mask << " (" << std::setprecision(1)
              << 100 * input.ignore_mask->masked_fraction() << std::setprecision(3)
              << " % of the image): " << r.masked_truth << " truth boxes and "
              << r.masked_detections << " detections (any score) left out\n";
  }
  if (f.ignore_overlapped > 0) {
    std::cerr << "  " << m.ignored_overlapped
              << " boxes overlapped by a nearer cone at IoU >= " << std::defaultfloat
              << f.ignore_overlapped << std::fixed << " ignored\n";
  }
  for (int c = 0; c < core::kNumConeClasses; ++c) {
    if (m.truth_count[c] == 0) continue;
    std::cerr << "  " << std::setw(14) << std::left
              << core::cone_class_name(static_cast<core::ConeClass>(c)) << std::right << " AP "
              << m.ap[c] << " (" << m.truth_count[c] << " boxes; at the operating score "
              << m.missed[c] << " missed";
    for (int d = 0; d < core::kNumConeClasses; ++d) {
      if (m.confused[c][d] > 0) {
        std::cerr << ", " << m.confused[c][d] << " found as "
                  << core::cone_class_name(static_cast<core::ConeClass>(d));
      }
    }
    std::cerr << ")\n";
  }
  for (const auto& b : m.median_iou_by_height) {
    if (b.truth == 0 && b.false_positives == 0) continue;
    std::cerr << "  height " << std::setw(4) << static_cast<int>(b.lo_px) << "-" << std::setw(4)
              << (b.hi_px > 1e6 ? std::string("inf") : std::to_string(static_cast<int>(b.hi_px)))
              << " px: found " << b.n << " of " << b.truth << ", median IoU " << b.median_iou
              << "; detection - truth: centre " << std::showpos << std::setprecision(2)
              << b.median_dx_px << ", " << b.median_dy_px << " px, size " << b.median_dw_px << " x "
              << b.median_dh_px << " px" << std::noshowpos << std::setprecision(3)
              << "; false positives " << b.false_positives << " (" << b.false_positives_background
              << " on nothing labelled)\n";
  }
  std::cerr << std::defaultfloat;
  nlohmann::json j = eval::to_json(m);
  j["model"] = f.model;
  j["backend"] = det.backend();
  j["min_height_px"] = f.min_height;
  j["match_iou"] = f.match_iou;
  j["ignore_overlapped_iou"] = f.ignore_overlapped;
  j["ignored_overlapped"] = m.ignored_overlapped;
  j["score_threshold"] = operating;
  j["nms_iou_threshold"] = dopt.nms_iou_threshold;
  j["box_fusion_iou"] = dopt.box_fusion_iou;
  j["soft_nms_sigma"] = dopt.soft_nms_sigma;
  j["soft_nms_max_iou"] = dopt.soft_nms_max_iou;
  j["input_scale"] = {input.scale_x, input.scale_y};
  j["near_pass_scale"] = dopt.near_pass_scale;
  j["near_pass_min_height_px"] = dopt.near_pass_min_height_px;
  j["near_pass_min_image_height_px"] = dopt.near_pass_min_image_height_px;
  if (input.ignore_mask) {
    j["ignore_mask"] = f.ignore_mask;
    j["ignore_mask_max_covered"] = f.ignore_mask_covered;
    j["masked_truth"] = r.masked_truth;
    j["masked_detections"] = r.masked_detections;
  }
  j["images"] = r.images;
  j["skipped_images"] = r.skipped;
  j["data"] = f.data;
  {
    std::ofstream out(f.json);
    out << j.dump(2) << "\n";
    if (!out) throw UserError("eval detector: cannot write " + f.json);
  }
  std::cerr << "eval detector: wrote " << f.json << "\n";
  if (!f.plots.empty()) {
    std::filesystem::create_directories(f.plots);
    const std::string title = std::filesystem::path(f.model).filename().string();
    for (const auto& [name, plot] :
         {std::pair{std::string("pr_curve.png"), eval::pr_curve_plot(m, title)},
          std::pair{std::string("iou_by_height.png"), eval::iou_by_height_plot(m, title)}}) {
      const std::string path = (std::filesystem::path(f.plots) / name).string();
      if (std::string err = eval::write_plot(plot, path); !err.empty()) {
        throw UserError("eval detector: " + err);
      }
      std::cerr << "eval detector: wrote " << path << "\n";
    }
  }
}

}  // namespace

void add_eval_detector_command(CLI::App& ev) {
  auto f = std::make_shared<EvalDetectorFlags>();
  CLI::App* c = ev.add_subcommand(
      "detector",
      "mAP@0.5 (all-point), per-class AP, precision/recall at the operating threshold and "
      "median IoU by box height of a detector on YOLO datasets.");
  c->add_option("--model", f->model, "Detector: .pt, Darknet .cfg (+ .weights) or .onnx")
      ->required()
      ->check(CLI::ExistingFile);
  c->add_option("--data", f->data, "YOLO dataset(s) (repeat the flag)")
      ->required()
      ->check(CLI::ExistingDirectory);
  c->add_option("--min-height", f->min_height,
                "Ignore boxes lower than this on both sides, px (real labels miss far cones)");
  c->add_option("--match-iou", f->match_iou,
                "IoU at which a detection matches a truth box (default 0.5; \"map50\" in the "
                "JSON is the mAP at this IoU): a lower one shows how much of the loss is box "
                "placement")
      ->check(CLI::Range(0.05, 0.95));
  c->add_option("--ignore-overlapped", f->ignore_overlapped,
                "Ignore truth boxes that a nearer cone's box overlaps by at least this IoU, as "
                "boxes below --min-height are (0 = count all). The NMS (--nms, 0.3) drops such "
                "cones by design; at its value the metric scores what the detector should find")
      ->check(CLI::Range(0.0, 1.0));
  c->add_option("--input-scale", f->input_scale,
                "Resize each image by SX (and SY) before the detector; detections are mapped "
                "back and scored against the labels as stored. For a set exported stretched, "
                "e.g. bgracing's 16:9 frames squeezed to 640x640: --input-scale 1.78 1")
      ->expected(1, 2);
  c->add_option("--ignore-mask", f->ignore_mask,
                "PNG in the images' pixels (any resolution of their aspect ratio), white where "
                "no cone can be (the car's body, a burnt-in overlay): detections and truth "
                "boxes it covers are left out on both sides, as with --min-height");
  c->add_option("--ignore-mask-covered", f->ignore_mask_covered,
                "Share of a box's area the mask must cover for the box to be left out "
                "(default 0.5)")
      ->check(CLI::Range(0.01, 1.0));
  c->add_option("--threshold", f->threshold,
                "Operating score threshold (default 0.5, detect.score_threshold)");
  c->add_option("--nms", f->nms, "NMS IoU threshold (default 0.3)");
  c->add_option("--box-fusion", f->box_fusion,
                "Weighted NMS: each kept box is the score-weighted mean of the boxes it "
                "suppresses at this IoU or more (default 0.4; 0 = plain NMS)");
  c->add_option("--soft-nms", f->soft_nms,
                "Soft NMS: a box a kept one overlaps by --nms up to --soft-nms-max-iou stays "
                "with its score times exp(-IoU^2 / SIGMA) (default 0.1, which keeps such boxes "
                "below the operating score; 0 = hard NMS)");
  c->add_option("--soft-nms-max-iou", f->soft_nms_max_iou,
                "Soft NMS: boxes overlapping a kept one by this IoU or more go as duplicates "
                "(default 0.7)");
  c->add_option("--near-pass", f->near_pass,
                "Near pass: also run each image at least --near-pass-min-image-height rows "
                "tall shrunk by this factor and keep that pass's boxes of at least "
                "--near-pass-min-height px, for near cones larger than any in training "
                "(default 0.5; 0 = never)");
  c->add_option("--near-pass-min-height", f->near_pass_min_height,
                "Lowest box the near pass keeps, px in the image as the detector sees it "
                "(default 48)");
  c->add_option("--near-pass-min-image-height", f->near_pass_min_image_height,
                "Images the near pass runs on: at least this many rows as the detector sees "
                "them (default 480, 1.5x the 320-row training frames; 0 = all)");
  c->add_option("--json", f->json, "Write the metrics here")->required();
  c->add_option("--draw", f->draw,
                "Write the first images with truth (white) and detections (class colour) here");
  c->add_option("--draw-count", f->draw_count, "How many images --draw writes (20)");
  c->add_option("--plots", f->plots, "Write pr_curve.png and iou_by_height.png here");
  c->callback([f] { run_eval_detector(*f); });
}

}  // namespace conesight::cli
