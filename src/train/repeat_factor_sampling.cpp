#include "repeat_factor_sampling.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace conesight::train::internal {

std::vector<double> class_repeat_factors(const std::vector<std::uint32_t>& class_masks,
                                         int num_classes, double threshold) {
  std::vector<double> r(static_cast<std::size_t>(num_classes), 1.0);
  if (!(threshold > 0) || class_masks.empty()) return r;
  for (int c = 0; c < num_classes; ++c) {
    const auto holding = std::count_if(class_masks.begin(), class_masks.end(),
                                       [c](std::uint32_t m) { return (m >> c) & 1u; });
    if (holding == 0) continue;  // nothing to repeat
    const double f = static_cast<double>(holding) / static_cast<double>(class_masks.size());
    r[c] = std::max(1.0, std::sqrt(threshold / f));
  }
  return r;
}

std::vector<double> repeat_factors(const std::vector<std::uint32_t>& class_masks, int num_classes,
                                   double threshold) {
  const std::vector<double> rc = class_repeat_factors(class_masks, num_classes, threshold);
  std::vector<double> r(class_masks.size(), 1.0);
  for (std::size_t i = 0; i < class_masks.size(); ++i)
    for (int c = 0; c < num_classes; ++c)
      if ((class_masks[i] >> c) & 1u) r[i] = std::max(r[i], rc[c]);
  return r;
}

std::vector<int> epoch_order(const std::vector<double>& repeat, core::Rng& offset_rng,
                             core::Rng& shuffle_rng) {
  const int n = static_cast<int>(repeat.size());
  std::vector<int> order;
  if (std::all_of(repeat.begin(), repeat.end(), [](double r) { return r == 1.0; })) {
    order.resize(n);
    std::iota(order.begin(), order.end(), 0);
  } else {
    const double total = std::accumulate(repeat.begin(), repeat.end(), 0.0);
    const int entries = std::max(1, static_cast<int>(std::lround(total)));
    const double step = total / entries;
    // Points u, u + step, ... over the images' cumulated factors: image i, spanning r_i of
    // them, is hit floor(r_i / step) or one more time.
    double point = offset_rng.uniform() * step, cum = 0;
    order.reserve(entries);
    for (int i = 0; i < n && static_cast<int>(order.size()) < entries; ++i) {
      cum += repeat[i];
      while (point < cum && static_cast<int>(order.size()) < entries) {
        order.push_back(i);
        point += step;
      }
    }
  }
  for (int i = static_cast<int>(order.size()) - 1; i > 0; --i)
    std::swap(order[i], order[shuffle_rng.uniform_int(0, i)]);
  return order;
}

}  // namespace conesight::train::internal
