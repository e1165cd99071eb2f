// The native libtorch backend: runs a conesight .pt model.
#include <stdexcept>

#include "backend.h"
#include "yolo_net.h"

namespace conesight::detect::internal {
namespace {

class TorchBackend : public Detector::Backend {
 public:
  explicit TorchBackend(const std::filesystem::path& path) : model_(load_model(path)) {
    model_.net->fuse();
  }

  std::vector<std::vector<Detection>> run(const std::vector<cv::Mat>& images,
                                          double score_threshold) override {
    c10::InferenceMode guard;
    const torch::Tensor x = images_to_tensor(images, model_.config.max_stride())
                                .contiguous(torch::MemoryFormat::ChannelsLast);
    std::vector<torch::Tensor> heads = model_.net->forward(x);
    for (auto& h : heads) h = h.contiguous();
    std::vector<std::vector<Detection>> out(images.size());
    for (std::size_t i = 0; i < images.size(); ++i) {
      std::vector<HeadView> views;
      for (const auto& h : heads) {
        const torch::Tensor hi = h[static_cast<long>(i)];
        views.push_back({hi.data_ptr<float>(), static_cast<int>(hi.size(0)),
                         static_cast<int>(hi.size(1)), static_cast<int>(hi.size(2))});
      }
      out[i] = decode_heads(views, model_.config, score_threshold, images[i].cols, images[i].rows);
    }
    return out;
  }
  const NetworkConfig& network() const override { return model_.config; }
  std::string name() const override { return "libtorch"; }

 private:
  LoadedModel model_;
};

}  // namespace

std::unique_ptr<Detector::Backend> make_torch_backend(const std::filesystem::path& model) {
  return std::make_unique<TorchBackend>(model);
}

}  // namespace conesight::detect::internal
