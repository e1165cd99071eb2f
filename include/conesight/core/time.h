#pragma once
/// @file
/// Time in conesight: signed 64-bit nanoseconds everywhere (see docs/conventions.md).

#include <cstdint>

namespace conesight::core {

/// A time stamp or a duration in nanoseconds. Host time stamps count from an arbitrary
/// epoch of the recording (the simulator starts at 0); camera clocks have their own epoch.
using TimeNs = std::int64_t;

// Convert with these integers rather than with floating-point factors, so stamps stay exact.
inline constexpr TimeNs kNsPerSecond = 1'000'000'000;   ///< nanoseconds in a second
inline constexpr TimeNs kNsPerMillisecond = 1'000'000;  ///< nanoseconds in a millisecond
inline constexpr TimeNs kNsPerMicrosecond = 1'000;      ///< nanoseconds in a microsecond

/// Seconds (double) to nanoseconds, rounded to nearest.
constexpr TimeNs seconds_to_ns(double s) {
  return static_cast<TimeNs>(s * 1e9 + (s >= 0 ? 0.5 : -0.5));
}
/// Nanoseconds to seconds (double).
constexpr double ns_to_seconds(TimeNs ns) { return static_cast<double>(ns) * 1e-9; }

}  // namespace conesight::core
