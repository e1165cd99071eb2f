// The keypoint detector: crops around boxes, one batched forward pass, soft-argmax in C++.
#include "conesight/keypoints/keypoint_detector.h"

#include <cmath>
#include <opencv2/core.hpp>
#include <stdexcept>

#include "conesight/keypoints/heatmap.h"
#include "keypoint_net.h"

namespace conesight::keypoints {

struct KeypointDetector::Impl {
  internal::LoadedKeypointModel model;
  KeypointOptions options;
};

KeypointDetector::KeypointDetector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
KeypointDetector::KeypointDetector(KeypointDetector&&) noexcept = default;
KeypointDetector& KeypointDetector::operator=(KeypointDetector&&) noexcept = default;
KeypointDetector::~KeypointDetector() = default;

KeypointDetector KeypointDetector::load(const std::filesystem::path& model,
                                        KeypointOptions options) {
  if (std::string why = options.validate(); !why.empty()) {
    throw std::invalid_argument("keypoint options: " + why);
  }
  auto impl = std::make_unique<Impl>();
  impl->model = internal::load_keypoint_model(model);
  impl->model.net->fuse();
  impl->options = options;
  // libtorch's thread pool is process-wide; only touch it when asked.
  if (options.threads > 0) torch::set_num_threads(options.threads);
  return KeypointDetector(std::move(impl));
}

const KeypointNetworkConfig& KeypointDetector::config() const { return impl_->model.net->config; }
const KeypointOptions& KeypointDetector::options() const { return impl_->options; }

std::optional<std::array<core::Vec2, core::kNumKeypoints>> KeypointDetector::mean_layout() const {
  const nlohmann::json& m = impl_->model.metadata;
  if (!m.contains("mean_layout") || !m["mean_layout"].is_array() ||
      m["mean_layout"].size() != core::kNumKeypoints) {
    return std::nullopt;
  }
  std::array<core::Vec2, core::kNumKeypoints> out;
  for (int k = 0; k < core::kNumKeypoints; ++k) {
    out[k] = {m["mean_layout"][k].at(0).get<double>(), m["mean_layout"][k].at(1).get<double>()};
  }
  return out;
}

namespace {

// Heatmaps [B, 7, h, w] -> keypoints in network-input pixels.
std::vector<ConeKeypoints> decode(const torch::Tensor& heatmaps, double stride) {
  const torch::Tensor hm = heatmaps.contiguous();
  const int b = static_cast<int>(hm.size(0)), h = static_cast<int>(hm.size(2)),
            w = static_cast<int>(hm.size(3));
  const float* data = hm.data_ptr<float>();
  std::vector<ConeKeypoints> out(b);
  for (int i = 0; i < b; ++i) {
    for (int k = 0; k < core::kNumKeypoints; ++k) {
      const HeatmapPoint p = soft_argmax(
          data + (static_cast<std::size_t>(i) * core::kNumKeypoints + k) * h * w, h, w, stride);
      out[i].points[k] = p.pixel;
      out[i].spread_px[k] = p.spread_px;
    }
  }
  return out;
}

std::vector<ConeKeypoints> run(internal::KeypointNet& net, const std::vector<cv::Mat>& crops) {
  if (crops.empty()) return {};
  c10::InferenceMode guard;
  const auto& c = net->config;
  // libtorch runs a batch of one small image through its slow native convolution instead of
  // oneDNN (4x slower here: ~8 ms against ~2 ms for a batch of 20); two copies take the fast
  // path.
  std::vector<cv::Mat> batch = crops;
  if (batch.size() == 1) batch.push_back(batch[0]);
  const torch::Tensor x = internal::crops_to_tensor(batch, c.input_width, c.input_height);
  std::vector<ConeKeypoints> out = decode(net->forward(x), c.heatmap_stride);
  out.resize(crops.size());
  return out;
}

double mean_spread(const ConeKeypoints& k) {
  double sum = 0;
  for (double s : k.spread_px) sum += s;
  return sum / core::kNumKeypoints;
}

// As run(), but the crops flagged `wide` also run turned by +-90 degrees and keep the
// sharpest version (KeypointOptions::turn_wide_crops); points in network-input pixels of the
// crop as given.
std::vector<ConeKeypoints> run_turning(internal::KeypointNet& net,
                                       const std::vector<cv::Mat>& crops,
                                       const std::vector<bool>& wide) {
  const auto& c = net->config;
  if (c.input_width != c.input_height) return run(net, crops);
  std::vector<cv::Mat> batch = crops;
  std::vector<int> turned(crops.size(), -1);  // batch index of the clockwise copy
  for (std::size_t i = 0; i < crops.size(); ++i) {
    if (!wide[i]) continue;
    turned[i] = static_cast<int>(batch.size());
    cv::Mat cw, ccw;
    cv::rotate(crops[i], cw, cv::ROTATE_90_CLOCKWISE);
    cv::rotate(crops[i], ccw, cv::ROTATE_90_COUNTERCLOCKWISE);
    batch.push_back(cw);
    batch.push_back(ccw);
  }
  const std::vector<ConeKeypoints> found = run(net, batch);
  // Input pixel (u', v') of a turned copy is (v', n - 1 - u') (clockwise) or
  // (n - 1 - v', u') (counter-clockwise) of the crop as given: the input is n x n whatever
  // the crop's aspect, so the turn commutes with the resize.
  const double n1 = c.input_width - 1.0;
  std::vector<ConeKeypoints> out(found.begin(), found.begin() + crops.size());
  for (std::size_t i = 0; i < crops.size(); ++i) {
    if (turned[i] < 0) continue;
    const ConeKeypoints& cw = found[turned[i]];
    const ConeKeypoints& ccw = found[turned[i] + 1];
    const double s0 = mean_spread(out[i]), s1 = mean_spread(cw), s2 = mean_spread(ccw);
    if (s0 <= s1 && s0 <= s2) continue;
    const bool clockwise = s1 <= s2;
    ConeKeypoints k = clockwise ? cw : ccw;
    for (core::Vec2& p : k.points) {
      p = clockwise ? core::Vec2(p.y(), n1 - p.x()) : core::Vec2(n1 - p.y(), p.x());
    }
    out[i] = k;
  }
  return out;
}

}  // namespace

std::vector<ConeKeypoints> KeypointDetector::detect_crops(const std::vector<cv::Mat>& crops) const {
  std::vector<bool> wide(crops.size(), false);
  for (std::size_t i = 0; i < crops.size(); ++i)
    wide[i] = impl_->options.turn_wide_crops && crops[i].cols > crops[i].rows;
  std::vector<ConeKeypoints> out = run_turning(impl_->model.net, crops, wide);
  const auto& c = config();
  for (std::size_t i = 0; i < out.size(); ++i) {
    CropWindow win;
    win.scale = {static_cast<double>(c.input_width) / crops[i].cols,
                 static_cast<double>(c.input_height) / crops[i].rows};
    const double s = std::sqrt(win.scale.x() * win.scale.y());
    for (int k = 0; k < core::kNumKeypoints; ++k) {
      out[i].points[k] = win.to_image(out[i].points[k]);
      out[i].spread_px[k] /= s;
    }
  }
  return out;
}

std::vector<core::Result<ConeKeypoints>> KeypointDetector::detect(
    const cv::Mat& image, const std::vector<core::Box>& boxes) const {
  std::vector<core::Result<ConeKeypoints>> out;
  out.reserve(boxes.size());
  if (image.empty() || image.type() != CV_8UC3) {
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      out.emplace_back(core::fail("keypoints: the image is empty or not BGR 8-bit"));
    }
    return out;
  }
  const auto& c = config();
  std::vector<cv::Mat> crops;
  std::vector<CropWindow> windows;
  std::vector<bool> wide;
  std::vector<int> index(boxes.size(), -1);
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const core::Box& b = boxes[i];
    const bool finite = std::isfinite(b.x_min) && std::isfinite(b.x_max) &&
                        std::isfinite(b.y_min) && std::isfinite(b.y_max);
    if (!finite || !(b.width() > 0 && b.height() > 0)) continue;
    if (b.x_max < -0.5 || b.y_max < -0.5 || b.x_min > image.cols - 0.5 ||
        b.y_min > image.rows - 0.5) {
      continue;
    }
    windows.push_back(crop_window(b, impl_->options.margin, c.input_width, c.input_height));
    crops.push_back(cut_crop(image, windows.back(), c.input_width, c.input_height));
    wide.push_back(impl_->options.turn_wide_crops && b.width() > b.height());
    index[i] = static_cast<int>(crops.size()) - 1;
  }
  const std::vector<ConeKeypoints> found = run_turning(impl_->model.net, crops, wide);
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    if (index[i] < 0) {
      out.emplace_back(core::fail("keypoints: box " + std::to_string(i) +
                                  " has no positive size or lies outside the image"));
      continue;
    }
    ConeKeypoints k = found[index[i]];
    const CropWindow& w = windows[index[i]];
    const double s = std::sqrt(w.scale.x() * w.scale.y());
    for (int j = 0; j < core::kNumKeypoints; ++j) {
      k.points[j] = w.to_image(k.points[j]);
      k.spread_px[j] /= s;
    }
    out.emplace_back(std::move(k));
  }
  return out;
}

void write_untrained_keypoint_model(const KeypointNetworkConfig& config, std::uint64_t seed,
                                    const std::filesystem::path& path) {
  torch::manual_seed(seed);
  internal::KeypointNet net(config);
  internal::save_keypoint_model(net, {{"trained", false}}, path);
}

}  // namespace conesight::keypoints
