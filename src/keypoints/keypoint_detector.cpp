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

// One crop to find keypoints in: `crop` is the window of `source` at the network's input size
// (or any size, resized by crops_to_tensor); a wide one may hold a lying cone and also runs
// turned (KeypointOptions::turn_wide_crops).
struct CropJob {
  const cv::Mat* source = nullptr;
  CropWindow window;
  cv::Mat crop;
  bool wide = false;
};

// The turns a wide crop also runs at: +-step, +-2 step, ... short of 180 degrees.
std::vector<double> turn_angles(double step_deg) {
  std::vector<double> out;
  for (double a = step_deg; a < 180 - 1e-9; a += step_deg) {
    out.push_back(a);
    out.push_back(-a);
  }
  return out;
}

// Keypoints of each job in pixels of its source: the plain crop, and for wide ones every turn,
// in one batch; the version with the sharpest heatmaps (lowest mean spread) wins.
std::vector<ConeKeypoints> run_jobs(internal::KeypointNet& net, const KeypointOptions& options,
                                    const std::vector<CropJob>& jobs) {
  const auto& c = net->config;
  const std::vector<double> angles =
      options.turn_wide_crops ? turn_angles(options.turn_step_deg) : std::vector<double>{};
  std::vector<cv::Mat> batch;
  std::vector<TurnedWindow> turned;  // batch index jobs.size() + i
  std::vector<int> first_turn(jobs.size(), -1);
  for (const CropJob& j : jobs) batch.push_back(j.crop);
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    if (!jobs[i].wide || angles.empty()) continue;
    first_turn[i] = static_cast<int>(turned.size());
    for (double a : angles) {
      turned.push_back(turn_window(jobs[i].window, a, c.input_width, c.input_height));
      batch.push_back(cut_turned_crop(*jobs[i].source, turned.back()));
    }
  }
  const std::vector<ConeKeypoints> found = run(net, batch);
  std::vector<ConeKeypoints> out(jobs.size());
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    const CropWindow& w = jobs[i].window;
    ConeKeypoints best = found[i];
    // Sharpness in the network's own pixels: in image pixels the larger windows of the
    // oblique turns would lose by their size alone (lying AUEB crops: 0.055 -> 0.31 of the
    // crop height, docs/keypoints.md).
    // A turn must sharpen clearly: upright cones in wide boxes (a turned base plate widens a
    // near cone's box) sharpen by a few percent at +-30 degrees, lying ones by 25-40 %.
    double best_spread = mean_spread(best) * (1 - options.turn_min_gain);
    const double s = std::sqrt(w.scale.x() * w.scale.y());
    for (int k = 0; k < core::kNumKeypoints; ++k) {
      best.points[k] = w.to_image(best.points[k]);
      best.spread_px[k] /= s;
    }
    for (std::size_t a = 0; first_turn[i] >= 0 && a < angles.size(); ++a) {
      const int t = first_turn[i] + static_cast<int>(a);
      ConeKeypoints k = found[jobs.size() + t];
      const double spread = mean_spread(k);
      if (spread >= best_spread) continue;
      best_spread = spread;
      const TurnedWindow& tw = turned[t];
      const double ts = std::sqrt(static_cast<double>(tw.input_width) * tw.input_height /
                                  (tw.size.x() * tw.size.y()));
      for (int j = 0; j < core::kNumKeypoints; ++j) {
        k.points[j] = tw.to_image(k.points[j]);
        k.spread_px[j] /= ts;
      }
      best = k;
    }
    out[i] = best;
  }
  return out;
}

}  // namespace

std::vector<ConeKeypoints> KeypointDetector::detect_crops(const std::vector<cv::Mat>& crops) const {
  const auto& c = config();
  std::vector<CropJob> jobs(crops.size());
  for (std::size_t i = 0; i < crops.size(); ++i) {
    jobs[i].source = &crops[i];
    jobs[i].window.scale = {static_cast<double>(c.input_width) / crops[i].cols,
                            static_cast<double>(c.input_height) / crops[i].rows};
    jobs[i].crop = crops[i];
    jobs[i].wide = crops[i].cols > crops[i].rows;
  }
  return run_jobs(impl_->model.net, impl_->options, jobs);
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
  std::vector<CropJob> jobs;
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
    CropJob j;
    j.source = &image;
    j.window = crop_window(b, impl_->options.margin, c.input_width, c.input_height);
    j.crop = cut_crop(image, j.window, c.input_width, c.input_height);
    j.wide = b.width() > b.height();
    jobs.push_back(std::move(j));
    index[i] = static_cast<int>(jobs.size()) - 1;
  }
  const std::vector<ConeKeypoints> found = run_jobs(impl_->model.net, impl_->options, jobs);
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    if (index[i] < 0) {
      out.emplace_back(core::fail("keypoints: box " + std::to_string(i) +
                                  " has no positive size or lies outside the image"));
      continue;
    }
    out.emplace_back(found[index[i]]);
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
