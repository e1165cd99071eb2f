// The OpenCV DNN backend: Darknet (.cfg + .weights) and ONNX networks. Two output layouts
// are understood: raw YOLO heads [1, A*(5+C), H, W] described by a sidecar <model>.json
// (what export_darknet writes), and the decoded rows [N, 5+C] of Darknet [yolo] layers
// (centre, size normalised to the input, objectness, class scores) of a team's own YOLOv3,
// with a <model>.names file mapping its classes.
#include <fstream>
#include <map>
#include <opencv2/dnn.hpp>
#include <stdexcept>

#include "backend.h"

namespace conesight::detect::internal {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const fs::path& p, const std::string& why) {
  throw std::runtime_error(p.string() + ": " + why);
}

class DnnBackend : public Detector::Backend {
 public:
  explicit DnnBackend(const fs::path& model) {
    std::error_code ec;
    const fs::path sidecar = fs::path(model).replace_extension(".json");
    const fs::path names = fs::path(model).replace_extension(".names");
    try {
      if (model.extension() == ".cfg") {
        const fs::path weights = fs::path(model).replace_extension(".weights");
        if (!fs::is_regular_file(weights, ec)) fail(weights, "missing (the Darknet weights)");
        net_ = cv::dnn::readNetFromDarknet(model.string(), weights.string());
      } else {
        net_ = cv::dnn::readNetFromONNX(model.string());
      }
    } catch (const cv::Exception& e) {
      fail(model, std::string("OpenCV DNN cannot read the network: ") + e.err);
    }
    if (net_.empty()) fail(model, "OpenCV DNN read an empty network");
    net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    out_names_ = net_.getUnconnectedOutLayersNames();
    if (fs::is_regular_file(sidecar, ec)) {
      std::ifstream in(sidecar);
      try {
        config_ = network_config_from_json(nlohmann::json::parse(in).at("network"));
      } catch (const std::exception& e) {
        fail(sidecar, std::string("bad network description: ") + e.what());
      }
      raw_heads_ = true;
    } else if (fs::is_regular_file(names, ec)) {
      std::ifstream in(names);
      std::string line;
      int n = 0;
      while (std::getline(in, line)) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) continue;
        auto c = core::parse_cone_class(line);
        if (!c)
          fail(names, "line " + std::to_string(n + 1) + ": '" + line + "' is not a cone class");
        class_map_.push_back(*c);
        ++n;
      }
      if (class_map_.empty()) fail(names, "no class names");
      config_.name = model.stem().string();
      config_.num_classes = static_cast<int>(class_map_.size());
      raw_heads_ = false;
    } else {
      fail(model, "no " + sidecar.filename().string() + " (network description) or " +
                      names.filename().string() + " (class names) beside it");
    }
  }

  std::vector<std::vector<Detection>> run(const std::vector<cv::Mat>& images,
                                          double score_threshold) override {
    const int w = images[0].cols, h = images[0].rows;
    // Raw heads need the network's stride; Darknet [yolo] networks have 32.
    const int m = raw_heads_ ? config_.max_stride() : 32;
    const int pw = (w + m - 1) / m * m, ph = (h + m - 1) / m * m;
    cv::Mat blob = input_blob(images, m);
    net_.setInput(blob);
    std::vector<cv::Mat> outs;
    net_.forward(outs, out_names_);
    std::vector<std::vector<Detection>> result(images.size());
    if (raw_heads_) {
      // Heads by their grid size: finest first.
      std::map<int, const cv::Mat*> by_rows;
      for (const auto& o : outs) {
        if (o.dims != 4) throw std::runtime_error("opencv-dnn: unexpected output rank");
        by_rows[-o.size[2]] = &o;
      }
      for (std::size_t i = 0; i < images.size(); ++i) {
        std::vector<HeadView> views;
        for (const auto& [neg_rows, o] : by_rows) {
          const std::size_t per_image =
              static_cast<std::size_t>(o->size[1]) * o->size[2] * o->size[3];
          views.push_back({o->ptr<float>() + i * per_image, o->size[1], o->size[2], o->size[3]});
        }
        result[i] = decode_heads(views, config_, score_threshold, w, h);
      }
      return result;
    }
    // Darknet [yolo] rows; OpenCV stacks the batch's rows image after image.
    for (const auto& o : outs) {
      const int nc = static_cast<int>(class_map_.size());
      if (o.dims != 2 || o.cols != 5 + nc) {
        throw std::runtime_error("opencv-dnn: [yolo] output has " + std::to_string(o.cols) +
                                 " columns, expected " + std::to_string(5 + nc));
      }
      const int rows_per_image = o.rows / static_cast<int>(images.size());
      for (int r = 0; r < o.rows; ++r) {
        const float* row = o.ptr<float>(r);
        int best = 0;
        for (int k = 1; k < nc; ++k) {
          if (row[5 + k] > row[5 + best]) best = k;
        }
        if (row[5 + best] < score_threshold) continue;
        const double cx = row[0] * pw - 0.5, cy = row[1] * ph - 0.5;
        const double bw = row[2] * pw, bh = row[3] * ph;
        Detection d;
        d.cone_class = class_map_[best];
        d.score = row[5 + best];
        d.box = {std::max(-0.5, cx - bw / 2), std::max(-0.5, cy - bh / 2),
                 std::min(w - 0.5, cx + bw / 2), std::min(h - 0.5, cy + bh / 2)};
        if (d.box.width() > 0 && d.box.height() > 0) {
          result[std::min<std::size_t>(r / rows_per_image, images.size() - 1)].push_back(d);
        }
      }
    }
    return result;
  }
  const NetworkConfig& network() const override { return config_; }
  std::string name() const override { return "opencv-dnn"; }

 private:
  cv::dnn::Net net_;
  std::vector<std::string> out_names_;
  NetworkConfig config_;
  bool raw_heads_ = true;
  std::vector<core::ConeClass> class_map_;
};

}  // namespace

std::unique_ptr<Detector::Backend> make_dnn_backend(const std::filesystem::path& model) {
  return std::make_unique<DnnBackend>(model);
}

}  // namespace conesight::detect::internal
