#pragma once
/// @file
/// The architecture of conesight's YOLOv3-family cone detector (paper V-B), as plain data: a
/// Darknet-style residual backbone of stride-2 stages, a YOLOv3 feature pyramid and one
/// YOLO head per scale. The same description builds the libtorch network, is stored inside
/// every model file, and is written out as a Darknet `.cfg` for the OpenCV DNN backend.
///
/// Head output layout (identical to Darknet's [yolo] layer input): for anchor a of a head,
/// channels a*(5+C) .. a*(5+C)+4+C hold tx, ty, tw, th, objectness, then C class logits;
/// centre = (xy_scale * sigmoid(t) - (xy_scale - 1) / 2 + cell) * stride, size = anchor *
/// exp(t) (detect/boxes.h; xy_scale 1 is YOLOv3's decoding).

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "conesight/detect/anchors.h"

namespace conesight::detect {

/// One backbone stage: a stride-2 3x3 convolution to `channels`, then `blocks` Darknet
/// residual blocks (1x1 to channels/2, 3x3 back to channels, plus the input).
struct StageConfig {
  int channels = 0;  ///< output channels of the stage; a multiple of 4 (validate())
  int blocks = 0;    ///< residual blocks after the stride-2 convolution, >= 0
};

/// The whole network. Every convolution but the heads' last is conv + batch norm + leaky ReLU.
struct NetworkConfig {
  std::string name = "compact";  ///< preset it came from, for people
  int num_classes = 4;           ///< conesight's classes: blue, yellow, orange, large orange
  int stem_channels = 16;        ///< first 3x3 convolution
  int stem_stride = 2;           ///< 1 (Darknet-53) or 2 (cheaper at 800x320)
  /// Backbone stages, input to output, each halving the resolution; at least num_heads.
  std::vector<StageConfig> stages;
  /// Convolutions of each pyramid level before its head, alternating 1x1 (c/2) and 3x3 (c):
  /// 1, 3 or 5 (YOLOv3 uses 5).
  int neck_convs = 1;
  int num_heads = 3;         ///< the last num_heads stages get a head (coarsest = last stage)
  int anchors_per_head = 3;  ///< anchors of head 0 (finest) are the smallest
  /// num_heads * anchors_per_head anchor sizes at the network input, px, by area ascending.
  std::vector<BoxSize> anchors;
  int input_width = 800;   ///< training and benchmark input, px (any multiple of max_stride()
  int input_height = 320;  ///< works at inference: the network is fully convolutional)
  /// Negative slope of the leaky ReLUs, in [0, 1).
  double leaky_slope = 0.1;
  /// Range of a cell's centre offset: xy_scale * sigmoid(t) - (xy_scale - 1) / 2, so 1 gives
  /// YOLOv3's (0, 1) and 2 gives (-0.5, 1.5) (Darknet's `scale_x_y`; YOLOv5's decoding), which
  /// lets the cells next to a cone's own predict it too (`LossGains::neighbour_cells`). In [1, 3].
  double xy_scale = 1.0;

  /// Empty when valid, otherwise what is wrong (e.g. "stages: need at least num_heads (3)").
  std::string validate() const;
  /// validate() but for the anchors, which k-means may still fill (one per head and slot).
  std::string validate_shape() const;
  /// Stride of head h (0 = finest), px.
  int head_stride(int h) const;
  /// The largest stride: input sizes must be multiples of it (they are padded to one).
  int max_stride() const;
  /// Output channels of one head: anchors_per_head * (5 + num_classes).
  int head_channels() const { return anchors_per_head * (5 + num_classes); }
  /// Multiply-adds x 2 of one forward pass at width x height, in GFLOP (convolutions only).
  double gflops(int width, int height) const;
};

/// The default on a CPU: ~1 GFLOP at 800x320, three heads at strides 8, 16, 32.
NetworkConfig compact_network();
/// The full YOLOv3 (Darknet-53 backbone, 5-conv necks), for users with a GPU.
NetworkConfig yolov3_network();
/// A very small network for tests and quick experiments.
NetworkConfig tiny_network();
/// A preset by name ("compact", "yolov3", "tiny"). Throws std::invalid_argument naming the
/// known presets.
NetworkConfig network_preset(const std::string& name);
/// Anchors when none were computed from data: the project's k-means result on the synthetic
/// training set (prepared to 800x320), 9 sizes.
std::vector<BoxSize> default_anchors();

/// The configuration as JSON (stored in model files) and back. from_json throws
/// std::invalid_argument naming the key for a missing or wrong field and the reason for an
/// invalid configuration.
nlohmann::json to_json(const NetworkConfig& config);
/// Reads what to_json wrote; a missing `xy_scale` (older model files) reads as 1.
NetworkConfig network_config_from_json(const nlohmann::json& j);

}  // namespace conesight::detect
