#pragma once
/// @file
/// Monocular cone localisation: PnP of the 7 keypoints against the known cone (paper V-C),
/// with the paper's leave-one-out retry when the fit is poor.

#include <array>
#include <string>

#include "conesight/core/camera_model.h"
#include "conesight/core/cone.h"
#include "conesight/core/geometry.h"
#include "conesight/core/result.h"

namespace conesight::mono {

/// The PnP solvers conesight can use. IPPE is the default: the cone model is planar and IPPE is
/// made for planar targets (tens of µs, both planar solutions returned); EPnP is not offered, it
/// broke on the near-coplanar cone points at 10 m on this project's data.
enum class PnpSolver { kIppe, kSqpnp, kIterative };

/// Options of PnpLocalizer; most mirror the pipeline YAML's `mono.pnp.*`.
struct PnpOptions {
  /// Tried first; the others are fallbacks when it throws or finds no finite pose. YAML
  /// `mono.pnp.solver`: ippe, sqpnp or iterative.
  PnpSolver solver = PnpSolver::kIppe;
  /// Use what is known about the world: cones stand upright on flat ground, so after the free
  /// 6-DoF PnP the position is re-estimated with the cone's axis along the vehicle's vertical
  /// and the model facing the camera (3 unknowns instead of 6). With 1 px keypoint noise this
  /// cuts the error at 10 m several-fold: the free solve trades depth against out-of-plane
  /// tilt, which the 7 nearly coplanar points hardly constrain. The free solution still
  /// decides the plausibility flags (tilted, below ground).
  bool assume_upright = true;
  /// In the upright solve, model the body's keypoints where the camera sees the silhouette
  /// (`core::cone_keypoints_seen_from`) instead of in the plane through the axis: from 1.2 m
  /// up they lie up to ~1 cm behind it, which matters once the ground plane is fitted.
  bool silhouette_model = true;
  bool refine = true;  ///< Levenberg-Marquardt refinement after the solver
  /// RMS reprojection error (pixels of the input image) above which the leave-one-out subsets
  /// are tried, as in the paper.
  double retry_threshold_px = 2.0;
  double keypoint_sigma_px = 1.0;    ///< keypoint noise, for the covariance, px
  double max_tilt_deg = 25.0;        ///< axis tilt from vertical above which a cone is flagged
  double ground_tolerance_m = 0.15;  ///< base further below the ground than this is flagged
  /// A solution farther than this is a failure, m. Why: keypoints that fit no standing cone
  /// (upside down, all in a line: a keypoint network unsure of a small crop) leave the solve
  /// its degenerate answer, the cone at infinity with every keypoint projected onto one pixel
  /// and a reprojection error of just their spread (seen: 4e18 m at 4.3 px). No camera here
  /// resolves a cone at 100 m: 0.33 m is 4 px tall there through a 1200 px lens.
  double max_range_m = 100.0;

  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// Keypoints of one cone in one image.
struct ConeObservation {
  /// Chooses the cone model (size, stripe heights) the keypoints are fitted to.
  core::ConeClass cone_class = core::ConeClass::kBlue;
  std::array<core::Vec2, core::kNumKeypoints> keypoints{};  ///< distorted image pixels
  /// False leaves that keypoint out of the fit; at least 4 must stay valid.
  std::array<bool, core::kNumKeypoints> valid{true, true, true, true, true, true, true};
};

/// A localised cone.
struct ConeEstimate {
  core::Vec3 p_cone_in_camera{0, 0, 0};                ///< base centre, optical frame, m
  core::Vec3 p_cone_in_vehicle{0, 0, 0};               ///< base centre, vehicle frame, m
  core::Mat3 covariance_camera = core::Mat3::Zero();   ///< of p_cone_in_camera, m^2
  core::Mat3 covariance_vehicle = core::Mat3::Zero();  ///< of p_cone_in_vehicle, m^2
  double reprojection_error_px = 0;                    ///< RMS over the keypoints used
  int dropped_keypoint = -1;                           ///< index left out by the retry, -1 if none
  /// In the final fit: the valid keypoints, less the one the retry dropped.
  int keypoints_used = 0;
  double tilt_deg = 0;         ///< free PnP's cone axis from the vehicle's vertical
  bool upright_model = false;  ///< the position comes from the upright solve
  bool below_ground = false;   ///< implausible: base under the ground
  bool tilted = false;         ///< implausible for a standing cone
};

/// Localises cones seen by one camera. Immutable after construction; thread-safe.
class PnpLocalizer {
 public:
  /// Throws std::invalid_argument when options.validate() is not empty.
  PnpLocalizer(core::CameraModel camera, core::Transform T_vehicle_camera, PnpOptions options = {});

  /// Fails (with a message) for fewer than 4 valid keypoints, keypoints that are not finite or
  /// lie far outside the image, or when no solver finds a pose in front of the camera.
  core::Result<ConeEstimate> localize(const ConeObservation& observation) const;

  /// As given to the constructor (valid).
  const PnpOptions& options() const { return options_; }

 private:
  core::CameraModel camera_;
  core::Transform T_vehicle_camera_;
  PnpOptions options_;
};

}  // namespace conesight::mono
