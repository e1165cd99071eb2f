// Writes a conesight network as Darknet .cfg + .weights (+ the sidecar .json the OpenCV DNN
// backend reads), layer by layer in the order of YoloNetImpl::forward.
#include <cstring>
#include <fstream>
#include <sstream>

#include "conesight/detect/detector.h"
#include "yolo_net.h"

namespace conesight::detect {
namespace {

class DarknetWriter {
 public:
  int conv(const internal::ConvBn& c) {
    cfg_ << "[convolutional]\nbatch_normalize=1\nfilters=" << c->conv->options.out_channels()
         << "\nsize=" << c->kernel << "\nstride=" << c->stride << "\npad=1\nactivation=leaky\n\n";
    put(c->bn->bias);
    put(c->bn->weight);
    put(c->bn->running_mean);
    put(c->bn->running_var);
    put(c->conv->weight);
    return layer_++;
  }
  int head(const torch::nn::Conv2d& c) {
    cfg_ << "[convolutional]\nfilters=" << c->options.out_channels()
         << "\nsize=1\nstride=1\npad=1\nactivation=linear\n\n";
    put(c->bias);
    put(c->weight);
    return layer_++;
  }
  int shortcut() {
    cfg_ << "[shortcut]\nfrom=-3\nactivation=linear\n\n";
    return layer_++;
  }
  int route(const std::vector<int>& layers) {
    cfg_ << "[route]\nlayers=";
    for (std::size_t i = 0; i < layers.size(); ++i) cfg_ << (i ? "," : "") << layers[i];
    cfg_ << "\n\n";
    return layer_++;
  }
  int yolo(const NetworkConfig& cfg, int h) {
    cfg_ << "[yolo]\nmask=";
    for (int a = 0; a < cfg.anchors_per_head; ++a) {
      cfg_ << (a ? "," : "") << h * cfg.anchors_per_head + a;
    }
    cfg_ << "\nanchors=";
    for (std::size_t k = 0; k < cfg.anchors.size(); ++k) {
      cfg_ << (k ? ", " : "") << cfg.anchors[k].width << "," << cfg.anchors[k].height;
    }
    // Darknet's (and OpenCV's) [yolo] decoding of a wider centre range.
    if (cfg.xy_scale != 1) cfg_ << "\nscale_x_y=" << cfg.xy_scale;
    cfg_ << "\nclasses=" << cfg.num_classes << "\nnum=" << cfg.anchors.size()
         << "\njitter=.3\nignore_thresh=.5\ntruth_thresh=1\nrandom=0\n\n";
    return layer_++;
  }
  int upsample() {
    cfg_ << "[upsample]\nstride=2\n\n";
    return layer_++;
  }
  std::ostringstream cfg_;
  std::vector<float> weights_;

 private:
  void put(const torch::Tensor& t) {
    const torch::Tensor c = t.detach().to(torch::kFloat32).contiguous().view({-1});
    const float* p = c.data_ptr<float>();
    weights_.insert(weights_.end(), p, p + c.numel());
  }
  int layer_ = 0;
};

}  // namespace

namespace internal {
void write_file(const std::filesystem::path& p, const void* data, std::size_t n) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
  if (!out) throw std::runtime_error(p.string() + ": cannot write");
}
}  // namespace internal

void export_darknet(const std::filesystem::path& model, const std::filesystem::path& out_stem,
                    bool yolo_layers) {
  internal::LoadedModel m = internal::load_model(model);
  const NetworkConfig& cfg = m.config;
  if (std::abs(cfg.leaky_slope - 0.1) > 1e-9) {
    throw std::runtime_error(model.string() +
                             ": Darknet's leaky ReLU has slope 0.1, this network " +
                             std::to_string(cfg.leaky_slope));
  }
  DarknetWriter w;
  w.cfg_ << "# conesight network '" << cfg.name << "' exported from " << model.filename().string()
         << "\n[net]\nbatch=1\nwidth=" << cfg.input_width << "\nheight=" << cfg.input_height
         << "\nchannels=3\n\n";
  auto& net = m.net;
  w.conv(net->stem);
  std::vector<int> feature_layer;
  for (std::size_t i = 0; i < cfg.stages.size(); ++i) {
    int last = w.conv(net->downsample[i]);
    for (auto& b : net->blocks[i]) {
      w.conv(b->reduce);
      w.conv(b->expand);
      last = w.shortcut();
    }
    feature_layer.push_back(last);
  }
  const int n_stages = static_cast<int>(cfg.stages.size());
  int up = -1;
  for (int h = cfg.num_heads - 1; h >= 0; --h) {
    const int feat = feature_layer[n_stages - cfg.num_heads + h];
    int neck_out = up >= 0 ? w.route({up, feat}) : w.route({feat});
    for (auto& n : net->neck[h]) neck_out = w.conv(n);
    w.conv(net->pre_head[h]);
    w.head(net->head[h]);
    if (yolo_layers) w.yolo(cfg, h);
    if (h > 0) {
      w.route({neck_out});
      w.conv(net->lateral[h]);
      up = w.upsample();
    }
  }
  std::filesystem::path dir = out_stem.parent_path();
  std::error_code ec;
  if (!dir.empty()) std::filesystem::create_directories(dir, ec);
  const std::string cfg_text = w.cfg_.str();
  internal::write_file(out_stem.string() + ".cfg", cfg_text.data(), cfg_text.size());
  // Darknet weights header: major, minor, revision (int32), images seen (uint64).
  std::vector<char> bytes(12 + 8 + w.weights_.size() * sizeof(float), 0);
  const std::int32_t version[3] = {0, 2, 0};
  std::memcpy(bytes.data(), version, sizeof(version));
  std::memcpy(bytes.data() + 20, w.weights_.data(), w.weights_.size() * sizeof(float));
  internal::write_file(out_stem.string() + ".weights", bytes.data(), bytes.size());
  if (yolo_layers) {
    std::string names;
    for (int c = 0; c < cfg.num_classes; ++c) {
      names += std::string(core::cone_class_name(static_cast<core::ConeClass>(c))) + "\n";
    }
    internal::write_file(out_stem.string() + ".names", names.data(), names.size());
    std::error_code ec;
    std::filesystem::remove(out_stem.string() + ".json", ec);  // the .json would take precedence
  } else {
    const std::string side =
        nlohmann::json{{"network", to_json(cfg)}, {"source", model.filename().string()}}.dump(2);
    internal::write_file(out_stem.string() + ".json", side.data(), side.size());
  }
}

}  // namespace conesight::detect
