#pragma once
/// @file
/// Frame-level refinement of the mono cones: all cones of one image stand on one ground plane,
/// whose tilt against the vehicle (body pitch and roll on the suspension) is estimated jointly
/// with the cones' positions on it.
///
/// Why: a single cone's distance comes from its apparent size, whose error grows with the
/// square of the distance (docs/localization.md: about 0.4 m at 9 m for 1 px of keypoint noise).
/// The ray through a cone's foot meets a known ground plane about h / sqrt(S) ~ 12 times more
/// precisely (camera height h = 1.2 m against the cone's keypoint spread sqrt(S) = 0.1 m), but
/// only if the plane is known: 1 degree of body pitch moves the foot point by 1.2 m at 9 m.
/// Every cone carries the same amount of information about the pitch (its scale error and the
/// foot's sensitivity to pitch both grow with the distance squared), so a frame with many cones
/// pins the plane down, and every cone's position then profits from it.

#include <optional>
#include <string>
#include <vector>

#include "conesight/core/camera_model.h"
#include "conesight/core/geometry.h"
#include "conesight/core/result.h"
#include "conesight/core/time.h"
#include "conesight/mono/pnp.h"

namespace conesight::mono {

/// Options of GroundFitter and GroundTracker; most mirror the pipeline YAML's `mono.ground.*`.
struct GroundFitOptions {
  /// Prior on the ground's tilt against the calibrated vehicle frame (body pitch and roll), one
  /// standard deviation, degrees. A racing car pitches and rolls by up to ~1.5 degrees.
  double prior_sigma_deg = 1.5;
  /// Fits tilted further than this from the calibrated ground are rejected (not one flat
  /// ground), deg.
  double max_tilt_deg = 5.0;
  int min_cones = 2;               ///< fewer cones: no fit (their own estimates stand)
  double keypoint_sigma_px = 1.0;  ///< keypoint noise, px; weights and covariances
  /// Residuals beyond this (px) are down-weighted (Huber): outlier keypoints, knocked-over
  /// cones or a cone on a kerb do not tilt the plane.
  double huber_px = 2.0;
  /// A cone whose keypoints (the best 6 of 7) miss a standing cone on the fitted plane by more
  /// than this RMS, px, stops deciding the plane (it is still placed on it).
  double cone_misfit_px = 4.0;
  /// Only cones nearer than this decide the plane (the ground is flat near the car); farther
  /// cones are still placed on it, m.
  double max_fit_range_m = 25.0;
  /// Gauss-Newton iterations of the joint solve and of placing each non-deciding cone; >= 1.
  int max_iterations = 15;
  /// A tracked prior (`GroundPrior` with a covariance) that this frame's cones contradict — the
  /// squared Mahalanobis distance between the prior and the cones' own tilt, 2 degrees of
  /// freedom, above this — is dropped and the frame fitted again with the static prior: the
  /// body's attitude can jump faster than the tracker's random walk allows (a kerb strike, a
  /// hard braking onset), and that frame then trusts its own cones. So is a measurement of the
  /// frame's tilt given to the fit (the stereo pair's) that the cones contradict: a faint road
  /// beside a large object put the road's tilt 1.3 degrees off in roll, beyond its sigma.
  /// 9.21: 1 % of consistent frames refitted, per test. 0 = off.
  double prior_gate_chi2 = 9.21;
  /// How fast the tilt may change between frames beyond what its rate carries, for
  /// `GroundTracker`: a random walk of this many degrees per square root of a second. With the
  /// rate off (the default) this alone must follow a braking onset (~2 degrees within ~0.3 s),
  /// and 1.5 does; with the rate carried the ramps are the rate's, and 0.75 with a rate walk of
  /// 5 did best on oracle keypoints (docs/localization.md "The tilt's rate carried").
  double tilt_walk_deg_per_sqrt_s = 1.5;
  /// `GroundTracker` also carries the tilt's rate of change when this is above 0: the rate
  /// random-walks by this many deg/s per square root of a second, and the next frame's prior is
  /// extrapolated along it. Why: the body's pitch and roll follow the car's accelerations, so
  /// at a braking onset or into a long corner they ramp over a few frames, and a prior that
  /// stays where the last frame was lags the ramp. 0 = off (the default: it gained on oracle
  /// keypoints with 1 px noise, not on the keypoint network's): the tilt alone random-walks.
  double tilt_rate_walk_deg_per_s_per_sqrt_s = 0;
  /// With the rate carried: its uncertainty when the tracker starts (or restarts), deg/s, one
  /// standard deviation.
  double tilt_rate_sigma_deg_per_s = 5.0;

  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// The result for one frame.
struct GroundFit {
  /// Body attitude that tilts the ground in the vehicle frame, radians, as in
  /// `core::rotation_from_rpy` (pitch > 0: nose down). The ground in the vehicle frame is the
  /// plane through the vehicle origin with normal `ground_normal_in_vehicle()`.
  double pitch_rad = 0, roll_rad = 0;
  core::Mat2 covariance = core::Mat2::Zero();  ///< of (pitch, roll), rad^2
  int cones_used = 0;                          ///< cones that decided the plane
  double rms_px = 0;                           ///< reprojection RMS over those cones
  /// The tracked prior disagreed with the cones (`prior_gate_chi2`) and the fit is the one
  /// with the static prior.
  bool prior_rejected = false;
  /// One per measurement given to the fit, in order: false where the cones contradicted it
  /// (`prior_gate_chi2`) and it was left out.
  std::vector<bool> measurements_used;
  /// One per input cone, in input order: on the plane where `on_ground[i]`, otherwise the
  /// input estimate unchanged (it could not be re-solved).
  std::vector<ConeEstimate> cones;
  std::vector<bool> on_ground;  ///< per input cone: true when `cones[i]` lies on the plane

  /// The ground's upward unit normal in the vehicle frame.
  core::Vec3 ground_normal_in_vehicle() const;
};

/// Belief about the tilt (pitch, roll) before a frame's cones are seen.
struct GroundPrior {
  core::Vec2 pitch_roll = core::Vec2::Zero();  ///< rad
  core::Mat2 covariance = core::Mat2::Zero();  ///< rad^2; zero: use the options' static prior
};

/// `prior` sharpened by an independent Gaussian measurement of the tilt (`pitch_roll`, rad, with
/// its `covariance`, rad^2), e.g. the stereo pair's ground (`stereo::GroundPlaneEstimator`): the
/// product of the two Gaussians. A prior with a zero covariance is the options' static prior.
/// A measurement whose covariance is not positive definite or not finite leaves the prior as
/// it is.
GroundPrior fuse_tilt(const GroundPrior& prior, const core::Vec2& pitch_roll,
                      const core::Mat2& covariance, const GroundFitOptions& options);

/// Fits one frame's mono cones jointly with their ground plane. Immutable; thread-safe.
class GroundFitter {
 public:
  /// Throws std::invalid_argument when options.validate() is not empty.
  GroundFitter(core::CameraModel camera, core::Transform T_vehicle_camera,
               GroundFitOptions options = {});

  /// `observations[i]` and `estimates[i]` are one cone (estimates from `PnpLocalizer`, the
  /// start of the solve). All valid keypoints are used, the retry's dropped one too: the
  /// Huber loss handles outliers at least as well as the retry's choice, which at long range is
  /// often a noisy inlier. `prior` is the tilt before this frame (from `GroundTracker`; by
  /// default zero with `prior_sigma_deg`). `measured` are this frame's own measurements of the
  /// tilt, independent of its cones and of each other (the stereo pair's road, the stereo
  /// cones' feet): they sharpen the prior (`fuse_tilt`). With `prior_gate_chi2`, each
  /// measurement that the cones' own tilt contradicts is left out, then the tracked prior if
  /// the cones and the measurements kept contradict it, and the frame is fitted again without
  /// them (`prior_rejected`, `measurements_used`). Fails when the sizes differ, fewer than
  /// `min_cones` cones can be used, the solve diverges or ends beyond `max_tilt_deg`; the
  /// caller then keeps the per-cone estimates.
  core::Result<GroundFit> fit(const std::vector<ConeObservation>& observations,
                              const std::vector<ConeEstimate>& estimates,
                              const GroundPrior& prior = {},
                              const std::vector<GroundPrior>& measured = {}) const;

  /// As given to the constructor (valid).
  const GroundFitOptions& options() const { return options_; }

 private:
  core::CameraModel camera_;
  core::Transform T_vehicle_camera_;
  GroundFitOptions options_;
};

/// Carries the ground's tilt from frame to frame: the last fit, widened by the random walk
/// `tilt_walk_deg_per_sqrt_s` over the time since, is the next frame's prior (never wider than
/// the static prior). A single frame pins the pitch to ~0.3 deg with 1 px keypoint noise; the
/// body's attitude changes slowly enough that the last frames sharpen that. With
/// `tilt_rate_walk_deg_per_s_per_sqrt_s` above 0 it is a Kalman filter on (pitch, roll) and
/// their rates: each fit's own information (its covariance less the prior it was given) updates
/// both, and the prior is extrapolated along the rate. A fit that rejected the tracked prior
/// (`GroundFit::prior_rejected`) restarts it.
class GroundTracker {
 public:
  /// Starts with no fit (the static prior). Throws std::invalid_argument when
  /// options.validate() is not empty.
  explicit GroundTracker(GroundFitOptions options = {});

  /// The prior for a frame at `stamp_ns` (host clock, ns).
  GroundPrior prior(core::TimeNs stamp_ns) const;
  /// Takes a frame's fit. Stamps going backwards reset the tracker first.
  void update(const GroundFit& fit, core::TimeNs stamp_ns);
  /// Forgets the last fit: the next prior is the static one again.
  void reset() { last_.reset(); }

 private:
  GroundFitOptions options_;
  // (pitch, roll, pitch rate, roll rate), rad and rad/s, and its covariance.
  struct State {
    Eigen::Vector4d x = Eigen::Vector4d::Zero();
    Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
    core::TimeNs stamp_ns = 0;
  };
  // The state predicted to `stamp_ns` (at or after the last one's).
  State predict(core::TimeNs stamp_ns) const;
  // Starts over from one fit, the rate unknown.
  void restart(const GroundFit& fit, core::TimeNs stamp_ns);
  std::optional<State> last_;
};

}  // namespace conesight::mono
