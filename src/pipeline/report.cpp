#include "conesight/pipeline/report.h"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <tuple>

namespace conesight::pipeline {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string num(double v, int digits = 2) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

std::string html_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<')
      out += "&lt;";
    else if (c == '>')
      out += "&gt;";
    else if (c == '&')
      out += "&amp;";
    else
      out += c;
  }
  return out;
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

}  // namespace

struct RunReporter::Impl {
  fs::path out;
  core::Rig rig;
  PipelineOptions options;
  std::ostream* log = nullptr;
  std::string tag;
  EvaluationOptions evaluation;
  LandmarkEvaluator evaluator;
  bool any_truth = false;
  Clock::time_point start = Clock::now(), last_progress = Clock::now();
  int frames = 0;
  std::vector<double> totals;
  std::vector<int> indices;
  std::map<std::string, int> mono_rejected, stereo_rejected;
  FrameResult busiest;  ///< the frame with the most landmarks, for the bird's-eye plot
  std::vector<core::Vec3> busiest_truth;
  int mono_detections = 0, stereo_detections = 0, mono_cones = 0, stereo_cones = 0, fused = 0;

  Impl(const fs::path& o, const core::Rig& r, const PipelineOptions& p, std::ostream* l,
       std::string t, const EvaluationOptions& e)
      : out(o), rig(r), options(p), log(l), tag(std::move(t)), evaluation(e), evaluator(r, e) {}

  void on_frame(const FrameResult& result, const io::FrameRecord& frame) {
    ++frames;
    totals.push_back(result.timing.total);
    indices.push_back(result.index);
    for (const auto& [k, v] : result.mono_rejected) mono_rejected[k] += v;
    for (const auto& [k, v] : result.stereo_rejected) stereo_rejected[k] += v;
    mono_detections += result.mono_detections;
    stereo_detections += result.stereo_detections;
    mono_cones += static_cast<int>(result.mono.size());
    stereo_cones += static_cast<int>(result.stereo.size());
    for (const Landmark& l : result.landmarks) fused += l.sources == (kFromMono | kFromStereo);
    if (frames == 1 || result.landmarks.size() > busiest.landmarks.size()) {
      busiest = result;
      busiest_truth.clear();
      for (const auto& c : frame.cameras)
        if (c.labels)
          for (const auto& l : c.labels->cones) busiest_truth.push_back(l.p_cone_in_vehicle);
    }
    bool labelled = false;
    for (const auto& c : frame.cameras) labelled |= c.labels.has_value();
    if (labelled) {
      any_truth = true;
      evaluator.add(result, frame);
    }
    const int every = options.output.annotate_every;
    if (every > 0 && (frames - 1) % every == 0) {
      const io::CameraRecord* mono = rig.mono.empty() ? nullptr : frame.camera(rig.mono);
      const io::CameraRecord* left =
          rig.stereo.left.empty() ? nullptr : frame.camera(rig.stereo.left);
      const cv::Mat img =
          annotate_frame(mono ? mono->image : cv::Mat(), left ? left->image : cv::Mat(), result);
      if (!img.empty()) {
        fs::create_directories(out / "annotated");
        char name[32];
        std::snprintf(name, sizeof(name), "%06d.png", result.index);
        cv::imwrite((out / "annotated" / name).string(), img);
      }
    }
    const auto now = Clock::now();
    if (log && std::chrono::duration<double>(now - last_progress).count() > 2.0) {
      last_progress = now;
      *log << tag << ": frame " << result.index << ", " << result.landmarks.size() << " landmarks, "
           << num(result.timing.total, 1) << " ms\n";
    }
  }
};

RunReporter::RunReporter(const fs::path& out_dir, const core::Rig& rig,
                         const PipelineOptions& options, std::ostream* log, std::string tag,
                         const EvaluationOptions& evaluation)
    : impl_(std::make_unique<Impl>(out_dir, rig, options, log, std::move(tag), evaluation)) {}

RunReporter::~RunReporter() = default;

FrameCallback RunReporter::callback() {
  return [this](const FrameResult& r, const io::FrameRecord& f) { impl_->on_frame(r, f); };
}

nlohmann::json RunReporter::finish(const RunCounters& counters, const Pipeline& pipeline,
                                   const nlohmann::json& extra) {
  Impl& m = *impl_;
  nlohmann::json s = timing_json(counters.timings);
  s["frames_processed"] = counters.processed;
  s["frames_failed"] = counters.failed;
  s["frames_corrupt"] = counters.corrupt;
  s["source_stalls"] = counters.stalls;
  s["source_end"] = counters.end_message;
  s["problems"] = counters.problems;
  s["pipelines"] = {{"mono", pipeline.mono_enabled()}, {"stereo", pipeline.stereo_enabled()}};
  s["notes"] = pipeline.notes();
  s["boxes"] = {
      {"mono",
       {{"detections", m.mono_detections}, {"cones", m.mono_cones}, {"rejected", m.mono_rejected}}},
      {"stereo",
       {{"detections", m.stereo_detections},
        {"cones", m.stereo_cones},
        {"rejected", m.stereo_rejected}}},
      {"fused_landmarks", m.fused}};
  s["time_sync"] = pipeline.time_statistics().to_json();
  s["wall_time_s"] = std::chrono::duration<double>(Clock::now() - m.start).count();
  EvaluationSummary ev;
  if (m.any_truth) {
    ev = m.evaluator.summary();
    const nlohmann::json ej = to_json(ev, m.evaluation);
    for (auto it = ej.begin(); it != ej.end(); ++it) s[it.key()] = it.value();
  }
  for (auto it = extra.begin(); it != extra.end(); ++it) s[it.key()] = it.value();
  write_text(m.out / "summary.json", s.dump(2) + "\n");

  // Plots.
  std::vector<std::string> images;
  {
    eval::Plot p;
    p.title = "Processing latency per frame";
    p.x_label = "frame index";
    p.y_label = "ms";
    eval::Series total{"whole frame", {}, {}, cv::Scalar(40, 40, 40), true, false};
    eval::Series det{"detector", {}, {}, cv::Scalar(200, 90, 20), true, false};
    eval::Series disp{"disparity", {}, {}, cv::Scalar(30, 150, 30), true, false};
    eval::Series kp{"keypoints", {}, {}, cv::Scalar(160, 40, 160), true, false};
    for (std::size_t i = 0; i < counters.timings.size() && i < m.indices.size(); ++i) {
      const double x = m.indices[i];
      total.x.push_back(x);
      total.y.push_back(counters.timings[i].total);
      det.x.push_back(x);
      det.y.push_back(counters.timings[i].detect);
      disp.x.push_back(x);
      disp.y.push_back(counters.timings[i].disparity);
      kp.x.push_back(x);
      kp.y.push_back(counters.timings[i].keypoints);
    }
    if (!total.x.empty()) {
      p.series = {total, det, disp, kp};
      p.y_min = 0;
      if (eval::write_plot(p, (m.out / "latency.png").string()).empty())
        images.push_back("latency.png");
    }
  }
  if (m.frames > 0) {
    // Bird's-eye view of one frame in the vehicle frame (x forward up the page, y left).
    eval::Plot p;
    p.title = "Landmarks of frame " + std::to_string(m.busiest.index) + ", vehicle frame";
    p.x_label = "-y (right) [m]";
    p.y_label = "x (forward) [m]";
    p.width = 700;
    p.height = 900;
    eval::Series truth{"ground truth", {}, {}, cv::Scalar(0, 0, 0), false, true};
    for (const core::Vec3& t : m.busiest_truth) {
      truth.x.push_back(-t.y());
      truth.y.push_back(t.x());
    }
    const std::vector<std::tuple<unsigned, std::string, cv::Scalar>> groups = {
        {kFromStereo, "stereo", cv::Scalar(30, 150, 30)},
        {kFromMono, "mono", cv::Scalar(200, 90, 20)},
        {kFromMono | kFromStereo, "mono + stereo", cv::Scalar(160, 40, 160)}};
    for (const auto& [flags, label, colour] : groups) {
      eval::Series ser{label, {}, {}, colour, false, true};
      for (const Landmark& l : m.busiest.landmarks)
        if (l.sources == flags) {
          ser.x.push_back(-l.p_cone_in_vehicle.y());
          ser.y.push_back(l.p_cone_in_vehicle.x());
        }
      if (!ser.x.empty()) p.series.push_back(ser);
    }
    if (!truth.x.empty()) p.series.insert(p.series.begin(), truth);  // drawn first, under
    p.x_min = -15;
    p.x_max = 15;
    p.y_min = 0;
    p.y_max = 35;
    if (!p.series.empty() && eval::write_plot(p, (m.out / "landmarks_frame.png").string()).empty())
      images.push_back("landmarks_frame.png");
  }
  if (m.any_truth) {
    if (eval::write_plot(m.evaluator.error_plot(), (m.out / "error_vs_distance.png").string())
            .empty())
      images.push_back("error_vs_distance.png");
    if (eval::write_plot(m.evaluator.map_plot(), (m.out / "landmarks_map.png").string()).empty())
      images.push_back("landmarks_map.png");
  }

  // report.html
  std::string h = "<!doctype html><html><head><meta charset=\"utf-8\"><title>conesight " + m.tag +
                  " report</title><style>body{font-family:sans-serif;max-width:1000px;margin:auto}"
                  "td,th{padding:2px 10px;text-align:right}table{border-collapse:collapse}"
                  "tr:nth-child(even){background:#eee}</style></head><body>\n<h1>conesight " +
                  m.tag + " report</h1>\n<h2>Run</h2><table>\n";
  auto row = [&h](const std::string& k, const std::string& v) {
    h += "<tr><th style=\"text-align:left\">" + html_escape(k) + "</th><td>" + html_escape(v) +
         "</td></tr>\n";
  };
  for (auto it = extra.begin(); it != extra.end(); ++it)
    row(it.key(), it.value().is_string() ? it.value().get<std::string>() : it.value().dump());
  row("frames processed", std::to_string(counters.processed));
  row("frames failed / corrupt / stalls", std::to_string(counters.failed) + " / " +
                                              std::to_string(counters.corrupt) + " / " +
                                              std::to_string(counters.stalls));
  row("pipelines", std::string(pipeline.mono_enabled() ? "mono " : "") +
                       (pipeline.stereo_enabled() ? "stereo" : ""));
  for (const auto& n : pipeline.notes()) row("note", n);
  h += "</table>\n";
  if (m.any_truth) {
    h += "<h2>Landmarks vs ground truth</h2><table>\n";
    row("recall (cones within " + num(m.evaluation.max_distance_m, 0) + " m)", num(ev.recall, 3));
    row("false positives per frame", num(ev.false_positives_per_frame, 2));
    row("mean abs error within 10 m", num(ev.mean_abs_error_within_m["10"], 3) + " m");
    row("mean abs error within 20 m", num(ev.mean_abs_error_within_m["20"], 3) + " m");
    h += "</table>\n<h3>Mean absolute error by distance [m]</h3><table><tr><th>bin</th>";
    const std::vector<std::string> groups = {"all", "mono", "stereo", "fused"};
    for (const auto& g : groups) h += "<th>" + g + " (n)</th>";
    h += "</tr>\n";
    for (int b = 0; b * m.evaluation.bin_width_m < m.evaluation.max_error_distance_m; ++b) {
      const double lo = b * m.evaluation.bin_width_m;
      std::string cells;
      bool any = false;
      for (const auto& g : groups) {
        std::string cell = "&mdash;";
        for (const ErrorBin& e : ev.bins[g])
          if (std::abs(e.lo - lo) < 1e-9) {
            cell = num(e.mean_abs_error_m, 3) + " (" + std::to_string(e.n) + ")";
            any = true;
          }
        cells += "<td>" + cell + "</td>";
      }
      if (any)
        h += "<tr><td>" + num(lo, 0) + "-" + num(lo + m.evaluation.bin_width_m, 0) + " m</td>" +
             cells + "</tr>\n";
    }
    h += "</table>\n";
  }
  h += "<h2>Latency</h2><table><tr><th>stage</th><th>median ms</th></tr>\n";
  const nlohmann::json& medians = s["stage_median_ms"];
  for (auto it = medians.begin(); it != medians.end(); ++it)
    h += "<tr><td>" + it.key() + "</td><td>" + num(it.value().get<double>(), 2) + "</td></tr>\n";
  h += "<tr><td><b>whole frame p50 / p99</b></td><td>" +
       num(s["latency_ms"]["p50"].get<double>(), 1) + " / " +
       num(s["latency_ms"]["p99"].get<double>(), 1) + "</td></tr></table>\n";
  h += "<p>Stages in parallel overlap: the disparity runs beside the detector and the mono "
       "stages, so the stages do not add up to the whole frame.</p>\n";
  h += "<h2>Time treatment of the mono camera</h2><pre>" + html_escape(s["time_sync"].dump(2)) +
       "</pre>\n";
  for (const auto& img : images) h += "<p><img src=\"" + img + "\" style=\"max-width:100%\"></p>\n";
  h += "<p>Everything here is in summary.json; landmarks per frame in landmarks.jsonl "
       "(docs/pipeline.md).</p></body></html>\n";
  write_text(m.out / "report.html", h);

  if (m.log) {
    std::ostream& o = *m.log;
    o << m.tag << ": " << counters.processed << " frames processed";
    if (counters.failed || counters.corrupt || counters.stalls)
      o << " (" << counters.failed << " failed, " << counters.corrupt << " corrupt, "
        << counters.stalls << " stalls)";
    o << "; latency p50 " << num(s["latency_ms"]["p50"].get<double>(), 1) << " ms, p99 "
      << num(s["latency_ms"]["p99"].get<double>(), 1) << " ms\n";
    for (const auto& p : counters.problems) o << m.tag << ": problem: " << p << "\n";
    if (m.any_truth)
      o << m.tag << ": recall " << num(ev.recall, 3) << " (cones within "
        << num(m.evaluation.max_distance_m, 0) << " m), false positives/frame "
        << num(ev.false_positives_per_frame, 2) << ", mean abs error "
        << num(ev.mean_abs_error_within_m["10"], 3) << " m within 10 m, "
        << num(ev.mean_abs_error_within_m["20"], 3) << " m within 20 m\n";
  }
  return s;
}

}  // namespace conesight::pipeline
