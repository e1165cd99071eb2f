#include "conesight/pipeline/pipeline.h"

#include <chrono>
#include <cstdio>
#include <future>
#include <map>
#include <opencv2/core/utility.hpp>
#include <optional>
#include <stdexcept>

#include "conesight/detect/detector.h"
#include "conesight/detect/image_mask.h"
#include "conesight/mono/pnp.h"
#include "conesight/stereo/cone_cluster.h"
#include "conesight/stereo/disparity.h"

namespace conesight::pipeline {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

std::string fixed(double v, int digits = 1) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

/// The tallest cone's height plus a margin: a camera lower than this can see cone tops above
/// the horizon, so its rows above the horizon are not cut.
constexpr double kMinCameraHeightForCropM = 0.6;

const cv::Mat* delivered_image(const io::FrameRecord& frame, const std::string& camera) {
  if (camera.empty()) return nullptr;
  const io::CameraRecord* rec = frame.camera(camera);
  if (rec == nullptr || !rec->delivered || rec->image.empty()) return nullptr;
  return &rec->image;
}

/// What the stereo thread hands back.
struct StereoOutput {
  std::vector<ConeMeasurement> cones;
  std::map<std::string, int> rejected;
  std::vector<std::string> warnings;
  double disparity_ms = 0, cluster_ms = 0;
  std::optional<stereo::GroundPlaneEstimate> road;  ///< the road's tilt (mono.stereo_ground)
  double road_ms = 0;
};

/// What the stereo thread waits for after its disparity: the detector's stereo boxes, and
/// whether this frame's mono ground fit will want the road's tilt (it has mono cones).
struct StereoWork {
  std::vector<detect::Detection> boxes;
  bool road_wanted = false;
};

}  // namespace

struct Pipeline::Impl {
  core::Rig rig;
  PipelineOptions options;
  PipelineStages stages;
  std::optional<detect::Detector> detector;
  std::optional<keypoints::KeypointDetector> keypoint_net;
  std::unique_ptr<TimeTreatment> time;
  std::vector<std::string> notes;

  bool mono_on = false, stereo_on = false;
  core::CameraModel mono_camera;
  std::unique_ptr<mono::PnpLocalizer> pnp;
  std::unique_ptr<mono::GroundFitter> ground;
  std::unique_ptr<mono::GroundTracker> ground_tracker;
  DetectorView mono_view, stereo_view;
  std::optional<detect::ImageMask> mono_mask, stereo_mask;  // detect.*_ignore_mask

  std::unique_ptr<stereo::StereoRectifier> rectifier;
  std::unique_ptr<stereo::DisparityEstimator> sgm;
  std::unique_ptr<stereo::ConeClusterLocalizer> cluster;
  std::unique_ptr<stereo::GroundPlaneEstimator> stereo_ground;

  void plan_views();
  /// The disparity, then each box's cone, then (with `road_start`, the tracked tilt, where the
  /// work wants it) the road's tilt: all on the stereo thread.
  StereoOutput run_stereo(const cv::Mat& left, const cv::Mat& right,
                          std::shared_future<StereoWork> work,
                          std::optional<core::Vec2> road_start) const;
};

void Pipeline::Impl::plan_views() {
  const PreprocessOptions& p = options.preprocess;
  double mono_row = 0, stereo_row = 0;
  if (mono_on) {
    const core::CameraConfig& cfg = rig.camera(rig.mono);
    const core::CameraModel binned = mono_camera.binned(p.mono_binning);
    if (p.crop_above_horizon && cfg.T_vehicle_camera.translation().z() > kMinCameraHeightForCropM)
      mono_row = horizon_row(binned, cfg.T_vehicle_camera, p.horizon_margin_deg);
  }
  if (stereo_on) {
    if (p.crop_above_horizon &&
        rectifier->T_vehicle_rectified().translation().z() > kMinCameraHeightForCropM)
      stereo_row = horizon_row(rectifier->rectified_camera(), rectifier->T_vehicle_rectified(),
                               p.horizon_margin_deg);
  }
  if (mono_on) {
    mono_view = plan_view(mono_camera.width(), mono_camera.height(), p.mono_binning, mono_row,
                          p.crop_row_multiple);
  }
  if (stereo_on) {
    const core::CameraModel& c = rectifier->rectified_camera();
    stereo_view = plan_view(c.width(), c.height(), 1, stereo_row, p.crop_row_multiple);
  }
  // Equal sizes let the detector run both images as one batch: keep the larger of the two.
  if (mono_on && stereo_on && options.detect.batch && mono_view.width == stereo_view.width &&
      mono_camera.height() / p.mono_binning == rectifier->rectified_camera().height()) {
    const double row = std::min(mono_row, stereo_row);
    mono_view = plan_view(mono_camera.width(), mono_camera.height(), p.mono_binning, row,
                          p.crop_row_multiple);
    stereo_view = plan_view(rectifier->rectified_camera().width(),
                            rectifier->rectified_camera().height(), 1, row, p.crop_row_multiple);
  }
  if (mono_on)
    notes.push_back("mono detector input: " + std::to_string(mono_view.width) + "x" +
                    std::to_string(mono_view.height) + " (binned " +
                    std::to_string(mono_view.binning) + "x, rows from " +
                    std::to_string(mono_view.y0) + "; horizon + margin at row " + fixed(mono_row) +
                    ")");
  if (stereo_on)
    notes.push_back("stereo detector input: " + std::to_string(stereo_view.width) + "x" +
                    std::to_string(stereo_view.height) + " (rows from " +
                    std::to_string(stereo_view.y0) + "; horizon + margin at row " +
                    fixed(stereo_row) + ")");
}

StereoOutput Pipeline::Impl::run_stereo(const cv::Mat& left, const cv::Mat& right,
                                        std::shared_future<StereoWork> work,
                                        std::optional<core::Vec2> road_start) const {
  StereoOutput out;
  const auto t0 = Clock::now();
  const auto disparity = sgm->compute(left, right);
  out.disparity_ms = ms_since(t0);
  const std::vector<detect::Detection>& dets = work.get().boxes;
  if (!disparity.ok()) {
    out.warnings.push_back("stereo disparity: " + disparity.error().message);
    return out;
  }
  const auto t1 = Clock::now();
  const core::Mat3 R = rectifier->T_vehicle_rectified().linear();
  std::vector<core::Box> frame_boxes;
  for (const detect::Detection& d : dets) frame_boxes.push_back(stereo_view.to_source(d.box));
  const double exposure = cluster->exposure_reference(left);
  for (std::size_t i = 0; i < dets.size(); ++i) {
    const detect::Detection& d = dets[i];
    const core::Box& box = frame_boxes[i];
    if (box.height() < options.stereo.min_box_height_px) {
      ++out.rejected["small"];
      continue;
    }
    const auto est =
        cluster->localize(left, right, *disparity, box, d.cone_class, frame_boxes, exposure);
    if (!est.ok()) {  // too few points of the cone's colour: no 3D estimate
      ++out.rejected["cluster"];
      continue;
    }
    const double range = est->p_cone_in_camera.norm();
    if (range > options.stereo.max_range_m) {
      ++out.rejected["range"];
      continue;
    }
    ConeMeasurement m;
    m.cone_class = d.cone_class;
    m.p_cone_in_vehicle = est->p_cone_in_vehicle;
    m.covariance_vehicle = R * est->covariance_camera * R.transpose();
    m.confidence = d.score;
    m.range_m = range;
    m.box = box;
    out.cones.push_back(std::move(m));
  }
  out.cluster_ms = ms_since(t1);
  if (road_start && stereo_ground && work.get().road_wanted) {
    // Here, after the cones, not on the main thread beside the disparity: run there it slowed
    // the disparity by 8 ms (p50 +8 ms against +0.7 ms for the cones' feet alone, `conesight
    // bench`, 2026-12-17).
    const auto t2 = Clock::now();
    if (auto g = stereo_ground->refine(left, right, *road_start, frame_boxes); g.ok())
      out.road = *g;
    out.road_ms = ms_since(t2);
  }
  return out;
}

Pipeline::Pipeline(const core::Rig& rig, const PipelineOptions& options, PipelineStages stages)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (std::string why = options.validate(); !why.empty())
    throw std::invalid_argument("pipeline options: " + why);
  if (std::string why = rig.validate(); !why.empty())
    throw core::ConfigError("rig " + rig.name, "", why);
  m.rig = rig;
  m.options = options;
  m.stages = std::move(stages);
  m.time = std::make_unique<TimeTreatment>(options.time);
  if (options.opencv_threads > 0) cv::setNumThreads(options.opencv_threads);

  m.stereo_on = options.stereo.enabled && !rig.stereo.left.empty() && !rig.stereo.right.empty();
  if (options.stereo.enabled && !m.stereo_on)
    m.notes.push_back("stereo pipeline off: the rig has no stereo pair");
  if (m.stereo_on) {
    m.rectifier = std::make_unique<stereo::StereoRectifier>(rig);
    m.sgm = std::make_unique<stereo::DisparityEstimator>(options.stereo.disparity);
    m.cluster = std::make_unique<stereo::ConeClusterLocalizer>(
        m.rectifier->rectified_camera(), m.rectifier->baseline_m(),
        m.rectifier->T_vehicle_rectified(), options.stereo.cluster);
    if (options.mono.enabled && options.mono.ground_fit && options.mono.stereo_ground)
      m.stereo_ground = std::make_unique<stereo::GroundPlaneEstimator>(
          m.rectifier->rectified_camera(), m.rectifier->baseline_m(),
          m.rectifier->T_vehicle_rectified(), options.stereo.ground);
  }

  m.mono_on = options.mono.enabled && !rig.mono.empty();
  if (options.mono.enabled && rig.mono.empty())
    m.notes.push_back("mono pipeline off: the rig has no mono camera");
  if (m.mono_on && !m.stages.keypoints) {
    const std::string& model = options.mono.keypoint_model;
    const fs::path path = resolve_model_path(model);
    std::error_code ec;
    if (model.empty()) {
      m.mono_on = false;
      m.notes.push_back("mono pipeline off: no keypoint model configured (mono.keypoint_model)");
    } else if (!fs::exists(path, ec)) {
      if (model != MonoPipelineOptions{}.keypoint_model)
        throw std::runtime_error(model + ": mono.keypoint_model: no such file");
      m.mono_on = false;
      m.notes.push_back("mono pipeline off: no keypoint model at " + model +
                        " (train one with `conesight train keypoints`, or set "
                        "mono.keypoint_model)");
    } else {
      m.keypoint_net.emplace(keypoints::KeypointDetector::load(path, options.mono.keypoints));
      m.notes.push_back("keypoint model: " + path.string());
    }
  }
  if (m.mono_on) {
    const core::CameraConfig& cfg = rig.camera(rig.mono);
    m.mono_camera = cfg.model();
    m.pnp =
        std::make_unique<mono::PnpLocalizer>(m.mono_camera, cfg.T_vehicle_camera, options.mono.pnp);
    if (options.mono.ground_fit) {
      mono::GroundFitOptions g = options.mono.ground;
      g.keypoint_sigma_px = options.mono.pnp.keypoint_sigma_px;
      m.ground = std::make_unique<mono::GroundFitter>(m.mono_camera, cfg.T_vehicle_camera, g);
      m.ground_tracker = std::make_unique<mono::GroundTracker>(g);
    }
  }
  if (!m.mono_on && !m.stereo_on)
    throw core::ConfigError("pipeline", "mono.enabled",
                            "neither pipeline can run (" +
                                (m.notes.empty() ? std::string("both disabled") : m.notes.back()) +
                                ")");
  if (!m.stages.detect) {
    const fs::path path = resolve_model_path(options.detect.model);
    m.detector.emplace(detect::Detector::load(path, options.detect.detector));
    m.notes.push_back("detector: " + path.string() + " (" + m.detector->backend() + ")");
  }
  m.plan_views();
  // Masks load now and are checked against their cameras' images, so that a wrong one fails
  // here, naming its key, and not on every frame.
  auto load_mask = [&](const std::string& file, const char* key, bool on, cv::Size image) {
    std::optional<detect::ImageMask> out;
    if (file.empty() || !on) return out;
    auto mask = detect::ImageMask::load(resolve_model_path(file).string());
    if (!mask) throw core::ConfigError("pipeline", key, mask.error().message);
    if (auto f = mask->covered_fraction({0, 0, 1, 1}, image); !f)
      throw core::ConfigError("pipeline", key, f.error().message);
    m.notes.push_back(std::string(key) + ": " + mask->name() + " (" +
                      std::to_string(static_cast<int>(std::lround(100 * mask->masked_fraction()))) +
                      " % of the image)");
    out = std::move(mask).value();
    return out;
  };
  m.mono_mask = load_mask(options.detect.mono_ignore_mask, "detect.mono_ignore_mask", m.mono_on,
                          {m.mono_camera.width(), m.mono_camera.height()});
  if (m.stereo_on) {
    const core::CameraModel& c = m.rectifier->rectified_camera();
    m.stereo_mask = load_mask(options.detect.stereo_ignore_mask, "detect.stereo_ignore_mask", true,
                              {c.width(), c.height()});
  }
}

Pipeline::~Pipeline() = default;

core::Result<FrameResult> Pipeline::process(const io::FrameRecord& frame) {
  Impl& m = *impl_;
  const auto t_start = Clock::now();
  FrameResult r;
  r.index = frame.index;
  r.stamp_ns = frame.stereo_stamp_ns;

  const MonoTime mono_time = m.time->process(frame, m.mono_on ? m.rig.mono : std::string());
  r.mono_time = mono_time.status;
  r.mono_shift_ns = mono_time.shift_ns;
  const bool mono_timed =
      mono_time.status == MonoTimeStatus::kKept || mono_time.status == MonoTimeStatus::kHostStamped;
  const cv::Mat* mono_image =
      m.mono_on && mono_timed ? delivered_image(frame, m.rig.mono) : nullptr;
  const cv::Mat* left_raw = m.stereo_on ? delivered_image(frame, m.rig.stereo.left) : nullptr;
  const cv::Mat* right_raw = m.stereo_on ? delivered_image(frame, m.rig.stereo.right) : nullptr;
  if (m.stereo_on && (left_raw == nullptr) != (right_raw == nullptr))
    r.warnings.push_back("stereo: only one image of the pair delivered");
  const bool stereo_here = left_raw != nullptr && right_raw != nullptr;
  if (mono_image == nullptr && !stereo_here) {
    const bool time_skipped = m.mono_on && !mono_timed &&
                              mono_time.status != MonoTimeStatus::kAbsent &&
                              mono_time.status != MonoTimeStatus::kLost;
    if (time_skipped) {
      // Only the mono image was there and its stamp was not usable: an empty but valid frame.
      r.timing.total = ms_since(t_start);
      return r;
    }
    return core::fail("frame " + std::to_string(frame.index) +
                      ": no usable image (no delivered mono image with a valid stamp, no "
                      "stereo pair)");
  }

  // Prepare: detector inputs, rectified pair.
  const auto t_prep = Clock::now();
  std::vector<cv::Mat> inputs;
  int mono_slot = -1, stereo_slot = -1;
  cv::Mat left, right;
  if (mono_image != nullptr) {
    auto in = make_detector_input(*mono_image, m.mono_view);
    if (in.ok()) {
      mono_slot = static_cast<int>(inputs.size());
      inputs.push_back(std::move(in).value());
    } else {
      r.warnings.push_back("mono image: " + in.error().message);
      mono_image = nullptr;
    }
  }
  bool stereo_ok = stereo_here;
  if (stereo_here) {
    const core::CameraModel lc = m.rig.camera(m.rig.stereo.left).model();
    if (left_raw->cols != lc.width() || left_raw->rows != lc.height() ||
        right_raw->size() != left_raw->size() || left_raw->type() != CV_8UC3 ||
        right_raw->type() != CV_8UC3) {
      r.warnings.push_back("stereo images: not two " + std::to_string(lc.width()) + "x" +
                           std::to_string(lc.height()) + " BGR images as the rig says");
      stereo_ok = false;
    } else {
      m.rectifier->rectify(*left_raw, *right_raw, left, right);
      auto in = make_detector_input(left, m.stereo_view);
      if (in.ok()) {
        stereo_slot = static_cast<int>(inputs.size());
        inputs.push_back(std::move(in).value());
      } else {
        r.warnings.push_back("stereo left image: " + in.error().message);
        stereo_ok = false;
      }
    }
  }
  r.timing.prepare = ms_since(t_prep);

  // The stereo thread starts on the disparity now and waits for its boxes afterwards.
  std::promise<StereoWork> stereo_work;
  std::shared_future<StereoWork> stereo_work_future = stereo_work.get_future().share();
  std::future<StereoOutput> stereo_task;
  if (stereo_ok) {
    const auto launch = m.options.threads >= 2 ? std::launch::async : std::launch::deferred;
    // The road's tilt can be wanted where the mono ground fit runs: a mono image, a tracker.
    std::optional<core::Vec2> road_start;
    if (m.stereo_ground && m.ground_tracker && mono_image != nullptr)
      road_start = m.ground_tracker->prior(frame.stereo_stamp_ns).pitch_roll;
    stereo_task = std::async(launch, [&m, &left, &right, stereo_work_future, road_start] {
      return m.run_stereo(left, right, stereo_work_future, road_start);
    });
  }

  // Detect: both images in one call (one batch when their sizes match).
  const auto t_det = Clock::now();
  std::vector<core::Result<std::vector<detect::Detection>>> dets;
  auto run_detector = [&](const std::vector<cv::Mat>& images) {
    if (m.stages.detect) return m.stages.detect(images);
    return m.detector->detect(images);
  };
  try {
    if (m.options.detect.batch || inputs.size() < 2) {
      dets = run_detector(inputs);
    } else {
      for (const cv::Mat& img : inputs) dets.push_back(std::move(run_detector({img}).at(0)));
    }
  } catch (const std::exception& e) {
    dets.clear();
    r.warnings.push_back(std::string("detector: ") + e.what());
  }
  r.timing.detect = ms_since(t_det);
  auto detections_of = [&](int slot, const char* what) {
    std::vector<detect::Detection> out;
    if (slot < 0) return out;
    if (slot >= static_cast<int>(dets.size())) return out;
    if (!dets[slot].ok()) {
      r.warnings.push_back(std::string(what) + " detector: " + dets[slot].error().message);
      return out;
    }
    return dets[slot].value();
  };
  // Boxes on the car's own body (detect.*_ignore_mask) go before the 3D stages; the masks'
  // shapes were checked at load time.
  int stereo_masked = 0;
  auto unmasked = [&](std::vector<detect::Detection> found,
                      const std::optional<detect::ImageMask>& mask, const DetectorView& view,
                      cv::Size source, int& removed) {
    removed = 0;
    if (!mask || found.empty()) return found;
    detect::ImageMaskOptions mo;
    mo.max_covered_fraction = m.options.detect.ignore_mask_max_covered;
    auto kept = mask->keep_unmasked(found, source, mo, &removed,
                                    [&](const core::Box& b) { return view.to_source(b); });
    return kept ? std::move(kept).value() : found;
  };
  std::vector<detect::Detection> stereo_dets = detections_of(stereo_slot, "stereo");
  r.stereo_detections = static_cast<int>(stereo_dets.size());
  if (m.stereo_mask) {
    const core::CameraModel& c = m.rectifier->rectified_camera();
    stereo_dets = unmasked(std::move(stereo_dets), m.stereo_mask, m.stereo_view,
                           {c.width(), c.height()}, stereo_masked);
  }
  std::vector<detect::Detection> mono_dets = detections_of(mono_slot, "mono");
  r.mono_detections = static_cast<int>(mono_dets.size());
  if (m.mono_mask) {
    int masked = 0;
    mono_dets = unmasked(std::move(mono_dets), m.mono_mask, m.mono_view,
                         {m.mono_camera.width(), m.mono_camera.height()}, masked);
    if (masked > 0) r.mono_rejected["masked"] += masked;
  }
  // Without mono cones there is no ground fit to lean on the road's tilt.
  stereo_work.set_value({std::move(stereo_dets), mono_image != nullptr && !mono_dets.empty()});

  // The stereo thread's results, once: the mono ground fit waits for them when it leans on the
  // road's tilt or the cones' feet, else the frame's end does.
  bool stereo_joined = false;
  std::optional<stereo::GroundPlaneEstimate> stereo_ground_seen;  // the road's tilt
  auto join_stereo = [&] {
    if (stereo_joined || !stereo_task.valid()) return;
    stereo_joined = true;
    try {
      StereoOutput s = stereo_task.get();
      r.stereo = std::move(s.cones);
      r.stereo_rejected = std::move(s.rejected);
      if (stereo_masked > 0) r.stereo_rejected["masked"] += stereo_masked;
      r.timing.disparity = s.disparity_ms;
      r.timing.cluster = s.cluster_ms;
      r.timing.ground = s.road_ms;
      stereo_ground_seen = s.road;
      for (auto& w : s.warnings) r.warnings.push_back(std::move(w));
    } catch (const std::exception& e) {
      r.warnings.push_back(std::string("stereo: ") + e.what());
    }
  };

  // Mono: keypoints on the full-resolution image, then PnP.
  if (mono_image != nullptr && !mono_dets.empty()) {
    std::vector<core::Box> boxes;
    std::vector<const detect::Detection*> used;
    for (const detect::Detection& d : mono_dets) {
      const core::Box b = m.mono_view.to_source(d.box);
      if (b.height() < m.options.mono.min_box_height_px) {
        ++r.mono_rejected["small"];
        continue;
      }
      boxes.push_back(b);
      used.push_back(&d);
    }
    const auto t_kp = Clock::now();
    std::vector<core::Result<keypoints::ConeKeypoints>> kps;
    if (!boxes.empty()) {
      try {
        kps = m.stages.keypoints ? m.stages.keypoints(*mono_image, boxes)
                                 : m.keypoint_net->detect(*mono_image, boxes);
      } catch (const std::exception& e) {
        r.warnings.push_back(std::string("keypoints: ") + e.what());
      }
    }
    r.timing.keypoints = ms_since(t_kp);
    const auto t_pnp = Clock::now();
    double stereo_wait_ms = 0;  // of the PnP stage's wall time, spent waiting for stereo
    // Each cone on its own first, then all of them with the frame's ground plane.
    std::vector<std::size_t> solved;  // into boxes
    std::vector<mono::ConeObservation> observations;
    std::vector<mono::ConeEstimate> estimates;
    for (std::size_t i = 0; i < kps.size() && i < boxes.size(); ++i) {
      if (!kps[i].ok()) {
        ++r.mono_rejected["keypoints"];
        continue;
      }
      mono::ConeObservation obs;
      obs.cone_class = used[i]->cone_class;
      for (int k = 0; k < core::kNumKeypoints; ++k) obs.keypoints[k] = kps[i]->points[k];
      const auto est = m.pnp->localize(obs);
      if (!est.ok()) {
        ++r.mono_rejected["pnp"];
        continue;
      }
      if (est->reprojection_error_px > m.options.mono.max_reprojection_px) {
        ++r.mono_rejected["reprojection"];
        continue;
      }
      solved.push_back(i);
      observations.push_back(obs);
      estimates.push_back(*est);
    }
    if (m.ground && !estimates.empty()) {
      // This frame's stereo measurements of the tilt: the road's, and the stereo cones' feet
      // (which means waiting for the stereo thread; its time is not the fit's).
      std::vector<mono::GroundPrior> measured;
      auto add = [&](const stereo::GroundPlaneEstimate& g) {
        measured.push_back({core::Vec2(g.pitch_rad, g.roll_rad), g.covariance});
        return static_cast<int>(measured.size()) - 1;
      };
      if ((m.stereo_ground || m.options.mono.stereo_cone_ground) && stereo_task.valid()) {
        const auto t_wait = Clock::now();
        join_stereo();
        stereo_wait_ms = ms_since(t_wait);
      }
      const int road = stereo_ground_seen ? add(*stereo_ground_seen) : -1;
      int from_cones = -1;
      if (m.options.mono.stereo_cone_ground && stereo_joined) {
        std::vector<core::Vec3> feet;
        for (const ConeMeasurement& c : r.stereo) feet.push_back(c.p_cone_in_vehicle);
        if (const auto g = stereo::ground_tilt_from_cones(feet, m.options.stereo.cone_ground);
            g.ok()) {
          from_cones = add(*g);
        }
      }
      const auto fit = m.ground->fit(observations, estimates,
                                     m.ground_tracker->prior(frame.stereo_stamp_ns), measured);
      if (fit.ok()) {
        auto used = [&](int k) { return k >= 0 && fit->measurements_used[k]; };
        r.ground_from_stereo = used(road);
        r.ground_from_stereo_cones = used(from_cones);
        m.ground_tracker->update(*fit, frame.stereo_stamp_ns);
        estimates = fit->cones;
        r.ground_pitch_rad = fit->pitch_rad;
        r.ground_roll_rad = fit->roll_rad;
        r.ground_cones = fit->cones_used;
      }
    }
    for (std::size_t j = 0; j < solved.size(); ++j) {
      const std::size_t i = solved[j];
      const mono::ConeEstimate& est = estimates[j];
      const char* why = nullptr;
      if (m.options.mono.reject_implausible && (est.tilted || est.below_ground))
        why = "implausible";
      else if (est.p_cone_in_camera.norm() > m.options.mono.outside_stereo_max_range_m)
        why = "range";
      if (why != nullptr) {
        ++r.mono_rejected[why];
        continue;
      }
      const double range = est.p_cone_in_camera.norm();
      ConeMeasurement cm;
      cm.cone_class = observations[j].cone_class;
      cm.p_cone_in_vehicle = est.p_cone_in_vehicle;
      cm.covariance_vehicle = est.covariance_vehicle;
      cm.confidence = used[i]->score;
      cm.range_m = range;
      cm.box = boxes[i];
      cm.keypoints.assign(kps[i]->points.begin(), kps[i]->points.end());
      r.mono.push_back(std::move(cm));
    }
    r.timing.pnp = ms_since(t_pnp) - stereo_wait_ms;
  }

  join_stereo();

  // Beyond mono.max_range_m, mono serves only the cones the stereo camera cannot see (when
  // the stereo pipeline ran on this frame; otherwise mono is all there is).
  if (stereo_ok && m.stereo_on) {
    const core::CameraModel& sc = m.rectifier->rectified_camera();
    const core::Transform T_rect_vehicle = m.rectifier->T_vehicle_rectified().inverse();
    std::vector<ConeMeasurement> kept;
    for (ConeMeasurement& cm : r.mono) {
      if (cm.range_m > m.options.mono.max_range_m) {
        const double h = core::cone_geometry(cm.cone_class).height / 2;
        const auto px = sc.project(T_rect_vehicle * (cm.p_cone_in_vehicle + core::Vec3(0, 0, h)));
        if (px && sc.in_image(*px, -m.options.mono.stereo_view_margin_px)) {
          ++r.mono_rejected["stereo_view"];
          continue;
        }
      }
      kept.push_back(std::move(cm));
    }
    r.mono = std::move(kept);
  }

  const auto t_merge = Clock::now();
  r.landmarks = merge_measurements(r.mono, r.stereo, m.options.merge);
  r.timing.merge = ms_since(t_merge);
  r.timing.total = ms_since(t_start);
  return r;
}

const TimeStatistics& Pipeline::time_statistics() const { return impl_->time->statistics(); }
const std::vector<std::string>& Pipeline::notes() const { return impl_->notes; }
bool Pipeline::mono_enabled() const { return impl_->mono_on; }
bool Pipeline::stereo_enabled() const { return impl_->stereo_on; }
const DetectorView& Pipeline::mono_view() const { return impl_->mono_view; }
const DetectorView& Pipeline::stereo_view() const { return impl_->stereo_view; }
const PipelineOptions& Pipeline::options() const { return impl_->options; }

}  // namespace conesight::pipeline
