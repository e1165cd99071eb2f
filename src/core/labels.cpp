#include "conesight/core/labels.h"

#include <algorithm>

namespace conesight::core {

double iou(const Box& a, const Box& b) {
  const double ix = std::min(a.x_max, b.x_max) - std::max(a.x_min, b.x_min);
  const double iy = std::min(a.y_max, b.y_max) - std::max(a.y_min, b.y_min);
  if (ix <= 0 || iy <= 0) return 0.0;
  const double inter = ix * iy;
  const double uni = a.area() + b.area() - inter;
  return uni > 0 ? inter / uni : 0.0;
}

Box resized_box(const Box& b, double sx, double sy) {
  return {(b.x_min + 0.5) * sx - 0.5, (b.y_min + 0.5) * sy - 0.5, (b.x_max + 0.5) * sx - 0.5,
          (b.y_max + 0.5) * sy - 0.5};
}

}  // namespace conesight::core
