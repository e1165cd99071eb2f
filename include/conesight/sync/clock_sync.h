#pragma once
/// @file
/// Time treatment of the USB mono camera (paper III, Fig. "Monocular camera time
/// synchronization"): translate its own-clock stamps to host time from (camera stamp, host
/// receive time) pairs, then re-stamp each frame with the nearest stereo (hardware trigger,
/// PTP) stamp and drop it when that moves it by more than 15 ms.

#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "conesight/core/time.h"

namespace conesight::sync {

/// Options of the mono clock translation and re-stamping; the pipeline YAML's `time.*`.
struct ClockSyncOptions {
  int window = 400;              ///< (camera, receive) pairs kept for the fit
  int min_samples = 8;           ///< translations start after this many pairs
  double max_restamp_ms = 15.0;  ///< the paper's drop rule
  /// A receive time earlier than the fitted envelope by more than this means the camera clock
  /// jumped (reset, reconnect): the fit restarts, ms.
  double step_detect_ms = 50.0;

  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// Camera-to-host clock mapping host = offset + (1 + drift) * camera, fitted online to the
/// lower envelope of the receive times: transfer delays only ever add, so the fastest frames
/// carry the clock and the mean would be biased by the jitter. The constant part of the
/// minimum delay cannot be seen in receive times; re-stamping to the trigger removes it.
class MonoClockTranslator {
 public:
  /// Throws std::invalid_argument for invalid options.
  explicit MonoClockTranslator(ClockSyncOptions options = {});

  /// Adds a delivered frame's pair. Camera stamps must increase (an older one is ignored).
  void add(core::TimeNs camera_stamp_ns, core::TimeNs host_receive_ns);

  /// Host time of a camera stamp (exposure + the constant minimum delay), once enough pairs
  /// are in; empty before.
  std::optional<core::TimeNs> translate(core::TimeNs camera_stamp_ns) const;

  /// Fitted rate error of the camera clock against the host clock, ppm (positive: the camera
  /// clock runs fast, as sim::ClockOptions::mono_drift_ppm).
  double drift_ppm() const { return (1.0 / (1.0 + drift_) - 1.0) * 1e6; }
  /// Clock steps detected so far.
  int steps_detected() const { return steps_; }
  /// Pairs in the fit now: at most `window`, fewer after a clock step restarted it.
  int samples() const { return static_cast<int>(samples_.size()); }

 private:
  void refit();
  ClockSyncOptions options_;
  std::deque<std::pair<core::TimeNs, core::TimeNs>> samples_;  // camera, receive
  core::TimeNs origin_ = 0;        // camera time origin of the fit (keeps doubles precise)
  double offset_ = 0, drift_ = 0;  // host - camera at origin (ns), slope - 1
  bool fitted_ = false;
  int steps_ = 0;
};

/// Result of re-stamping one mono frame.
struct Restamp {
  bool kept = false;          ///< false: no stereo stamp within max_restamp_ms
  core::TimeNs stamp_ns = 0;  ///< the nearest stereo stamp
  core::TimeNs shift_ns = 0;  ///< stamp - translated
};

/// Nearest stereo stamp to `translated_ns` in the sorted `stereo_stamps_ns`; dropped when it is
/// further than `max_restamp_ms` away (or there is none).
Restamp restamp(core::TimeNs translated_ns, const std::vector<core::TimeNs>& stereo_stamps_ns,
                double max_restamp_ms = 15.0);

}  // namespace conesight::sync
