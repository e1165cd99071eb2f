#include "conesight/pipeline/runner.h"

#include <cstdio>
#include <opencv2/imgproc.hpp>

namespace conesight::pipeline {
namespace {

constexpr std::size_t kMaxProblems = 20;

cv::Scalar class_colour(core::ConeClass c) {
  switch (c) {
    case core::ConeClass::kBlue:
      return {255, 120, 0};
    case core::ConeClass::kYellow:
      return {0, 220, 255};
    case core::ConeClass::kOrange:
      return {0, 140, 255};
    case core::ConeClass::kLargeOrange:
      return {0, 60, 255};
  }
  return {255, 255, 255};
}

void draw_box(cv::Mat& img, const core::Box& b, core::ConeClass c, double scale,
              const std::string& text) {
  const cv::Point p0(static_cast<int>((b.x_min + 0.5) * scale),
                     static_cast<int>((b.y_min + 0.5) * scale));
  const cv::Point p1(static_cast<int>((b.x_max + 0.5) * scale),
                     static_cast<int>((b.y_max + 0.5) * scale));
  cv::rectangle(img, p0, p1, class_colour(c), core::is_large(c) ? 2 : 1);
  if (!text.empty())
    cv::putText(img, text, p0 + cv::Point(0, -3), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

std::string metres(double d) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%.1fm", d);
  return buf;
}

}  // namespace

RunCounters run_source(FrameSource& source, Pipeline& pipeline, LandmarkWriter* writer,
                       const FrameCallback& on_frame, int max_frames) {
  RunCounters c;
  auto problem = [&c](std::string m) {
    if (c.problems.size() < kMaxProblems) c.problems.push_back(std::move(m));
  };
  while (max_frames <= 0 || c.processed < max_frames) {
    SourceEvent e = source.next();
    if (e.status == SourceStatus::kEnd) {
      c.end_message = e.message;
      break;
    }
    ++c.events;
    if (e.status == SourceStatus::kStall) {
      ++c.stalls;
      problem(e.message);
      continue;
    }
    if (e.status == SourceStatus::kCorrupt) {
      ++c.corrupt;
      problem(e.message);
      continue;
    }
    auto result = pipeline.process(e.frame);
    if (!result.ok()) {
      ++c.failed;
      problem(result.error().message);
      continue;
    }
    FrameResult& r = result.value();
    r.timing.load = e.load_ms;
    if (writer) writer->write(r);
    c.timings.push_back(r.timing);
    ++c.processed;
    if (on_frame) on_frame(r, e.frame);
  }
  return c;
}

cv::Mat annotate_frame(const cv::Mat& mono, const cv::Mat& stereo_left, const FrameResult& r) {
  std::vector<cv::Mat> panels;
  const int height = !mono.empty() ? mono.rows : stereo_left.rows;
  // Distance label of each measurement: that of the landmark it ended in.
  std::vector<std::string> mono_text(r.mono.size()), stereo_text(r.stereo.size());
  for (const Landmark& l : r.landmarks) {
    const std::string t = metres(l.p_cone_in_vehicle.head<2>().norm()) +
                          ((l.sources & kFromMono) && (l.sources & kFromStereo) ? " M+S" : "");
    if (l.mono_index) mono_text[*l.mono_index] = t;
    if (l.stereo_index) stereo_text[*l.stereo_index] = t;
  }
  if (!mono.empty()) {
    cv::Mat img = mono.clone();
    for (std::size_t i = 0; i < r.mono.size(); ++i) {
      const ConeMeasurement& m = r.mono[i];
      draw_box(img, m.box, m.cone_class, 1.0, mono_text[i]);
      for (const core::Vec2& k : m.keypoints)
        cv::circle(img, cv::Point(static_cast<int>(k.x() + 0.5), static_cast<int>(k.y() + 0.5)), 2,
                   cv::Scalar(255, 0, 255), cv::FILLED, cv::LINE_AA);
    }
    panels.push_back(img);
  }
  if (!stereo_left.empty()) {
    const double s = static_cast<double>(height) / stereo_left.rows;
    cv::Mat img;
    cv::resize(stereo_left, img, cv::Size(), s, s, cv::INTER_LINEAR);
    for (std::size_t i = 0; i < r.stereo.size(); ++i)
      draw_box(img, r.stereo[i].box, r.stereo[i].cone_class, s, stereo_text[i]);
    panels.push_back(img);
  }
  if (panels.empty()) return {};
  cv::Mat out;
  cv::hconcat(panels, out);
  char caption[128];
  std::snprintf(caption, sizeof(caption), "frame %d  stamp %.3f s  %zu landmarks  %.1f ms", r.index,
                r.stamp_ns * 1e-9, r.landmarks.size(), r.timing.total);
  cv::putText(out, caption, cv::Point(8, 20), cv::FONT_HERSHEY_SIMPLEX, 0.6,
              cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
  return out;
}

}  // namespace conesight::pipeline
