#include "conesight/pipeline/landmark.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <tuple>

namespace conesight::pipeline {
namespace {

nlohmann::json vec_json(const core::Vec3& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::json mat_json(const core::Mat3& m) {
  nlohmann::json out = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) out.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return out;
}

nlohmann::json box_json(const core::Box& b) { return {b.x_min, b.y_min, b.x_max, b.y_max}; }

core::Mat3 floored(const core::Mat3& c, double min_sigma_m) {
  core::Mat3 out = 0.5 * (c + c.transpose());
  out += core::Mat3::Identity() * (min_sigma_m * min_sigma_m);
  return out;
}

Landmark single(const ConeMeasurement& m, unsigned source, int index) {
  Landmark l;
  l.cone_class = m.cone_class;
  l.p_cone_in_vehicle = m.p_cone_in_vehicle;
  l.covariance_vehicle = m.covariance_vehicle;
  l.confidence = m.confidence;
  l.sources = source;
  if (source == kFromMono)
    l.mono_index = index;
  else
    l.stereo_index = index;
  return l;
}

}  // namespace

std::string Landmark::size_class() const { return core::is_large(cone_class) ? "large" : "small"; }

core::Vec3 Landmark::sigma_m() const {
  const core::Vec3 d = covariance_vehicle.diagonal();
  return {std::sqrt(std::max(0.0, d.x())), std::sqrt(std::max(0.0, d.y())),
          std::sqrt(std::max(0.0, d.z()))};
}

std::string mono_time_status_name(MonoTimeStatus s) {
  switch (s) {
    case MonoTimeStatus::kKept:
      return "kept";
    case MonoTimeStatus::kHostStamped:
      return "host_stamped";
    case MonoTimeStatus::kWarmUp:
      return "warm_up";
    case MonoTimeStatus::kDropped:
      return "dropped";
    case MonoTimeStatus::kOtherTrigger:
      return "other_trigger";
    case MonoTimeStatus::kLost:
      return "lost";
    case MonoTimeStatus::kAbsent:
      return "absent";
  }
  return "?";
}

std::vector<Landmark> merge_measurements(const std::vector<ConeMeasurement>& mono,
                                         const std::vector<ConeMeasurement>& stereo,
                                         const MergeOptions& options) {
  std::vector<std::tuple<double, int, int>> pairs;  // ground distance, mono, stereo
  for (int i = 0; i < static_cast<int>(mono.size()); ++i)
    for (int j = 0; j < static_cast<int>(stereo.size()); ++j) {
      const double d =
          (mono[i].p_cone_in_vehicle.head<2>() - stereo[j].p_cone_in_vehicle.head<2>()).norm();
      if (d < options.gate_m) pairs.emplace_back(d, i, j);
    }
  std::sort(pairs.begin(), pairs.end());
  std::vector<int> mono_pair(mono.size(), -1), stereo_pair(stereo.size(), -1);
  for (const auto& [d, i, j] : pairs) {
    if (mono_pair[i] >= 0 || stereo_pair[j] >= 0) continue;
    mono_pair[i] = j;
    stereo_pair[j] = i;
  }
  std::vector<Landmark> out;
  for (int j = 0; j < static_cast<int>(stereo.size()); ++j) {
    const int i = stereo_pair[j];
    if (i < 0) {
      out.push_back(single(stereo[j], kFromStereo, j));
      continue;
    }
    const ConeMeasurement& m = mono[i];
    const ConeMeasurement& s = stereo[j];
    const core::Mat3 info_m = floored(m.covariance_vehicle, options.min_sigma_m).inverse();
    const core::Mat3 info_s = floored(s.covariance_vehicle, options.min_sigma_m).inverse();
    const core::Mat3 cov = (info_m + info_s).inverse();
    Landmark l;
    l.p_cone_in_vehicle = cov * (info_m * m.p_cone_in_vehicle + info_s * s.p_cone_in_vehicle);
    l.covariance_vehicle = cov;
    l.cone_class = m.confidence > s.confidence ? m.cone_class : s.cone_class;
    l.confidence = 1.0 - (1.0 - m.confidence) * (1.0 - s.confidence);
    l.sources = kFromMono | kFromStereo;
    l.mono_index = i;
    l.stereo_index = j;
    out.push_back(l);
  }
  for (int i = 0; i < static_cast<int>(mono.size()); ++i)
    if (mono_pair[i] < 0) out.push_back(single(mono[i], kFromMono, i));
  std::sort(out.begin(), out.end(), [](const Landmark& a, const Landmark& b) {
    return a.p_cone_in_vehicle.head<2>().squaredNorm() <
           b.p_cone_in_vehicle.head<2>().squaredNorm();
  });
  return out;
}

nlohmann::json frame_to_json(const FrameResult& f) {
  nlohmann::json landmarks = nlohmann::json::array();
  for (const Landmark& l : f.landmarks) {
    nlohmann::json sources = nlohmann::json::array();
    if (l.sources & kFromMono) sources.push_back("mono");
    if (l.sources & kFromStereo) sources.push_back("stereo");
    nlohmann::json j = {{"class", std::string(core::cone_class_name(l.cone_class))},
                        {"size", l.size_class()},
                        {"p_cone_in_vehicle", vec_json(l.p_cone_in_vehicle)},
                        {"sigma_m", vec_json(l.sigma_m())},
                        {"covariance_vehicle", mat_json(l.covariance_vehicle)},
                        {"confidence", l.confidence},
                        {"sources", sources}};
    if (l.mono_index) j["mono_box"] = box_json(f.mono[*l.mono_index].box);
    if (l.stereo_index) j["stereo_box"] = box_json(f.stereo[*l.stereo_index].box);
    landmarks.push_back(std::move(j));
  }
  nlohmann::json mono_rejected = nlohmann::json::object(),
                 stereo_rejected = nlohmann::json::object();
  for (const auto& [k, v] : f.mono_rejected) mono_rejected[k] = v;
  for (const auto& [k, v] : f.stereo_rejected) stereo_rejected[k] = v;
  const StageTiming& t = f.timing;
  nlohmann::json out = {
      {"index", f.index},
      {"stamp_ns", f.stamp_ns},
      {"mono_time", mono_time_status_name(f.mono_time)},
      {"mono_shift_ns", f.mono_shift_ns},
      {"detections", {{"mono", f.mono_detections}, {"stereo", f.stereo_detections}}},
      {"landmarks", landmarks},
      {"timing_ms",
       {{"load", t.load},
        {"prepare", t.prepare},
        {"detect", t.detect},
        {"keypoints", t.keypoints},
        {"pnp", t.pnp},
        {"disparity", t.disparity},
        {"cluster", t.cluster},
        {"ground", t.ground},
        {"merge", t.merge},
        {"total", t.total}}},
      {"warnings", f.warnings}};
  out["rejected"] = {{"mono", mono_rejected}, {"stereo", stereo_rejected}};
  if (f.ground_cones > 0)
    out["ground"] = {{"cones", f.ground_cones},
                     {"pitch_deg", f.ground_pitch_rad * 180 / M_PI},
                     {"roll_deg", f.ground_roll_rad * 180 / M_PI},
                     {"from_stereo", f.ground_from_stereo},
                     {"from_stereo_cones", f.ground_from_stereo_cones}};
  return out;
}

}  // namespace conesight::pipeline
