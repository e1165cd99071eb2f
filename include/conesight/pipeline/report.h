#pragma once
/// @file
/// What `conesight run` and `demo` write besides landmarks.jsonl: progress, annotated images,
/// summary.json (latency, time treatment, counters and, when the frames carry ground truth,
/// recall, false positives and error by distance), PNG plots and report.html.

#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>

#include "conesight/pipeline/evaluate.h"
#include "conesight/pipeline/runner.h"

namespace conesight::pipeline {

/// Collects a run frame by frame and writes its report at the end. Not thread-safe.
class RunReporter {
 public:
  /// `out_dir` must exist. `log` receives progress and the summary (null: quiet); `tag`
  /// prefixes its lines ("run", "demo"). Throws std::invalid_argument for invalid evaluation
  /// options.
  RunReporter(const std::filesystem::path& out_dir, const core::Rig& rig,
              const PipelineOptions& options, std::ostream* log, std::string tag,
              const EvaluationOptions& evaluation = {});
  /// Writes nothing: a run that never reaches finish() leaves no summary.json.
  ~RunReporter();

  /// The per-frame callback for run_source (evaluation, annotated images, progress).
  FrameCallback callback();

  /// Writes summary.json (with `extra` merged in at the top level) and, when there was ground
  /// truth, the plots and report.html; prints a short summary. Returns the summary. Throws
  /// std::runtime_error naming a file that cannot be written.
  nlohmann::json finish(const RunCounters& counters, const Pipeline& pipeline,
                        const nlohmann::json& extra = nlohmann::json::object());

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace conesight::pipeline
