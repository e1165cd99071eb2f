// `conesight bench`: per-stage and end-to-end latency of the pipeline on simulated frames
// with about N cones in view, optionally under background load on every core, and the
// view-to-landmark latency including the frame-to-frame delay at the camera rate.

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>
#include <thread>

#include "commands.h"
#include "conesight/io/recording.h"
#include "conesight/keypoints/keypoint_detector.h"
#include "conesight/pipeline/config.h"
#include "conesight/pipeline/evaluate.h"
#include "conesight/pipeline/pipeline.h"
#include "conesight/sim/simulator.h"

namespace conesight::cli {
namespace {

namespace fs = std::filesystem;

struct BenchFlags {
  int cones = 20;
  bool stress = false;
  std::string json;
  std::string config;
  int candidates = 40;
  int frames = 8;
  int repeat = 5;
  std::uint64_t seed = 3;
};

/// Distinct labelled cones of a frame seen by the mono or stereo-left camera, boxes >= 6 px.
int cones_in_view(const io::FrameRecord& f, const core::Rig& rig) {
  std::set<int> ids;
  for (const std::string& cam : {rig.mono, rig.stereo.left}) {
    const io::CameraRecord* r = f.camera(cam);
    if (r == nullptr || !r->labels) continue;
    for (const auto& l : r->labels->cones)
      if (l.box.height() >= 6) ids.insert(l.cone_id);
  }
  return static_cast<int>(ids.size());
}

/// Busy threads on every core while alive (the paper's background load).
class Stress {
 public:
  explicit Stress(bool on) {
    if (!on) return;
    const unsigned n = std::max(1u, std::thread::hardware_concurrency());
    for (unsigned i = 0; i < n; ++i)
      threads_.emplace_back([this, i] {
        volatile double x = 1.0 + i;
        while (!stop_.load(std::memory_order_relaxed))
          for (int k = 0; k < 10000; ++k) x = std::sqrt(x * x + 1.0);
      });
  }
  ~Stress() {
    stop_ = true;
    for (auto& t : threads_) t.join();
  }
  int threads() const { return static_cast<int>(threads_.size()); }

 private:
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
};

void run_bench(const BenchFlags& f) {
  if (f.json.empty()) throw UserError("bench: --json OUT is required");
  if (f.cones < 1 || f.frames < 1 || f.repeat < 1 || f.candidates < f.frames)
    throw UserError("bench: --cones, --frames, --repeat must be >= 1 and --candidates >= --frames");
  pipeline::PipelineOptions options =
      f.config.empty() ? pipeline::PipelineOptions{} : pipeline::load_pipeline_config(f.config);

  // Without a trained keypoint model, time an untrained one of the default architecture: the
  // cost is the same, the points are not (the bench reports latency only).
  std::string keypoint_note = "trained keypoint model " + options.mono.keypoint_model;
  fs::path tmp_model;
  if (!fs::exists(pipeline::resolve_model_path(options.mono.keypoint_model))) {
    tmp_model = fs::temp_directory_path() /
                ("conesight_bench_keypoints_" + std::to_string(::getpid()) + ".pt");
    keypoints::write_untrained_keypoint_model(keypoints::keypoint_network_preset("compact"), 1,
                                              tmp_model);
    options.mono.keypoint_model = tmp_model.string();
    keypoint_note = "untrained 'compact' keypoint model (no trained model found): timing only";
  }

  sim::SimulatorOptions so;
  so.track.kind = sim::TrackKind::kAutocross;
  so.seed = f.seed;
  so.frames = f.candidates;
  so.render_depth = false;
  std::cerr << "bench: rendering " << f.candidates << " candidate frames...\n";
  const sim::Simulator simulator(core::default_rig(), so);
  const core::Rig& rig = simulator.rig();
  std::vector<std::pair<int, io::FrameRecord>> frames;
  for (int i = 0; i < f.candidates; ++i) {
    io::FrameRecord r = io::frame_record_from_sim(simulator.frame(i), rig);
    // Host-stamp the mono image so that every repetition runs both pipelines (the time
    // treatment has its own tests; here only the processing is timed).
    for (auto& c : r.cameras)
      if (c.camera == rig.mono && c.delivered) {
        c.camera_stamp_ns.reset();
        c.host_receive_ns.reset();
        c.host_stamp_ns = r.stereo_stamp_ns;
      }
    const bool mono_ok = r.camera(rig.mono) && r.camera(rig.mono)->delivered;
    if (mono_ok) frames.emplace_back(cones_in_view(r, rig), std::move(r));
  }
  std::stable_sort(frames.begin(), frames.end(), [&](const auto& a, const auto& b) {
    return std::abs(a.first - f.cones) < std::abs(b.first - f.cones);
  });
  frames.resize(std::min<std::size_t>(frames.size(), static_cast<std::size_t>(f.frames)));

  pipeline::Pipeline pipe(rig, options);
  for (const auto& n : pipe.notes()) std::cerr << "bench: " << n << "\n";
  // Warm-up (first inference allocates).
  for (int k = 0; k < 2; ++k) (void)pipe.process(frames.front().second);

  std::vector<pipeline::StageTiming> timings;
  std::vector<int> cone_counts, landmark_counts;
  int stress_threads = 0;
  {
    Stress stress(f.stress);
    stress_threads = stress.threads();
    for (int rep = 0; rep < f.repeat; ++rep)
      for (auto& [n, frame] : frames) {
        const auto r = pipe.process(frame);
        if (!r.ok()) throw std::runtime_error("bench: " + r.error().message);
        timings.push_back(r->timing);
        cone_counts.push_back(n);
        landmark_counts.push_back(static_cast<int>(r->landmarks.size()));
      }
  }
  if (!tmp_model.empty()) fs::remove(tmp_model);

  nlohmann::json out = pipeline::timing_json(timings);
  double cones_mean = 0, landmarks_mean = 0;
  for (int c : cone_counts) cones_mean += c;
  for (int c : landmark_counts) landmarks_mean += c;
  cones_mean /= cone_counts.size();
  landmarks_mean /= landmark_counts.size();
  const double period_ms = 1000.0 / rig.trigger_rate_hz;
  const double p50 = out["latency_ms"]["p50"].get<double>();
  const double p99 = out["latency_ms"]["p99"].get<double>();
  out["cones_requested"] = f.cones;
  out["cones_in_view_mean"] = cones_mean;
  out["landmarks_mean"] = landmarks_mean;
  out["frames"] = frames.size();
  out["repeat"] = f.repeat;
  out["threads"] = options.threads;
  out["stress"] = f.stress;
  out["stress_threads"] = stress_threads;
  out["hardware_threads"] = std::thread::hardware_concurrency();
  out["keypoint_model"] = keypoint_note;
  out["pipelines"] = {{"mono", pipe.mono_enabled()}, {"stereo", pipe.stereo_enabled()}};
  // View to landmark: a cone seen at one exposure is reported after the frame interval (the
  // image of the next trigger cannot come sooner) plus the processing; the paper counts the
  // frame-to-frame delay into its 180 ms (28 %).
  out["frame_to_frame_delay_ms"] = period_ms;
  out["view_to_landmark_ms"] = {{"p50", period_ms + p50}, {"p99", period_ms + p99}};
  out["frame_to_frame_share_of_view_to_landmark_p50"] = period_ms / (period_ms + p50);
  {
    std::ofstream js(f.json);
    js << out.dump(2) << "\n";
    if (!js) throw UserError(f.json + ": cannot write");
  }
  std::cout << "bench: " << timings.size() << " frames (" << cones_mean << " cones in view on "
            << "average), threads " << options.threads << (f.stress ? ", under stress" : "")
            << "\n  processing p50 " << p50 << " ms, p99 " << p99 << " ms; view-to-landmark p50 "
            << period_ms + p50 << " ms\n  stage medians:";
  const nlohmann::json& medians = out["stage_median_ms"];
  for (auto it = medians.begin(); it != medians.end(); ++it)
    std::cout << " " << it.key() << " " << it.value().get<double>();
  std::cout << "\n  wrote " << f.json << "\n";
}

}  // namespace

void add_bench_command(CLI::App& app) {
  auto flags = std::make_shared<BenchFlags>();
  CLI::App* cmd = app.add_subcommand(
      "bench",
      "Per-stage and end-to-end latency of the pipeline on simulated frames with about N "
      "cones in view (run it on an otherwise idle machine).");
  cmd->add_option("--cones", flags->cones, "cones in view to pick frames by")
      ->capture_default_str();
  cmd->add_flag("--stress", flags->stress, "busy threads on every core while measuring");
  cmd->add_option("--json", flags->json, "write the figures here")->required();
  cmd->add_option("--config", flags->config, "pipeline YAML");
  cmd->add_option("--frames", flags->frames, "distinct frames timed")->capture_default_str();
  cmd->add_option("--repeat", flags->repeat, "times each frame is processed")
      ->capture_default_str();
  cmd->add_option("--candidates", flags->candidates, "frames rendered to choose from")
      ->capture_default_str();
  cmd->add_option("--seed", flags->seed, "simulation seed")->capture_default_str();
  cmd->callback([flags] { run_bench(*flags); });
}

}  // namespace conesight::cli
