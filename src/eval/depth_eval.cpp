#include "conesight/eval/depth_eval.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>

#include "conesight/core/random.h"

namespace conesight::eval {
namespace {

using core::Vec2;
using core::Vec3;

constexpr std::size_t kMaxFailureExamples = 5;

void record_failure(PipelineReport& r, const std::string& why) {
  ++r.failed;
  if (r.failure_examples.size() < kMaxFailureExamples) r.failure_examples.push_back(why);
}

bool scorable(const core::ConeLabel& l, const DepthEvalOptions& o) {
  return l.upright && l.occlusion <= o.max_occlusion && l.truncation <= o.max_truncation &&
         l.box.height() >= o.min_box_height_px && l.distance_m <= o.max_distance_m;
}

nlohmann::json bins_json(const std::vector<DistanceBin>& bins) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& b : bins)
    out.push_back({{"lo", b.lo},
                   {"hi", b.hi},
                   {"n", b.n},
                   {"mean_abs_error_m", b.mean_abs_error_m},
                   {"std_error_m", b.std_error_m},
                   {"max_abs_error_m", b.max_abs_error_m}});
  return out;
}

nlohmann::json pipeline_json(const PipelineReport& r) {
  double sum = 0;
  for (const auto& c : r.cones) sum += c.error_m;
  nlohmann::json cones = nlohmann::json::array();
  for (const auto& c : r.cones)
    cones.push_back({{"frame", c.frame},
                     {"cone_id", c.cone_id},
                     {"distance_m", c.distance_m},
                     {"error_m", c.error_m},
                     {"range_error_m", c.range_error_m},
                     {"outlier", c.outlier}});
  return {{"bins", bins_json(r.bins)},
          {"cones", cones},
          {"attempted", r.attempted},
          {"failed", r.failed},
          {"scored", r.cones.size()},
          {"mean_abs_error_m", r.cones.empty() ? 0.0 : sum / r.cones.size()},
          {"failure_examples", r.failure_examples}};
}

// A frame's tilt as JSON, its squared errors summed into se (pitch, roll) and n.
nlohmann::json tilt_json(const TiltRecord& g, double se[2], int& n) {
  nlohmann::json f = {{"frame", g.frame},
                      {"pitch_deg", g.pitch_deg},
                      {"roll_deg", g.roll_deg},
                      {"sigma_pitch_deg", g.sigma_pitch_deg},
                      {"sigma_roll_deg", g.sigma_roll_deg}};
  if (g.has_truth) {
    f["true_pitch_deg"] = g.true_pitch_deg;
    f["true_roll_deg"] = g.true_roll_deg;
    se[0] += std::pow(g.pitch_deg - g.true_pitch_deg, 2);
    se[1] += std::pow(g.roll_deg - g.true_roll_deg, 2);
    ++n;
  }
  return f;
}

// A stereo tilt estimate of frame `index` as a record, with the body's true attitude.
StereoGroundRecord tilt_record(int index, const stereo::GroundPlaneEstimate& g, bool has_truth,
                               const Vec3& true_rpy) {
  StereoGroundRecord rec;
  rec.frame = index;
  rec.pitch_deg = g.pitch_rad * 180 / M_PI;
  rec.roll_deg = g.roll_rad * 180 / M_PI;
  rec.sigma_pitch_deg = std::sqrt(g.covariance(0, 0)) * 180 / M_PI;
  rec.sigma_roll_deg = std::sqrt(g.covariance(1, 1)) * 180 / M_PI;
  rec.has_truth = has_truth;
  rec.true_roll_deg = true_rpy(0) * 180 / M_PI;
  rec.true_pitch_deg = true_rpy(1) * 180 / M_PI;
  return rec;
}

// The frame's stereo measurements of the tilt (the road's, the cones'), those there are.
std::vector<mono::GroundPrior> stereo_tilts(const std::optional<stereo::GroundPlaneEstimate>& a,
                                            const std::optional<stereo::GroundPlaneEstimate>& b) {
  std::vector<mono::GroundPrior> out;
  for (const auto* g : {&a, &b})
    if (*g) out.push_back({Vec2((*g)->pitch_rad, (*g)->roll_rad), (*g)->covariance});
  return out;
}

double mean_error(const std::vector<ConeError>& cones, bool outliers_only) {
  double s = 0;
  int n = 0;
  for (const auto& c : cones) {
    if (outliers_only && !c.outlier) continue;
    s += c.error_m;
    ++n;
  }
  return n ? s / n : 0.0;
}

}  // namespace

std::string DepthEvalOptions::validate() const {
  if (keypoint_noise_px < 0) return "keypoint_noise_px: must not be negative";
  if (outlier_fraction < 0 || outlier_fraction > 1) return "outlier_fraction: must be 0..1";
  if (!(outlier_min >= 0 && outlier_max >= outlier_min))
    return "outlier_min/outlier_max: need 0 <= min <= max";
  if (box_jitter < 0 || box_jitter > 0.5) return "box_jitter: must be 0..0.5";
  if (!(bin_width_m > 0)) return "bin_width_m: must be positive";
  if (!(max_distance_m > 0)) return "max_distance_m: must be positive";
  if (!(nondim_max_distance_m > 0)) return "nondim_max_distance_m: must be positive";
  for (const std::string& why : {pnp.validate(), ground.validate(), ground_plane.validate(),
                                 cone_ground.validate(), disparity.validate(), cluster.validate()})
    if (!why.empty()) return why;
  return "";
}

std::vector<DistanceBin> bin_errors(const std::vector<ConeError>& cones, double bin_width_m,
                                    double max_distance_m) {
  const int nbins = static_cast<int>(std::ceil(max_distance_m / bin_width_m));
  std::vector<std::vector<double>> errs(nbins);
  for (const auto& c : cones) {
    const int b = static_cast<int>(c.distance_m / bin_width_m);
    if (b >= 0 && b < nbins) errs[b].push_back(c.error_m);
  }
  std::vector<DistanceBin> bins;
  for (int b = 0; b < nbins; ++b) {
    if (errs[b].empty()) continue;
    DistanceBin bin;
    bin.lo = b * bin_width_m;
    bin.hi = (b + 1) * bin_width_m;
    bin.n = static_cast<int>(errs[b].size());
    double s = 0, s2 = 0;
    for (double e : errs[b]) {
      s += e;
      s2 += e * e;
      bin.max_abs_error_m = std::max(bin.max_abs_error_m, e);
    }
    bin.mean_abs_error_m = s / bin.n;
    bin.std_error_m =
        std::sqrt(std::max(0.0, s2 / bin.n - bin.mean_abs_error_m * bin.mean_abs_error_m));
    bins.push_back(bin);
  }
  return bins;
}

double max_error_slope(const std::vector<DistanceBin>& bins, double max_distance_m, int min_n) {
  double sxx = 0, sxy = 0;
  for (const auto& b : bins) {
    if (b.n < min_n || b.hi > max_distance_m + 1e-9) continue;
    const double x = (b.lo + b.hi) / 2;
    sxx += x * x;
    sxy += x * b.max_abs_error_m;
  }
  return sxx > 0 ? sxy / sxx : 0.0;
}

namespace {

// Each edge moves by up to `jitter` of the box's size, as a detector's box would.
core::Box jitter_box(core::Box box, double jitter, core::Rng& rng) {
  const double w = box.width(), h = box.height();
  box.x_min += rng.uniform(-1, 1) * jitter * w;
  box.x_max += rng.uniform(-1, 1) * jitter * w;
  box.y_min += rng.uniform(-1, 1) * jitter * h;
  box.y_max += rng.uniform(-1, 1) * jitter * h;
  return box;
}

}  // namespace

DepthEvalReport evaluate_depth_oracle(const io::RecordingReader& recording,
                                      const DepthEvalOptions& o,
                                      const std::function<void(int, int)>& progress,
                                      const keypoints::KeypointDetector* keypoint_model) {
  const std::string why = o.validate();
  if (!why.empty()) throw std::invalid_argument("depth evaluation options: " + why);
  const core::Rig& rig = recording.rig();
  if (rig.mono.empty()) throw std::runtime_error("the recording's rig has no mono camera");
  if (rig.stereo.left.empty()) throw std::runtime_error("the recording's rig has no stereo pair");

  const core::CameraConfig& mono_cfg = rig.camera(rig.mono);
  const core::CameraModel mono_cam = mono_cfg.model();
  mono::PnpOptions no_retry = o.pnp;
  no_retry.retry_threshold_px = 1e12;
  const mono::PnpLocalizer pnp(mono_cam, mono_cfg.T_vehicle_camera, o.pnp);
  const mono::PnpLocalizer pnp_plain(mono_cam, mono_cfg.T_vehicle_camera, no_retry);
  mono::GroundFitOptions ground_options = o.ground;
  ground_options.keypoint_sigma_px = o.pnp.keypoint_sigma_px;
  const mono::GroundFitter ground(mono_cam, mono_cfg.T_vehicle_camera, ground_options);
  mono::GroundTracker tracker(ground_options);
  mono::GroundTracker tracker_mono_only(ground_options);  // for "without_stereo_ground"

  const stereo::StereoRectifier rect(rig);
  const stereo::DisparityEstimator sgm(o.disparity);
  stereo::ClusterOptions raw_options = o.cluster;
  raw_options.correct_surface_bias = false;
  const stereo::ConeClusterLocalizer cluster(rect.rectified_camera(), rect.baseline_m(),
                                             rect.T_vehicle_rectified(), o.cluster);
  const stereo::ConeClusterLocalizer cluster_raw(rect.rectified_camera(), rect.baseline_m(),
                                                 rect.T_vehicle_rectified(), raw_options);
  const stereo::GroundPlaneEstimator stereo_ground(rect.rectified_camera(), rect.baseline_m(),
                                                   rect.T_vehicle_rectified(), o.ground_plane);
  const core::CameraConfig& left_cfg = rig.camera(rig.stereo.left);
  const core::CameraModel left_cam = left_cfg.model();
  const core::Transform T_rect_vehicle = rect.T_vehicle_rectified().inverse();
  const core::Mat3 R_rect_left = T_rect_vehicle.linear() * left_cfg.T_vehicle_camera.linear();
  // Boxes are labelled in the raw left image; carry their corners into the rectified image.
  auto to_rectified = [&](const core::Box& b) {
    if (rect.is_identity()) return b;
    core::Box out{1e9, 1e9, -1e9, -1e9};
    for (double u : {b.x_min, b.x_max})
      for (double v : {b.y_min, b.y_max}) {
        const Vec3 ray = R_rect_left * left_cam.backproject({u, v});
        if (const auto p = rect.rectified_camera().project(ray)) {
          out.x_min = std::min(out.x_min, p->x());
          out.y_min = std::min(out.y_min, p->y());
          out.x_max = std::max(out.x_max, p->x());
          out.y_max = std::max(out.y_max, p->y());
        }
      }
    return out;
  };
  const double noise = o.keypoint_noise_px * mono_cam.width() / 1600.0;
  const double fb = rect.rectified_camera().intrinsics().fx * rect.baseline_m();

  DepthEvalReport report;
  report.mono_focal_px = mono_cam.intrinsics().fx;
  double disparity_err_sum = 0;
  int labelled_frames = 0;
  const int total = recording.size();
  for (int i = 0; i < total; ++i) {
    const auto frame = recording.frame(i, io::LoadOptions{true, true, false});
    if (!frame.ok()) {
      record_failure(report.stereo, frame.error().message);
      if (progress) progress(i + 1, total);
      continue;
    }
    const io::CameraRecord* mono_rec = frame->camera(rig.mono);
    const io::CameraRecord* left_rec = frame->camera(rig.stereo.left);
    const io::CameraRecord* right_rec = frame->camera(rig.stereo.right);
    if ((mono_rec && mono_rec->labels) || (left_rec && left_rec->labels)) ++labelled_frames;
    const Vec3 true_rpy = frame->vehicle
                              ? core::rpy_from_rotation(frame->vehicle->T_world_vehicle.linear())
                              : Vec3::Zero();

    // A stereo tilt of this frame into the report (or its failure); the estimate when there is
    // one.
    auto record_tilt =
        [&](const core::Result<stereo::GroundPlaneEstimate>& g,
            std::vector<StereoGroundRecord>& frames, int& failed,
            std::vector<std::string>& examples) -> std::optional<stereo::GroundPlaneEstimate> {
      if (!g.ok()) {
        ++failed;
        if (examples.size() < kMaxFailureExamples) examples.push_back(g.error().message);
        return std::nullopt;
      }
      frames.push_back(tilt_record(frame->index, *g, frame->vehicle.has_value(), true_rpy));
      return *g;
    };

    // The stereo pair first: its disparity gives the stereo cones and the ground the mono fit
    // leans on.
    const bool stereo_here = left_rec && right_rec && left_rec->labels && left_rec->delivered &&
                             right_rec->delivered && !left_rec->image.empty() &&
                             !right_rec->image.empty();
    cv::Mat l_img, r_img;
    std::optional<core::Result<cv::Mat>> disparity;
    std::vector<core::Box> stereo_boxes;  // every labelled cone's jittered box, rectified
    std::optional<stereo::GroundPlaneEstimate> ground_seen;
    if (stereo_here) {
      rect.rectify(left_rec->image, right_rec->image, l_img, r_img);
      disparity = sgm.compute(l_img, r_img);
      // Every labelled cone's box, as a detector would give them all: a cone in front of
      // another is told by its box.
      for (const auto& l : left_rec->labels->cones) {
        core::Rng rng(core::Rng::derive(o.seed, 2, static_cast<std::uint64_t>(frame->index),
                                        static_cast<std::uint64_t>(l.cone_id)));
        stereo_boxes.push_back(to_rectified(jitter_box(l.box, o.box_jitter, rng)));
      }
      if (o.stereo_ground && o.ground_fit) {
        // As the pipeline does it: the direct fit from the tilt tracked so far, without
        // waiting for the disparity (SGM's own plane drifts by up to a degree on weak texture
        // and is not used).
        const core::TimeNs stamp = frame->stereo_stamp_ns;
        const Vec2 start = o.ground_tracking ? tracker.prior(stamp).pitch_roll : Vec2::Zero();
        ground_seen = record_tilt(stereo_ground.refine(l_img, r_img, start, stereo_boxes),
                                  report.stereo_ground_frames, report.stereo_ground_failed,
                                  report.stereo_ground_failure_examples);
      }
    }

    // The stereo cones next: their feet trace the road's plane for the mono fit.
    std::vector<Vec3> stereo_feet;
    if (stereo_here) {
      if (!disparity->ok()) {
        record_failure(report.stereo, disparity->error().message);
      } else {
        const std::vector<core::Box>& boxes = stereo_boxes;
        // Both localizers share the filter's options, so one exposure serves them.
        const double exposure = cluster.exposure_reference(l_img);
        for (std::size_t b = 0; b < left_rec->labels->cones.size(); ++b) {
          const auto& l = left_rec->labels->cones[b];
          if (!scorable(l, o)) continue;
          const core::Box& box = boxes[b];
          const Vec3 truth_rect = T_rect_vehicle * l.p_cone_in_vehicle;
          for (auto [loc, out] :
               {std::pair{&cluster, &report.stereo},
                std::pair{&cluster_raw, &report.stereo_without_bias_correction}}) {
            ++out->attempted;
            const auto est =
                loc->localize(l_img, r_img, disparity->value(), box, l.cone_class, boxes, exposure);
            if (!est.ok()) {
              record_failure(*out, est.error().message);
              continue;
            }
            ConeError e{frame->index,
                        l.cone_id,
                        l.distance_m,
                        (est->p_cone_in_vehicle - l.p_cone_in_vehicle).norm(),
                        est->p_cone_in_camera.norm() - truth_rect.norm(),
                        false};
            out->cones.push_back(e);
            if (out == &report.stereo) stereo_feet.push_back(est->p_cone_in_vehicle);
            if (out == &report.stereo)
              disparity_err_sum += std::abs(est->p_cone_in_camera.z() - truth_rect.z()) * fb /
                                   (truth_rect.z() * truth_rect.z());
          }
        }
      }
    }
    std::optional<stereo::GroundPlaneEstimate> cone_ground_seen;
    if (o.stereo_cone_ground && o.ground_fit && stereo_here && disparity->ok())
      cone_ground_seen = record_tilt(stereo::ground_tilt_from_cones(stereo_feet, o.cone_ground),
                                     report.cone_ground_frames, report.cone_ground_failed,
                                     report.cone_ground_failure_examples);

    if (mono_rec && mono_rec->labels && mono_rec->delivered) {
      // The network's keypoints for all scorable cones of the frame, in one batch.
      std::vector<core::Result<keypoints::ConeKeypoints>> found;
      if (keypoint_model != nullptr && !mono_rec->image.empty()) {
        std::vector<core::Box> boxes;
        for (const auto& l : mono_rec->labels->cones) {
          if (!scorable(l, o)) continue;
          core::Rng rng(core::Rng::derive(o.seed, 3, static_cast<std::uint64_t>(frame->index),
                                          static_cast<std::uint64_t>(l.cone_id)));
          boxes.push_back(jitter_box(l.box, o.box_jitter, rng));
        }
        found = keypoint_model->detect(mono_rec->image, boxes);
      }
      // All cones of the frame first (the ground fit needs them together), then scored.
      struct Localized {
        mono::ConeObservation obs;
        const core::ConeLabel* label = nullptr;
        bool outlier = false;
        std::vector<mono::ConeEstimate> estimates;  // one per variant that succeeded
      };
      std::vector<Localized> cones;
      const std::pair<const mono::PnpLocalizer*, PipelineReport*> variants[] = {
          {&pnp, &report.mono},
          {&pnp_plain, &report.mono_without_retry},
          {&pnp, &report.mono_without_ground_fit},
          {&pnp, &report.mono_without_stereo_ground}};
      constexpr int kVariants = 4;
      // Which variants run: 2 is the per-cone one, 3 the ground fit without the stereo ground.
      auto runs = [&](int v) {
        return !((v == 2 && !o.ground_fit) ||
                 (v == 3 && !(o.ground_fit && (o.stereo_ground || o.stereo_cone_ground))));
      };
      std::vector<std::vector<mono::ConeObservation>> var_obs(kVariants);
      std::vector<std::vector<mono::ConeEstimate>> var_est(kVariants);
      std::vector<std::vector<const Localized*>> var_cone(kVariants);
      std::size_t scored = 0;
      for (const auto& l : mono_rec->labels->cones) {
        if (!scorable(l, o)) continue;
        core::Rng rng(core::Rng::derive(o.seed, 1, static_cast<std::uint64_t>(frame->index),
                                        static_cast<std::uint64_t>(l.cone_id)));
        Localized c;
        c.label = &l;
        mono::ConeObservation& obs = c.obs;
        obs.cone_class = l.cone_class;
        int visible = 0;
        if (keypoint_model != nullptr) {
          if (scored >= found.size() || !found[scored].ok()) {
            ++scored;
            continue;
          }
          obs.keypoints = found[scored++]->points;
          visible = core::kNumKeypoints;
        } else {
          for (int k = 0; k < core::kNumKeypoints; ++k) {
            obs.keypoints[k] = l.keypoints[k].pixel + Vec2(rng.normal(), rng.normal()) * noise;
            obs.valid[k] = l.keypoints[k].visible;
            visible += obs.valid[k];
          }
        }
        c.outlier = keypoint_model == nullptr && rng.bernoulli(o.outlier_fraction);
        if (c.outlier) {
          const int k = rng.uniform_int(0, core::kNumKeypoints - 1);
          const double a = rng.uniform(0, 2 * M_PI);
          const double m = rng.uniform(o.outlier_min, o.outlier_max) * l.box.height();
          obs.keypoints[k] += Vec2(std::cos(a), std::sin(a)) * m;
        }
        if (visible < 4) continue;
        cones.push_back(std::move(c));
      }
      for (const Localized& c : cones)
        for (int v = 0; v < kVariants; ++v) {
          if (!runs(v)) continue;
          ++variants[v].second->attempted;
          const auto est = variants[v].first->localize(c.obs);
          if (!est.ok()) {
            record_failure(*variants[v].second, est.error().message);
            continue;
          }
          var_obs[v].push_back(c.obs);
          var_est[v].push_back(*est);
          var_cone[v].push_back(&c);
        }
      for (int v = 0; v < kVariants; ++v) {
        if (!runs(v)) continue;
        if (o.ground_fit && v == 3) {
          const core::TimeNs stamp = frame->stereo_stamp_ns;
          const auto fit =
              ground.fit(var_obs[v], var_est[v],
                         o.ground_tracking ? tracker_mono_only.prior(stamp) : mono::GroundPrior{});
          if (fit.ok()) {
            tracker_mono_only.update(*fit, stamp);
            var_est[v] = fit->cones;
          }
        }
        if (o.ground_fit && v == 0) {
          const core::TimeNs stamp = frame->stereo_stamp_ns;
          const mono::GroundPrior prior =
              o.ground_tracking ? tracker.prior(stamp) : mono::GroundPrior{};
          const auto fit = ground.fit(var_obs[v], var_est[v], prior,
                                      stereo_tilts(ground_seen, cone_ground_seen));
          ++(fit.ok() ? report.ground_fits : report.ground_fits_failed);
          if (fit.ok()) {
            tracker.update(*fit, stamp);
            GroundFitRecord g;
            g.frame = frame->index;
            g.cones = fit->cones_used;
            g.prior_rejected = fit->prior_rejected;
            g.stereo_tilts_rejected = static_cast<int>(
                std::count(fit->measurements_used.begin(), fit->measurements_used.end(), false));
            g.pitch_deg = fit->pitch_rad * 180 / M_PI;
            g.roll_deg = fit->roll_rad * 180 / M_PI;
            g.sigma_pitch_deg = std::sqrt(fit->covariance(0, 0)) * 180 / M_PI;
            g.sigma_roll_deg = std::sqrt(fit->covariance(1, 1)) * 180 / M_PI;
            if (frame->vehicle) {
              g.has_truth = true;
              g.true_roll_deg = true_rpy(0) * 180 / M_PI;
              g.true_pitch_deg = true_rpy(1) * 180 / M_PI;
            }
            report.ground_fit_frames.push_back(g);
          }
          if (fit.ok()) var_est[v] = fit->cones;
        }
        for (std::size_t j = 0; j < var_est[v].size(); ++j) {
          const core::ConeLabel& l = *var_cone[v][j]->label;
          const mono::ConeEstimate& est = var_est[v][j];
          variants[v].second->cones.push_back(ConeError{
              frame->index, l.cone_id, l.distance_m,
              (est.p_cone_in_camera - l.p_cone_in_camera).norm(),
              est.p_cone_in_camera.norm() - l.p_cone_in_camera.norm(), var_cone[v][j]->outlier});
        }
      }
    }

    if (progress) progress(i + 1, total);
  }
  if (labelled_frames == 0)
    throw std::runtime_error(recording.directory().string() +
                             ": no ground-truth labels (labels/*.json) to evaluate against");
  report.frames = total;
  for (PipelineReport* r :
       {&report.mono, &report.mono_without_retry, &report.mono_without_ground_fit,
        &report.mono_without_stereo_ground, &report.stereo, &report.stereo_without_bias_correction})
    r->bins = bin_errors(r->cones, o.bin_width_m, o.max_distance_m);
  report.mono_nondim_constant =
      report.mono_focal_px * max_error_slope(report.mono.bins, o.nondim_max_distance_m);
  report.nondim_max_distance_m = o.nondim_max_distance_m;
  report.stereo_effective_disparity_error_px =
      report.stereo.cones.empty() ? 0.0 : disparity_err_sum / report.stereo.cones.size();
  return report;
}

nlohmann::json to_json(const DepthEvalReport& r) {
  nlohmann::json mono = pipeline_json(r.mono);
  mono["nondim_constant"] = r.mono_nondim_constant;
  mono["focal_px"] = r.mono_focal_px;
  mono["without_retry"] = pipeline_json(r.mono_without_retry);
  mono["without_retry"]["nondim_constant"] =
      r.mono_focal_px * max_error_slope(r.mono_without_retry.bins, r.nondim_max_distance_m);
  mono["nondim_max_distance_m"] = r.nondim_max_distance_m;
  if (!r.mono_without_ground_fit.cones.empty() || r.mono_without_ground_fit.attempted > 0) {
    mono["without_ground_fit"] = pipeline_json(r.mono_without_ground_fit);
    mono["without_ground_fit"]["nondim_constant"] =
        r.mono_focal_px * max_error_slope(r.mono_without_ground_fit.bins, r.nondim_max_distance_m);
  }
  if (r.mono_without_stereo_ground.attempted > 0) {
    mono["without_stereo_ground"] = pipeline_json(r.mono_without_stereo_ground);
    mono["without_stereo_ground"]["nondim_constant"] =
        r.mono_focal_px *
        max_error_slope(r.mono_without_stereo_ground.bins, r.nondim_max_distance_m);
  }
  nlohmann::json frames = nlohmann::json::array();
  double se[2] = {0, 0};
  int n_truth = 0, rejected = 0, stereo_rejected = 0;
  for (const GroundFitRecord& g : r.ground_fit_frames) {
    rejected += g.prior_rejected ? 1 : 0;
    stereo_rejected += g.stereo_tilts_rejected > 0 ? 1 : 0;
    nlohmann::json f = tilt_json(g, se, n_truth);
    f["cones"] = g.cones;
    f["prior_rejected"] = g.prior_rejected;
    f["stereo_tilts_rejected"] = g.stereo_tilts_rejected;
    frames.push_back(f);
  }
  mono["ground_fits"] = {{"frames_fitted", r.ground_fits},
                         {"frames_failed", r.ground_fits_failed},
                         {"frames_prior_rejected", rejected},
                         {"frames_stereo_tilt_rejected", stereo_rejected},
                         {"frames", frames}};
  if (n_truth > 0) {
    mono["ground_fits"]["rms_pitch_error_deg"] = std::sqrt(se[0] / n_truth);
    mono["ground_fits"]["rms_roll_error_deg"] = std::sqrt(se[1] / n_truth);
  }
  // The retry is a per-cone mechanism: compare it on per-cone solutions; the final figure is
  // the ground fit's.
  const bool fitted = r.mono_without_ground_fit.attempted > 0;
  mono["outlier_cones_mean_abs_error_m"] = {
      {"with_retry", mean_error(fitted ? r.mono_without_ground_fit.cones : r.mono.cones, true)},
      {"without_retry", mean_error(r.mono_without_retry.cones, true)},
      {"final", mean_error(r.mono.cones, true)}};
  nlohmann::json stereo = pipeline_json(r.stereo);
  stereo["effective_disparity_error_px"] = r.stereo_effective_disparity_error_px;
  stereo["without_bias_correction"] = pipeline_json(r.stereo_without_bias_correction);
  if (!r.stereo_ground_frames.empty() || r.stereo_ground_failed > 0) {
    nlohmann::json gf = nlohmann::json::array();
    double se_stereo[2] = {0, 0};
    int n_stereo = 0;
    for (const StereoGroundRecord& g : r.stereo_ground_frames)
      gf.push_back(tilt_json(g, se_stereo, n_stereo));
    // Every recorded frame is the direct fit's (what the mono fit leans on); the others failed,
    // most for too little texture on the road.
    stereo["ground"] = {{"frames_refined", r.stereo_ground_frames.size()},
                        {"frames_failed", r.stereo_ground_failed},
                        {"failure_examples", r.stereo_ground_failure_examples},
                        {"frames", gf}};
    if (n_stereo > 0) {
      stereo["ground"]["refined_rms_pitch_error_deg"] = std::sqrt(se_stereo[0] / n_stereo);
      stereo["ground"]["refined_rms_roll_error_deg"] = std::sqrt(se_stereo[1] / n_stereo);
    }
  }
  if (!r.cone_ground_frames.empty() || r.cone_ground_failed > 0) {
    nlohmann::json gf = nlohmann::json::array();
    double se[2] = {0, 0};
    int n = 0;
    for (const StereoGroundRecord& g : r.cone_ground_frames) gf.push_back(tilt_json(g, se, n));
    stereo["cone_ground"] = {{"frames_fitted", r.cone_ground_frames.size()},
                             {"frames_failed", r.cone_ground_failed},
                             {"failure_examples", r.cone_ground_failure_examples},
                             {"frames", gf}};
    if (n > 0) {
      stereo["cone_ground"]["rms_pitch_error_deg"] = std::sqrt(se[0] / n);
      stereo["cone_ground"]["rms_roll_error_deg"] = std::sqrt(se[1] / n);
    }
  }
  return {{"frames", r.frames}, {"mono", mono}, {"stereo", stereo}};
}

Plot depth_error_plot(const DepthEvalReport& r) {
  Plot p;
  p.title = "Depth error vs distance (oracle inputs)";
  p.x_label = "distance to the cone [m]";
  p.y_label = "error [m]";
  auto add = [&](const PipelineReport& rep, const std::string& name, cv::Scalar colour) {
    Series mean{name + " mean abs error", {}, {}, colour, true, true};
    Series mx{name + " max abs error", {}, {}, colour * 0.6, true, false};
    for (const auto& b : rep.bins) {
      mean.x.push_back((b.lo + b.hi) / 2);
      mean.y.push_back(b.mean_abs_error_m);
      mx.x.push_back((b.lo + b.hi) / 2);
      mx.y.push_back(b.max_abs_error_m);
    }
    p.series.push_back(mean);
    p.series.push_back(mx);
  };
  add(r.mono, "mono", cv::Scalar(200, 90, 20));
  add(r.stereo, "stereo", cv::Scalar(30, 150, 30));
  p.references.push_back({"requirement 0.5 m", 0.5, cv::Scalar(40, 40, 220)});
  p.x_min = 0;
  p.x_max = 30;
  p.y_min = 0;
  p.y_max = 1.5;
  return p;
}

}  // namespace conesight::eval
