#include "conesight/sim/simulator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

#include "conesight/core/random.h"
#include "conesight/core/result.h"

namespace conesight::sim {
namespace {

using core::Transform;
using core::Vec2;
using core::Vec3;

constexpr double kDeg = M_PI / 180.0;

// Sub-stream keys, so that each random decision has its own stream and adding one does not
// shift the others.
enum StreamKey : std::uint64_t {
  kTrackStream = 1,
  kWorldStream,
  kClockStream,
  kMountStream,
  kSensorStream,
  kNoiseStream,
  kCarBodyStream,
  kMeterStream
};

// The whole rig moves together on its mount: height and pitch jitter keep the baseline exact.
core::Rig randomize_mount(core::Rig rig, const SimulatorOptions& o) {
  core::Rng rng(core::Rng::derive(o.seed, kMountStream));
  const double dz = rng.uniform(-1.0, 1.0) * o.camera_height_jitter_m;
  const double dpitch = rng.uniform(-1.0, 1.0) * o.camera_pitch_jitter_deg * kDeg;
  Vec3 pivot = Vec3::Zero();
  for (const auto& [name, cam] : rig.cameras) pivot += cam.T_vehicle_camera.translation();
  pivot /= static_cast<double>(rig.cameras.size());
  Transform delta = Transform::Identity();
  delta.translation() = pivot + Vec3(0, 0, dz);
  delta.linear() = core::rotation_from_rpy(0, dpitch, 0);
  Transform to_pivot = Transform::Identity();
  to_pivot.translation() = -pivot;
  for (auto& [name, cam] : rig.cameras)
    cam.T_vehicle_camera = delta * to_pivot * cam.T_vehicle_camera;
  return rig;
}

// Points on the outline of a cone (plate corners, body circles) in the cone frame, used for the
// box of the whole cone as if nothing hid it.
std::vector<Vec3> cone_outline(const core::ConeGeometry& g) {
  std::vector<Vec3> pts;
  const double h = g.base_width / 2;
  for (double z : {0.0, g.base_thickness})
    for (double x : {-h, h})
      for (double y : {-h, h}) pts.emplace_back(x, y, z);
  for (double z : {g.base_thickness, (g.base_thickness + g.top_height) / 2, g.top_height}) {
    const double r = g.radius_at(z);
    for (int k = 0; k < 16; ++k) {
      const double a = 2 * M_PI * k / 16;
      pts.emplace_back(r * std::cos(a), r * std::sin(a), z);
    }
  }
  return pts;
}

// The two silhouette generators of the cone body seen from `eye` (cone frame). The body's normal
// is constant along each generator, so the silhouette is two straight lines: the condition
// n(phi) . (P - eye) = 0 reduces to eye_u cos(phi) + eye_v sin(phi) = r0 + k z0 - k eye_z,
// independent of the height.
bool silhouette_angles(const core::ConeGeometry& g, const Vec3& eye, double& phi_a, double& phi_b) {
  const double cos_d = g.silhouette_cos(std::hypot(eye.x(), eye.y()), eye.z());
  if (!std::isfinite(cos_d)) return false;  // looking down the axis
  const double psi = std::atan2(eye.y(), eye.x());
  const double d = std::acos(cos_d);
  phi_a = psi + d;
  phi_b = psi - d;
  return true;
}

core::Box box_of(const std::vector<Vec2>& px) {
  core::Box b{std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
              std::numeric_limits<double>::lowest(), std::numeric_limits<double>::lowest()};
  for (const Vec2& p : px) {
    b.x_min = std::min(b.x_min, p.x());
    b.y_min = std::min(b.y_min, p.y());
    b.x_max = std::max(b.x_max, p.x());
    b.y_max = std::max(b.y_max, p.y());
  }
  return b;
}

bool id_near(const cv::Mat& ids, const Vec2& px, int id) {
  const int u = static_cast<int>(std::lround(px.x()));
  const int v = static_cast<int>(std::lround(px.y()));
  for (int dv = -1; dv <= 1; ++dv)
    for (int du = -1; du <= 1; ++du) {
      const int x = u + du, y = v + dv;
      if (x >= 0 && y >= 0 && x < ids.cols && y < ids.rows && ids.at<int>(y, x) == id) return true;
    }
  return false;
}

}  // namespace

std::string SimulatorOptions::validate() const {
  for (const std::string& why : {track.validate(), drive.validate(), world.validate(),
                                 clock.validate(), renderer.validate(), sensor.validate()}) {
    if (!why.empty()) return why;
  }
  if (frames < 1) return "frames: must be at least 1";
  if (camera_height_jitter_m < 0) return "camera_height_jitter_m: must not be negative";
  if (camera_pitch_jitter_deg < 0) return "camera_pitch_jitter_deg: must not be negative";
  if (!(max_label_distance_m > 0)) return "max_label_distance_m: must be positive";
  if (!(exposure_target_grey > 0 && exposure_target_grey < 255))
    return "exposure_target_grey: must be in (0, 255)";
  if (!(exposure_metering_error >= 0 && exposure_metering_error <= 1))
    return "exposure_metering_error: must be in [0, 1]";
  if (!(car_body_probability >= 0 && car_body_probability <= 1))
    return "car_body_probability: must be in [0, 1]";
  if (min_visible_pixels < 1) return "min_visible_pixels: must be at least 1";
  return "";
}

struct Simulator::Impl {
  SimulatorOptions options;
  core::Rig rig;
  Track track;
  std::unique_ptr<Trajectory> trajectory;
  std::vector<FrameTiming> timing;
  std::unique_ptr<Renderer> renderer;
  std::map<std::string, SensorOptions> sensors;
  std::map<int, std::vector<Vec3>> outlines;  // per cone class index

  // Auto-exposure, as a real camera does: each camera (the stereo pair as one) is metered once
  // on a small render of the first frame and its exposure scaled so the mean grey level hits
  // the target, with the metering error of SimulatorOptions. Without it, a narrow camera that
  // sees mostly sky and far tarmac comes out far brighter than the wide one.
  void meter_exposure();

  core::ImageLabels label(const CameraFrame& frame, const RenderOutput& out,
                          const core::CameraModel& cam, const VehicleState& vehicle) const;
};

Simulator::Simulator(const core::Rig& rig, const SimulatorOptions& options)
    : impl_(std::make_unique<Impl>()) {
  const std::string why = options.validate();
  if (!why.empty()) throw std::invalid_argument("simulator options: " + why);
  const std::string rig_why = rig.validate();
  if (!rig_why.empty()) throw core::ConfigError(rig.name, "", rig_why);
  Impl& s = *impl_;
  s.options = options;
  s.rig = randomize_mount(rig, options);
  s.track = generate_track(options.track, core::Rng::derive(options.seed, kTrackStream));
  s.trajectory = std::make_unique<Trajectory>(s.track, options.drive);
  ClockOptions clock = options.clock;
  clock.trigger_rate_hz = rig.trigger_rate_hz;
  s.timing = simulate_timing(clock, options.frames, core::Rng::derive(options.seed, kClockStream));
  Scene scene = build_scene(s.track, options.world, core::Rng::derive(options.seed, kWorldStream));
  // The stereo pair is one hardware-triggered unit: both cameras share exposure, gain and
  // processing (different exposure times would shift moving content differently in the two
  // images, a disparity bias of ~0.1 px that a real synchronised pair does not have). Other
  // cameras get their own settings.
  std::uint64_t cam_index = 0;
  for (const auto& [name, cam] : s.rig.cameras) {
    const bool stereo = name == s.rig.stereo.left || name == s.rig.stereo.right;
    const std::uint64_t key = stereo ? 1000 : cam_index;
    s.sensors[name] = options.world.randomize_sensor
                          ? randomize_sensor(options.sensor, scene.environment,
                                             core::Rng::derive(options.seed, kSensorStream, key))
                          : options.sensor;
    ++cam_index;
  }
  for (int c = 0; c < core::kNumConeClasses; ++c)
    s.outlines[c] = cone_outline(core::cone_geometry(static_cast<core::ConeClass>(c)));
  RendererOptions renderer_options = options.renderer;
  if (options.car_body_probability > 0) {
    core::Rng rng(core::Rng::derive(options.seed, kCarBodyStream));
    renderer_options.car_body = rng.bernoulli(options.car_body_probability);
  }
  s.renderer = std::make_unique<Renderer>(std::move(scene), renderer_options);
  if (options.auto_exposure) s.meter_exposure();
}

void Simulator::Impl::meter_exposure() {
  const VehicleState vehicle = trajectory->at(timing.front().exposure_true_ns);
  std::map<std::string, double> factor;  // per metering group
  core::Rng rng(core::Rng::derive(options.seed, kMeterStream));
  for (const auto& [name, cfg] : rig.cameras) {
    const bool stereo = name == rig.stereo.left || name == rig.stereo.right;
    const std::string group = stereo ? "stereo" : name;
    if (factor.count(group)) continue;
    const double target = std::clamp(
        options.exposure_target_grey * std::exp(rng.normal(0.0, options.exposure_metering_error)),
        40.0, 220.0);
    RenderRequest req;
    req.camera = cfg.model().scaled(0.25);
    req.T_world_camera = vehicle.T_world_vehicle * cfg.T_vehicle_camera;
    req.T_world_vehicle = vehicle.T_world_vehicle;
    req.sensor = sensors.at(name);
    req.sensor.motion_blur = false;
    req.sensor.jpeg_quality = 0;
    double f = 1.0;
    // The output is gamma-encoded: scaling the exposure by x scales grey levels by about
    // x^(1/gamma), so a few fixed-point steps converge.
    for (int it = 0; it < 3; ++it) {
      req.sensor.exposure_scale = sensors.at(name).exposure_scale * f;
      const RenderOutput out = renderer->render(req);
      const cv::Scalar mean = cv::mean(out.image);
      const double grey = std::max(1.0, (mean[0] + mean[1] + mean[2]) / 3.0);
      f *= std::clamp(std::pow(target / grey, req.sensor.gamma), 0.25, 4.0);
    }
    factor[group] = std::clamp(f, 0.05, 20.0);
  }
  for (auto& [name, sensor] : sensors) {
    const bool stereo = name == rig.stereo.left || name == rig.stereo.right;
    sensor.exposure_scale *= factor.at(stereo ? "stereo" : name);
  }
}

Simulator::~Simulator() = default;

const core::Rig& Simulator::rig() const { return impl_->rig; }
const Track& Simulator::track() const { return impl_->track; }
const Scene& Simulator::scene() const { return impl_->renderer->scene(); }
const std::vector<FrameTiming>& Simulator::timing() const { return impl_->timing; }

core::ImageLabels Simulator::Impl::label(const CameraFrame& frame, const RenderOutput& out,
                                         const core::CameraModel& cam,
                                         const VehicleState& vehicle) const {
  core::ImageLabels labels;
  const Transform T_camera_world = frame.T_world_camera.inverse();
  const Transform T_vehicle_world = vehicle.T_world_vehicle.inverse();
  const Scene& scene = renderer->scene();
  for (const ConePixels& px : out.cones) {
    if (px.visible_pixels < options.min_visible_pixels) continue;
    const auto it = std::find_if(scene.cones.begin(), scene.cones.end(),
                                 [&](const ConeInstance& c) { return c.id == px.cone_id; });
    if (it == scene.cones.end()) continue;
    const ConeInstance& cone = *it;
    const Vec3 p_world = cone.T_world_cone.translation();
    core::ConeLabel l;
    l.cone_id = cone.id;
    l.cone_class = cone.cone_class;
    l.p_cone_in_camera = T_camera_world * p_world;
    l.p_cone_in_vehicle = T_vehicle_world * p_world;
    l.distance_m = l.p_cone_in_camera.norm();
    if (l.distance_m > options.max_label_distance_m) continue;
    l.upright = !cone.knocked_over;
    l.visible_pixels = px.visible_pixels;
    l.box = px.visible_box;
    l.occlusion = px.unoccluded_pixels > 0
                      ? std::clamp(1.0 - double(px.visible_pixels) / px.unoccluded_pixels, 0.0, 1.0)
                      : 1.0;

    const Transform T_camera_cone = T_camera_world * cone.T_world_cone;
    std::vector<Vec2> outline;
    for (const Vec3& p : outlines.at(static_cast<int>(cone.cone_class))) {
      const Vec3 pc = T_camera_cone * p;
      if (auto uv = cam.project(pc)) outline.push_back(*uv);
    }
    if (!outline.empty()) {
      l.full_box = box_of(outline);
      l.full_box.x_max += 0.5;  // pixel edges, as the visible box
      l.full_box.y_max += 0.5;
      l.full_box.x_min -= 0.5;
      l.full_box.y_min -= 0.5;
      core::Box in = l.full_box;
      in.x_min = std::max(in.x_min, -0.5);
      in.y_min = std::max(in.y_min, -0.5);
      in.x_max = std::min(in.x_max, cam.width() - 0.5);
      in.y_max = std::min(in.y_max, cam.height() - 0.5);
      l.truncation = l.full_box.area() > 0 ? 1.0 - in.area() / l.full_box.area() : 0.0;
    }

    // Keypoints: apex, and the silhouette generators at the stripe and base heights.
    const core::ConeGeometry& g = core::cone_geometry(cone.cone_class);
    const Vec3 eye = cone.T_world_cone.inverse() * frame.T_world_camera.translation();
    const auto kp_model = core::cone_keypoints(cone.cone_class);
    std::array<Vec3, core::kNumKeypoints> kp_cone;
    kp_cone[0] = kp_model[0];
    double phi_a = 0, phi_b = 0;
    const bool has_silhouette = silhouette_angles(g, eye, phi_a, phi_b);
    for (int i = 1; i < core::kNumKeypoints; i += 2) {
      const double z = kp_model[i].z();
      const double r = g.radius_at(z);
      if (has_silhouette) {
        kp_cone[i] = Vec3(r * std::cos(phi_a), r * std::sin(phi_a), z);
        kp_cone[i + 1] = Vec3(r * std::cos(phi_b), r * std::sin(phi_b), z);
      } else {
        kp_cone[i] = kp_model[i];
        kp_cone[i + 1] = kp_model[i + 1];
      }
    }
    // Left/right as seen along the cone's axis in the image (base to apex pointing up), so
    // that knocked-over cones keep a consistent order.
    const auto base_px = cam.project(T_camera_cone * Vec3(0, 0, g.base_thickness));
    const auto apex_px = cam.project(T_camera_cone * kp_cone[0]);
    for (int i = 1; i < core::kNumKeypoints; i += 2) {
      const auto a = cam.project(T_camera_cone * kp_cone[i]);
      if (base_px && apex_px && a) {
        const Vec2 axis = *apex_px - *base_px;
        const Vec2 rel = *a - *base_px;
        // Image y points down: a point left of an upward axis has a negative cross product.
        const double cross = axis.x() * rel.y() - axis.y() * rel.x();
        if (cross > 0) std::swap(kp_cone[i], kp_cone[i + 1]);
      }
    }
    for (int i = 0; i < core::kNumKeypoints; ++i) {
      core::KeypointLabel& k = l.keypoints[i];
      const auto uv = cam.project(T_camera_cone * kp_cone[i]);
      if (!uv) continue;
      k.pixel = *uv;
      k.in_image = cam.in_image(*uv);
      k.visible = k.in_image && id_near(out.object_id, *uv, cone.id);
    }
    labels.cones.push_back(l);
  }
  std::sort(
      labels.cones.begin(), labels.cones.end(),
      [](const core::ConeLabel& a, const core::ConeLabel& b) { return a.cone_id < b.cone_id; });
  return labels;
}

SimFrame Simulator::frame(int index) const {
  const Impl& s = *impl_;
  if (index < 0 || index >= static_cast<int>(s.timing.size()))
    throw std::out_of_range("frame " + std::to_string(index) + " outside 0.." +
                            std::to_string(s.timing.size() - 1));
  SimFrame f;
  f.index = index;
  f.timing = s.timing[index];
  f.vehicle = s.trajectory->at(f.timing.exposure_true_ns);
  std::uint64_t cam_index = 0;
  for (const auto& [name, cfg] : s.rig.cameras) {
    CameraFrame cf;
    cf.camera = name;
    const core::CameraModel cam = cfg.model();
    cf.T_world_camera = f.vehicle.T_world_vehicle * cfg.T_vehicle_camera;
    RenderRequest req;
    req.camera = cam;
    req.T_world_camera = cf.T_world_camera;
    req.T_world_vehicle = f.vehicle.T_world_vehicle;
    const Vec3 lever = f.vehicle.T_world_vehicle.linear() * cfg.T_vehicle_camera.translation();
    req.velocity_world = f.vehicle.velocity_world + f.vehicle.angular_velocity_world.cross(lever);
    req.angular_velocity_world = f.vehicle.angular_velocity_world;
    req.sensor = s.sensors.at(name);
    req.noise_seed = core::Rng::derive(s.options.seed, kNoiseStream,
                                       static_cast<std::uint64_t>(index), cam_index);
    RenderOutput out = s.renderer->render(req);
    cf.image = out.image;
    cf.labels = s.label(cf, out, cam, f.vehicle);
    if (name == s.rig.stereo.left && s.options.render_depth) {
      cf.depth = out.depth;
      const double fb = cam.intrinsics().fx * s.rig.stereo_baseline();
      f.disparity = cv::Mat(out.depth.size(), CV_32FC1);
      for (int v = 0; v < out.depth.rows; ++v) {
        const float* z = out.depth.ptr<float>(v);
        float* d = f.disparity.ptr<float>(v);
        for (int u = 0; u < out.depth.cols; ++u)
          d[u] = std::isfinite(z[u]) && z[u] > 0 ? static_cast<float>(fb / z[u]) : 0.0f;
      }
    }
    f.cameras.push_back(std::move(cf));
    ++cam_index;
  }
  return f;
}

}  // namespace conesight::sim
