// `conesight eval keypoints`: point errors, PCK and the constant baseline of a keypoint model
// on labelled crops.

#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "conesight/eval/keypoint_metrics.h"

namespace conesight::cli {
namespace {

struct EvalKeypointFlags {
  std::string model, json, plots, baseline_from;
  std::vector<std::string> data;
  int samples = 24;
  keypoints::KeypointOptions options;
};

/// Mean layout of a dataset's points, fractions of the crop (the baseline without a model's).
eval::KeypointArray layout_of(const std::string& path) {
  const io::KeypointDataset ds = io::open_keypoint_dataset(path);
  eval::KeypointArray sum{};
  for (auto& p : sum) p = {0, 0};
  int n = 0;
  for (std::size_t i = 0; i < ds.entries.size(); ++i) {
    auto s = io::load_keypoint_sample(ds, i);
    if (!s) continue;
    for (int k = 0; k < core::kNumKeypoints; ++k) {
      sum[k] += core::Vec2{(s->entry.points[k].x() + 0.5) / s->image.cols,
                           (s->entry.points[k].y() + 0.5) / s->image.rows};
    }
    ++n;
  }
  if (n == 0) throw UserError("eval keypoints: --baseline-from " + path + ": no readable crops");
  for (auto& p : sum) p /= n;
  return sum;
}

void run_eval_keypoints(const EvalKeypointFlags& f) {
  const keypoints::KeypointDetector det = keypoints::KeypointDetector::load(f.model, f.options);
  std::vector<io::KeypointDataset> sets;
  for (const auto& d : f.data) sets.push_back(io::open_keypoint_dataset(d));
  std::optional<eval::KeypointArray> layout =
      f.baseline_from.empty() ? det.mean_layout() : std::optional(layout_of(f.baseline_from));
  if (!layout) {
    std::cerr << "eval keypoints: the model stores no training layout and --baseline-from is "
                 "not given: no baseline\n";
  }
  std::vector<cv::Mat> drawn;
  const auto r = eval::evaluate_keypoints(
      det, sets, layout,
      [](const std::string& line) { std::cerr << "eval keypoints: " << line << "\n"; },
      [&](const cv::Mat& crop, const eval::KeypointArray& truth, const eval::KeypointArray& pred) {
        if (!f.plots.empty() && static_cast<int>(drawn.size()) < f.samples) {
          drawn.push_back(eval::draw_keypoints(crop, truth, pred, 160));
        }
      });
  const auto& m = r.metrics;
  std::cerr << std::fixed << std::setprecision(4) << "eval keypoints: " << m.n_crops << " crops ("
            << r.skipped << " skipped), " << r.seconds * 1000 / std::max(1, m.n_crops)
            << " ms per crop\n"
            << "  mean error " << m.mean_error_norm << " of the crop height (" << m.mean_error_px
            << " px), median " << m.median_error_norm << ", PCK@5% " << m.pck05 << "\n";
  if (m.baseline_mean_error_norm >= 0) {
    std::cerr << "  constant baseline: mean error " << m.baseline_mean_error_norm << ", PCK@5% "
              << m.baseline_pck05 << "\n";
  }
  if (r.upright.n_crops != m.n_crops) {
    std::cerr << "  upright cones only (" << r.upright.n_crops << " crops; "
              << m.n_crops - r.upright.n_crops << " knocked-over ordered along their axis): mean "
              << r.upright.mean_error_norm << ", PCK@5% " << r.upright.pck05 << "\n";
  }
  for (int k = 0; k < core::kNumKeypoints; ++k) {
    std::cerr << "  " << std::setw(10) << std::left << core::keypoint_name(k) << std::right << " "
              << m.per_keypoint_mean_error_norm[k] << "\n";
  }
  std::cerr << std::defaultfloat;
  nlohmann::json j = eval::to_json(m);
  j["model"] = f.model;
  j["data"] = f.data;
  j["skipped_crops"] = r.skipped;
  j["upright_only"] = eval::to_json(r.upright);
  j["baseline_source"] = !f.baseline_from.empty() ? f.baseline_from
                         : layout                 ? std::string("model training layout")
                                                  : std::string("none");
  {
    std::ofstream out(f.json);
    out << j.dump(2) << "\n";
    if (!out) throw UserError("eval keypoints: cannot write " + f.json);
  }
  std::cerr << "eval keypoints: wrote " << f.json << "\n";
  if (f.plots.empty()) return;
  std::filesystem::create_directories(f.plots);
  const std::string title = std::filesystem::path(f.model).filename().string();
  const std::string plot = (std::filesystem::path(f.plots) / "error_per_keypoint.png").string();
  if (std::string err = eval::write_plot(eval::keypoint_error_plot(m, title), plot); !err.empty()) {
    throw UserError("eval keypoints: " + err);
  }
  std::cerr << "eval keypoints: wrote " << plot << "\n";
  if (drawn.empty()) return;
  // A contact sheet of the first crops: 8 per row, each 160 px high.
  const int per_row = 8, cell_w = 170, cell_h = 170;
  const int rows = (static_cast<int>(drawn.size()) + per_row - 1) / per_row;
  cv::Mat sheet(rows * cell_h, per_row * cell_w, CV_8UC3, cv::Scalar(40, 40, 40));
  for (std::size_t i = 0; i < drawn.size(); ++i) {
    const cv::Mat& d = drawn[i];
    const int w = std::min(d.cols, cell_w - 10);
    d(cv::Rect(0, 0, w, d.rows))
        .copyTo(sheet(cv::Rect(static_cast<int>(i % per_row) * cell_w + 5,
                               static_cast<int>(i / per_row) * cell_h + 5, w, d.rows)));
  }
  const std::string samples = (std::filesystem::path(f.plots) / "samples.png").string();
  if (!cv::imwrite(samples, sheet)) throw UserError("eval keypoints: cannot write " + samples);
  std::cerr << "eval keypoints: wrote " << samples << "\n";
}

}  // namespace

void add_eval_keypoints_command(CLI::App& ev) {
  auto f = std::make_shared<EvalKeypointFlags>();
  CLI::App* c = ev.add_subcommand(
      "keypoints",
      "Mean / median keypoint error (crop pixels and fractions of the crop height), per "
      "keypoint, PCK@5% and a constant baseline (the training crops' mean layout in every crop) "
      "of a keypoint model on labelled crops (RektNet CSV or Label Studio ann.json).");
  c->add_option("--model", f->model, "Keypoint model (.pt)")->required()->check(CLI::ExistingFile);
  c->add_option("--data", f->data, "Crop dataset(s): directory or file (repeat the flag)")
      ->required()
      ->check(CLI::ExistingPath);
  c->add_option("--json", f->json, "Write the metrics here")->required();
  c->add_option("--plots", f->plots, "Write error_per_keypoint.png and samples.png here");
  c->add_option("--samples", f->samples, "Crops on samples.png (24)");
  c->add_option("--baseline-from", f->baseline_from,
                "Take the baseline layout from this dataset instead of the model's training "
                "crops");
  c->add_flag("!--no-turn", f->options.turn_wide_crops,
              "Do not also run wide crops turned (they may hold lying cones)");
  c->add_option("--turn-step", f->options.turn_step_deg,
                "Wide crops also run turned by +-this, +-twice this, ... short of 180 degrees "
                "(30)")
      ->check(CLI::Range(5.0, 90.0));
  c->add_option("--turn-min-gain", f->options.turn_min_gain,
                "A turned version wins only when its heatmaps are this much sharper (0.15)")
      ->check(CLI::Range(0.0, 0.99));
  c->callback([f] { run_eval_keypoints(*f); });
}

}  // namespace conesight::cli
