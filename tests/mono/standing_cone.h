#pragma once
// Test helpers of the mono tests: the paper's mono camera and the keypoints it sees of a
// standing cone, as the simulator labels them (the body's points on its silhouette).

#include "conesight/core/cone.h"
#include "conesight/core/rig.h"
#include "conesight/mono/pnp.h"

namespace conesight::mono::test_support {

struct MonoCamera {
  core::CameraModel camera;
  core::Transform T_vehicle_camera;
};

inline MonoCamera paper_mono() {
  const core::Rig rig = core::default_rig();
  return {rig.camera("mono").model(), rig.camera("mono").T_vehicle_camera};
}

// Exact keypoints of a cone standing at `base` (vehicle frame) on ground whose upward normal
// is `up` (vehicle frame).
inline ConeObservation observe_standing(const MonoCamera& s, core::ConeClass c,
                                        const core::Vec3& base,
                                        const core::Vec3& up = core::Vec3::UnitZ()) {
  core::Vec3 away = base - s.T_vehicle_camera.translation();
  const double eye_height = -away.dot(up);
  away -= away.dot(up) * up;
  const double rho = away.norm();
  away.normalize();
  const core::Vec3 right = away.cross(up);  // viewer's right
  ConeObservation obs;
  obs.cone_class = c;
  const auto model = core::cone_keypoints_seen_from(c, rho, eye_height);
  const core::Transform T_camera_vehicle = s.T_vehicle_camera.inverse();
  for (int i = 0; i < core::kNumKeypoints; ++i) {
    const core::Vec3 p = base + right * model[i].x() + away * model[i].y() + up * model[i].z();
    obs.keypoints[i] = *s.camera.project(T_camera_vehicle * p);
  }
  return obs;
}

}  // namespace conesight::mono::test_support
