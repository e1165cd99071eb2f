#pragma once
/// @file
/// The paper's time treatment (III) applied frame by frame as frames arrive: the mono
/// camera's own-clock stamps are translated to host time online (sync::MonoClockTranslator),
/// re-stamped with the nearest stereo trigger stamp and dropped beyond 15 ms (sync::restamp);
/// with statistics against the true exposure times when a recording has them.

#include <deque>
#include <nlohmann/json.hpp>
#include <optional>
#include <vector>

#include "conesight/core/time.h"
#include "conesight/io/recording.h"
#include "conesight/pipeline/config.h"
#include "conesight/pipeline/landmark.h"
#include "conesight/sync/clock_sync.h"

namespace conesight::pipeline {

/// The time decision for one frame's mono image.
struct MonoTime {
  MonoTimeStatus status = MonoTimeStatus::kAbsent;  ///< only kKept and kHostStamped are used
  core::TimeNs stamp_ns = 0;  ///< host stamp: kept, host-stamped, or the other trigger's
  std::optional<core::TimeNs> translated_ns;  ///< translated camera stamp, when available
  core::TimeNs shift_ns = 0;  ///< stamp - translated (kKept / kDropped / kOtherTrigger)
};

/// Counters and residuals of the time treatment so far.
struct TimeStatistics {
  int frames = 0;              ///< frames seen
  int mono_kept = 0;           ///< translated and re-stamped onto their frame
  int mono_host_stamped = 0;   ///< already in host time (no camera stamp or receive time)
  int mono_warm_up = 0;        ///< not used: the clock fit had too few pairs yet
  int mono_dropped = 0;        ///< the 15 ms rule
  int mono_other_trigger = 0;  ///< re-stamped onto another trigger than their frame's
  int mono_lost = 0;           ///< not delivered
  int mono_absent = 0;         ///< no mono record in the frame, or no mono camera (pipeline off)
  int clock_steps = 0;         ///< camera clock steps detected by the translator
  double drift_ppm = 0;        ///< fitted camera clock rate error, ppm
  /// translated - true exposure, ns, over kept frames whose recording knows the truth. The
  /// constant part is the camera's minimum transfer delay, which receive times cannot show.
  std::vector<core::TimeNs> translated_minus_true_ns;
  /// re-stamped - true exposure (the PTP error of the stereo stamp), ns, same frames.
  std::vector<core::TimeNs> restamped_minus_true_ns;

  /// Summary as JSON: counts, drift, and for both residuals median, spread (max |r - median|)
  /// and max |r| in microseconds.
  nlohmann::json to_json() const;
};

/// Decides the stamp of each frame's mono image. Feed frames in arrival order. Not
/// thread-safe.
class TimeTreatment {
 public:
  /// Throws std::invalid_argument when options.validate() is not empty.
  explicit TimeTreatment(const TimeOptions& options = {});

  /// The mono time decision for `frame`, whose mono camera is `mono_camera` (may be empty:
  /// then kAbsent). Remembers the frame's stereo stamp for later re-stamping and feeds the
  /// mono (camera stamp, receive time) pair to the clock fit before translating.
  MonoTime process(const io::FrameRecord& frame, const std::string& mono_camera);

  /// Counts over every process() call so far; residuals only where exposures are known.
  const TimeStatistics& statistics() const { return stats_; }

 private:
  TimeOptions options_;
  sync::MonoClockTranslator translator_;
  std::deque<core::TimeNs> stereo_stamps_;
  TimeStatistics stats_;
};

}  // namespace conesight::pipeline
