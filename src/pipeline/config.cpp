#include "conesight/pipeline/config.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "conesight/core/result.h"

namespace conesight::pipeline {
namespace {

namespace fs = std::filesystem;

/// Visits every configurable value with its dotted YAML key. One list for parsing, printing
/// and documentation, so the three cannot disagree.
template <typename Options, typename Visitor>
void for_each_field(Options& o, Visitor&& f) {
  f("threads", o.threads);
  f("opencv_threads", o.opencv_threads);
  f("time.window", o.time.clock.window);
  f("time.min_samples", o.time.clock.min_samples);
  f("time.max_restamp_ms", o.time.clock.max_restamp_ms);
  f("time.step_detect_ms", o.time.clock.step_detect_ms);
  f("time.stereo_history", o.time.stereo_history);
  f("preprocess.mono_binning", o.preprocess.mono_binning);
  f("preprocess.crop_above_horizon", o.preprocess.crop_above_horizon);
  f("preprocess.horizon_margin_deg", o.preprocess.horizon_margin_deg);
  f("preprocess.crop_row_multiple", o.preprocess.crop_row_multiple);
  f("detect.model", o.detect.model);
  f("detect.batch", o.detect.batch);
  f("detect.mono_ignore_mask", o.detect.mono_ignore_mask);
  f("detect.stereo_ignore_mask", o.detect.stereo_ignore_mask);
  f("detect.ignore_mask_max_covered", o.detect.ignore_mask_max_covered);
  f("detect.score_threshold", o.detect.detector.score_threshold);
  f("detect.nms_iou_threshold", o.detect.detector.nms_iou_threshold);
  f("detect.class_agnostic_nms", o.detect.detector.class_agnostic_nms);
  f("detect.box_fusion_iou", o.detect.detector.box_fusion_iou);
  f("detect.soft_nms_sigma", o.detect.detector.soft_nms_sigma);
  f("detect.soft_nms_max_iou", o.detect.detector.soft_nms_max_iou);
  f("detect.max_detections", o.detect.detector.max_detections);
  f("detect.near_pass_scale", o.detect.detector.near_pass_scale);
  f("detect.near_pass_min_height_px", o.detect.detector.near_pass_min_height_px);
  f("detect.near_pass_min_image_height_px", o.detect.detector.near_pass_min_image_height_px);
  f("mono.enabled", o.mono.enabled);
  f("mono.keypoint_model", o.mono.keypoint_model);
  f("mono.keypoint_margin", o.mono.keypoints.margin);
  f("mono.keypoint_threads", o.mono.keypoints.threads);
  f("mono.keypoint_turn_wide_crops", o.mono.keypoints.turn_wide_crops);
  f("mono.keypoint_turn_step_deg", o.mono.keypoints.turn_step_deg);
  f("mono.keypoint_turn_min_gain", o.mono.keypoints.turn_min_gain);
  f("mono.max_range_m", o.mono.max_range_m);
  f("mono.outside_stereo_max_range_m", o.mono.outside_stereo_max_range_m);
  f("mono.stereo_view_margin_px", o.mono.stereo_view_margin_px);
  f("mono.min_box_height_px", o.mono.min_box_height_px);
  f("mono.max_reprojection_px", o.mono.max_reprojection_px);
  f("mono.reject_implausible", o.mono.reject_implausible);
  f("mono.pnp.solver", o.mono.pnp.solver);
  f("mono.pnp.assume_upright", o.mono.pnp.assume_upright);
  f("mono.pnp.refine", o.mono.pnp.refine);
  f("mono.pnp.retry_threshold_px", o.mono.pnp.retry_threshold_px);
  f("mono.pnp.keypoint_sigma_px", o.mono.pnp.keypoint_sigma_px);
  f("mono.pnp.max_tilt_deg", o.mono.pnp.max_tilt_deg);
  f("mono.pnp.ground_tolerance_m", o.mono.pnp.ground_tolerance_m);
  f("mono.pnp.max_range_m", o.mono.pnp.max_range_m);
  f("mono.ground_fit", o.mono.ground_fit);
  f("mono.ground.prior_sigma_deg", o.mono.ground.prior_sigma_deg);
  f("mono.ground.max_tilt_deg", o.mono.ground.max_tilt_deg);
  f("mono.ground.min_cones", o.mono.ground.min_cones);
  f("mono.ground.huber_px", o.mono.ground.huber_px);
  f("mono.ground.cone_misfit_px", o.mono.ground.cone_misfit_px);
  f("mono.ground.max_fit_range_m", o.mono.ground.max_fit_range_m);
  f("mono.ground.tilt_walk_deg_per_sqrt_s", o.mono.ground.tilt_walk_deg_per_sqrt_s);
  f("mono.ground.tilt_rate_walk_deg_per_s_per_sqrt_s",
    o.mono.ground.tilt_rate_walk_deg_per_s_per_sqrt_s);
  f("mono.ground.tilt_rate_sigma_deg_per_s", o.mono.ground.tilt_rate_sigma_deg_per_s);
  f("mono.ground.prior_gate_chi2", o.mono.ground.prior_gate_chi2);
  f("mono.stereo_ground", o.mono.stereo_ground);
  f("mono.stereo_cone_ground", o.mono.stereo_cone_ground);
  f("stereo.enabled", o.stereo.enabled);
  f("stereo.max_range_m", o.stereo.max_range_m);
  f("stereo.min_box_height_px", o.stereo.min_box_height_px);
  f("stereo.disparity.mode", o.stereo.disparity.mode);
  f("stereo.disparity.block_size", o.stereo.disparity.block_size);
  f("stereo.disparity.min_disparity", o.stereo.disparity.min_disparity);
  f("stereo.disparity.num_disparities", o.stereo.disparity.num_disparities);
  f("stereo.disparity.uniqueness_ratio", o.stereo.disparity.uniqueness_ratio);
  f("stereo.disparity.speckle_window", o.stereo.disparity.speckle_window);
  f("stereo.disparity.speckle_range", o.stereo.disparity.speckle_range);
  f("stereo.disparity.disp12_max_diff", o.stereo.disparity.disp12_max_diff);
  f("stereo.disparity.pre_filter_cap", o.stereo.disparity.pre_filter_cap);
  f("stereo.cluster.min_saturation", o.stereo.cluster.min_saturation);
  f("stereo.cluster.min_value", o.stereo.cluster.min_value);
  f("stereo.cluster.exposure_percentile", o.stereo.cluster.exposure_percentile);
  f("stereo.cluster.max_points", o.stereo.cluster.max_points);
  f("stereo.cluster.clusters", o.stereo.cluster.clusters);
  f("stereo.cluster.colour_scale_m", o.stereo.cluster.colour_scale_m);
  f("stereo.cluster.kmeans_iterations", o.stereo.cluster.kmeans_iterations);
  f("stereo.cluster.min_points", o.stereo.cluster.min_points);
  f("stereo.cluster.correct_surface_bias", o.stereo.cluster.correct_surface_bias);
  f("stereo.cluster.disparity_sigma_px", o.stereo.cluster.disparity_sigma_px);
  f("stereo.cluster.merge_hue_deg", o.stereo.cluster.merge_hue_deg);
  f("stereo.cluster.hue_tolerance_deg", o.stereo.cluster.hue_tolerance_deg);
  f("stereo.cluster.hue_sigma_deg", o.stereo.cluster.hue_sigma_deg);
  f("stereo.cluster.box_centre_sigma", o.stereo.cluster.box_centre_sigma);
  f("stereo.cluster.refine_disparity", o.stereo.cluster.refine_disparity);
  f("stereo.cluster.fit_disparity_gate_px", o.stereo.cluster.fit_disparity_gate_px);
  f("stereo.ground.min_range_m", o.stereo.ground.min_range_m);
  f("stereo.ground.max_range_m", o.stereo.ground.max_range_m);
  f("stereo.ground.stride_px", o.stereo.ground.stride_px);
  f("stereo.ground.disparity_sigma_px", o.stereo.ground.disparity_sigma_px);
  f("stereo.ground.gate_sigma", o.stereo.ground.gate_sigma);
  f("stereo.ground.max_tilt_deg", o.stereo.ground.max_tilt_deg);
  f("stereo.ground.refine_photometric", o.stereo.ground.refine_photometric);
  f("stereo.ground.photometric_blur_px", o.stereo.ground.photometric_blur_px);
  f("stereo.ground.max_refine_step_deg", o.stereo.ground.max_refine_step_deg);
  f("stereo.ground.min_texture_ratio", o.stereo.ground.min_texture_ratio);
  f("stereo.ground.refined_pitch_floor_deg", o.stereo.ground.refined_pitch_floor_deg);
  f("stereo.ground.refined_roll_floor_deg", o.stereo.ground.refined_roll_floor_deg);
  f("stereo.cone_ground.min_range_m", o.stereo.cone_ground.min_range_m);
  f("stereo.cone_ground.max_range_m", o.stereo.cone_ground.max_range_m);
  f("stereo.cone_ground.min_cones", o.stereo.cone_ground.min_cones);
  f("stereo.cone_ground.height_sigma_m", o.stereo.cone_ground.height_sigma_m);
  f("stereo.cone_ground.height_sigma_per_m", o.stereo.cone_ground.height_sigma_per_m);
  f("stereo.cone_ground.offset_sigma_m", o.stereo.cone_ground.offset_sigma_m);
  f("stereo.cone_ground.gate_sigma", o.stereo.cone_ground.gate_sigma);
  f("stereo.cone_ground.max_tilt_deg", o.stereo.cone_ground.max_tilt_deg);
  f("stereo.cone_ground.pitch_floor_deg", o.stereo.cone_ground.pitch_floor_deg);
  f("stereo.cone_ground.roll_floor_deg", o.stereo.cone_ground.roll_floor_deg);
  f("merge.gate_m", o.merge.gate_m);
  f("merge.min_sigma_m", o.merge.min_sigma_m);
  f("output.csv", o.output.csv);
  f("output.fsync", o.output.fsync);
  f("output.annotate_every", o.output.annotate_every);
}

const std::map<std::string, mono::PnpSolver> kSolvers = {
    {"ippe", mono::PnpSolver::kIppe},
    {"sqpnp", mono::PnpSolver::kSqpnp},
    {"iterative", mono::PnpSolver::kIterative}};
const std::map<std::string, stereo::DisparityOptions::Mode> kModes = {
    {"sgbm", stereo::DisparityOptions::Mode::kSgbm},
    {"sgbm_3way", stereo::DisparityOptions::Mode::kSgbm3Way},
    {"hh", stereo::DisparityOptions::Mode::kHh}};

template <typename E>
std::string enum_name(const std::map<std::string, E>& names, E value) {
  for (const auto& [n, v] : names)
    if (v == value) return n;
  return "?";
}

template <typename E>
std::string enum_choices(const std::map<std::string, E>& names) {
  std::string out;
  for (const auto& kv : names) out += (out.empty() ? "" : ", ") + kv.first;
  return out;
}

/// Reads one YAML scalar into a field, throwing ConfigError on a type mismatch.
struct Reader {
  const std::string& file;
  const std::map<std::string, YAML::Node>& leaves;
  std::vector<std::string>& seen;

  const YAML::Node* find(const char* key) {
    const auto it = leaves.find(key);
    if (it == leaves.end()) return nullptr;
    seen.push_back(key);
    if (!it->second.IsScalar()) throw core::ConfigError(file, key, "must be a single value");
    return &it->second;
  }
  template <typename T>
  T as(const YAML::Node& n, const char* key, const char* what) {
    try {
      return n.as<T>();
    } catch (const YAML::Exception&) {
      throw core::ConfigError(file, key,
                              std::string("must be ") + what + ", got '" + n.Scalar() + "'");
    }
  }
  void operator()(const char* key, int& v) {
    if (const auto* n = find(key)) v = as<int>(*n, key, "an integer");
  }
  void operator()(const char* key, double& v) {
    if (const auto* n = find(key)) {
      v = as<double>(*n, key, "a number");
      if (!std::isfinite(v)) throw core::ConfigError(file, key, "must be finite");
    }
  }
  void operator()(const char* key, bool& v) {
    if (const auto* n = find(key)) v = as<bool>(*n, key, "true or false");
  }
  void operator()(const char* key, std::string& v) {
    if (const auto* n = find(key)) v = n->Scalar();
  }
  template <typename E>
  void read_enum(const char* key, E& v, const std::map<std::string, E>& names) {
    if (const auto* n = find(key)) {
      const auto it = names.find(n->Scalar());
      if (it == names.end())
        throw core::ConfigError(
            file, key, "unknown value '" + n->Scalar() + "' (" + enum_choices(names) + ")");
      v = it->second;
    }
  }
  void operator()(const char* key, mono::PnpSolver& v) { read_enum(key, v, kSolvers); }
  void operator()(const char* key, stereo::DisparityOptions::Mode& v) { read_enum(key, v, kModes); }
};

/// Flattens nested mappings into dotted keys; sequences and scalars are leaves.
void flatten(const YAML::Node& node, const std::string& prefix, const std::string& file,
             std::map<std::string, YAML::Node>& out) {
  for (const auto& kv : node) {
    std::string key;
    try {
      key = kv.first.as<std::string>();
    } catch (const YAML::Exception&) {
      throw core::ConfigError(file, prefix, "keys must be strings");
    }
    const std::string full = prefix.empty() ? key : prefix + "." + key;
    if (kv.second.IsMap())
      flatten(kv.second, full, file, out);
    else
      out[full] = kv.second;
  }
}

/// Which key of the YAML a validate() message is about (messages start with "key: ").
std::string key_of(const std::string& why) {
  const auto colon = why.find(": ");
  return colon == std::string::npos ? "" : why.substr(0, colon);
}

}  // namespace

std::string TimeOptions::validate() const {
  if (std::string why = clock.validate(); !why.empty()) return "time." + why;
  if (stereo_history < 1) return "time.stereo_history: must be at least 1";
  return "";
}

std::string PreprocessOptions::validate() const {
  if (mono_binning < 1 || mono_binning > 4) return "preprocess.mono_binning: must be 1..4";
  if (!(horizon_margin_deg >= -10 && horizon_margin_deg <= 45))
    return "preprocess.horizon_margin_deg: must be -10..45 degrees";
  if (crop_row_multiple < 1 || crop_row_multiple > 256)
    return "preprocess.crop_row_multiple: must be 1..256";
  return "";
}

std::string DetectOptions::validate() const {
  if (model.empty()) return "detect.model: must name a model file";
  if (!(ignore_mask_max_covered > 0 && ignore_mask_max_covered <= 1))
    return "detect.ignore_mask_max_covered: must be in (0, 1]";
  const std::string why = detector.validate();
  if (!why.empty()) return key_of(why).empty() ? "detect: " + why : "detect." + why;
  return "";
}

std::string MonoPipelineOptions::validate() const {
  if (std::string why = keypoints.validate(); !why.empty()) return "mono.keypoint_" + why;
  if (std::string why = pnp.validate(); !why.empty()) return "mono.pnp." + why;
  if (std::string why = ground.validate(); !why.empty()) return "mono.ground." + why;
  if (!(max_range_m > 0)) return "mono.max_range_m: must be positive";
  if (!(outside_stereo_max_range_m >= max_range_m))
    return "mono.outside_stereo_max_range_m: must be at least mono.max_range_m";
  if (!(min_box_height_px >= 0)) return "mono.min_box_height_px: must not be negative";
  if (!(max_reprojection_px > 0)) return "mono.max_reprojection_px: must be positive";
  return "";
}

std::string StereoPipelineOptions::validate() const {
  if (std::string why = disparity.validate(); !why.empty()) return "stereo.disparity." + why;
  if (std::string why = cluster.validate(); !why.empty()) return "stereo.cluster." + why;
  if (std::string why = ground.validate(); !why.empty()) return "stereo.ground." + why;
  if (std::string why = cone_ground.validate(); !why.empty()) return "stereo.cone_ground." + why;
  if (!(max_range_m > 0)) return "stereo.max_range_m: must be positive";
  if (!(min_box_height_px >= 0)) return "stereo.min_box_height_px: must not be negative";
  return "";
}

std::string MergeOptions::validate() const {
  if (!(gate_m > 0)) return "merge.gate_m: must be positive";
  if (!(min_sigma_m > 0)) return "merge.min_sigma_m: must be positive";
  return "";
}

std::string OutputOptions::validate() const {
  if (annotate_every < 0) return "output.annotate_every: must not be negative";
  return "";
}

std::string PipelineOptions::validate() const {
  if (threads < 1 || threads > 2) return "threads: must be 1 or 2";
  if (opencv_threads < 0 || opencv_threads > 256) return "opencv_threads: must be 0..256";
  for (const std::string& why :
       {time.validate(), preprocess.validate(), detect.validate(), mono.validate(),
        stereo.validate(), merge.validate(), output.validate()})
    if (!why.empty()) return why;
  if (!mono.enabled && !stereo.enabled) return "mono.enabled: at least one pipeline must be on";
  return "";
}

PipelineOptions parse_pipeline_config(const std::string& yaml_text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw core::ConfigError(source, "", std::string("not valid YAML: ") + e.what());
  }
  PipelineOptions o;
  if (root.IsNull()) return o;  // an empty file: all defaults
  if (!root.IsMap()) throw core::ConfigError(source, "", "must be a mapping of keys");
  std::map<std::string, YAML::Node> leaves;
  flatten(root, "", source, leaves);
  std::vector<std::string> seen;
  for_each_field(o, Reader{source, leaves, seen});
  for (const auto& kv : leaves)
    if (std::find(seen.begin(), seen.end(), kv.first) == seen.end())
      throw core::ConfigError(source, kv.first, "unknown key (see conesight run --print-config)");
  if (std::string why = o.validate(); !why.empty()) {
    const std::string key = key_of(why);
    throw core::ConfigError(source, key, key.empty() ? why : why.substr(key.size() + 2));
  }
  return o;
}

PipelineOptions load_pipeline_config(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw core::ConfigError(file.string(), "", "cannot read the file");
  std::stringstream text;
  text << in.rdbuf();
  return parse_pipeline_config(text.str(), file.string());
}

std::string pipeline_config_to_yaml(const PipelineOptions& options) {
  PipelineOptions o = options;
  YAML::Node root(YAML::NodeType::Map);
  auto node_at = [&root](const std::string& key) {
    std::vector<std::string> parts;
    std::string part;
    std::stringstream ss(key);
    while (std::getline(ss, part, '.')) parts.push_back(part);
    // yaml-cpp nodes are handles: walk down by reassigning a handle copy.
    std::vector<YAML::Node> chain{root};
    for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
      YAML::Node child = chain.back()[parts[i]];
      if (!child.IsMap()) child = YAML::Node(YAML::NodeType::Map);
      chain.back()[parts[i]] = child;
      chain.push_back(chain.back()[parts[i]]);
    }
    return std::pair{chain.back(), parts.back()};
  };
  struct Writer {
    decltype(node_at)& at;
    void operator()(const char* key, int v) {
      auto [n, k] = at(key);
      n[k] = v;
    }
    void operator()(const char* key, double v) {
      auto [n, k] = at(key);
      // Shortest text that reads back to the same double (0.3, not 0.29999999999999999).
      char buf[32];
      const auto res = std::to_chars(buf, buf + sizeof(buf), v);
      n[k] = std::string(buf, res.ptr);
    }
    void operator()(const char* key, bool v) {
      auto [n, k] = at(key);
      n[k] = v;
    }
    void operator()(const char* key, const std::string& v) {
      auto [n, k] = at(key);
      n[k] = v;
    }
    void operator()(const char* key, mono::PnpSolver v) {
      auto [n, k] = at(key);
      n[k] = enum_name(kSolvers, v);
    }
    void operator()(const char* key, stereo::DisparityOptions::Mode v) {
      auto [n, k] = at(key);
      n[k] = enum_name(kModes, v);
    }
  };
  for_each_field(o, Writer{node_at});
  YAML::Emitter out;
  out << root;
  return std::string("# conesight pipeline configuration (docs/pipeline.md)\n") + out.c_str() +
         "\n";
}

fs::path resolve_model_path(const std::string& path) {
  const fs::path p(path);
  std::error_code ec;
  if (p.empty() || p.is_absolute() || fs::exists(p, ec)) return p;
#ifdef CONESIGHT_PROJECT_DIR
  const fs::path in_tree = fs::path(CONESIGHT_PROJECT_DIR) / p;
  if (fs::exists(in_tree, ec)) return in_tree;
#endif
  return p;
}

}  // namespace conesight::pipeline
