#include "conesight/pipeline/time_sync.h"

#include <algorithm>
#include <cstdlib>
#include <stdexcept>

namespace conesight::pipeline {
namespace {

nlohmann::json residual_json(std::vector<core::TimeNs> r) {
  if (r.empty()) return {{"n", 0}};
  std::sort(r.begin(), r.end());
  const core::TimeNs median = r[r.size() / 2];
  core::TimeNs spread = 0, max_abs = 0;
  for (core::TimeNs x : r) {
    spread = std::max<core::TimeNs>(spread, x > median ? x - median : median - x);
    max_abs = std::max<core::TimeNs>(max_abs, x < 0 ? -x : x);
  }
  return {{"n", r.size()},
          {"median_us", median / 1e3},
          {"spread_us", spread / 1e3},
          {"max_abs_us", max_abs / 1e3}};
}

}  // namespace

nlohmann::json TimeStatistics::to_json() const {
  return {{"frames", frames},
          {"mono",
           {{"kept", mono_kept},
            {"host_stamped", mono_host_stamped},
            {"warm_up", mono_warm_up},
            {"dropped_15ms", mono_dropped},
            {"other_trigger", mono_other_trigger},
            {"lost", mono_lost},
            {"absent", mono_absent}}},
          {"clock_steps", clock_steps},
          {"drift_ppm", drift_ppm},
          {"translated_minus_true", residual_json(translated_minus_true_ns)},
          {"restamped_minus_true", residual_json(restamped_minus_true_ns)}};
}

TimeTreatment::TimeTreatment(const TimeOptions& options)
    : options_(options), translator_(options.clock) {
  if (std::string why = options.validate(); !why.empty())
    throw std::invalid_argument("time options: " + why);
}

MonoTime TimeTreatment::process(const io::FrameRecord& frame, const std::string& mono_camera) {
  ++stats_.frames;
  if (stereo_stamps_.empty() || frame.stereo_stamp_ns > stereo_stamps_.back())
    stereo_stamps_.push_back(frame.stereo_stamp_ns);
  while (static_cast<int>(stereo_stamps_.size()) > options_.stereo_history)
    stereo_stamps_.pop_front();

  MonoTime out;
  const io::CameraRecord* rec = mono_camera.empty() ? nullptr : frame.camera(mono_camera);
  if (rec == nullptr) {
    ++stats_.mono_absent;
    return out;
  }
  if (!rec->delivered) {
    out.status = MonoTimeStatus::kLost;
    ++stats_.mono_lost;
    return out;
  }
  if (!rec->camera_stamp_ns || !rec->host_receive_ns) {
    // A camera stamped in host time already (a team's synchronised camera, a video source).
    out.status = MonoTimeStatus::kHostStamped;
    out.stamp_ns = rec->host_stamp_ns.value_or(frame.stereo_stamp_ns);
    ++stats_.mono_host_stamped;
    return out;
  }
  translator_.add(*rec->camera_stamp_ns, *rec->host_receive_ns);
  stats_.clock_steps = translator_.steps_detected();
  stats_.drift_ppm = translator_.drift_ppm();
  out.translated_ns = translator_.translate(*rec->camera_stamp_ns);
  if (!out.translated_ns) {
    out.status = MonoTimeStatus::kWarmUp;
    ++stats_.mono_warm_up;
    return out;
  }
  const std::vector<core::TimeNs> stamps(stereo_stamps_.begin(), stereo_stamps_.end());
  const sync::Restamp r = sync::restamp(*out.translated_ns, stamps, options_.clock.max_restamp_ms);
  out.shift_ns = r.shift_ns;
  if (!r.kept) {
    out.status = MonoTimeStatus::kDropped;
    ++stats_.mono_dropped;
    return out;
  }
  out.stamp_ns = r.stamp_ns;
  if (r.stamp_ns != frame.stereo_stamp_ns) {
    out.status = MonoTimeStatus::kOtherTrigger;
    ++stats_.mono_other_trigger;
    return out;
  }
  out.status = MonoTimeStatus::kKept;
  ++stats_.mono_kept;
  if (rec->exposure_true_ns) {
    stats_.translated_minus_true_ns.push_back(*out.translated_ns - *rec->exposure_true_ns);
    stats_.restamped_minus_true_ns.push_back(out.stamp_ns - *rec->exposure_true_ns);
  }
  return out;
}

}  // namespace conesight::pipeline
