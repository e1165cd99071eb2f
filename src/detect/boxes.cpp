#include "conesight/detect/boxes.h"

#include <algorithm>
#include <cmath>
#include <utility>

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

namespace {

// Score-weighted sums of the boxes fused into a kept one.
struct BoxSum {
  double w = 0, x_min = 0, y_min = 0, x_max = 0, y_max = 0;
  void add(const Detection& d) {
    w += d.score;
    x_min += d.score * d.box.x_min;
    y_min += d.score * d.box.y_min;
    x_max += d.score * d.box.x_max;
    y_max += d.score * d.box.y_max;
  }
};

void apply_fusion(std::vector<Detection>& kept, const std::vector<BoxSum>& sums) {
  for (std::size_t k = 0; k < kept.size(); ++k) {
    const BoxSum& s = sums[k];
    if (s.w > 0) kept[k].box = {s.x_min / s.w, s.y_min / s.w, s.x_max / s.w, s.y_max / s.w};
  }
}

// The box of `kept` that `d` overlaps most at the NMS's IoU or more (of d's class unless the
// NMS is class-agnostic): its index and that IoU, or -1.
std::pair<int, double> most_overlapped(const std::vector<Detection>& kept, const Detection& d,
                                       const NmsOptions& o) {
  int best = -1;
  double best_iou = 0;
  for (std::size_t k = 0; k < kept.size(); ++k) {
    if (!o.class_agnostic && kept[k].cone_class != d.cone_class) continue;
    const double iou = core::iou(kept[k].box, d.box);
    if (iou >= o.iou_threshold && iou > best_iou) {
      best = static_cast<int>(k);
      best_iou = iou;
    }
  }
  return {best, best_iou};
}

std::vector<Detection> hard_nms(std::vector<Detection> dets, const NmsOptions& o) {
  std::stable_sort(dets.begin(), dets.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  std::vector<Detection> kept;
  // The overlap tests use the kept box as it was found, so fusing does not drift it towards
  // later boxes.
  std::vector<BoxSum> sums;
  for (const Detection& d : dets) {
    if (d.score < o.min_score) break;
    // Once full, later boxes only matter for fusing into the kept ones.
    if (static_cast<int>(kept.size()) >= o.max_detections && o.fusion_iou <= 0) break;
    const auto [best, best_iou] = most_overlapped(kept, d, o);
    if (best >= 0) {
      if (o.fusion_iou > 0 && best_iou >= o.fusion_iou) sums[best].add(d);
      continue;
    }
    if (static_cast<int>(kept.size()) >= o.max_detections) continue;
    kept.push_back(d);
    sums.emplace_back().add(d);
  }
  if (o.fusion_iou > 0) apply_fusion(kept, sums);
  return kept;
}

std::vector<Detection> soft_nms(std::vector<Detection> dets, const NmsOptions& o) {
  std::stable_sort(dets.begin(), dets.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  struct Item {
    std::size_t rank;       // in dets, highest score first
    double score;           // after the down-weighting so far
    bool softened = false;  // down-weighted at least once
  };
  std::vector<Item> rest, next;
  for (std::size_t r = 0; r < dets.size(); ++r) rest.push_back({r, dets[r].score, false});
  std::vector<Item> kept_items;
  // An NMS threshold above soft_max_iou (1: suppress nothing) leaves no band to soften.
  const double drop_iou = std::max(o.iou_threshold, o.soft_max_iou);
  while (static_cast<int>(kept_items.size()) < o.max_detections) {
    // Scores only fall, so the next box to keep is the best of what is left (the first of
    // equals: hard NMS's order).
    auto top_it = std::max_element(rest.begin(), rest.end(),
                                   [](const Item& a, const Item& b) { return a.score < b.score; });
    if (top_it == rest.end() || top_it->score < o.min_score) break;
    const Item top = *top_it;
    rest.erase(top_it);
    kept_items.push_back(top);
    const Detection& k = dets[top.rank];
    next.clear();
    for (Item& r : rest) {
      const Detection& d = dets[r.rank];
      if (!o.class_agnostic && d.cone_class != k.cone_class) {
        next.push_back(r);
        continue;
      }
      const double iou = core::iou(k.box, d.box);
      if (iou >= drop_iou) continue;
      if (iou >= o.iou_threshold) {
        r.score *= std::exp(-iou * iou / o.soft_sigma);
        r.softened = true;
        if (r.score < o.min_score) continue;
      }
      next.push_back(r);
    }
    rest.swap(next);
  }
  std::vector<Detection> kept;
  for (const Item& it : kept_items) {
    kept.push_back(dets[it.rank]);
    kept.back().score = it.score;
  }
  if (o.fusion_iou <= 0) return kept;
  // Fused as hard NMS fuses, into the boxes kept as they came (the primaries, which hard NMS
  // keeps too): each other box, the softened ones kept included, into the higher-scored primary
  // it overlaps most, at the NMS's and the fusion's IoU or more, with its score as it came. So
  // the boxes above the operating score come out as hard NMS places them, whatever the list
  // holds below it; the softened boxes keep their own edges.
  std::vector<int> primary_at(dets.size(), -1);  // rank -> index in kept
  for (std::size_t i = 0; i < kept_items.size(); ++i) {
    if (!kept_items[i].softened) primary_at[kept_items[i].rank] = static_cast<int>(i);
  }
  // In rank order, as hard NMS walks them: the primaries so far are the higher-scored ones.
  std::vector<Detection> primaries;
  std::vector<int> primary_slot;  // index in kept of each of primaries
  std::vector<BoxSum> sums(kept_items.size());
  for (std::size_t r = 0; r < dets.size(); ++r) {
    if (primary_at[r] >= 0) {
      primaries.push_back(dets[r]);
      primary_slot.push_back(primary_at[r]);
      sums[primary_at[r]].add(dets[r]);
      continue;
    }
    if (dets[r].score < o.min_score) continue;
    const auto [best, best_iou] = most_overlapped(primaries, dets[r], o);
    if (best >= 0 && best_iou >= o.fusion_iou) sums[primary_slot[best]].add(dets[r]);
  }
  apply_fusion(kept, sums);
  return kept;
}

}  // namespace

std::vector<Detection> non_max_suppression(std::vector<Detection> dets, const NmsOptions& o) {
  return o.soft_sigma > 0 ? soft_nms(std::move(dets), o) : hard_nms(std::move(dets), o);
}

}  // namespace conesight::detect
