#pragma once
/// @file
/// Order statistics the components and the evaluation share, so that one figure means the same
/// wherever it is computed.

#include <algorithm>
#include <cstddef>
#include <limits>
#include <vector>

namespace conesight::core {

/// The element of rank `n / 2` of `values` (0-based, as if sorted ascending): the median for an
/// odd count, the upper of the two middle values for an even one. Why not their mean: it is
/// always one of the values (a disparity SGM produced, a box height that exists), and every
/// figure conesight has published was computed with it. O(n); `values` is taken by value and
/// reordered, so pass an rvalue where the caller no longer needs the order. NaN when empty.
template <typename T>
T upper_median(std::vector<T> values) {
  if (values.empty()) return std::numeric_limits<T>::quiet_NaN();
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

/// The median with the mean of the two middle values for an even count (the textbook one, for
/// error statistics that are reported as such). O(n); NaN when empty.
template <typename T>
T median(std::vector<T> values) {
  if (values.empty()) return std::numeric_limits<T>::quiet_NaN();
  const std::size_t m = values.size() / 2;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(m);
  std::nth_element(values.begin(), mid, values.end());
  if (values.size() % 2 == 1) return *mid;
  // nth_element leaves the lower half before `mid`: the lower middle value is its largest.
  return (*mid + *std::max_element(values.begin(), mid)) / 2;
}

}  // namespace conesight::core
