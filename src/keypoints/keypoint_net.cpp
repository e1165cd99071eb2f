#include "keypoint_net.h"

#include <cmath>
#include <map>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "common/model_archive.h"

namespace conesight::keypoints {

std::string KeypointNetworkConfig::validate() const {
  if (name.empty()) return "name: must not be empty";
  if (stage_channels.empty()) return "stage_channels: at least one stage is needed";
  if (stem_channels < 4) return "stem_channels: must be at least 4";
  for (int c : stage_channels) {
    if (c < 4) return "stage_channels: each must be at least 4";
  }
  if (blocks_per_stage < 0 || blocks_per_stage > 8) return "blocks_per_stage: must be in 0..8";
  if (static_cast<int>(stage_channels.size()) > 5) return "stage_channels: at most 5 stages";
  const int ms = max_stride();
  if (input_width < 16 || input_height < 16 || input_width > 512 || input_height > 512) {
    return "input_width, input_height: must be in 16..512";
  }
  if (input_width % ms != 0 || input_height % ms != 0) {
    return "input_width, input_height: must be multiples of the network's stride " +
           std::to_string(ms);
  }
  bool power = false;
  for (int s = 2; s <= ms; s *= 2) power = power || s == heatmap_stride;
  if (!power) {
    return "heatmap_stride: must be a power of 2 from 2 to the network's stride " +
           std::to_string(ms);
  }
  return {};
}

int KeypointNetworkConfig::max_stride() const {
  return 2 << static_cast<int>(stage_channels.size());
}

double KeypointNetworkConfig::mflops() const {
  // 2 x multiply-adds of every convolution (batch norm and additions are negligible).
  double f = 0;
  auto conv = [&](int cin, int cout, int k, int stride_out) {
    const double hw = static_cast<double>(input_width / stride_out) * (input_height / stride_out);
    f += 2.0 * hw * cin * cout * k * k;
  };
  std::vector<int> ch = {stem_channels};
  conv(3, stem_channels, 3, 2);
  for (std::size_t i = 0; i < stage_channels.size(); ++i) {
    const int s = 4 << i;
    conv(ch.back(), stage_channels[i], 3, s);
    for (int b = 0; b < blocks_per_stage; ++b) {
      conv(stage_channels[i], stage_channels[i], 3, s);
      conv(stage_channels[i], stage_channels[i], 3, s);
    }
    ch.push_back(stage_channels[i]);
  }
  int level = static_cast<int>(ch.size()) - 1;
  for (int s = max_stride(); s > heatmap_stride; s /= 2, --level) {
    conv(ch[level], ch[level - 1], 1, s);
    conv(ch[level - 1], ch[level - 1], 3, s / 2);
  }
  conv(ch[level], core::kNumKeypoints, 1, heatmap_stride);
  return f / 1e6;
}

KeypointNetworkConfig keypoint_network_preset(const std::string& name) {
  KeypointNetworkConfig c;
  if (name == "compact") return c;
  if (name == "rektnet") {
    c.name = "rektnet";
    c.input_width = c.input_height = 80;
    c.stem_channels = 32;
    c.stage_channels = {64, 128};
    c.blocks_per_stage = 2;
    return c;
  }
  throw std::invalid_argument("unknown keypoint network preset '" + name +
                              "' (known: compact, rektnet)");
}

std::string KeypointOptions::validate() const {
  if (!(margin >= 0 && margin <= 2)) return "margin: must be in [0, 2]";
  if (threads < 0) return "threads: must be >= 0";
  if (!(turn_step_deg >= 5 && turn_step_deg <= 90)) return "turn_step_deg: must be in [5, 90]";
  if (!(turn_min_gain >= 0 && turn_min_gain < 1)) return "turn_min_gain: must be in [0, 1)";
  return {};
}

namespace internal {

namespace nn = torch::nn;

ConvBnReluImpl::ConvBnReluImpl(int cin, int cout, int k, int s, bool r)
    : kernel(k), stride(s), relu(r) {
  conv = register_module(
      "conv", nn::Conv2d(nn::Conv2dOptions(cin, cout, k).stride(s).padding(k / 2).bias(false)));
  bn = register_module("bn", nn::BatchNorm2d(nn::BatchNorm2dOptions(cout).momentum(0.1)));
}

torch::Tensor ConvBnReluImpl::forward(const torch::Tensor& x) {
  torch::Tensor y = fused_weight.defined()
                        ? torch::conv2d(x, fused_weight, fused_bias, stride, kernel / 2)
                        : bn(conv(x));
  return relu ? torch::relu(y) : y;
}

void ConvBnReluImpl::fuse() {
  torch::NoGradGuard no_grad;
  const torch::Tensor scale = bn->weight / torch::sqrt(bn->running_var + bn->options.eps());
  fused_weight =
      (conv->weight * scale.view({-1, 1, 1, 1})).contiguous(torch::MemoryFormat::ChannelsLast);
  fused_bias = (bn->bias - bn->running_mean * scale).contiguous();
}

BasicBlockImpl::BasicBlockImpl(int c) {
  a = register_module("a", ConvBnRelu(c, c, 3, 1, true));
  b = register_module("b", ConvBnRelu(c, c, 3, 1, false));
}

torch::Tensor BasicBlockImpl::forward(const torch::Tensor& x) { return torch::relu(x + b(a(x))); }

KeypointNetImpl::KeypointNetImpl(const KeypointNetworkConfig& cfg) : config(cfg) {
  if (std::string why = cfg.validate(); !why.empty()) {
    throw std::invalid_argument("keypoint network: " + why);
  }
  stem = register_module("stem", ConvBnRelu(3, cfg.stem_channels, 3, 2));
  std::vector<int> ch = {cfg.stem_channels};
  for (std::size_t i = 0; i < cfg.stage_channels.size(); ++i) {
    const int co = cfg.stage_channels[i];
    const std::string is = std::to_string(i);
    down.push_back(register_module("down" + is, ConvBnRelu(ch.back(), co, 3, 2)));
    blocks.emplace_back();
    for (int b = 0; b < cfg.blocks_per_stage; ++b) {
      blocks.back().push_back(
          register_module("stage" + is + "_block" + std::to_string(b), BasicBlock(co)));
    }
    ch.push_back(co);
  }
  int level = static_cast<int>(ch.size()) - 1;
  for (int s = cfg.max_stride(); s > cfg.heatmap_stride; s /= 2, --level) {
    const std::string ls = std::to_string(level);
    lateral.push_back(register_module("lateral" + ls, ConvBnRelu(ch[level], ch[level - 1], 1, 1)));
    smooth.push_back(
        register_module("smooth" + ls, ConvBnRelu(ch[level - 1], ch[level - 1], 3, 1)));
  }
  head = register_module(
      "head", nn::Conv2d(nn::Conv2dOptions(ch[level], core::kNumKeypoints, 1).bias(true)));
}

torch::Tensor KeypointNetImpl::forward(const torch::Tensor& input) {
  std::vector<torch::Tensor> features;
  torch::Tensor x = stem(input);
  features.push_back(x);
  for (std::size_t i = 0; i < down.size(); ++i) {
    x = down[i](x);
    for (auto& b : blocks[i]) x = b(x);
    features.push_back(x);
  }
  int level = static_cast<int>(features.size()) - 1;
  for (std::size_t k = 0; k < lateral.size(); ++k, --level) {
    const torch::Tensor& skip = features[level - 1];
    x = torch::upsample_nearest2d(lateral[k](x), {skip.size(2), skip.size(3)});
    x = smooth[k](x + skip);
  }
  return head(x);
}

void KeypointNetImpl::fuse() {
  stem->fuse();
  for (auto& d : down) d->fuse();
  for (auto& s : blocks) {
    for (auto& b : s) {
      b->a->fuse();
      b->b->fuse();
    }
  }
  for (auto& l : lateral) l->fuse();
  for (auto& s : smooth) s->fuse();
}

torch::Tensor soft_argmax_tensor(const torch::Tensor& logits, double stride) {
  const auto b = logits.size(0), k = logits.size(1), h = logits.size(2), w = logits.size(3);
  const torch::Tensor p = torch::softmax(logits.reshape({b, k, h * w}), 2).reshape({b, k, h, w});
  const auto opts = torch::TensorOptions().dtype(logits.dtype());
  const torch::Tensor xs = (torch::arange(w, opts) + 0.5) * stride - 0.5;
  const torch::Tensor ys = (torch::arange(h, opts) + 0.5) * stride - 0.5;
  const torch::Tensor ex = (p.sum(2) * xs).sum(2);  // marginal over rows, then E[x]
  const torch::Tensor ey = (p.sum(3) * ys).sum(2);
  return torch::stack({ex, ey}, 2);
}

torch::Tensor crops_to_tensor(const std::vector<cv::Mat>& crops, int width, int height) {
  std::vector<cv::Mat> sized;
  sized.reserve(crops.size());
  for (const auto& c : crops) {
    if (c.empty() || c.type() != CV_8UC3) throw std::invalid_argument("crops must be BGR 8-bit");
    if (c.cols == width && c.rows == height) {
      sized.push_back(c);
      continue;
    }
    cv::Mat r;
    const bool shrink = c.cols > width && c.rows > height;
    cv::resize(c, r, cv::Size(width, height), 0, 0, shrink ? cv::INTER_AREA : cv::INTER_LINEAR);
    sized.push_back(r);
  }
  cv::Mat blob =
      cv::dnn::blobFromImages(sized, 1.0 / 255.0, cv::Size(), cv::Scalar(), true, false, CV_32F);
  return torch::from_blob(blob.ptr<float>(),
                          {blob.size[0], blob.size[1], blob.size[2], blob.size[3]}, torch::kFloat32)
      .clone()
      .contiguous(torch::MemoryFormat::ChannelsLast);
}

namespace {

constexpr int kFormatVersion = 1;
constexpr const char* kFormat = "conesight-keypoints";

}  // namespace

nlohmann::json to_json(const KeypointNetworkConfig& c) {
  return {{"name", c.name},
          {"input_width", c.input_width},
          {"input_height", c.input_height},
          {"stem_channels", c.stem_channels},
          {"stage_channels", c.stage_channels},
          {"blocks_per_stage", c.blocks_per_stage},
          {"heatmap_stride", c.heatmap_stride}};
}

KeypointNetworkConfig keypoint_config_from_json(const nlohmann::json& j) {
  KeypointNetworkConfig c;
  try {
    c.name = j.at("name").get<std::string>();
    c.input_width = j.at("input_width").get<int>();
    c.input_height = j.at("input_height").get<int>();
    c.stem_channels = j.at("stem_channels").get<int>();
    c.stage_channels = j.at("stage_channels").get<std::vector<int>>();
    c.blocks_per_stage = j.at("blocks_per_stage").get<int>();
    c.heatmap_stride = j.at("heatmap_stride").get<int>();
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(e.what());
  }
  if (std::string why = c.validate(); !why.empty()) throw std::invalid_argument(why);
  return c;
}

void save_keypoint_model(const KeypointNet& net, const nlohmann::json& metadata,
                         const std::filesystem::path& path) {
  conesight::internal::save_module_archive(*net,
                                           {{"format", kFormat},
                                            {"version", kFormatVersion},
                                            {"network", to_json(net->config)},
                                            {"metadata", metadata}},
                                           path);
}

LoadedKeypointModel load_keypoint_model(const std::filesystem::path& path) {
  const conesight::internal::ModuleArchive a =
      conesight::internal::read_module_archive(path, kFormat, kFormatVersion, "keypoint");
  KeypointNetworkConfig config;
  try {
    config = keypoint_config_from_json(a.header.at("network"));
  } catch (const std::exception& e) {
    conesight::internal::model_file_error(path,
                                          std::string("bad network configuration: ") + e.what());
  }
  LoadedKeypointModel m;
  m.metadata = a.header.value("metadata", nlohmann::json::object());
  m.net = KeypointNet(config);
  conesight::internal::assign_module_weights(*m.net, a, path);
  m.net->eval();
  return m;
}

}  // namespace internal
}  // namespace conesight::keypoints
