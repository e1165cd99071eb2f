#pragma once
/// @file
/// The perception pipeline (paper III, V, VI): one frame in (the stereo pair and the mono
/// image of one hardware trigger), time-stamped coloured landmarks out. The stereo disparity
/// runs on a second thread beside the detector (both images in one batch) and the mono
/// keypoints and PnP; the stereo clustering follows on that thread once the boxes are there;
/// the two pipelines' cones are then merged (landmark.h).

#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/core/result.h"
#include "conesight/core/rig.h"
#include "conesight/detect/boxes.h"
#include "conesight/io/recording.h"
#include "conesight/keypoints/keypoint_detector.h"
#include "conesight/pipeline/config.h"
#include "conesight/pipeline/image_prep.h"
#include "conesight/pipeline/landmark.h"
#include "conesight/pipeline/time_sync.h"

namespace conesight::pipeline {

/// The detector stage: detections for each image, in that image's pixels, one result per
/// image (detect::Detector::detect's contract).
using DetectFunction = std::function<std::vector<core::Result<std::vector<detect::Detection>>>(
    const std::vector<cv::Mat>& images)>;
/// The keypoint stage: 7 keypoints per box of the full-resolution mono image, one result per
/// box (keypoints::KeypointDetector::detect's contract).
using KeypointFunction = std::function<std::vector<core::Result<keypoints::ConeKeypoints>>(
    const cv::Mat& image, const std::vector<core::Box>& boxes)>;

/// Stages to use instead of the models named in the options (tests, oracles, other
/// backends). An empty function means: load the model from the options.
struct PipelineStages {
  DetectFunction detect;       ///< replaces the detector of `detect.model`
  KeypointFunction keypoints;  ///< replaces the network of `mono.keypoint_model`
};

/// One pipeline for one rig. Not thread-safe: frames go in one at a time, in arrival order
/// (the time treatment depends on the order); it uses up to options.threads threads itself.
class Pipeline {
 public:
  /// Loads the models and plans the detector views from the rig. The mono pipeline is off
  /// (see notes()) when the rig has no mono camera or when the keypoint model is the default
  /// path and not there; the stereo pipeline is off when the rig has no stereo pair. Throws
  /// std::invalid_argument for invalid options, std::runtime_error naming the file for a model
  /// that cannot be loaded (also a keypoint model named explicitly that is missing) and
  /// core::ConfigError when neither pipeline can run.
  Pipeline(const core::Rig& rig, const PipelineOptions& options, PipelineStages stages = {});
  /// No worker thread outlives a process() call: there is nothing to wait for here.
  ~Pipeline();
  /// Not copyable: it owns the models and the time treatment's state.
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;  ///< not copyable either

  /// Processes one frame. A stage that fails for this frame (an image of the wrong size, a
  /// detector error) leaves a warning in the result and the other pipeline's landmarks; a
  /// frame with no usable image at all fails with a message.
  core::Result<FrameResult> process(const io::FrameRecord& frame);

  /// Statistics of the time treatment so far.
  const TimeStatistics& time_statistics() const;
  /// What was decided at construction, for a person to read (a pipeline off and why, the
  /// crop rows, the models).
  const std::vector<std::string>& notes() const;
  /// Whether the mono pipeline runs: mono.enabled, a mono camera, a keypoint model or stage.
  bool mono_enabled() const;
  /// Whether the stereo pipeline runs: stereo.enabled and a stereo pair in the rig.
  bool stereo_enabled() const;
  /// The mono detector input's view of the full-resolution mono image (binning, crop).
  const DetectorView& mono_view() const;
  /// The stereo detector input's view of the rectified left image (crop).
  const DetectorView& stereo_view() const;
  /// The options as given to the constructor.
  const PipelineOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace conesight::pipeline
