#pragma once
/// @file
/// The loop of `conesight run` and `demo`: frames from a source through the pipeline into the
/// output files, as they come, with every end, stall, corrupt frame and failed frame counted;
/// and the annotated image of a frame.

#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/pipeline/landmark.h"
#include "conesight/pipeline/output.h"
#include "conesight/pipeline/pipeline.h"
#include "conesight/pipeline/source.h"

namespace conesight::pipeline {

/// What happened during a run.
struct RunCounters {
  int events = 0;                     ///< events from the source (frames, corrupt frames, stalls)
  int processed = 0;                  ///< frames through the pipeline (written)
  int failed = 0;                     ///< frames the pipeline could not process (no usable image)
  int corrupt = 0;                    ///< frames the source could not read
  int stalls = 0;                     ///< stall events of the source
  std::string end_message;            ///< why the source ended
  std::vector<std::string> problems;  ///< the first messages of corrupt/failed frames
  std::vector<StageTiming> timings;   ///< per processed frame
};

/// Called after each processed frame with its result and the frame as read.
using FrameCallback = std::function<void(const FrameResult&, const io::FrameRecord&)>;

/// Runs `source` through `pipeline` until the source ends (or `max_frames` frames were
/// processed, 0 = no limit), writing each frame to `writer` (may be null) before calling
/// `on_frame`. Source problems and failed frames are counted, not thrown; an exception of the
/// writer (disk full) or the callback propagates.
RunCounters run_source(FrameSource& source, Pipeline& pipeline, LandmarkWriter* writer,
                       const FrameCallback& on_frame = {}, int max_frames = 0);

/// The full-resolution mono image with the mono boxes, keypoints and the distance of each
/// landmark drawn on it, and the stereo-left image beside it with the stereo boxes (scaled to
/// the same height). Either image may be empty.
cv::Mat annotate_frame(const cv::Mat& mono, const cv::Mat& stereo_left, const FrameResult& result);

}  // namespace conesight::pipeline
