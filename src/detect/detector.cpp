#include "conesight/detect/detector.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "backend.h"

namespace conesight::detect {

std::string DetectorOptions::validate() const {
  if (!(score_threshold >= 0 && score_threshold <= 1)) return "score_threshold: must be in 0..1";
  if (!(nms_iou_threshold > 0 && nms_iou_threshold <= 1)) {
    return "nms_iou_threshold: must be in (0, 1]";
  }
  if (max_detections < 1) return "max_detections: must be at least 1";
  if (!(box_fusion_iou >= 0 && box_fusion_iou <= 1)) {
    return "box_fusion_iou: must be in 0..1 (0 = off)";
  }
  if (!(near_pass_scale == 0 || (near_pass_scale > 0 && near_pass_scale < 1))) {
    return "near_pass_scale: must be 0 (off) or in (0, 1)";
  }
  if (!(soft_nms_sigma >= 0 && std::isfinite(soft_nms_sigma))) {
    return "soft_nms_sigma: must be >= 0 (0 = hard NMS)";
  }
  if (!(soft_nms_max_iou > 0 && soft_nms_max_iou <= 1)) {
    return "soft_nms_max_iou: must be in (0, 1]";
  }
  if (near_pass_min_image_height_px < 0) return "near_pass_min_image_height_px: must be >= 0";
  if (!(near_pass_min_height_px >= 0)) return "near_pass_min_height_px: must be >= 0";
  return {};
}

NmsOptions DetectorOptions::nms() const {
  NmsOptions o;
  o.iou_threshold = nms_iou_threshold;
  o.class_agnostic = class_agnostic_nms;
  o.max_detections = max_detections;
  o.fusion_iou = box_fusion_iou;
  o.soft_sigma = soft_nms_sigma;
  o.soft_max_iou = soft_nms_max_iou;
  o.min_score = score_threshold;
  return o;
}

Detector::Detector(std::unique_ptr<Backend> backend, const DetectorOptions& options)
    : backend_(std::move(backend)), options_(options) {}
Detector::Detector(Detector&&) noexcept = default;
Detector& Detector::operator=(Detector&&) noexcept = default;
Detector::~Detector() = default;

Detector Detector::load(const std::filesystem::path& model, const DetectorOptions& options) {
  if (std::string why = options.validate(); !why.empty()) {
    throw std::invalid_argument("detector: " + why);
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(model, ec)) {
    throw std::runtime_error(model.string() + ": no such model file");
  }
  const std::string ext = model.extension().string();
  if (ext == ".pt") return Detector(internal::make_torch_backend(model), options);
  if (ext == ".cfg" || ext == ".onnx") return Detector(internal::make_dnn_backend(model), options);
  throw std::runtime_error(model.string() +
                           ": unknown model type (expected .pt, .cfg with .weights, or .onnx)");
}

const NetworkConfig& Detector::network() const { return backend_->network(); }
std::string Detector::backend() const { return backend_->name(); }
const DetectorOptions& Detector::options() const { return options_; }

void Detector::set_options(const DetectorOptions& options) {
  if (std::string why = options.validate(); !why.empty()) {
    throw std::invalid_argument("detector: " + why);
  }
  options_ = options;
}

std::vector<core::Result<std::vector<Detection>>> Detector::detect(
    const std::vector<cv::Mat>& images) {
  std::vector<core::Result<std::vector<Detection>>> out(images.size(), core::fail("not processed"));
  // Group by size so that each group runs as one batch.
  std::map<std::pair<int, int>, std::vector<std::size_t>> groups;
  std::vector<cv::Mat> bgr(images.size());
  for (std::size_t i = 0; i < images.size(); ++i) {
    const cv::Mat& im = images[i];
    if (im.empty()) {
      out[i] = core::fail("detector: empty image");
      continue;
    }
    if (im.depth() != CV_8U) {
      out[i] = core::fail("detector: image must be 8-bit, got depth " + std::to_string(im.depth()));
      continue;
    }
    if (im.channels() == 3) {
      bgr[i] = im;
    } else if (im.channels() == 1) {
      cv::cvtColor(im, bgr[i], cv::COLOR_GRAY2BGR);
    } else if (im.channels() == 4) {
      cv::cvtColor(im, bgr[i], cv::COLOR_BGRA2BGR);
    } else {
      out[i] = core::fail("detector: image has " + std::to_string(im.channels()) + " channels");
      continue;
    }
    groups[{im.cols, im.rows}].push_back(i);
  }
  for (const auto& [size, idx] : groups) {
    std::vector<cv::Mat> batch;
    for (std::size_t i : idx) batch.push_back(bgr[i]);
    std::vector<std::vector<Detection>> raw = backend_->run(batch, options_.score_threshold);
    if (options_.near_pass_scale > 0 && size.second >= options_.near_pass_min_image_height_px) {
      add_near_pass(batch, raw);
    }
    for (std::size_t k = 0; k < idx.size(); ++k) {
      out[idx[k]] = non_max_suppression(std::move(raw[k]), options_.nms());
    }
  }
  return out;
}

void Detector::add_near_pass(const std::vector<cv::Mat>& batch,
                             std::vector<std::vector<Detection>>& raw) {
  const double s = options_.near_pass_scale;
  const cv::Size small(std::max(1, static_cast<int>(std::lround(batch[0].cols * s))),
                       std::max(1, static_cast<int>(std::lround(batch[0].rows * s))));
  // The exact factors of the rounded size, so that boxes map back onto the image given.
  const double fx = static_cast<double>(batch[0].cols) / small.width;
  const double fy = static_cast<double>(batch[0].rows) / small.height;
  std::vector<cv::Mat> shrunk(batch.size());
  for (std::size_t i = 0; i < batch.size(); ++i) {
    cv::resize(batch[i], shrunk[i], small, 0, 0, cv::INTER_AREA);
  }
  std::vector<std::vector<Detection>> near = backend_->run(shrunk, options_.score_threshold);
  for (std::size_t i = 0; i < near.size(); ++i) {
    for (Detection d : near[i]) {
      d.box = core::resized_box(d.box, fx, fy);
      if (d.box.height() >= options_.near_pass_min_height_px) raw[i].push_back(d);
    }
  }
}

core::Result<std::vector<Detection>> Detector::detect(const cv::Mat& image) {
  return std::move(detect(std::vector<cv::Mat>{image})[0]);
}

namespace internal {

cv::Mat input_blob(const std::vector<cv::Mat>& images, int multiple) {
  if (images.empty()) throw std::invalid_argument("no images");
  const int w = images[0].cols, h = images[0].rows;
  const int pw = (w + multiple - 1) / multiple * multiple;
  const int ph = (h + multiple - 1) / multiple * multiple;
  std::vector<cv::Mat> padded;
  for (const auto& im : images) {
    if (im.cols != w || im.rows != h || im.type() != CV_8UC3) {
      throw std::invalid_argument("images of one batch must be BGR 8-bit and of one size");
    }
    if (pw == w && ph == h) {
      padded.push_back(im);
    } else {
      cv::Mat p;
      cv::copyMakeBorder(im, p, 0, ph - h, 0, pw - w, cv::BORDER_CONSTANT,
                         cv::Scalar(127.5, 127.5, 127.5));
      padded.push_back(p);
    }
  }
  return cv::dnn::blobFromImages(padded, 1.0 / 255.0, cv::Size(), cv::Scalar(), true, false,
                                 CV_32F);
}

}  // namespace internal

std::vector<Detection> decode_heads(const std::vector<HeadView>& heads, const NetworkConfig& cfg,
                                    double score_threshold, int image_width, int image_height) {
  if (static_cast<int>(heads.size()) != cfg.num_heads) {
    throw std::invalid_argument("decode_heads: " + std::to_string(heads.size()) +
                                " heads, the network has " + std::to_string(cfg.num_heads));
  }
  const int nc = cfg.num_classes, per = 5 + nc;
  // Objectness bounds the score, so most cells are rejected on one logit.
  const double thr = std::clamp(score_threshold, 1e-6, 1.0 - 1e-6);
  const float obj_logit_min = static_cast<float>(std::log(thr / (1 - thr)));
  std::vector<Detection> out;
  for (int h = 0; h < cfg.num_heads; ++h) {
    const HeadView& v = heads[h];
    if (v.channels != cfg.head_channels()) {
      throw std::invalid_argument("decode_heads: head " + std::to_string(h) + " has " +
                                  std::to_string(v.channels) + " channels, expected " +
                                  std::to_string(cfg.head_channels()));
    }
    const int stride = cfg.head_stride(h);
    const std::size_t plane = static_cast<std::size_t>(v.rows) * v.cols;
    for (int a = 0; a < cfg.anchors_per_head; ++a) {
      const BoxSize& anchor = cfg.anchors[h * cfg.anchors_per_head + a];
      const float* base = v.data + static_cast<std::size_t>(a) * per * plane;
      for (int r = 0; r < v.rows; ++r) {
        for (int c = 0; c < v.cols; ++c) {
          const std::size_t at = static_cast<std::size_t>(r) * v.cols + c;
          const float obj_logit = base[4 * plane + at];
          if (obj_logit < obj_logit_min) continue;
          const double obj = 1.0 / (1.0 + std::exp(-static_cast<double>(obj_logit)));
          int best = 0;
          double max_logit = base[5 * plane + at];
          for (int k = 1; k < nc; ++k) {
            const double l = base[(5 + k) * plane + at];
            if (l > max_logit) {
              max_logit = l;
              best = k;
            }
          }
          double denom = 0;
          for (int k = 0; k < nc; ++k) denom += std::exp(base[(5 + k) * plane + at] - max_logit);
          const double score = obj / denom;
          if (score < score_threshold) continue;
          BoxEncoding e;
          e.tx = base[0 * plane + at];
          e.ty = base[1 * plane + at];
          e.tw = std::clamp<double>(base[2 * plane + at], -8.0, 8.0);
          e.th = std::clamp<double>(base[3 * plane + at], -8.0, 8.0);
          e.cell_x = c;
          e.cell_y = r;
          core::Box b = decode_box(e, anchor, stride, cfg.xy_scale);
          b.x_min = std::clamp(b.x_min, -0.5, image_width - 0.5);
          b.x_max = std::clamp(b.x_max, -0.5, image_width - 0.5);
          b.y_min = std::clamp(b.y_min, -0.5, image_height - 0.5);
          b.y_max = std::clamp(b.y_max, -0.5, image_height - 0.5);
          if (b.width() <= 0 || b.height() <= 0) continue;
          Detection d;
          d.cone_class = static_cast<core::ConeClass>(std::min(best, core::kNumConeClasses - 1));
          d.box = b;
          d.score = score;
          out.push_back(d);
        }
      }
    }
  }
  return out;
}

}  // namespace conesight::detect
