#pragma once
// The conesight subcommands. Each adds itself to the app; flags are translated into the
// library's Options structs in small functions, so the library never sees CLI11.

#include <CLI/CLI.hpp>
#include <cstdlib>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>

namespace conesight::cli {

/// A mistake of the user (bad flag value, missing file): printed as one line, exit code 1.
class UserError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A recording's note `key` as `simulate` wrote it (a share such as
/// "traffic_cone_probability") when it is above 0: such a recording is detector data only.
/// Empty when the note is missing or 0.
inline std::optional<std::string> positive_share_note(
    const std::map<std::string, std::string>& notes, const std::string& key) {
  const auto it = notes.find(key);
  if (it == notes.end() || !(std::atof(it->second.c_str()) > 0)) return std::nullopt;
  return it->second;
}

/// `conesight simulate ...`: renders a recording.
void add_simulate_command(CLI::App& app);
/// `conesight dataset export ...`: writes training datasets from a recording.
void add_dataset_command(CLI::App& app);
/// `conesight eval depth ...`: measures the system against ground truth.
void add_eval_command(CLI::App& app);
/// `conesight anchors ...`: YOLO anchors by k-means on a dataset.
void add_anchors_command(CLI::App& app);
/// `conesight train detector ...`: trains the cone detector.
void add_train_command(CLI::App& app);
/// `conesight train keypoints ...` (added to the train command).
void add_train_keypoints_command(CLI::App& train);
/// `conesight eval keypoints ...` (added to the eval command).
void add_eval_keypoints_command(CLI::App& eval);
/// `conesight eval detector ...` (added to the eval command).
void add_eval_detector_command(CLI::App& eval);
/// `conesight export detector ...`: a .pt detector as Darknet .cfg/.weights for OpenCV DNN.
void add_export_command(CLI::App& app);

/// `conesight run ...`: the perception pipeline on a recording, images, video or camera.
void add_run_command(CLI::App& app);
/// `conesight demo`: simulate a lap, run the full pipeline, write a report.
void add_demo_command(CLI::App& app);
/// `conesight bench ...`: per-stage and end-to-end latency of the pipeline.
void add_bench_command(CLI::App& app);

}  // namespace conesight::cli
