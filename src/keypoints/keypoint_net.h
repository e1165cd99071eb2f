#pragma once
// The libtorch keypoint network of a KeypointNetworkConfig. Internal: only the keypoint
// detector, the model files and the trainer include this (libtorch stays out of public
// headers).

#include <torch/torch.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <vector>

#include "conesight/keypoints/keypoint_detector.h"

namespace conesight::keypoints::internal {

/// conv (no bias) + batch norm + ReLU; fuse() folds the norm into the conv for inference.
struct ConvBnReluImpl : torch::nn::Module {
  ConvBnReluImpl(int cin, int cout, int kernel, int stride, bool relu = true);
  torch::Tensor forward(const torch::Tensor& x);
  void fuse();
  torch::nn::Conv2d conv{nullptr};
  torch::nn::BatchNorm2d bn{nullptr};
  torch::Tensor fused_weight, fused_bias;
  int kernel = 3, stride = 1;
  bool relu = true;
};
TORCH_MODULE(ConvBnRelu);

/// Basic residual block: relu(x + bn(conv3(relu(bn(conv3(x)))))).
struct BasicBlockImpl : torch::nn::Module {
  explicit BasicBlockImpl(int channels);
  torch::Tensor forward(const torch::Tensor& x);
  ConvBnRelu a{nullptr}, b{nullptr};
};
TORCH_MODULE(BasicBlock);

/// Stem, stages, a top-down path back to heatmap_stride, a 1x1 head with 7 heatmaps.
struct KeypointNetImpl : torch::nn::Module {
  explicit KeypointNetImpl(const KeypointNetworkConfig& config);
  /// x: [B, 3, H, W] RGB in 0..1 -> [B, 7, H / s, W / s] heatmap logits.
  torch::Tensor forward(const torch::Tensor& x);
  void fuse();

  KeypointNetworkConfig config;
  ConvBnRelu stem{nullptr};
  std::vector<ConvBnRelu> down;
  std::vector<std::vector<BasicBlock>> blocks;
  std::vector<ConvBnRelu> lateral;  // per top-down step: 1x1 to the shallower level's channels
  std::vector<ConvBnRelu> smooth;   // per top-down step: 3x3 after the addition
  torch::nn::Conv2d head{nullptr};
};
TORCH_MODULE(KeypointNet);

/// Soft-argmax inside the graph (differentiable, for training): [B, K, h, w] logits ->
/// [B, K, 2] expected (x, y) in input pixels (cell centres at (c + 0.5) * stride - 0.5).
torch::Tensor soft_argmax_tensor(const torch::Tensor& logits, double stride);

/// BGR 8-bit crops, each resized to width x height, as a [B, 3, height, width] RGB tensor in
/// 0..1 (channels-last).
torch::Tensor crops_to_tensor(const std::vector<cv::Mat>& crops, int width, int height);

struct LoadedKeypointModel {
  KeypointNet net{nullptr};
  nlohmann::json metadata;
};

/// Writes network + configuration + metadata to one file (atomic rename). Throws
/// std::runtime_error naming the file.
void save_keypoint_model(const KeypointNet& net, const nlohmann::json& metadata,
                         const std::filesystem::path& path);
/// Reads a file of save_keypoint_model (network in eval mode). Throws std::runtime_error
/// naming the file and the problem (not a keypoint model, missing or misshaped weight).
LoadedKeypointModel load_keypoint_model(const std::filesystem::path& path);

nlohmann::json to_json(const KeypointNetworkConfig& config);
/// Throws std::invalid_argument for a missing key or an invalid configuration.
KeypointNetworkConfig keypoint_config_from_json(const nlohmann::json& j);

}  // namespace conesight::keypoints::internal
