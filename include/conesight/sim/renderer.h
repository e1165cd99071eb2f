#pragma once
/// @file
/// Ray-casting renderer of the synthetic world with a physically motivated sensor model.
/// Thread-safe: render() is const and may be called from several threads.

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/core/camera_model.h"
#include "conesight/core/labels.h"
#include "conesight/sim/scene.h"

namespace conesight::sim {

/// Sensor and image-formation settings of one camera.
struct SensorOptions {
  double exposure_s = 0.002;    ///< exposure time (drives motion blur), s
  double full_well_e = 10000;   ///< electrons at saturation (drives shot noise)
  double read_noise_e = 8.0;    ///< read noise, electrons rms
  double exposure_scale = 1.0;  ///< scene radiance to sensor exposure (auto-exposure result)
  double vignetting = 0.3;      ///< relative fall-off at the image corner, 0..1
  /// Smear by the camera's motion (RenderRequest velocities) during exposure_s.
  bool motion_blur = true;
  int jpeg_quality = 0;               ///< 0 = off, else JPEG round trip at this quality (1..100)
  double gamma = 2.2;                 ///< display gamma of the 8-bit output
  double saturation = 1.0;            ///< colour processing of the camera, 1 = neutral
  core::Vec3 white_balance{1, 1, 1};  ///< per-channel gains (RGB)
  /// Optical blur of lens and demosaicing, Gaussian sigma in output pixels (0 = off).
  double lens_blur_px = 0.6;

  /// Empty when valid, otherwise every problem, "; "-separated ("gamma must be > 0; ...").
  std::string validate() const;
};

/// Renderer-wide settings.
struct RendererOptions {
  int supersampling = 2;        ///< samples per axis on object edges (anti-aliasing), >= 1
  double max_distance_m = 300;  ///< rays beyond this see sky
  bool shadows = true;          ///< sun shadows; off: every point gets the full sunlight
  bool car_body = false;        ///< draw the own car's nose/body in the lower image

  /// Empty when valid, otherwise every problem, "; "-separated.
  std::string validate() const;
};

/// What to render: a camera at a pose, moving.
struct RenderRequest {
  /// Intrinsics, distortion and image size; one without pixels (the default) gives an empty
  /// RenderOutput.
  core::CameraModel camera;
  core::Transform T_world_camera = core::Transform::Identity();   ///< optical frame -> world
  core::Transform T_world_vehicle = core::Transform::Identity();  ///< for the car body
  core::Vec3 velocity_world{0, 0, 0};          ///< camera linear velocity, m/s (motion blur)
  core::Vec3 angular_velocity_world{0, 0, 0};  ///< rad/s (motion blur)
  SensorOptions sensor;          ///< this camera's exposure, noise and colour processing
  std::uint64_t noise_seed = 0;  ///< seeds shot/read noise; same seed, same image
};

/// Per-cone pixel statistics of one render, from the id buffer.
struct ConePixels {
  int cone_id = -1;           ///< ConeInstance::id, as in RenderOutput::object_id
  int visible_pixels = 0;     ///< pixels where this cone is the nearest surface
  int unoccluded_pixels = 0;  ///< in-image pixels the cone would cover with nothing in front
  core::Box visible_box;      ///< tight box of the visible pixels (pixel edges)
};

/// Id buffer values besides cone ids (>= 0).
inline constexpr int kIdSky = -1;
inline constexpr int kIdGround = -2;   ///< asphalt, grass and painted lines
inline constexpr int kIdClutter = -3;  ///< any ClutterObject
inline constexpr int kIdCarBody = -4;  ///< the own car (RendererOptions::car_body)

/// One rendered image with its exact buffers.
struct RenderOutput {
  cv::Mat image;      ///< CV_8UC3, BGR, sensor output (noise, blur, JPEG applied)
  cv::Mat depth;      ///< CV_32FC1, z of the nearest surface in the optical frame, m; +inf sky
  cv::Mat object_id;  ///< CV_32SC1, cone id or one of kId*
  std::vector<ConePixels> cones;  ///< cones with at least one unoccluded pixel in the image
};

/// Draws a scene. Construction precomputes acceleration structures (ground map, bounds).
class Renderer {
 public:
  /// Throws std::invalid_argument when options.validate() is not empty.
  Renderer(Scene scene, RendererOptions options = {});
  ~Renderer();  ///< out of line, where Impl is complete
  /// Movable, not copyable: it owns the scene and its acceleration structures.
  Renderer(Renderer&&) noexcept;
  Renderer& operator=(Renderer&&) noexcept;  ///< as the move constructor

  /// The scene given to the constructor; lives as long as the renderer.
  const Scene& scene() const;

  /// Renders one image. Deterministic for the same request.
  RenderOutput render(const RenderRequest& request) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace conesight::sim
