#pragma once
/// @file
/// Timing of the rig: one hardware trigger for all cameras. The stereo pair's stamps reach the
/// host clock through PTP (sub-microsecond jitter); the mono camera stamps exposures on its own
/// clock (offset + drift) and its frames reach the host after a USB transfer delay with jitter,
/// sometimes dropped. The true exposure times are kept as ground truth for the sync component.

#include <cstdint>
#include <string>
#include <vector>

#include "conesight/core/time.h"

namespace conesight::sim {

/// The trigger and clock model of one recording (docs/sim-world.md, "Timing").
struct ClockOptions {
  /// Hardware trigger rate, Hz. sim::Simulator replaces it with the rig's trigger_rate_hz.
  double trigger_rate_hz = 20.0;
  double ptp_jitter_ns = 200.0;         ///< stereo stamp error, rms
  double mono_offset_s = 1234.567;      ///< camera clock minus host clock at t = 0
  double mono_drift_ppm = 35.0;         ///< camera clock rate error
  double mono_stamp_jitter_ns = 50.0;   ///< camera's own stamping noise, rms
  double transfer_latency_ms = 6.0;     ///< minimum USB transfer + driver delay
  double transfer_jitter_ms = 3.0;      ///< extra delay, exponential with this mean
  double mono_drop_probability = 0.02;  ///< frames lost in transfer
  double trigger_to_exposure_ns = 0.0;  ///< fixed delay between trigger and exposure start
  /// Exposure plus sensor read-out of the mono camera before its frame can leave the camera
  /// (the GS3-U3-23S6C reads 1600x640 in about 2 ms), ms.
  double mono_readout_ms = 2.5;
  /// Host time of the first trigger, s, >= 0 (host stamps are never negative).
  double start_time_s = 0.0;

  /// Empty when valid, otherwise "key: reason" with the allowed range.
  std::string validate() const;
};

/// Timing of one trigger.
struct FrameTiming {
  int index = 0;                      ///< trigger number k, from 0
  core::TimeNs exposure_true_ns = 0;  ///< true host-clock exposure time (ground truth)
  core::TimeNs stereo_stamp_ns = 0;   ///< stereo stamp in host clock (PTP)
  bool mono_delivered = true;         ///< false when the mono frame was dropped
  /// Mono stamp on the camera's clock: offset + (1 + drift) * true + jitter. Kept for dropped
  /// frames too (the camera stamped the exposure; the host never saw it).
  core::TimeNs mono_camera_stamp_ns = 0;
  /// Host time the mono frame arrived. Frames arrive in trigger order (USB is FIFO), so this
  /// increases with the index over delivered frames. 0 when the frame was dropped.
  core::TimeNs mono_host_receive_ns = 0;
};

/// Draws the timing of `frames` triggers deterministically from the seed. Trigger k exposes at
/// start_time_s + k / trigger_rate_hz + trigger_to_exposure_ns (host clock, the ground truth).
/// Throws std::invalid_argument when options.validate() is not empty or frames < 0.
std::vector<FrameTiming> simulate_timing(const ClockOptions& options, int frames,
                                         std::uint64_t seed);

}  // namespace conesight::sim
