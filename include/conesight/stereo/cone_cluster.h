#pragma once
/// @file
/// Stereo cone localisation inside a detector box (paper V-D): HSV filter, downsampling,
/// clustering in XYZ + RGB, the cluster whose hue fits the cone's colour wins.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/core/camera_model.h"
#include "conesight/core/cone.h"
#include "conesight/core/labels.h"
#include "conesight/core/result.h"

namespace conesight::stereo {

/// Options of ConeClusterLocalizer; the pipeline YAML's `stereo.cluster.*`.
struct ClusterOptions {
  double min_saturation = 0.3;  ///< HSV S below this is dropped (white/black stripes, asphalt)
  double min_value = 0.3;       ///< HSV V below this is dropped (shadow, black stripe)
  /// When positive, min_value is taken relative to the frame's exposure: the threshold is
  /// min_value times the V below which this fraction of the left image's pixels lie (at most
  /// 1; sampled on every 4th row and column), so that a fully exposed frame is filtered as by
  /// the paper's fixed 0.3 and a dim one keeps its cones. 0: the paper's fixed threshold.
  /// Why: a dim, hazy render (the brightest pixels at V 0.46, blue cones at 0.17-0.24) lost
  /// 227 of its 399 stereo cones to the fixed threshold, where a camera's auto-exposure would
  /// have kept them; 0.99 recovers them all and keeps every depth target on 27 recordings
  /// (docs/localization.md).
  double exposure_percentile = 0.99;
  int max_points = 200;         ///< deterministic downsampling above this many points
  int clusters = 3;             ///< k of k-means (cone, background, ground/others)
  double colour_scale_m = 0.5;  ///< metres that one unit of RGB (0..1) weighs in the distance
  /// Most k-means passes (>= 1); it stops earlier once no point changes cluster.
  int kmeans_iterations = 10;
  int min_points = 5;  ///< fewer valid points than this is a failure
  /// Move the visible-surface centroid onto the cone's axis and down to the ground: the
  /// points lie on the near half of the body, on average pi/4 of the radius in front of it.
  bool correct_surface_bias = true;
  /// Disparity error of the matcher, px (the paper measured 0.15 px), for the covariance and
  /// as the weight of SGM's median disparity against the sub-pixel fit's (refine_disparity).
  double disparity_sigma_px = 0.2;
  /// Clusters within this hue of the winner and within a cone's size of it are merged into it
  /// (the stripe often splits a cone in two), degrees.
  double merge_hue_deg = 25.0;
  /// A cluster whose mean hue is within this of the class's hue counts as the cone's colour,
  /// degrees; without one, the closest hue wins (the paper's rule).
  double hue_tolerance_deg = 35.0;
  /// Among the clusters of the cone's colour the one with the most points, each weighted by
  /// exp(-(hue difference / hue_sigma_deg)^2), is the cone, degrees. Size matters because the
  /// box is tight to its own cone while another cone of the same colour further down the row
  /// may show in a corner; the hue because sunlit grass behind a yellow cone (~80 against
  /// 52 degrees) can outnumber the cone's own points, and did: +2 m errors at 6-10 m.
  double hue_sigma_deg = 15.0;
  /// ... and by where its pixels lie in the box: the box is tight to its own cone, whose
  /// pixels centre on the box's middle column at ~60 % of its height, while another cone of
  /// the same colour behind or in front shows at a side or corner. Weight
  /// exp(-(dx^2 + dy^2) / (2 sigma^2)), dx and dy the offset of the cluster's pixel centroid in
  /// box widths and heights; sigma in those units.
  double box_centre_sigma = 0.2;
  /// Refine the cone's disparity by matching all its pixels between the two images with a
  /// continuous shift (Gauss-Newton with bilinear interpolation) when the right image is
  /// given. SGM's sub-pixel interpolation is biased towards whole pixels ("pixel locking"), and
  /// all pixels of a far cone share nearly one disparity, so averaging them cannot remove
  /// that bias; a direct sub-pixel fit of the whole cone does.
  /// The fit's result is combined with SGM's median, each weighted by its inverse variance
  /// (the fit's from its residuals, SGM's disparity_sigma_px).
  bool refine_disparity = true;
  /// Pixels whose SGM disparity is more than this from the cluster's median are left out of the
  /// refinement's fit (0 = none left out): the fit gives every pixel one shift, so the few of
  /// another surface (a cone or the ground behind, an outline mixing both) pull it off, where
  /// the median does not move. 0.3 px (1.5 of SGM's sigma) chosen on 28 recordings
  /// (docs/localization.md, "The fit's pixels gated by SGM's disparity").
  double fit_disparity_gate_px = 0.3;

  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// A cone localised by stereo.
struct StereoConeEstimate {
  core::Vec3 p_cone_in_camera{0, 0, 0};   ///< base centre, rectified left optical frame, m
  core::Vec3 p_cone_in_vehicle{0, 0, 0};  ///< base centre, vehicle frame, m
  core::Mat3 covariance_camera = core::Mat3::Zero();  ///< m^2
  core::Vec3 surface_centroid_in_camera{0, 0, 0};     ///< before the bias correction, m
  int points = 0;                                     ///< points after filtering and downsampling
  int cluster_points = 0;                             ///< points in the chosen cluster
  double cluster_spread_m = 0;  ///< RMS distance of the cluster's points from its centroid
  double cluster_hue_deg = 0;   ///< mean hue of the chosen cluster
  double disparity_px = 0;      ///< the cone's disparity (refined when refinement ran), px
  /// The sub-pixel fit ran and succeeded, so disparity_px is the weighted combination.
  bool disparity_refined = false;
  /// Standard error of the sub-pixel fit alone, px: from its residuals and curvature, widened
  /// by the residuals' correlation between neighbouring pixels (the pixels of one cone are
  /// not independent); 0 when no refinement ran.
  double disparity_fit_sigma_px = 0;
};

/// Localises cones from a rectified left image and its disparity. Thread-safe.
class ConeClusterLocalizer {
 public:
  /// `camera`: the rectified left camera; `baseline_m` > 0. Throws std::invalid_argument on
  /// invalid options.
  ConeClusterLocalizer(core::CameraModel camera, double baseline_m,
                       core::Transform T_vehicle_camera, ClusterOptions options = {});

  /// Fails with a message for an empty box, a box outside the image, images of the wrong
  /// size/type, or too few valid disparities of the cone's colour.
  core::Result<StereoConeEstimate> localize(const cv::Mat& left_bgr, const cv::Mat& disparity,
                                            const core::Box& box, core::ConeClass cone_class) const;

  /// As above, with the rectified right image (8-bit BGR, same size) for the sub-pixel
  /// disparity refinement (ClusterOptions::refine_disparity), and optionally the other boxes
  /// of the frame (rectified left pixels; `box` itself may be among them): a box whose bottom
  /// edge lies lower in the image is a cone nearer on the ground, and where it overlaps `box`
  /// it hides this cone, so its pixels are left out (unless that leaves too few points). A
  /// same-coloured cone in front otherwise wins the box of the cone it half hides.
  /// `exposure`: the frame's `exposure_reference(left_bgr)`, computed once for all its boxes;
  /// negative (default): computed here.
  core::Result<StereoConeEstimate> localize(const cv::Mat& left_bgr, const cv::Mat& right_bgr,
                                            const cv::Mat& disparity, const core::Box& box,
                                            core::ConeClass cone_class,
                                            const std::vector<core::Box>& frame_boxes = {},
                                            double exposure = -1) const;

  /// The frame's bright level that ClusterOptions::exposure_percentile scales min_value by
  /// (V, 0..1; 1 when the option is off). A property of the whole left image: compute it
  /// once per frame and pass it to `localize`.
  double exposure_reference(const cv::Mat& left_bgr) const;

 private:
  core::CameraModel camera_;
  double baseline_;
  core::Transform T_vehicle_camera_;
  ClusterOptions options_;
};

/// Typical hue of a cone class's body, degrees (OpenCV-independent 0..360).
double cone_hue_deg(core::ConeClass c);

}  // namespace conesight::stereo
