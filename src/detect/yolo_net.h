#pragma once
// The libtorch network of a NetworkConfig. Internal: only the few .cpp files that need
// libtorch include this (one torch TU costs ~24 s to compile), never a public header.

#include <torch/torch.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/detect/network.h"

namespace conesight::detect::internal {

/// conv (no bias) + batch norm + leaky ReLU, the Darknet [convolutional] with batch_normalize.
struct ConvBnImpl : torch::nn::Module {
  ConvBnImpl(int cin, int cout, int kernel, int stride, double slope);
  torch::Tensor forward(const torch::Tensor& x);
  /// Folds the batch norm into the convolution for inference (one pass over the
  /// activations fewer per layer). Irreversible; only for a network in eval mode.
  void fuse();
  torch::nn::Conv2d conv{nullptr};
  torch::nn::BatchNorm2d bn{nullptr};
  torch::Tensor fused_weight, fused_bias;  // defined after fuse()
  int kernel = 1, stride = 1;
  double slope = 0.1;
};
TORCH_MODULE(ConvBn);

/// Darknet residual block: x + conv3x3(conv1x1(x)).
struct ResidualImpl : torch::nn::Module {
  ResidualImpl(int channels, double slope);
  torch::Tensor forward(const torch::Tensor& x);
  ConvBn reduce{nullptr}, expand{nullptr};
};
TORCH_MODULE(Residual);

/// Backbone, pyramid and heads. forward() returns one raw head tensor per scale, finest
/// first, each [B, anchors_per_head * (5 + C), H / stride, W / stride].
struct YoloNetImpl : torch::nn::Module {
  explicit YoloNetImpl(const NetworkConfig& config);
  std::vector<torch::Tensor> forward(const torch::Tensor& x);
  /// ConvBn::fuse() on every layer (inference only).
  void fuse();

  NetworkConfig config;
  ConvBn stem{nullptr};
  std::vector<ConvBn> downsample;             // per stage
  std::vector<std::vector<Residual>> blocks;  // per stage
  std::vector<std::vector<ConvBn>> neck;      // per head
  std::vector<ConvBn> pre_head;               // per head, 3x3
  std::vector<torch::nn::Conv2d> head;        // per head, 1x1 with bias
  std::vector<ConvBn> lateral;                // per head > 0: 1x1 to c/4 before upsampling
};
TORCH_MODULE(YoloNet);

/// Output of load_model: the network (in eval mode) and its configuration.
struct LoadedModel {
  YoloNet net{nullptr};
  NetworkConfig config;
  nlohmann::json metadata;  // training provenance stored with the weights
};

/// Writes the network, its configuration and `metadata` to one file (atomic: a temporary file
/// renamed into place). Throws std::runtime_error naming the file.
void save_model(const YoloNet& net, const nlohmann::json& metadata,
                const std::filesystem::path& path);
/// Writes `n` bytes to `path` (replacing it); the exports' files. Throws std::runtime_error
/// naming the file when it cannot be written.
void write_file(const std::filesystem::path& path, const void* data, std::size_t n);

/// Reads a file written by save_model. Throws std::runtime_error naming the file and the
/// problem: not a conesight model, a bad configuration, a missing parameter, a parameter of
/// the wrong shape.
LoadedModel load_model(const std::filesystem::path& path);

/// Initialises the heads' objectness biases to a low prior (few anchors hold a cone), as
/// in RetinaNet/YOLOv5, so training starts without a flood of background loss.
void init_head_biases(YoloNet& net, double prior = 0.01);

/// BGR 8-bit images (all the same size) to a [B, 3, H, W] float RGB tensor in 0..1, padded at
/// the right and bottom with grey (0.5) to multiples of `multiple`.
torch::Tensor images_to_tensor(const std::vector<cv::Mat>& images, int multiple);

}  // namespace conesight::detect::internal
