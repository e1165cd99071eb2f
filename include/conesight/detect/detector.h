#pragma once
/// @file
/// Running a cone detector on images (paper V-B): one interface over two backends, the
/// native libtorch one (conesight `.pt` models from `conesight train detector`) and OpenCV
/// DNN (Darknet `.cfg` + `.weights`, or `.onnx`), with the same decoding and the same
/// aggressive non-maximum suppression for both.
///
/// Detections are in pixels of the image given (box edges, docs/conventions.md). The network
/// is fully convolutional: an image of any size is padded at the right and bottom to a
/// multiple of the network's largest stride, never resized; give the detector images at the
/// scale it was trained for (the binned 800x320 mono image, the stereo-left image).

#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/core/result.h"
#include "conesight/detect/boxes.h"
#include "conesight/detect/network.h"

namespace conesight::detect {

/// How detections are kept.
struct DetectorOptions {
  /// Operating point: objectness x class probability, 0..1. The paper's choice of keeping
  /// only confident cones; evaluation lowers it to trace the PR curve. 0.5 chosen on the
  /// synthetic validation recordings, the demo lap and the real set (docs/detector.md, "The
  /// operating score"): against 0.3 a third fewer false cones for half a percent of recall.
  double score_threshold = 0.5;
  /// Boxes overlapping a higher-scored one by this IoU are dropped. Low on purpose: the
  /// paper drops overlapping (occluded) cones, whose 3D estimate would be poor anyway.
  double nms_iou_threshold = 0.3;
  bool class_agnostic_nms = true;  ///< a cone has one colour: suppress across classes
  /// Weighted NMS (`non_max_suppression`'s `fusion_iou`): a kept box is the score-weighted
  /// mean of the boxes it suppresses at this IoU or more. 0 = off (plain NMS). 0.4 chosen on
  /// the synthetic validation recordings (docs/detector.md, "Weighted NMS").
  double box_fusion_iou = 0.4;
  /// Soft NMS (NmsOptions::soft_sigma): a box overlapping a kept one by IoU in
  /// [`nms_iou_threshold`, `soft_nms_max_iou`) stays with its score times exp(-IoU^2 / sigma)
  /// instead of going; at `soft_nms_max_iou` or more it goes as a duplicate. 0 = hard NMS. At
  /// 0.1 with the NMS at 0.3 such a box keeps at most exp(-0.9) = 0.41 of its score, below the
  /// operating score of 0.5: what the pipeline keeps is what hard NMS keeps, and only the ranked
  /// list below it (the PR curve, a lower threshold) gains the cones half hidden behind nearer
  /// ones. 0.1 and 0.7 chosen on the synthetic validation recordings (docs/detector.md, "Soft
  /// NMS").
  double soft_nms_sigma = 0.1;
  double soft_nms_max_iou = 0.7;  ///< see `soft_nms_sigma`; in (0, 1]
  int max_detections = 100;       ///< per image, after NMS
  /// The NMS these options ask for, dropping boxes below `score_threshold`.
  NmsOptions nms() const;
  /// A second pass for near cones: an image at least `near_pass_min_image_height_px` tall is
  /// also run shrunk by this factor (0 < s < 1; 0 = never) and that pass's boxes at least
  /// `near_pass_min_height_px` tall (in the image given) join the full-size pass's before the
  /// NMS. A network sees cones only as large as its training had (the simulator's nearest:
  /// ~136 px in the binned mono image) and boxes the larger ones poorly or not at all; shrunk,
  /// they fall inside that range (SNIP, Singh & Davis 2018, scores each scale only on the
  /// sizes it was trained for). Costs a pass of s^2 the pixels (docs/detector.md).
  double near_pass_scale = 0.5;
  /// Only images at least this tall (px) get the near pass: 1.5x the 320 rows of the frames
  /// the shipped models were trained on, since the same camera's cones grow with its
  /// resolution. The car's binned 800x320 frames (and less, cropped above the horizon) never
  /// get it, so its latency is unchanged; bgracing's 640-row frames do. 0 = every image.
  int near_pass_min_image_height_px = 480;
  /// Boxes of the near pass lower than this (px, in the image given) are dropped: small cones
  /// shrunk lose detail, and the full-size pass boxes them better.
  double near_pass_min_height_px = 48;
  /// Empty when valid, otherwise what is wrong.
  std::string validate() const;
};

/// A loaded detector. Not thread-safe: use one per thread.
class Detector {
 public:
  /// Loads a model by its file name: `*.pt` a conesight libtorch model; `*.cfg` a Darknet
  /// network whose weights are beside it (`*.weights`); `*.onnx` an ONNX network. For Darknet
  /// and ONNX files the head layout comes from a sidecar `<model>.json` (written by
  /// `conesight export detector`); a Darknet YOLOv3 with [yolo] layers needs none but a
  /// `<model>.names` file with one class name per line (e.g. blue_cone) instead.
  /// Throws std::runtime_error naming the file and the problem (missing, not a model, wrong
  /// shapes, unknown class names) and std::invalid_argument for invalid options.
  static Detector load(const std::filesystem::path& model, const DetectorOptions& options = {});

  /// Move-only, as it owns the loaded network. A moved-from detector may only be destroyed or
  /// assigned to.
  Detector(Detector&&) noexcept;
  /// Releases this detector's network and takes the other's.
  Detector& operator=(Detector&&) noexcept;
  /// Defined in the .cpp, where Backend is complete; releases the network.
  ~Detector();

  /// Detects cones in each image (BGR or grey, 8-bit). Images of one size run as one batch.
  /// A per-image failure (empty image, unsupported type) is returned for that image only.
  std::vector<core::Result<std::vector<Detection>>> detect(const std::vector<cv::Mat>& images);
  /// One image.
  core::Result<std::vector<Detection>> detect(const cv::Mat& image);

  /// The network description (anchors, strides, classes).
  const NetworkConfig& network() const;
  /// "libtorch" or "opencv-dnn".
  std::string backend() const;
  /// The options in force: those given to load(), or the last set_options().
  const DetectorOptions& options() const;
  /// Changes the operating point etc. Throws std::invalid_argument when invalid.
  void set_options(const DetectorOptions& options);

  /// Internal: one backend's view. Public only so that the backends can derive from it.
  class Backend;

 private:
  explicit Detector(std::unique_ptr<Backend> backend, const DetectorOptions& options);
  /// Runs the near pass on one batch and appends its boxes, in the batch's pixels, to raw.
  void add_near_pass(const std::vector<cv::Mat>& batch, std::vector<std::vector<Detection>>& raw);
  std::unique_ptr<Backend> backend_;
  DetectorOptions options_;
};

/// One head's raw output for one image: `channels` planes of rows x cols floats (CHW).
struct HeadView {
  const float* data = nullptr;           ///< not owned; must stay valid during decode_heads
  int channels = 0, rows = 0, cols = 0;  ///< channels == head_channels(), else decode_heads throws
};

/// Decodes raw YOLO heads (finest first, as NetworkConfig describes) into detections with
/// score >= score_threshold, clipped to an image of image_width x image_height px. Objectness
/// is a sigmoid, class probabilities a softmax (the loss trains them so). No NMS.
std::vector<Detection> decode_heads(const std::vector<HeadView>& heads, const NetworkConfig& config,
                                    double score_threshold, int image_width, int image_height);

/// Writes a conesight `.pt` detector as a Darknet network: `<out>.cfg`, `<out>.weights` and
/// the sidecar `<out>.json`, which OpenCV DNN (and Darknet) run with the same outputs.
/// With `yolo_layers`, each head ends in a Darknet [yolo] layer instead (what a Darknet
/// YOLOv3 looks like; OpenCV then decodes, with logistic rather than softmax class scores)
/// and a `<out>.names` file replaces the `.json`.
/// Throws std::runtime_error naming the file for a model that cannot be read or written.
void export_darknet(const std::filesystem::path& model, const std::filesystem::path& out_stem,
                    bool yolo_layers = false);

/// Writes the conesight `.pt` detector `model` as `<out_stem>.onnx` (ONNX opset 11: Conv with
/// the batch norms folded in, LeakyRelu, Add, Concat, Resize; input "images" [1, 3, H, W] RGB
/// in 0..1, outputs "head0".. the raw heads, finest first) and `<out_stem>.json` (the head
/// layout and anchors, which Detector::load needs beside an .onnx of raw heads). For runtimes
/// that read ONNX (OpenCV DNN here; ONNX Runtime, TensorRT). Throws std::runtime_error naming
/// the file for a model that cannot be read or written.
void export_onnx(const std::filesystem::path& model, const std::filesystem::path& out_stem);

}  // namespace conesight::detect
