#include "conesight/core/camera_model.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace conesight::core {

std::string CameraIntrinsics::validate() const {
  std::ostringstream why;
  if (width <= 0 || height <= 0)
    why << "image size must be positive (got " << width << "x" << height << ")";
  else if (!(fx > 0) || !(fy > 0))
    why << "focal length must be positive (got fx=" << fx << ", fy=" << fy << ")";
  else if (!std::isfinite(cx) || !std::isfinite(cy))
    why << "principal point must be finite";
  else {
    for (double d : distortion) {
      if (!std::isfinite(d)) {
        why << "distortion coefficients must be finite";
        break;
      }
    }
  }
  return why.str();
}

CameraModel::CameraModel(const CameraIntrinsics& intrinsics) : k_(intrinsics) {
  const std::string why = k_.validate();
  if (!why.empty()) throw std::invalid_argument("camera intrinsics: " + why);
}

bool CameraModel::has_distortion() const {
  for (double d : k_.distortion)
    if (d != 0.0) return true;
  return false;
}

Vec2 CameraModel::distort_normalized(const Vec2& xn) const {
  const auto& d = k_.distortion;
  const double x = xn.x(), y = xn.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
  const double xd = x * radial + 2.0 * d[2] * x * y + d[3] * (r2 + 2.0 * x * x);
  const double yd = y * radial + d[2] * (r2 + 2.0 * y * y) + 2.0 * d[3] * x * y;
  return {xd, yd};
}

Vec2 CameraModel::undistort_normalized(const Vec2& xd) const {
  if (!has_distortion()) return xd;
  // Newton's method on distort(x) = xd with a numeric Jacobian; starts from the distorted
  // point, which is close for the moderate distortion of real lenses.
  Vec2 x = xd;
  for (int it = 0; it < 20; ++it) {
    const Vec2 f = distort_normalized(x) - xd;
    if (f.squaredNorm() < 1e-24) break;
    constexpr double h = 1e-7;
    Eigen::Matrix2d J;
    J.col(0) = (distort_normalized(x + Vec2(h, 0)) - distort_normalized(x - Vec2(h, 0))) / (2 * h);
    J.col(1) = (distort_normalized(x + Vec2(0, h)) - distort_normalized(x - Vec2(0, h))) / (2 * h);
    const double det = J.determinant();
    if (std::abs(det) < 1e-12) break;
    x -= J.inverse() * f;
  }
  return x;
}

std::optional<Vec2> CameraModel::project(const Vec3& p) const {
  if (!(p.z() > 1e-3)) return std::nullopt;
  const Vec2 xd = distort_normalized({p.x() / p.z(), p.y() / p.z()});
  return Vec2(k_.fx * xd.x() + k_.cx, k_.fy * xd.y() + k_.cy);
}

Vec3 CameraModel::backproject(const Vec2& pixel) const {
  const Vec2 xd((pixel.x() - k_.cx) / k_.fx, (pixel.y() - k_.cy) / k_.fy);
  const Vec2 xn = undistort_normalized(xd);
  return Vec3(xn.x(), xn.y(), 1.0).normalized();
}

bool CameraModel::in_image(const Vec2& pixel, double margin) const {
  return pixel.x() >= -0.5 - margin && pixel.y() >= -0.5 - margin &&
         pixel.x() < k_.width - 0.5 + margin && pixel.y() < k_.height - 0.5 + margin;
}

CameraModel CameraModel::cropped(int x0, int y0, int width, int height) const {
  if (x0 < 0 || y0 < 0 || width <= 0 || height <= 0 || x0 + width > k_.width ||
      y0 + height > k_.height) {
    throw std::invalid_argument("crop window outside the image");
  }
  CameraIntrinsics k = k_;
  k.width = width;
  k.height = height;
  k.cx -= x0;
  k.cy -= y0;
  return CameraModel(k);
}

CameraModel CameraModel::binned(int factor) const {
  if (factor < 1) throw std::invalid_argument("binning factor must be >= 1");
  if (factor == 1) return *this;
  CameraIntrinsics k = k_;
  const double b = factor;
  k.width = k_.width / factor;
  k.height = k_.height / factor;
  k.fx /= b;
  k.fy /= b;
  k.cx = (k_.cx + 0.5) / b - 0.5;
  k.cy = (k_.cy + 0.5) / b - 0.5;
  return CameraModel(k);
}

CameraModel CameraModel::scaled(double s) const {
  if (!(s > 0)) throw std::invalid_argument("scale must be positive");
  CameraIntrinsics k = k_;
  k.width = static_cast<int>(std::lround(k_.width * s));
  k.height = static_cast<int>(std::lround(k_.height * s));
  k.fx *= s;
  k.fy *= s;
  k.cx = (k_.cx + 0.5) * s - 0.5;
  k.cy = (k_.cy + 0.5) * s - 0.5;
  return CameraModel(k);
}

double CameraModel::horizontal_fov() const {
  const Vec3 l = backproject({-0.5, k_.cy});
  const Vec3 r = backproject({k_.width - 0.5, k_.cy});
  return std::atan2(-l.x(), l.z()) + std::atan2(r.x(), r.z());
}

double CameraModel::vertical_fov() const {
  const Vec3 t = backproject({k_.cx, -0.5});
  const Vec3 b = backproject({k_.cx, k_.height - 0.5});
  return std::atan2(-t.y(), t.z()) + std::atan2(b.y(), b.z());
}

}  // namespace conesight::core
