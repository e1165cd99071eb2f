// `conesight run`: the perception pipeline on a recording, a folder of images, a video file
// or a live camera; landmarks out as JSON Lines (docs/pipeline.md).

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <optional>

#include "commands.h"
#include "conesight/io/files.h"
#include "conesight/pipeline/config.h"
#include "conesight/pipeline/evaluate.h"
#include "conesight/pipeline/output.h"
#include "conesight/pipeline/pipeline.h"
#include "conesight/pipeline/report.h"
#include "conesight/pipeline/runner.h"
#include "conesight/pipeline/source.h"

namespace conesight::cli {
namespace {

namespace fs = std::filesystem;

struct RunFlags {
  std::string recording, images, video;
  std::optional<int> camera;
  std::string rig;
  std::string config;
  std::string out;
  bool print_config = false;
  bool force = false;
  bool follow = false;
  bool csv = false;
  int annotate_every = -1;
  int max_frames = 0;
  bool quiet = false;
};

std::unique_ptr<pipeline::FrameSource> open_source(const RunFlags& f) {
  const int given =
      !f.recording.empty() + !f.images.empty() + !f.video.empty() + f.camera.has_value();
  if (given != 1)
    throw UserError(
        "run: give exactly one source: --recording DIR, --images DIR, --video FILE "
        "or --camera N");
  if (!f.recording.empty()) {
    pipeline::RecordingSourceOptions o;
    o.follow = f.follow;
    return pipeline::open_recording(f.recording, o);
  }
  pipeline::CaptureSourceOptions o;
  if (!f.rig.empty()) o.rig = core::load_rig(f.rig);
  if (!f.images.empty()) return pipeline::open_image_folder(f.images, o);
  if (!f.video.empty()) return pipeline::open_video(f.video, o);
  return pipeline::open_camera(*f.camera, o);
}

void run_run(const RunFlags& f) {
  pipeline::PipelineOptions options =
      f.config.empty() ? pipeline::PipelineOptions{} : pipeline::load_pipeline_config(f.config);
  if (f.csv) options.output.csv = true;
  if (f.annotate_every >= 0) options.output.annotate_every = f.annotate_every;
  if (std::string why = options.validate(); !why.empty()) throw UserError("run: " + why);
  if (f.print_config) {
    std::cout << pipeline::pipeline_config_to_yaml(options);
    return;
  }
  if (f.out.empty()) throw UserError("run: --out DIR is required");
  auto source = open_source(f);
  for (const auto& w : source->warnings()) std::cerr << "run: warning: " << w << "\n";
  io::prepare_output_directory(f.out, f.force, pipeline::kLandmarksFile);
  pipeline::Pipeline pipe(source->rig(), options);
  if (!f.quiet) {
    std::cerr << "run: " << source->describe() << "\n";
    for (const auto& n : pipe.notes()) std::cerr << "run: " << n << "\n";
  }
  {
    std::ofstream cfg(fs::path(f.out) / "config.yaml");
    cfg << pipeline::pipeline_config_to_yaml(options);
  }
  pipeline::RunReporter outputs(f.out, source->rig(), options, f.quiet ? nullptr : &std::cerr,
                                "run");
  pipeline::LandmarkWriter writer(f.out, options.output.csv, options.output.fsync);
  const pipeline::RunCounters counters =
      pipeline::run_source(*source, pipe, &writer, outputs.callback(), f.max_frames);
  const nlohmann::json summary = outputs.finish(counters, pipe, {{"source", source->describe()}});
  if (!f.quiet) std::cerr << "run: wrote " << (fs::path(f.out) / "summary.json").string() << "\n";
  (void)summary;
}

}  // namespace

void add_run_command(CLI::App& app) {
  auto flags = std::make_shared<RunFlags>();
  CLI::App* cmd = app.add_subcommand(
      "run",
      "Runs the perception pipeline (mono and stereo in parallel) on a recording, an image "
      "folder, a video or a camera and writes landmarks.jsonl (docs/pipeline.md).");
  cmd->add_option("--recording", flags->recording,
                  "recording directory (docs/recording-format.md)");
  cmd->add_option("--images", flags->images,
                  "folder of mono images with stamps.txt (<file> <stamp ns> per line)");
  cmd->add_option("--video", flags->video, "video file (mono camera)");
  cmd->add_option("--camera", flags->camera, "live camera, OpenCV device index (mono camera)");
  cmd->add_option("--rig", flags->rig,
                  "rig YAML for --images/--video/--camera (default: the paper's rig)");
  cmd->add_option("--config", flags->config, "pipeline YAML (configs/pipeline/default.yaml)");
  cmd->add_flag("--print-config", flags->print_config,
                "print the resolved configuration (defaults + --config) and exit");
  cmd->add_option("--out", flags->out, "output directory (landmarks.jsonl, summary.json, ...)");
  cmd->add_flag("--force", flags->force, "replace an earlier run's output directory");
  cmd->add_flag("--follow", flags->follow, "keep reading a recording that is still being written");
  cmd->add_flag("--csv", flags->csv, "also write landmarks.csv");
  cmd->add_option("--annotate", flags->annotate_every,
                  "write an annotated image every N frames into OUT/annotated/ (0 = none)");
  cmd->add_option("--max-frames", flags->max_frames, "stop after N frames (0 = all)");
  cmd->add_flag("-q,--quiet", flags->quiet, "no progress output");
  cmd->callback([flags] { run_run(*flags); });
}

}  // namespace conesight::cli
