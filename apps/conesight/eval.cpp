// `conesight eval depth`: accuracy of the 3D stage on a labelled recording.

#include <chrono>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>

#include "commands.h"
#include "conesight/eval/depth_eval.h"
#include "conesight/io/recording.h"
#include "conesight/pipeline/config.h"

namespace conesight::cli {
namespace {

struct DepthFlags {
  std::string recording;
  std::string source = "oracle";
  std::string keypoint_model = "models/keypoints/keypoints.pt";
  std::string json;
  std::string plot;
  std::string config;
  std::optional<double> keypoint_noise;
  std::optional<double> outliers;
  std::optional<double> box_jitter;
  std::optional<double> max_distance;
  std::optional<double> exposure_percentile;
  std::optional<double> tilt_walk;
  std::optional<double> tilt_rate_walk;
  std::uint64_t seed = 1;
  bool no_ground_fit = false;
  bool no_ground_tracking = false;
  bool stereo_ground = true;
  bool stereo_cone_ground = true;
  // Set when the flag was given: it then overrides --config's value.
  CLI::Option* stereo_ground_flag = nullptr;
  CLI::Option* stereo_cone_ground_flag = nullptr;
};

eval::DepthEvalOptions depth_options(const DepthFlags& f) {
  eval::DepthEvalOptions o;
  if (!f.config.empty()) {
    // The 3D stage's options as the pipeline runs them: a team measures what it races with.
    const pipeline::PipelineOptions p = pipeline::load_pipeline_config(f.config);
    o.pnp = p.mono.pnp;
    o.ground_fit = p.mono.ground_fit;
    o.ground = p.mono.ground;
    o.stereo_ground = p.mono.stereo_ground;
    o.stereo_cone_ground = p.mono.stereo_cone_ground;
    o.ground_plane = p.stereo.ground;
    o.cone_ground = p.stereo.cone_ground;
    o.disparity = p.stereo.disparity;
    o.cluster = p.stereo.cluster;
  }
  if (f.keypoint_noise) o.keypoint_noise_px = *f.keypoint_noise;
  if (f.outliers) o.outlier_fraction = *f.outliers;
  if (f.box_jitter) o.box_jitter = *f.box_jitter;
  if (f.max_distance) o.max_distance_m = *f.max_distance;
  if (f.exposure_percentile) o.cluster.exposure_percentile = *f.exposure_percentile;
  if (f.tilt_walk) o.ground.tilt_walk_deg_per_sqrt_s = *f.tilt_walk;
  if (f.tilt_rate_walk) o.ground.tilt_rate_walk_deg_per_s_per_sqrt_s = *f.tilt_rate_walk;
  o.seed = f.seed;
  if (f.no_ground_fit) o.ground_fit = false;
  o.ground_tracking = !f.no_ground_tracking;
  if (f.config.empty() || f.stereo_ground_flag->count() > 0) o.stereo_ground = f.stereo_ground;
  if (f.config.empty() || f.stereo_cone_ground_flag->count() > 0)
    o.stereo_cone_ground = f.stereo_cone_ground;
  if (std::string e = o.validate(); !e.empty()) throw UserError("eval depth: " + e);
  return o;
}

void print_bins(const char* name, const eval::PipelineReport& r) {
  std::cerr << name << ": " << r.cones.size() << " cones scored, " << r.failed << " failed\n";
  for (const auto& b : r.bins)
    std::cerr << "  " << std::setw(4) << b.lo << "-" << std::setw(2) << b.hi << " m  n "
              << std::setw(4) << b.n << "  mean " << std::fixed << std::setprecision(3)
              << b.mean_abs_error_m << "  max " << b.max_abs_error_m << " m\n"
              << std::defaultfloat;
}

void run_depth(const DepthFlags& f) {
  if (f.source != "oracle" && f.source != "keypoints") {
    throw UserError("eval depth: --source " + f.source +
                    ": unknown (oracle = ground-truth keypoints and boxes with injected noise; "
                    "keypoints = jittered ground-truth boxes, keypoints from --keypoint-model)");
  }
  std::optional<keypoints::KeypointDetector> model;
  if (f.source == "keypoints") {
    // Found as `run` finds its models: as given, else in the source tree, so that the
    // default works from any directory.
    const std::filesystem::path path = pipeline::resolve_model_path(f.keypoint_model);
    if (!std::filesystem::exists(path)) {
      throw UserError("eval depth: --keypoint-model " + f.keypoint_model + ": no such file");
    }
    model.emplace(keypoints::KeypointDetector::load(path));
  }
  const eval::DepthEvalOptions o = depth_options(f);
  const io::RecordingReader rec(f.recording);
  if (auto share = positive_share_note(rec.metadata().notes, "cone_variety_probability")) {
    // Their shapes are not the PnP model's, and their keypoint labels are the rules' shape's.
    throw UserError("eval depth: " + f.recording + ": simulated with --cone-variety-probability " +
                    *share +
                    ", whose cones are not the rules' shape; measure depth on a "
                    "recording simulated without it");
  }
  const auto start = std::chrono::steady_clock::now();
  const auto report = eval::evaluate_depth_oracle(
      rec, o,
      [&](int done, int total) {
        if (done % 10 == 0 || done == total) {
          const double s =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
          std::cerr << "\reval depth: frame " << done << "/" << total << " (" << std::fixed
                    << std::setprecision(1) << done / std::max(s, 1e-9) << " frames/s, ETA "
                    << (total - done) * s / std::max(done, 1) << " s)   " << std::defaultfloat
                    << std::flush;
        }
      },
      model ? &*model : nullptr);
  std::cerr << "\n";
  print_bins("mono", report.mono);
  std::cerr << "  non-dimensional constant " << report.mono_nondim_constant << " (paper 34.6)\n";
  if (o.ground_fit) {
    const double k =
        report.mono_focal_px *
        eval::max_error_slope(report.mono_without_ground_fit.bins, report.nondim_max_distance_m);
    std::cerr << "  ground fit in " << report.ground_fits << " frames ("
              << report.ground_fits_failed
              << " without: too few cones); each cone on its own instead: constant " << k
              << ", see \"without_ground_fit\" in the JSON\n";
    if (o.stereo_ground)
      std::cerr << "  stereo ground (the road's tilt) in " << report.stereo_ground_frames.size()
                << " of " << report.frames
                << " frames (the others: see stereo.ground.failure_examples in the JSON)\n";
    if (o.stereo_cone_ground)
      std::cerr << "  the stereo cones' ground in " << report.cone_ground_frames.size() << " of "
                << report.frames
                << " frames (the others: see stereo.cone_ground.failure_examples in the JSON)\n";
    if (o.stereo_ground || o.stereo_cone_ground) {
      const double ks =
          report.mono_focal_px * eval::max_error_slope(report.mono_without_stereo_ground.bins,
                                                       report.nondim_max_distance_m);
      std::cerr << "  the fit without either: constant " << ks
                << ", see \"without_stereo_ground\" in the JSON\n";
    }
  }
  print_bins("stereo", report.stereo);
  std::cerr << "  effective disparity error " << report.stereo_effective_disparity_error_px
            << " px (paper 0.15)\n";
  nlohmann::json j = eval::to_json(report);
  j["source"] = f.source;
  if (model) j["keypoint_model"] = f.keypoint_model;
  {
    std::ofstream out(f.json);
    if (!out) throw UserError("eval depth: cannot write " + f.json);
    out << j.dump(2) << "\n";
    if (!out) throw UserError("eval depth: cannot write " + f.json);
  }
  std::cerr << "eval depth: wrote " << f.json << "\n";
  if (!f.plot.empty()) {
    const std::string err = eval::write_plot(eval::depth_error_plot(report), f.plot);
    if (!err.empty()) throw UserError("eval depth: " + err);
    std::cerr << "eval depth: wrote " << f.plot << "\n";
  }
}

}  // namespace

void add_eval_command(CLI::App& app) {
  CLI::App* ev = app.add_subcommand("eval", "Measure the system against ground truth.");
  ev->require_subcommand(1);
  auto flags = std::make_shared<DepthFlags>();
  CLI::App* depth = ev->add_subcommand(
      "depth",
      "3D localisation error vs distance of the mono (PnP) and stereo (clustering) pipelines "
      "on every labelled cone of a recording.");
  depth->add_option("--recording", flags->recording, "Recording directory with labels")
      ->required()
      ->check(CLI::ExistingDirectory);
  depth->add_option("--source", flags->source,
                    "Where keypoints and boxes come from: oracle = ground truth with injected "
                    "noise (default); keypoints = the keypoint network (--keypoint-model) in "
                    "jittered ground-truth boxes");
  depth->add_option("--keypoint-model", flags->keypoint_model,
                    "Keypoint model for --source keypoints (models/keypoints/keypoints.pt)");
  depth->add_option("--keypoint-noise", flags->keypoint_noise,
                    "Keypoint noise, px rms at 1600 px width (default 1)");
  depth->add_option("--outliers", flags->outliers,
                    "Fraction of cones with one gross outlier keypoint (default 0.1)");
  depth->add_option("--box-jitter", flags->box_jitter,
                    "Box edges move by up to this fraction of the box size (default 0.05)");
  depth->add_option("--max-distance", flags->max_distance, "Score cones up to this far, m (30)");
  depth->add_option("--seed", flags->seed, "Seed of the injected noise (default 1)");
  depth->add_flag("--no-ground-fit", flags->no_ground_fit,
                  "Localise each mono cone on its own, without the frame's joint ground-plane fit "
                  "(it is reported beside the fit anyway)");
  depth->add_flag("--no-ground-tracking", flags->no_ground_tracking,
                  "Fit each frame's ground from its own cones and the static prior, without the "
                  "tilt tracked from the frames before");
  depth->add_option("--tilt-walk", flags->tilt_walk,
                    "Ground tracking: how fast the tilt may change, deg per square root of a "
                    "second, beyond what its rate carries (default 1.5, as "
                    "mono.ground.tilt_walk_deg_per_sqrt_s)");
  depth->add_option("--tilt-rate-walk", flags->tilt_rate_walk,
                    "Ground tracking: carry the tilt's rate too, which random-walks by this many "
                    "deg/s per square root of a second (as "
                    "mono.ground.tilt_rate_walk_deg_per_s_per_sqrt_s; default 0 = off)");
  flags->stereo_ground_flag = depth->add_flag(
      "--stereo-ground,!--no-stereo-ground", flags->stereo_ground,
      "Lean each frame's mono ground fit on the tilt of the road the stereo pair "
      "sees, where the road has the texture for it (the default, as "
      "mono.stereo_ground in the pipeline; the fit without it is reported beside as "
      "\"without_stereo_ground\"; docs/localization.md). --no-stereo-ground: the "
      "cones' own fit alone");
  flags->stereo_cone_ground_flag =
      depth->add_flag("--stereo-cone-ground,!--no-stereo-cone-ground", flags->stereo_cone_ground,
                      "Lean it also on the tilt of the plane the stereo cones' feet trace (the "
                      "default, as mono.stereo_cone_ground in the pipeline; left out of "
                      "\"without_stereo_ground\" too). --no-stereo-cone-ground: without it");
  depth->add_option("--exposure-percentile", flags->exposure_percentile,
                    "Stereo colour filter: V threshold relative to this percentile of the "
                    "frame's V (default 0.99, as stereo.cluster.exposure_percentile in the "
                    "pipeline); 0: the paper's fixed 0.3");
  depth
      ->add_option("--config", flags->config,
                   "Pipeline YAML (as for `conesight run`): its mono.pnp.*, mono.ground.*, "
                   "mono.ground_fit, mono.stereo_ground, mono.stereo_cone_ground and "
                   "stereo.disparity / cluster / ground / cone_ground options replace the "
                   "defaults; the flags above still override it. Note that the pipeline's SGM "
                   "searches 64 disparities, this command's default 128")
      ->check(CLI::ExistingFile);
  depth->add_option("--json", flags->json, "Write the report here (JSON)")->required();
  depth->add_option("--plot", flags->plot, "Write the depth-error-vs-distance figure (PNG)");
  depth->callback([flags] { run_depth(*flags); });
  add_eval_detector_command(*ev);
  add_eval_keypoints_command(*ev);
}

}  // namespace conesight::cli
