// `conesight demo`: simulates a lap of a default track with the default rig (fixed seed), runs
// the full pipeline with the shipped models on it as the frames come, and writes a report
// (report.html with its plots, summary.json, landmarks.jsonl).

#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <optional>

#include "commands.h"
#include "conesight/io/files.h"
#include "conesight/io/recording.h"
#include "conesight/pipeline/config.h"
#include "conesight/pipeline/output.h"
#include "conesight/pipeline/pipeline.h"
#include "conesight/pipeline/report.h"
#include "conesight/pipeline/runner.h"
#include "conesight/sim/simulator.h"
#include "conesight/sim/trajectory.h"

namespace conesight::cli {
namespace {

namespace fs = std::filesystem;

struct DemoFlags {
  std::string out = "demo_out/pipeline";
  std::string config;
  std::uint64_t seed = 1;
  int frames = 0;
  bool force = true;
  int annotate_every = 25;
  bool quiet = false;
};

/// Frames rendered by the simulator as the pipeline asks for them (no recording on disk).
class SimulatorSource final : public pipeline::FrameSource {
 public:
  SimulatorSource(const sim::Simulator& sim, int frames) : sim_(sim), frames_(frames) {}
  pipeline::SourceEvent next() override {
    pipeline::SourceEvent e;
    if (next_ >= frames_) {
      e.status = pipeline::SourceStatus::kEnd;
      e.message = "end of the simulated lap after " + std::to_string(frames_) + " frames";
      return e;
    }
    e.frame = io::frame_record_from_sim(sim_.frame(next_++), sim_.rig());
    e.status = pipeline::SourceStatus::kFrame;
    return e;  // load_ms stays 0: rendering is not part of the pipeline's latency
  }
  const core::Rig& rig() const override { return sim_.rig(); }
  std::string describe() const override {
    return "simulated " + sim_.track().name + ", " + std::to_string(frames_) + " frames";
  }

 private:
  const sim::Simulator& sim_;
  int frames_;
  int next_ = 0;
};

void run_demo(const DemoFlags& f) {
  pipeline::PipelineOptions options =
      f.config.empty() ? pipeline::PipelineOptions{} : pipeline::load_pipeline_config(f.config);
  options.output.annotate_every = f.annotate_every;
  if (std::string why = options.validate(); !why.empty()) throw UserError("demo: " + why);

  sim::SimulatorOptions so;
  so.track.kind = sim::TrackKind::kAutocross;
  so.seed = f.seed;
  so.render_depth = false;
  so.frames = 1;
  int frames = f.frames;
  if (frames <= 0) {
    // One lap: the simulator's own track and drive for this seed.
    const sim::Simulator probe(core::default_rig(), so);
    const sim::Trajectory lap(probe.track(), so.drive);
    frames = static_cast<int>(std::ceil(lap.lap_time_s() * probe.rig().trigger_rate_hz));
  }
  so.frames = frames;
  const sim::Simulator simulator(core::default_rig(), so);

  io::prepare_output_directory(f.out, f.force, pipeline::kLandmarksFile);
  SimulatorSource source(simulator, frames);
  pipeline::Pipeline pipe(simulator.rig(), options);
  std::ostream* log = f.quiet ? nullptr : &std::cerr;
  if (log) {
    *log << "demo: " << source.describe() << " (seed " << f.seed << ", default rig)\n";
    for (const auto& n : pipe.notes()) *log << "demo: " << n << "\n";
  }
  pipeline::RunReporter reporter(f.out, simulator.rig(), options, log, "demo");
  pipeline::LandmarkWriter writer(f.out, options.output.csv, options.output.fsync);
  const pipeline::RunCounters counters =
      pipeline::run_source(source, pipe, &writer, reporter.callback());
  const nlohmann::json summary = reporter.finish(
      counters, pipe,
      {{"source", source.describe()}, {"seed", f.seed}, {"track", simulator.track().name}});
  // The short summary on stdout.
  std::cout << "conesight demo: " << counters.processed << " frames of " << simulator.track().name
            << "\n  latency p50 " << summary["latency_ms"]["p50"].get<double>() << " ms, p99 "
            << summary["latency_ms"]["p99"].get<double>()
            << " ms (pipelines:" << (pipe.mono_enabled() ? " mono" : "")
            << (pipe.stereo_enabled() ? " stereo" : "") << ")\n";
  if (summary.contains("recall"))
    std::cout << "  recall " << summary["recall"].get<double>() << " (cones within "
              << summary["recall_max_distance_m"].get<double>() << " m), false positives/frame "
              << summary["false_positives_per_frame"].get<double>() << "\n";
  std::cout << "  report: " << (fs::path(f.out) / "report.html").string() << "\n";
}

}  // namespace

void add_demo_command(CLI::App& app) {
  auto flags = std::make_shared<DemoFlags>();
  CLI::App* cmd = app.add_subcommand(
      "demo",
      "Simulates a lap of a default autocross track with the default rig (fixed seed), runs "
      "the full pipeline with the shipped models and writes a report (report.html, "
      "summary.json, plots, landmarks.jsonl).");
  cmd->add_option("--out", flags->out, "output directory (replaced if it holds an earlier run)")
      ->capture_default_str();
  cmd->add_option("--config", flags->config, "pipeline YAML (default: built-in defaults)");
  cmd->add_option("--seed", flags->seed, "simulation seed")->capture_default_str();
  cmd->add_option("--frames", flags->frames, "frames to simulate (0 = one lap)")
      ->capture_default_str();
  cmd->add_option("--annotate", flags->annotate_every, "annotated image every N frames (0 = none)")
      ->capture_default_str();
  cmd->add_flag("-q,--quiet", flags->quiet, "no progress output");
  cmd->callback([flags] { run_demo(*flags); });
}

}  // namespace conesight::cli
