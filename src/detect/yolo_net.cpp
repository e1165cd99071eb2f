#include "yolo_net.h"

#include <map>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "backend.h"
#include "common/model_archive.h"

namespace conesight::detect::internal {

namespace nn = torch::nn;

ConvBnImpl::ConvBnImpl(int cin, int cout, int k, int s, double leaky)
    : kernel(k), stride(s), slope(leaky) {
  conv = register_module(
      "conv", nn::Conv2d(nn::Conv2dOptions(cin, cout, k).stride(s).padding(k / 2).bias(false)));
  // Darknet's batch norm epsilon, so that a Darknet export computes the same numbers.
  bn =
      register_module("bn", nn::BatchNorm2d(nn::BatchNorm2dOptions(cout).eps(1e-5).momentum(0.03)));
}

torch::Tensor ConvBnImpl::forward(const torch::Tensor& x) {
  if (fused_weight.defined()) {
    // oneDNN directly: libtorch's dispatcher sends 1x1 convolutions on one thread (and small
    // batch-1 inputs) to its native path, 5x slower here, and the pipeline runs the detector
    // on one thread beside the disparity.
    const int64_t pad = kernel / 2;
    return torch::leaky_relu(at::mkldnn_convolution(x, fused_weight, fused_bias, {pad, pad},
                                                    {stride, stride}, {1, 1}, 1),
                             slope);
  }
  return torch::leaky_relu(bn(conv(x)), slope);
}

void ConvBnImpl::fuse() {
  torch::NoGradGuard no_grad;
  const torch::Tensor scale = bn->weight / torch::sqrt(bn->running_var + bn->options.eps());
  fused_weight =
      (conv->weight * scale.view({-1, 1, 1, 1})).contiguous(torch::MemoryFormat::ChannelsLast);
  fused_bias = (bn->bias - bn->running_mean * scale).contiguous();
}

ResidualImpl::ResidualImpl(int c, double slope) {
  reduce = register_module("reduce", ConvBn(c, c / 2, 1, 1, slope));
  expand = register_module("expand", ConvBn(c / 2, c, 3, 1, slope));
}

torch::Tensor ResidualImpl::forward(const torch::Tensor& x) { return x + expand(reduce(x)); }

YoloNetImpl::YoloNetImpl(const NetworkConfig& cfg) : config(cfg) {
  if (std::string why = cfg.validate(); !why.empty()) {
    throw std::invalid_argument("network: " + why);
  }
  const double a = cfg.leaky_slope;
  stem = register_module("stem", ConvBn(3, cfg.stem_channels, 3, cfg.stem_stride, a));
  int c = cfg.stem_channels;
  const int n_stages = static_cast<int>(cfg.stages.size());
  for (int i = 0; i < n_stages; ++i) {
    const int co = cfg.stages[i].channels;
    downsample.push_back(register_module("down" + std::to_string(i), ConvBn(c, co, 3, 2, a)));
    blocks.emplace_back();
    for (int b = 0; b < cfg.stages[i].blocks; ++b) {
      blocks.back().push_back(register_module(
          "stage" + std::to_string(i) + "_block" + std::to_string(b), Residual(co, a)));
    }
    c = co;
  }
  neck.resize(cfg.num_heads);
  pre_head.resize(cfg.num_heads, nullptr);
  head.resize(cfg.num_heads, nullptr);
  lateral.resize(cfg.num_heads, nullptr);
  int lateral_channels = 0;
  for (int h = cfg.num_heads - 1; h >= 0; --h) {
    const int cs = cfg.stages[n_stages - cfg.num_heads + h].channels;
    const std::string hs = std::to_string(h);
    int cin = cs + lateral_channels;
    for (int k = 0; k < cfg.neck_convs; ++k) {
      const int cout = k % 2 == 0 ? cs / 2 : cs;
      neck[h].push_back(register_module("neck" + hs + "_" + std::to_string(k),
                                        ConvBn(cin, cout, k % 2 == 0 ? 1 : 3, 1, a)));
      cin = cout;
    }
    pre_head[h] = register_module("prehead" + hs, ConvBn(cs / 2, cs, 3, 1, a));
    head[h] = register_module("head" + hs,
                              nn::Conv2d(nn::Conv2dOptions(cs, cfg.head_channels(), 1).bias(true)));
    if (h > 0) {
      lateral[h] = register_module("lateral" + hs, ConvBn(cs / 2, cs / 4, 1, 1, a));
      lateral_channels = cs / 4;
    }
  }
}

std::vector<torch::Tensor> YoloNetImpl::forward(const torch::Tensor& input) {
  const int n_stages = static_cast<int>(config.stages.size());
  std::vector<torch::Tensor> features;
  torch::Tensor x = stem(input);
  for (int i = 0; i < n_stages; ++i) {
    x = downsample[i](x);
    for (auto& b : blocks[i]) x = b(x);
    features.push_back(x);
  }
  std::vector<torch::Tensor> out(config.num_heads);
  torch::Tensor up;
  for (int h = config.num_heads - 1; h >= 0; --h) {
    torch::Tensor y = features[n_stages - config.num_heads + h];
    if (up.defined()) y = torch::cat({up, y}, 1);  // Darknet [route] order: upsampled first
    for (auto& n : neck[h]) y = n(y);
    out[h] = head[h](pre_head[h](y));
    if (h > 0) {
      const torch::Tensor l = lateral[h](y);
      up = torch::upsample_nearest2d(l, {l.size(2) * 2, l.size(3) * 2});
    }
  }
  return out;
}

void YoloNetImpl::fuse() {
  stem->fuse();
  for (auto& d : downsample) d->fuse();
  for (auto& st : blocks) {
    for (auto& b : st) {
      b->reduce->fuse();
      b->expand->fuse();
    }
  }
  for (auto& n : neck) {
    for (auto& c : n) c->fuse();
  }
  for (auto& p : pre_head) p->fuse();
  for (auto& l : lateral) {
    if (l) l->fuse();
  }
}

void init_head_biases(YoloNet& net, double prior) {
  torch::NoGradGuard no_grad;
  const int per = 5 + net->config.num_classes;
  const float obj = static_cast<float>(std::log(prior / (1 - prior)));
  for (auto& h : net->head) {
    auto b = h->bias;
    b.zero_();
    for (int a = 0; a < net->config.anchors_per_head; ++a) b[a * per + 4] = obj;
  }
}

namespace {

constexpr int kFormatVersion = 1;
constexpr const char* kFormat = "conesight-detector";

}  // namespace

void save_model(const YoloNet& net, const nlohmann::json& metadata,
                const std::filesystem::path& path) {
  conesight::internal::save_module_archive(*net,
                                           {{"format", kFormat},
                                            {"version", kFormatVersion},
                                            {"network", to_json(net->config)},
                                            {"metadata", metadata}},
                                           path);
}

LoadedModel load_model(const std::filesystem::path& path) {
  const conesight::internal::ModuleArchive a =
      conesight::internal::read_module_archive(path, kFormat, kFormatVersion, "detector");
  LoadedModel m;
  try {
    m.config = network_config_from_json(a.header.at("network"));
  } catch (const std::exception& e) {
    conesight::internal::model_file_error(path,
                                          std::string("bad network configuration: ") + e.what());
  }
  m.metadata = a.header.value("metadata", nlohmann::json::object());
  m.net = YoloNet(m.config);
  conesight::internal::assign_module_weights(*m.net, a, path);
  m.net->eval();
  return m;
}

torch::Tensor images_to_tensor(const std::vector<cv::Mat>& images, int multiple) {
  cv::Mat blob = input_blob(images, multiple);
  return torch::from_blob(blob.ptr<float>(),
                          {blob.size[0], blob.size[1], blob.size[2], blob.size[3]}, torch::kFloat32)
      .clone();
}

}  // namespace conesight::detect::internal
