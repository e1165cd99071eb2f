#include "conesight/pipeline/evaluate.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>
#include <tuple>

namespace conesight::pipeline {
namespace {

struct Truth {
  int id = -1;
  core::Vec3 p_cone_in_vehicle{0, 0, 0};
  double distance_m = 0;
  bool to_find = false;     ///< well visible in some camera and within range
  bool stereo_saw = false;  ///< well visible in the stereo-left camera
};

std::vector<ErrorBin> make_bins(const std::vector<std::pair<double, double>>& de, double width,
                                double max_distance) {
  const int nbins = static_cast<int>(std::ceil(max_distance / width));
  std::vector<ErrorBin> bins(nbins);
  for (int b = 0; b < nbins; ++b) {
    bins[b].lo = b * width;
    bins[b].hi = (b + 1) * width;
  }
  for (const auto& [d, e] : de) {
    const int b = static_cast<int>(d / width);
    if (b < 0 || b >= nbins) continue;
    ErrorBin& bin = bins[b];
    bin.mean_abs_error_m += e;
    bin.max_abs_error_m = std::max(bin.max_abs_error_m, e);
    ++bin.n;
  }
  std::vector<ErrorBin> out;
  for (ErrorBin& b : bins) {
    if (b.n == 0) continue;
    b.mean_abs_error_m /= b.n;
    out.push_back(b);
  }
  return out;
}

}  // namespace

std::string EvaluationOptions::validate() const {
  if (!(match_gate_m > 0)) return "match_gate_m: must be positive";
  if (!(max_distance_m > 0)) return "max_distance_m: must be positive";
  if (!(bin_width_m > 0)) return "bin_width_m: must be positive";
  if (!(max_error_distance_m > 0)) return "max_error_distance_m: must be positive";
  return "";
}

LandmarkEvaluator::LandmarkEvaluator(const core::Rig& rig, const EvaluationOptions& options)
    : rig_(rig), options_(options) {
  if (std::string why = options.validate(); !why.empty())
    throw std::invalid_argument("evaluation options: " + why);
}

void LandmarkEvaluator::add(const FrameResult& result, const io::FrameRecord& frame) {
  std::map<int, Truth> truth;
  bool any_labels = false;
  for (const std::string& cam : {rig_.mono, rig_.stereo.left}) {
    if (cam.empty()) continue;
    const io::CameraRecord* rec = frame.camera(cam);
    if (rec == nullptr || !rec->labels) continue;
    any_labels = true;
    for (const core::ConeLabel& l : rec->labels->cones) {
      Truth& t = truth[l.cone_id];
      if (t.id < 0) {
        t.id = l.cone_id;
        t.p_cone_in_vehicle = l.p_cone_in_vehicle;
        t.distance_m = l.distance_m;
      }
      const bool visible = l.upright && l.occlusion <= options_.max_occlusion &&
                           l.truncation <= options_.max_truncation &&
                           l.box.height() >= options_.min_box_height_px;
      // A cone not delivered in this camera this frame cannot be asked for from it.
      const bool delivered = rec->delivered && !rec->image.empty();
      if (visible && delivered && l.distance_m <= options_.max_distance_m) {
        t.to_find = true;
        if (cam == rig_.stereo.left) t.stereo_saw = true;
      }
    }
  }
  if (!any_labels) return;
  ++frames_;
  std::vector<Truth> cones;
  for (const auto& kv : truth) cones.push_back(kv.second);

  std::vector<std::tuple<double, int, int>> pairs;  // distance, landmark, truth
  for (int i = 0; i < static_cast<int>(result.landmarks.size()); ++i)
    for (int j = 0; j < static_cast<int>(cones.size()); ++j) {
      const double d =
          (result.landmarks[i].p_cone_in_vehicle.head<2>() - cones[j].p_cone_in_vehicle.head<2>())
              .norm();
      if (d < options_.match_gate_m) pairs.emplace_back(d, i, j);
    }
  std::sort(pairs.begin(), pairs.end());
  std::vector<int> lm_match(result.landmarks.size(), -1), truth_match(cones.size(), -1);
  for (const auto& [d, i, j] : pairs) {
    if (lm_match[i] >= 0 || truth_match[j] >= 0) continue;
    lm_match[i] = j;
    truth_match[j] = i;
  }
  for (int j = 0; j < static_cast<int>(cones.size()); ++j) {
    if (!cones[j].to_find) continue;
    ++to_find_;
    found_ += truth_match[j] >= 0;
    wanted_.push_back({cones[j].distance_m, cones[j].stereo_saw, truth_match[j] >= 0});
  }
  landmarks_ += static_cast<int>(result.landmarks.size());
  for (int i = 0; i < static_cast<int>(result.landmarks.size()); ++i) {
    const Landmark& l = result.landmarks[i];
    if (lm_match[i] < 0) {
      ++false_positives_;
      continue;
    }
    const Truth& t = cones[lm_match[i]];
    matched_.push_back(
        {t.distance_m, (l.p_cone_in_vehicle - t.p_cone_in_vehicle).norm(), l.sources});
  }
  if (frame.vehicle) {
    const core::Transform& T = frame.vehicle->T_world_vehicle;
    for (const Truth& t : cones)
      if (std::find(truth_ids_.begin(), truth_ids_.end(), t.id) == truth_ids_.end()) {
        truth_ids_.push_back(t.id);
        truth_world_.push_back((T * t.p_cone_in_vehicle).head<2>());
      }
    for (const Landmark& l : result.landmarks)
      landmarks_world_.emplace_back((T * l.p_cone_in_vehicle).head<2>(), l.sources);
  }
}

EvaluationSummary LandmarkEvaluator::summary() const {
  EvaluationSummary s;
  s.frames = frames_;
  s.cones_to_find = to_find_;
  s.cones_found = found_;
  s.false_positives = false_positives_;
  s.landmarks = landmarks_;
  s.recall = to_find_ > 0 ? static_cast<double>(found_) / to_find_ : 0.0;
  s.false_positives_per_frame = frames_ > 0 ? static_cast<double>(false_positives_) / frames_ : 0;
  const std::vector<std::pair<std::string, unsigned>> groups = {
      {"mono", kFromMono}, {"stereo", kFromStereo}, {"fused", kFromMono | kFromStereo}};
  std::vector<std::pair<double, double>> all;
  for (const Matched& m : matched_) all.emplace_back(m.distance_m, m.error_m);
  s.bins["all"] = make_bins(all, options_.bin_width_m, options_.max_error_distance_m);
  for (const auto& [name, flags] : groups) {
    std::vector<std::pair<double, double>> de;
    for (const Matched& m : matched_)
      if (m.sources == flags) de.emplace_back(m.distance_m, m.error_m);
    s.bins[name] = make_bins(de, options_.bin_width_m, options_.max_error_distance_m);
  }
  for (const bool stereo : {false, true}) {
    std::map<int, std::array<double, 4>> bins;
    for (const Wanted& w : wanted_) {
      if (w.stereo_saw != stereo) continue;
      const int b = static_cast<int>(w.distance_m / options_.bin_width_m);
      auto& bin = bins[b];
      bin[0] = b * options_.bin_width_m;
      bin[1] = (b + 1) * options_.bin_width_m;
      bin[2] += 1;
      bin[3] += w.found;
    }
    auto& out = s.recall_by_distance[stereo ? "stereo" : "mono_only"];
    for (const auto& kv : bins) out.push_back(kv.second);
  }
  for (double range : {10.0, 20.0}) {
    double sum = 0;
    int n = 0;
    for (const Matched& m : matched_)
      if (m.distance_m <= range) {
        sum += m.error_m;
        ++n;
      }
    s.mean_abs_error_within_m[std::to_string(static_cast<int>(range))] = n ? sum / n : 0.0;
  }
  return s;
}

eval::Plot LandmarkEvaluator::error_plot() const {
  const EvaluationSummary s = summary();
  eval::Plot p;
  p.title = "Landmark error vs distance (pipeline output vs ground truth)";
  p.x_label = "distance to the cone [m]";
  p.y_label = "mean abs error [m]";
  const std::vector<std::tuple<std::string, std::string, cv::Scalar>> series = {
      {"all", "all landmarks", cv::Scalar(40, 40, 40)},
      {"mono", "mono only", cv::Scalar(200, 90, 20)},
      {"stereo", "stereo only", cv::Scalar(30, 150, 30)},
      {"fused", "mono + stereo", cv::Scalar(160, 40, 160)}};
  for (const auto& [key, label, colour] : series) {
    eval::Series ser{label, {}, {}, colour, true, true};
    for (const ErrorBin& b : s.bins.at(key)) {
      ser.x.push_back((b.lo + b.hi) / 2);
      ser.y.push_back(b.mean_abs_error_m);
    }
    if (!ser.x.empty()) p.series.push_back(ser);
  }
  p.references.push_back({"requirement 0.5 m", 0.5, cv::Scalar(40, 40, 220)});
  p.x_min = 0;
  p.x_max = options_.max_error_distance_m;
  p.y_min = 0;
  p.y_max = 1.0;
  return p;
}

eval::Plot LandmarkEvaluator::map_plot() const {
  eval::Plot p;
  p.title = "Landmarks (all frames) over the true cones, world frame";
  p.x_label = "x [m]";
  p.y_label = "y [m]";
  p.width = 900;
  p.height = 900;
  eval::Series truth{"true cones", {}, {}, cv::Scalar(0, 0, 0), false, true};
  for (const core::Vec2& t : truth_world_) {
    truth.x.push_back(t.x());
    truth.y.push_back(t.y());
  }
  const std::vector<std::tuple<unsigned, std::string, cv::Scalar>> groups = {
      {kFromStereo, "stereo", cv::Scalar(30, 150, 30)},
      {kFromMono, "mono", cv::Scalar(200, 90, 20)},
      {kFromMono | kFromStereo, "mono + stereo", cv::Scalar(160, 40, 160)}};
  for (const auto& [flags, label, colour] : groups) {
    eval::Series s{label, {}, {}, colour, false, true};
    for (const auto& [p_world, src] : landmarks_world_)
      if (src == flags) {
        s.x.push_back(p_world.x());
        s.y.push_back(p_world.y());
      }
    if (!s.x.empty()) p.series.push_back(s);
  }
  p.series.push_back(truth);
  // Equal spans on both axes around the true cones (the plot's automatic y starts at 0).
  if (!truth_world_.empty()) {
    double x0 = 1e18, x1 = -1e18, y0 = 1e18, y1 = -1e18;
    for (const core::Vec2& t : truth_world_) {
      x0 = std::min(x0, t.x());
      x1 = std::max(x1, t.x());
      y0 = std::min(y0, t.y());
      y1 = std::max(y1, t.y());
    }
    const double half = std::max(x1 - x0, y1 - y0) / 2 + 5.0;
    const double cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
    p.x_min = cx - half;
    p.x_max = cx + half;
    p.y_min = cy - half;
    p.y_max = cy + half;
  }
  return p;
}

LatencyStats latency_stats(std::vector<double> v) {
  LatencyStats s;
  s.n = static_cast<int>(v.size());
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto rank = [&](double q) {
    const std::size_t i = static_cast<std::size_t>(std::ceil(q * v.size()));
    return v[std::min(v.size() - 1, i == 0 ? 0 : i - 1)];
  };
  s.p50 = rank(0.5);
  s.p90 = rank(0.9);
  s.p99 = rank(0.99);
  s.max = v.back();
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / v.size();
  return s;
}

namespace {

nlohmann::json recall_by_distance(const EvaluationSummary& s) {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [name, bins] : s.recall_by_distance) {
    nlohmann::json arr = nlohmann::json::array();
    for (const auto& b : bins)
      arr.push_back({{"lo", b[0]},
                     {"hi", b[1]},
                     {"n", static_cast<int>(b[2])},
                     {"found", static_cast<int>(b[3])},
                     {"recall", b[2] > 0 ? b[3] / b[2] : 0.0}});
    out[name] = arr;
  }
  return out;
}

}  // namespace

nlohmann::json to_json(const EvaluationSummary& s, const EvaluationOptions& o) {
  nlohmann::json by_distance = nlohmann::json::object();
  for (const auto& [name, bins] : s.bins) {
    nlohmann::json arr = nlohmann::json::array();
    for (const ErrorBin& b : bins)
      arr.push_back({{"lo", b.lo},
                     {"hi", b.hi},
                     {"n", b.n},
                     {"mean_abs_error_m", b.mean_abs_error_m},
                     {"max_abs_error_m", b.max_abs_error_m}});
    by_distance[name] = arr;
  }
  return {{"frames", s.frames},
          {"recall", s.recall},
          {"recall_max_distance_m", o.max_distance_m},
          {"cones_to_find", s.cones_to_find},
          {"cones_found", s.cones_found},
          {"false_positives", s.false_positives},
          {"false_positives_per_frame", s.false_positives_per_frame},
          {"landmarks", s.landmarks},
          {"match_gate_m", o.match_gate_m},
          {"mean_abs_error_m_within", s.mean_abs_error_within_m},
          {"mean_abs_error_m_by_distance", by_distance},
          {"recall_by_distance", recall_by_distance(s)}};
}

nlohmann::json timing_json(const std::vector<StageTiming>& timings) {
  std::map<std::string, std::vector<double>> stages;
  std::vector<double> total;
  for (const StageTiming& t : timings) {
    stages["load"].push_back(t.load);
    stages["prepare"].push_back(t.prepare);
    stages["detect"].push_back(t.detect);
    stages["keypoints"].push_back(t.keypoints);
    stages["pnp"].push_back(t.pnp);
    stages["disparity"].push_back(t.disparity);
    stages["cluster"].push_back(t.cluster);
    stages["ground"].push_back(t.ground);
    stages["merge"].push_back(t.merge);
    total.push_back(t.total);
  }
  const LatencyStats l = latency_stats(total);
  nlohmann::json medians = nlohmann::json::object();
  for (const auto& [name, v] : stages) medians[name] = latency_stats(v).p50;
  return {{"latency_ms",
           {{"p50", l.p50},
            {"p90", l.p90},
            {"p99", l.p99},
            {"max", l.max},
            {"mean", l.mean},
            {"n", l.n}}},
          {"stage_median_ms", medians}};
}

}  // namespace conesight::pipeline
