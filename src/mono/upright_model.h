#pragma once
// Internal to the mono component: the standing-cone model shared by the per-cone upright solve
// (pnp.cpp) and the frame-level ground fit (ground_fit.cpp).

#include <cmath>
#include <limits>
#include <opencv2/core/types.hpp>
#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/geometry.h"

namespace conesight::mono::detail {

// Cone model points in the camera frame for a standing cone with base centre t: axis along
// up_c (the ground's normal in camera coordinates), model plane facing the camera. `model`
// holds points of `core::cone_keypoints` (any subset); with `shape`, the body's points are
// moved onto the silhouette the camera really sees (`core::cone_keypoints_seen_from`: from
// above it lies behind the axis plane, by ~1 cm at 5 m).
inline void upright_points(const std::vector<cv::Point3d>& model, const core::Vec3& t,
                           const core::Vec3& up_c, std::vector<core::Vec3>& out,
                           const core::ConeGeometry* shape = nullptr) {
  core::Vec3 away = t - t.dot(up_c) * up_c;
  const double rho = away.norm();
  if (rho < 1e-9) away = core::Vec3::UnitZ();
  away.normalize();
  const core::Vec3 right = away.cross(up_c);
  const double cos_d = shape != nullptr ? shape->silhouette_cos(rho, -t.dot(up_c))
                                        : std::numeric_limits<double>::quiet_NaN();
  out.resize(model.size());
  for (std::size_t i = 0; i < model.size(); ++i) {
    core::Vec3 p(model[i].x, model[i].y, model[i].z);
    if (std::isfinite(cos_d)) p = core::keypoint_on_silhouette(p, cos_d);
    out[i] = t + right * p.x() + away * p.y() + up_c * p.z();
  }
}

}  // namespace conesight::mono::detail
