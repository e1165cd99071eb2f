#include "conesight/detect/anchors.h"

#include <algorithm>
#include <limits>
#include <stdexcept>

#include "conesight/core/random.h"
#include "conesight/core/statistics.h"

namespace conesight::detect {

double size_iou(const BoxSize& a, const BoxSize& b) {
  const double inter = std::min(a.width, b.width) * std::min(a.height, b.height);
  const double uni = a.width * a.height + b.width * b.height - inter;
  return uni > 0 ? inter / uni : 0.0;
}

namespace {

double mean_best(const std::vector<BoxSize>& boxes, const std::vector<BoxSize>& anchors) {
  double s = 0;
  for (const auto& b : boxes) {
    double best = 0;
    for (const auto& a : anchors) best = std::max(best, size_iou(b, a));
    s += best;
  }
  return s / boxes.size();
}

}  // namespace

AnchorResult kmeans_anchors(const std::vector<BoxSize>& boxes, int k, std::uint64_t seed,
                            int restarts, int max_iterations) {
  if (k < 1) throw std::invalid_argument("anchors: k must be at least 1");
  if (boxes.empty()) throw std::invalid_argument("anchors: no boxes");
  AnchorResult best;
  best.mean_best_iou = -1;
  for (int r = 0; r < std::max(1, restarts); ++r) {
    core::Rng rng(core::Rng::derive(seed, static_cast<std::uint64_t>(r)));
    // k-means++: each next centre drawn with probability proportional to its distance.
    std::vector<BoxSize> centres{boxes[rng.uniform_int(0, static_cast<int>(boxes.size()) - 1)]};
    while (static_cast<int>(centres.size()) < k) {
      std::vector<double> d(boxes.size());
      double total = 0;
      for (std::size_t i = 0; i < boxes.size(); ++i) {
        double m = 1.0;
        for (const auto& c : centres) m = std::min(m, 1.0 - size_iou(boxes[i], c));
        d[i] = m * m;
        total += d[i];
      }
      if (total <= 0) break;  // fewer distinct sizes than k
      double pick = rng.uniform() * total;
      std::size_t i = 0;
      while (i + 1 < boxes.size() && pick > d[i]) pick -= d[i++];
      centres.push_back(boxes[i]);
    }
    std::vector<int> label(boxes.size(), -1);
    int it = 0;
    for (; it < max_iterations; ++it) {
      bool changed = false;
      for (std::size_t i = 0; i < boxes.size(); ++i) {
        int arg = 0;
        double bd = std::numeric_limits<double>::max();
        for (std::size_t c = 0; c < centres.size(); ++c) {
          const double dist = 1.0 - size_iou(boxes[i], centres[c]);
          if (dist < bd) {
            bd = dist;
            arg = static_cast<int>(c);
          }
        }
        changed |= label[i] != arg;
        label[i] = arg;
      }
      if (!changed) break;
      // Centres move to the median of their members (robust, as common YOLO tools do).
      for (std::size_t c = 0; c < centres.size(); ++c) {
        std::vector<double> w, h;
        for (std::size_t i = 0; i < boxes.size(); ++i)
          if (label[i] == static_cast<int>(c)) {
            w.push_back(boxes[i].width);
            h.push_back(boxes[i].height);
          }
        if (w.empty()) continue;
        centres[c] = {core::upper_median(std::move(w)), core::upper_median(std::move(h))};
      }
    }
    const double m = mean_best(boxes, centres);
    if (m > best.mean_best_iou) {
      best.anchors = centres;
      best.mean_best_iou = m;
      best.iterations = it;
    }
  }
  std::sort(best.anchors.begin(), best.anchors.end(), [](const BoxSize& a, const BoxSize& b) {
    return a.width * a.height < b.width * b.height;
  });
  return best;
}

}  // namespace conesight::detect
