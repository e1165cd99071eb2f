#pragma once
// Internal to the mono component: the standing-cone model shared by the per-cone upright solve
// (pnp.cpp) and the frame-level ground fit (ground_fit.cpp).

#include <opencv2/core/types.hpp>
#include <vector>

#include "conesight/core/geometry.h"

namespace conesight::mono::detail {

// Cone model points in the camera frame for a standing cone with base centre t: axis along
// up_c (the ground's normal in camera coordinates), model plane facing the camera.
inline void upright_points(const std::vector<cv::Point3d>& model, const core::Vec3& t,
                           const core::Vec3& up_c, std::vector<core::Vec3>& out) {
  core::Vec3 away = t - t.dot(up_c) * up_c;
  if (away.norm() < 1e-9) away = core::Vec3::UnitZ();
  away.normalize();
  const core::Vec3 right = away.cross(up_c);
  out.resize(model.size());
  for (std::size_t i = 0; i < model.size(); ++i)
    out[i] = t + right * model[i].x + away * model[i].y + up_c * model[i].z;
}

}  // namespace conesight::mono::detail
