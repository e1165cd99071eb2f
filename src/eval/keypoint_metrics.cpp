#include "conesight/eval/keypoint_metrics.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "conesight/core/statistics.h"

namespace conesight::eval {

namespace {

// Zero for no crops, as the report has always written it.
double median(const std::vector<double>& v) { return v.empty() ? 0 : core::median(v); }

double mean(const std::vector<double>& v) {
  return v.empty() ? 0 : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}

double fraction_within(const std::vector<double>& v, double limit) {
  if (v.empty()) return 0;
  return static_cast<double>(
             std::count_if(v.begin(), v.end(), [&](double e) { return e <= limit; })) /
         v.size();
}

constexpr double kPckLimit = 0.05;

}  // namespace

KeypointEvaluator::KeypointEvaluator(std::optional<KeypointArray> baseline_layout)
    : baseline_(std::move(baseline_layout)) {}

void KeypointEvaluator::add(const KeypointArray& predicted, const KeypointArray& truth, int width,
                            int height) {
  ++crops_;
  for (int k = 0; k < core::kNumKeypoints; ++k) {
    const double e = (predicted[k] - truth[k]).norm();
    err_px_.push_back(e);
    err_norm_.push_back(e / height);
    per_kp_sum_[k] += e / height;
    if (baseline_) {
      const core::Vec2 b{(*baseline_)[k].x() * width - 0.5, (*baseline_)[k].y() * height - 0.5};
      base_norm_.push_back((b - truth[k]).norm() / height);
    }
  }
}

KeypointMetrics KeypointEvaluator::compute() const {
  KeypointMetrics m;
  m.n_crops = crops_;
  m.mean_error_px = mean(err_px_);
  m.median_error_px = median(err_px_);
  m.mean_error_norm = mean(err_norm_);
  m.median_error_norm = median(err_norm_);
  m.pck05 = fraction_within(err_norm_, kPckLimit);
  for (int k = 0; k < core::kNumKeypoints; ++k) {
    m.per_keypoint_mean_error_norm[k] = crops_ ? per_kp_sum_[k] / crops_ : 0;
  }
  if (baseline_) {
    m.baseline_mean_error_norm = mean(base_norm_);
    m.baseline_pck05 = fraction_within(base_norm_, kPckLimit);
  }
  return m;
}

nlohmann::json to_json(const KeypointMetrics& m) {
  nlohmann::json per = nlohmann::json::array();
  for (int k = 0; k < core::kNumKeypoints; ++k) {
    per.push_back({{"name", std::string(core::keypoint_name(k))},
                   {"mean_error_norm", m.per_keypoint_mean_error_norm[k]}});
  }
  nlohmann::json j = {{"n_crops", m.n_crops},
                      {"mean_error_px", m.mean_error_px},
                      {"median_error_px", m.median_error_px},
                      {"mean_error_norm", m.mean_error_norm},
                      {"median_error_norm", m.median_error_norm},
                      {"pck05", m.pck05},
                      {"per_keypoint", per}};
  j["baseline_mean_error_norm"] =
      m.baseline_mean_error_norm >= 0 ? nlohmann::json(m.baseline_mean_error_norm) : nullptr;
  j["baseline_pck05"] = m.baseline_pck05 >= 0 ? nlohmann::json(m.baseline_pck05) : nullptr;
  return j;
}

KeypointEvalReport evaluate_keypoints(
    const keypoints::KeypointDetector& detector, const std::vector<io::KeypointDataset>& datasets,
    std::optional<KeypointArray> baseline_layout,
    const std::function<void(const std::string&)>& log,
    const std::function<void(const cv::Mat&, const KeypointArray&, const KeypointArray&)>& draw) {
  const auto t0 = std::chrono::steady_clock::now();
  KeypointEvaluator ev(baseline_layout), upright(baseline_layout);
  KeypointEvalReport report;
  std::vector<io::KeypointSample> batch;
  auto flush = [&] {
    if (batch.empty()) return;
    std::vector<cv::Mat> crops;
    for (const auto& s : batch) crops.push_back(s.image);
    const std::vector<keypoints::ConeKeypoints> found = detector.detect_crops(crops);
    for (std::size_t i = 0; i < batch.size(); ++i) {
      ev.add(found[i].points, batch[i].entry.points, batch[i].image.cols, batch[i].image.rows);
      if (!batch[i].entry.axis_ordered) {
        upright.add(found[i].points, batch[i].entry.points, batch[i].image.cols,
                    batch[i].image.rows);
      }
      if (draw) draw(batch[i].image, batch[i].entry.points, found[i].points);
    }
    batch.clear();
  };
  for (const auto& ds : datasets) {
    for (std::size_t i = 0; i < ds.entries.size(); ++i) {
      auto s = io::load_keypoint_sample(ds, i);
      if (!s) {
        log("skipping " + s.error().message);
        ++report.skipped;
        continue;
      }
      batch.push_back(std::move(s.value()));
      if (batch.size() == 32) flush();
    }
  }
  flush();
  report.metrics = ev.compute();
  report.upright = upright.compute();
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

Plot keypoint_error_plot(const KeypointMetrics& m, const std::string& title) {
  Plot p;
  p.title = title;
  p.x_label = "keypoint (0 top, 1-2 mid top L/R, 3-4 mid bottom L/R, 5-6 base L/R)";
  p.y_label = "mean error / crop height";
  Series s;
  s.label = "model";
  for (int k = 0; k < core::kNumKeypoints; ++k) {
    s.x.push_back(k);
    s.y.push_back(m.per_keypoint_mean_error_norm[k]);
  }
  p.series.push_back(s);
  p.references.push_back({"overall mean", m.mean_error_norm, {40, 160, 40}});
  if (m.baseline_mean_error_norm >= 0) {
    p.references.push_back({"constant baseline", m.baseline_mean_error_norm, {40, 40, 220}});
  }
  p.x_min = -0.5;
  p.x_max = 6.5;
  p.y_min = 0;
  return p;
}

cv::Mat draw_keypoints(const cv::Mat& crop, const KeypointArray& truth,
                       const KeypointArray& predicted, int size) {
  const double f = static_cast<double>(size) / std::max(1, crop.rows);
  cv::Mat big;
  cv::resize(crop, big, cv::Size(std::max(1, static_cast<int>(std::lround(crop.cols * f))), size),
             0, 0, cv::INTER_CUBIC);
  auto at = [&](const core::Vec2& p) {
    return cv::Point(static_cast<int>(std::lround((p.x() + 0.5) * f - 0.5)),
                     static_cast<int>(std::lround((p.y() + 0.5) * f - 0.5)));
  };
  static const cv::Scalar kColours[core::kNumKeypoints] = {
      {0, 0, 255},   {0, 160, 255}, {0, 255, 255}, {0, 255, 0},
      {255, 255, 0}, {255, 0, 0},   {255, 0, 255}};
  for (int k = 0; k < core::kNumKeypoints; ++k) {
    cv::circle(big, at(truth[k]), 5, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    cv::circle(big, at(predicted[k]), 3, kColours[k], cv::FILLED, cv::LINE_AA);
  }
  return big;
}

}  // namespace conesight::eval
