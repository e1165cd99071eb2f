#include "conesight/sync/clock_sync.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace conesight::sync {

std::string ClockSyncOptions::validate() const {
  if (window < 3) return "window: must be at least 3";
  if (min_samples < 2 || min_samples > window) return "min_samples: must be in [2, window]";
  if (!(max_restamp_ms > 0)) return "max_restamp_ms: must be positive";
  if (!(step_detect_ms > 0)) return "step_detect_ms: must be positive";
  return "";
}

MonoClockTranslator::MonoClockTranslator(ClockSyncOptions options) : options_(options) {
  const std::string why = options_.validate();
  if (!why.empty()) throw std::invalid_argument("clock sync options: " + why);
}

void MonoClockTranslator::add(core::TimeNs camera, core::TimeNs receive) {
  if (!samples_.empty() && camera <= samples_.back().first) return;
  if (fitted_) {
    // Below the envelope by far: the receive time is earlier than any delay allows, so the
    // camera clock stepped. Far above is just a slow transfer and is fine.
    const double predicted = static_cast<double>(*translate(camera));
    if (static_cast<double>(receive) < predicted - options_.step_detect_ms * 1e6 ||
        static_cast<double>(receive) > predicted + 20 * options_.step_detect_ms * 1e6) {
      samples_.clear();
      fitted_ = false;
      ++steps_;
    }
  }
  samples_.emplace_back(camera, receive);
  while (static_cast<int>(samples_.size()) > options_.window) samples_.pop_front();
  if (static_cast<int>(samples_.size()) >= options_.min_samples) refit();
}

// The lower envelope: the edge of the lower convex hull of (camera, receive - camera) under the
// samples' mean camera time. It is the line below all points that minimises their summed
// distance to it, which follows the fastest transfers.
void MonoClockTranslator::refit() {
  origin_ = samples_.front().first;
  std::vector<std::pair<double, double>> p;
  p.reserve(samples_.size());
  for (const auto& [c, r] : samples_)
    p.emplace_back(static_cast<double>(c - origin_), static_cast<double>(r - c));
  std::vector<std::pair<double, double>> hull;
  for (const auto& q : p) {
    while (hull.size() >= 2) {
      const auto& a = hull[hull.size() - 2];
      const auto& b = hull.back();
      const double cross =
          (b.first - a.first) * (q.second - a.second) - (b.second - a.second) * (q.first - a.first);
      if (cross <= 0)
        hull.pop_back();  // b lies on or above the segment a-q
      else
        break;
    }
    hull.push_back(q);
  }
  double mean_x = 0;
  for (const auto& q : p) mean_x += q.first;
  mean_x /= p.size();
  std::size_t i = 0;
  while (i + 2 < hull.size() && hull[i + 1].first < mean_x) ++i;
  const auto& a = hull[i];
  const auto& b = hull[std::min(i + 1, hull.size() - 1)];
  drift_ = b.first > a.first ? (b.second - a.second) / (b.first - a.first) : 0.0;
  offset_ = a.second - drift_ * a.first;
  fitted_ = true;
}

std::optional<core::TimeNs> MonoClockTranslator::translate(core::TimeNs camera) const {
  if (!fitted_) return std::nullopt;
  const double x = static_cast<double>(camera - origin_);
  return camera + static_cast<core::TimeNs>(std::llround(offset_ + drift_ * x));
}

Restamp restamp(core::TimeNs t, const std::vector<core::TimeNs>& stereo, double max_ms) {
  Restamp r;
  if (stereo.empty()) return r;
  const auto it = std::lower_bound(stereo.begin(), stereo.end(), t);
  core::TimeNs best = it == stereo.end() ? stereo.back() : *it;
  if (it != stereo.begin() && (it == stereo.end() || t - *(it - 1) < *it - t)) best = *(it - 1);
  r.stamp_ns = best;
  r.shift_ns = best - t;
  r.kept = std::abs(static_cast<double>(r.shift_ns)) <= max_ms * 1e6;
  return r;
}

}  // namespace conesight::sync
