#include "conesight/detect/boxes.h"

#include <algorithm>
#include <cmath>

namespace conesight::detect {
namespace {

double logit(double p) {
  p = std::clamp(p, 1e-9, 1.0 - 1e-9);
  return std::log(p / (1.0 - p));
}
double sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

}  // namespace

// Grid coordinates use the image's edge origin (-0.5 px), so cell c covers
// [c * stride - 0.5, (c + 1) * stride - 0.5).
BoxEncoding encode_box(const core::Box& box, const BoxSize& anchor, double stride,
                       double xy_scale) {
  const double cx = (box.x_min + box.x_max) / 2 + 0.5;
  const double cy = (box.y_min + box.y_max) / 2 + 0.5;
  BoxEncoding e;
  e.cell_x = static_cast<int>(std::floor(cx / stride));
  e.cell_y = static_cast<int>(std::floor(cy / stride));
  const double shift = (xy_scale - 1) / 2;
  e.tx = logit((cx / stride - e.cell_x + shift) / xy_scale);
  e.ty = logit((cy / stride - e.cell_y + shift) / xy_scale);
  e.tw = std::log(box.width() / anchor.width);
  e.th = std::log(box.height() / anchor.height);
  return e;
}

core::Box decode_box(const BoxEncoding& e, const BoxSize& anchor, double stride, double xy_scale) {
  const double shift = (xy_scale - 1) / 2;
  const double cx = (xy_scale * sigmoid(e.tx) - shift + e.cell_x) * stride - 0.5;
  const double cy = (xy_scale * sigmoid(e.ty) - shift + e.cell_y) * stride - 0.5;
  const double w = anchor.width * std::exp(e.tw);
  const double h = anchor.height * std::exp(e.th);
  return {cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2};
}

std::vector<Detection> non_max_suppression(std::vector<Detection> dets, double iou_threshold,
                                           bool class_agnostic, int max_detections,
                                           double fusion_iou) {
  std::stable_sort(dets.begin(), dets.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  std::vector<Detection> kept;
  // Score-weighted sums of the boxes fused into each kept one; the overlap tests use the kept
  // box as it was found, so fusing does not drift it towards later boxes.
  struct Sum {
    double w = 0, x_min = 0, y_min = 0, x_max = 0, y_max = 0;
    void add(const Detection& d) {
      w += d.score;
      x_min += d.score * d.box.x_min;
      y_min += d.score * d.box.y_min;
      x_max += d.score * d.box.x_max;
      y_max += d.score * d.box.y_max;
    }
  };
  std::vector<Sum> sums;
  for (const Detection& d : dets) {
    // Once full, later boxes only matter for fusing into the kept ones.
    if (static_cast<int>(kept.size()) >= max_detections && fusion_iou <= 0) break;
    int best = -1;
    double best_iou = 0;
    for (std::size_t k = 0; k < kept.size(); ++k) {
      if (!class_agnostic && kept[k].cone_class != d.cone_class) continue;
      const double iou = core::iou(kept[k].box, d.box);
      if (iou >= iou_threshold && iou > best_iou) {
        best = static_cast<int>(k);
        best_iou = iou;
      }
    }
    if (best >= 0) {
      if (fusion_iou > 0 && best_iou >= fusion_iou) sums[best].add(d);
      continue;
    }
    if (static_cast<int>(kept.size()) >= max_detections) continue;
    kept.push_back(d);
    sums.emplace_back().add(d);
  }
  if (fusion_iou > 0) {
    for (std::size_t k = 0; k < kept.size(); ++k) {
      const Sum& s = sums[k];
      if (s.w > 0) kept[k].box = {s.x_min / s.w, s.y_min / s.w, s.x_max / s.w, s.y_max / s.w};
    }
  }
  return kept;
}

}  // namespace conesight::detect
