// `conesight simulate`: drives the synthetic car around a track and writes a recording.

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <future>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>

#include "commands.h"
#include "conesight/core/rig.h"
#include "conesight/io/files.h"
#include "conesight/io/preview.h"
#include "conesight/io/recording.h"
#include "conesight/sim/simulator.h"

namespace conesight::cli {
namespace {

namespace fs = std::filesystem;

struct SimulateFlags {
  std::string track = "autocross";
  std::uint64_t seed = 0;
  int frames = 100;
  std::string out;
  std::string rig;
  std::string preview;
  int preview_frames = 6;
  std::optional<double> speed;
  std::optional<double> start_speed;
  std::optional<double> knocked_probability;
  double traffic_cone_probability = 0.0;
  double cone_variety_probability = 0.0;
  bool force = false;
  bool quiet = false;
  int png_compression = -1;
  bool no_depth = false;
};

/// --track: a layout name, or a cone map CSV.
sim::TrackOptions track_options(const std::string& value) {
  sim::TrackOptions t;
  for (const char* name : {"autocross", "acceleration", "skidpad"}) {
    if (value == name) {
      t.kind = sim::parse_track_kind(value);
      return t;
    }
  }
  const bool looks_like_file = value.size() > 4 && value.substr(value.size() - 4) == ".csv";
  std::error_code ec;
  if (looks_like_file || fs::exists(value, ec)) {
    if (!fs::is_regular_file(value, ec)) {
      throw UserError(value + ": --track: no such cone map file");
    }
    t.kind = sim::TrackKind::kFile;
    t.file = value;
    return t;
  }
  throw UserError("--track: unknown track '" + value +
                  "' (autocross, acceleration, skidpad or a cone map FILE.csv)");
}

/// Flags to simulator options.
sim::SimulatorOptions simulator_options(const SimulateFlags& f) {
  sim::SimulatorOptions o;
  o.track = track_options(f.track);
  o.seed = f.seed;
  o.frames = f.frames;
  if (f.speed) o.drive.max_speed = *f.speed;
  if (f.start_speed) {
    if (*f.start_speed > o.drive.max_speed) {
      std::ostringstream why;
      why << "--start-speed " << *f.start_speed << " m/s is above the car's top speed of "
          << o.drive.max_speed << " m/s (--speed)";
      throw UserError(why.str());
    }
    o.drive.start_speed = *f.start_speed;
  }
  if (f.knocked_probability) {
    // Leaning cones keep their share; knocked-over ones take theirs from the upright ones.
    o.world.knocked_probability = *f.knocked_probability;
    o.world.lean_probability =
        std::min(o.world.lean_probability, 1.0 - o.world.knocked_probability);
  }
  o.world.traffic_cone_probability = f.traffic_cone_probability;
  o.world.cone_variety_probability = f.cone_variety_probability;
  o.render_depth = !f.no_depth;
  if (std::string e = o.validate(); !e.empty()) throw UserError("simulate: " + e);
  return o;
}

/// Flags to writer options.
io::WriterOptions writer_options(const SimulateFlags& f) {
  io::WriterOptions w;
  w.png_compression = f.png_compression;
  w.write_depth = !f.no_depth;
  if (std::string e = w.validate(); !e.empty()) throw UserError("simulate: " + e);
  return w;
}

std::string format_duration(double s) {
  char buf[32];
  if (!std::isfinite(s) || s < 0) return "?";
  if (s < 60) {
    std::snprintf(buf, sizeof(buf), "%.0f s", s);
  } else {
    std::snprintf(buf, sizeof(buf), "%d min %02d s", static_cast<int>(s) / 60,
                  static_cast<int>(s) % 60);
  }
  return buf;
}

/// Progress on stderr: rewritten in place on a terminal, one line every ~2 s otherwise.
class Progress {
 public:
  Progress(int total, bool quiet)
      : total_(total),
        quiet_(quiet),
        tty_(::isatty(STDERR_FILENO) != 0),
        start_(std::chrono::steady_clock::now()),
        last_(start_) {}

  void update(int done) {
    if (quiet_) return;
    const auto now = std::chrono::steady_clock::now();
    const double since_last = std::chrono::duration<double>(now - last_).count();
    if (done < total_ && since_last < (tty_ ? 0.2 : 2.0)) return;
    last_ = now;
    const double elapsed = seconds();
    const double rate = elapsed > 0 ? done / elapsed : 0.0;
    const double eta = rate > 0 ? (total_ - done) / rate : NAN;
    char buf[160];
    std::snprintf(buf, sizeof(buf), "simulate: %d/%d frames  %.2f frames/s  ETA %s", done, total_,
                  rate, format_duration(eta).c_str());
    std::cerr << (tty_ ? "\r" : "") << buf << (tty_ ? "\033[K" : "\n") << std::flush;
  }
  void finish() {
    if (!quiet_ && tty_) std::cerr << "\n";
  }
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  int total_;
  bool quiet_;
  bool tty_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_;
};

void run_simulate(const SimulateFlags& flags) {
  const sim::SimulatorOptions options = simulator_options(flags);
  const io::WriterOptions wopts = writer_options(flags);
  if (!flags.preview.empty()) {
    // Create the preview's directory up front, so that a bad path fails before the work.
    const fs::path p(flags.preview);
    std::error_code ec;
    if (p.has_parent_path()) fs::create_directories(p.parent_path(), ec);
    if (ec || (p.has_parent_path() && !fs::is_directory(p.parent_path(), ec))) {
      throw UserError(flags.preview + ": --preview: cannot create directory " +
                      p.parent_path().string());
    }
  }
  const core::Rig rig = flags.rig.empty() ? core::default_rig() : core::load_rig(flags.rig);
  io::prepare_output_directory(flags.out, flags.force, io::kMetadataFile);

  sim::Simulator simulator(rig, options);
  io::RecordingMetadata meta;
  meta.source = "conesight simulate";
  meta.seed = flags.seed;
  meta.track = simulator.track().name.empty() ? flags.track : simulator.track().name;
  meta.frames_planned = flags.frames;
  meta.notes["max_speed_m_s"] = std::to_string(options.drive.max_speed);
  meta.notes["start_speed_m_s"] = std::to_string(options.drive.start_speed);
  meta.notes["knocked_probability"] = std::to_string(options.world.knocked_probability);
  // Shares that make a recording detector data only (read by positive_share_note).
  auto note_share = [&meta](const std::string& key, double share) {
    if (share <= 0) return;
    std::ostringstream text;
    text << share;
    meta.notes[key] = text.str();
  };
  note_share("traffic_cone_probability", options.world.traffic_cone_probability);
  note_share("cone_variety_probability", options.world.cone_variety_probability);
  meta.notes["track_kind"] = sim::track_kind_name(options.track.kind);
  io::RecordingWriter writer(flags.out, simulator.rig(), meta, wopts);
  writer.write_track(io::track_map_from_sim(simulator.track(), &simulator.scene()));

  Progress progress(flags.frames, flags.quiet);
  // Render frame i + 1 while frame i is encoded and written (two cores at work).
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  };
  double render_s = 0, write_s = 0, wait_s = 0;
  std::future<void> pending;
  for (int i = 0; i < flags.frames; ++i) {
    const auto t0 = Clock::now();
    auto frame = std::make_shared<sim::SimFrame>(simulator.frame(i));
    render_s += since(t0);
    const auto t1 = Clock::now();
    if (pending.valid()) pending.get();  // rethrows a write error
    wait_s += since(t1);
    progress.update(i);
    pending = std::async(std::launch::async, [&writer, &write_s, &since, frame] {
      const auto t = Clock::now();
      writer.write(*frame);
      write_s += since(t);  // only this task touches write_s until get()
    });
  }
  const auto t2 = Clock::now();
  if (pending.valid()) pending.get();
  wait_s += since(t2);
  progress.update(flags.frames);
  progress.finish();
  writer.close();
  const double secs = progress.seconds();

  if (!flags.preview.empty()) {
    io::RecordingReader reader(flags.out);
    io::PreviewOptions popts;
    popts.frames = flags.preview_frames;
    if (std::string e = popts.validate(); !e.empty()) throw UserError("--preview-frames: " + e);
    io::write_contact_sheet(reader, flags.preview, popts);
  }
  if (!flags.quiet) {
    char buf[200];
    std::snprintf(buf, sizeof(buf), "simulate: wrote %d frames to %s in %.1f s (%.2f frames/s)",
                  flags.frames, flags.out.c_str(), secs, secs > 0 ? flags.frames / secs : 0.0);
    std::cerr << buf << (flags.preview.empty() ? "" : ", preview " + flags.preview) << "\n";
    std::snprintf(buf, sizeof(buf),
                  "simulate: rendering %.1f s, encoding and writing %.1f s (overlapped; %.1f s "
                  "waited for the writer)",
                  render_s, write_s, wait_s);
    std::cerr << buf << "\n";
  }
}

}  // namespace

void add_simulate_command(CLI::App& app) {
  auto flags = std::make_shared<SimulateFlags>();
  CLI::App* sub = app.add_subcommand("simulate",
                                     "Drive the synthetic car around a track and write a recording "
                                     "(docs/recording-format.md).");
  sub->add_option("--track", flags->track,
                  "autocross | acceleration | skidpad | FILE.csv (a cone map)")
      ->capture_default_str();
  sub->add_option("--seed", flags->seed, "Seed of the world, track and noise")
      ->capture_default_str();
  sub->add_option("--frames", flags->frames, "Number of hardware triggers to render")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000000));
  sub->add_option("--out", flags->out, "Recording directory (missing or empty)")->required();
  sub->add_option("--rig", flags->rig, "Rig YAML (default: the paper's rig)")
      ->check(CLI::ExistingFile);
  sub->add_option("--preview", flags->preview, "Also write a contact sheet PNG here");
  sub->add_option("--preview-frames", flags->preview_frames, "Frames on the contact sheet")
      ->capture_default_str();
  sub->add_option("--speed", flags->speed, "Top speed of the car, m/s (default 15)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--start-speed", flags->start_speed,
                  "Speed at the first frame, m/s (default 0: from standstill; at most --speed)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--knocked-probability", flags->knocked_probability,
                  "Fraction of cones lying on their side, 0..1 (default 0.01)")
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--traffic-cone-probability", flags->traffic_cone_probability,
                  "Fraction of the orange and large orange cones drawn as common traffic cones, "
                  "broad white bands (one on a small cone, two on a large one) instead of the "
                  "rules' two thin ones, 0..1 (default 0). "
                  "For detector data: those cones' keypoint labels keep the rule bands' corners, "
                  "so do not train or score keypoints on such a recording")
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--cone-variety-probability", flags->cone_variety_probability,
                  "Fraction of all cones drawn as another maker's cone: a smaller plate (0.6-1 "
                  "of the rules' side), a slimmer body (0.75-1), a shade from the rules' colour "
                  "to the class's other common one (sky blue, lemon, red-orange) and, on 40 % of "
                  "them, a dark top; height and colour class stay, 0..1 (default 0). For "
                  "detector data: those cones' keypoint labels and the PnP model keep the rules' "
                  "shape, so do not train or score keypoints or depth on such a recording")
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--png-compression", flags->png_compression,
                  "zlib level of the PNGs, 0..9, or -1 for the fast default")
      ->capture_default_str()
      ->check(CLI::Range(-1, 9));
  sub->add_flag("--no-depth", flags->no_depth, "Do not write stereo depth and disparity");
  sub->add_flag("--force", flags->force, "Replace an existing recording in --out");
  sub->add_flag("--quiet,-q", flags->quiet, "No progress output");
  sub->callback([flags] { run_simulate(*flags); });
}

}  // namespace conesight::cli
