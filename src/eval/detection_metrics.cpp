#include "conesight/eval/detection_metrics.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "conesight/core/statistics.h"

namespace conesight::eval {

DetectionEvaluator::DetectionEvaluator(DetectionMetricsOptions options)
    : options_(std::move(options)) {}

void DetectionEvaluator::add_image(const std::vector<detect::Detection>& detections,
                                   const std::vector<TruthBox>& truth_in) {
  // Boxes below min_height are ignored, not wrong (KITTI/COCO "don't care"): truth below it
  // is not counted, and a detection is ignored when it matches such a truth box or is itself
  // below it. Filtering both lists independently instead would punish a correct detection
  // whose box ends up a pixel on the other side of the limit than its truth.
  std::vector<TruthBox> truth, ignored;
  for (const auto& t : truth_in) {
    bool hidden = false;  // overlapped by a nearer cone (DetectionMetricsOptions)
    if (options_.ignore_overlapped_iou > 0) {
      for (const auto& u : truth_in) {
        if (&u != &t && u.box.y_max > t.box.y_max &&
            core::iou(u.box, t.box) >= options_.ignore_overlapped_iou) {
          hidden = true;
          break;
        }
      }
    }
    if (hidden && t.box.height() >= options_.min_height_px) ++ignored_overlapped_;
    (!hidden && t.box.height() >= options_.min_height_px ? truth : ignored).push_back(t);
  }
  std::vector<detect::Detection> dets = detections;
  std::stable_sort(dets.begin(), dets.end(),
                   [](const auto& a, const auto& b) { return a.score > b.score; });
  for (const auto& t : truth) {
    ++truth_count_[static_cast<int>(t.cone_class)];
    truth_heights_.push_back(t.box.height());
  }
  std::vector<bool> used(truth.size(), false), used_at_threshold(truth.size(), false);
  for (const auto& d : dets) {
    int best = -1;
    double best_iou = options_.iou_threshold;
    for (std::size_t i = 0; i < truth.size(); ++i) {
      if (used[i] || truth[i].cone_class != d.cone_class) continue;
      const double v = core::iou(d.box, truth[i].box);
      if (v >= best_iou) {
        best_iou = v;
        best = static_cast<int>(i);
      }
    }
    if (best < 0) {
      bool dont_care = d.box.height() < options_.min_height_px;
      for (const auto& t : ignored) {
        if (!dont_care && core::iou(d.box, t.box) >= options_.iou_threshold) dont_care = true;
      }
      if (dont_care) continue;
    }
    const bool tp = best >= 0;
    if (tp) used[best] = true;
    if (tp && d.score >= options_.score_threshold) used_at_threshold[best] = true;
    if (!tp && d.score >= options_.score_threshold) {
      double same = 0, same_used = 0, other = 0;  // best IoU with truth of each kind
      for (std::size_t i = 0; i < truth.size(); ++i) {
        const double v = core::iou(d.box, truth[i].box);
        if (truth[i].cone_class != d.cone_class) {
          other = std::max(other, v);
        } else if (used[i]) {
          same_used = std::max(same_used, v);
        } else {
          same = std::max(same, v);
        }
      }
      auto& fp = false_positives_;
      bool background = false;
      if (same_used >= options_.iou_threshold) {
        ++fp.duplicate;
      } else if (other >= options_.iou_threshold) {
        ++fp.wrong_class;
      } else if (std::max(same, same_used) >= 0.1) {
        ++fp.poorly_placed;
      } else {
        ++fp.background;
        background = true;
      }
      false_positives_by_height_.push_back({d.box.height(), background});
    }
    scored_.push_back({d.score, tp, static_cast<int>(d.cone_class)});
    if (d.score >= options_.score_threshold) {
      ++detections_at_threshold_;
      if (tp) {
        ++true_positives_at_threshold_;
        const core::Box& t = truth[best].box;
        matched_.push_back({t.height(), best_iou,
                            (d.box.x_min + d.box.x_max - t.x_min - t.x_max) / 2,
                            (d.box.y_min + d.box.y_max - t.y_min - t.y_max) / 2,
                            d.box.width() - t.width(), d.box.height() - t.height()});
      }
    }
  }
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (used_at_threshold[i]) continue;
    const int t = static_cast<int>(truth[i].cone_class);
    int cls = -1;
    double best_iou = options_.iou_threshold;
    for (const auto& d : dets) {
      if (d.score < options_.score_threshold || d.cone_class == truth[i].cone_class) continue;
      const double v = core::iou(d.box, truth[i].box);
      if (v >= best_iou) {
        best_iou = v;
        cls = static_cast<int>(d.cone_class);
      }
    }
    if (cls >= 0) {
      ++confused_[t][cls];
    } else {
      ++missed_[t];
    }
  }
}

double average_precision(const std::vector<bool>& tp, int truth_count) {
  if (truth_count <= 0) return 0.0;
  std::vector<double> recall, precision;
  int cum_tp = 0;
  for (std::size_t i = 0; i < tp.size(); ++i) {
    cum_tp += tp[i];
    recall.push_back(static_cast<double>(cum_tp) / truth_count);
    precision.push_back(static_cast<double>(cum_tp) / (i + 1));
  }
  // Precision envelope from the right, then the area over the recall steps.
  for (int i = static_cast<int>(precision.size()) - 2; i >= 0; --i)
    precision[i] = std::max(precision[i], precision[i + 1]);
  double ap = 0, prev_recall = 0;
  for (std::size_t i = 0; i < recall.size(); ++i) {
    ap += (recall[i] - prev_recall) * precision[i];
    prev_recall = recall[i];
  }
  return ap;
}

DetectionMetrics DetectionEvaluator::compute() const {
  DetectionMetrics m;
  m.truth_count = truth_count_;
  m.ignored_overlapped = ignored_overlapped_;
  m.confused = confused_;
  m.missed = missed_;
  m.false_positives = false_positives_;
  std::vector<Scored> sorted = scored_;
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const Scored& a, const Scored& b) { return a.score > b.score; });
  int classes = 0;
  double sum = 0;
  for (int c = 0; c < core::kNumConeClasses; ++c) {
    std::vector<bool> tp;
    for (const auto& s : sorted)
      if (s.cls == c) tp.push_back(s.true_positive);
    m.ap[c] = average_precision(tp, truth_count_[c]);
    if (truth_count_[c] > 0) {
      sum += m.ap[c];
      ++classes;
    }
  }
  m.map50 = classes ? sum / classes : 0.0;
  int total_truth = 0;
  for (int n : truth_count_) total_truth += n;
  m.precision = detections_at_threshold_
                    ? double(true_positives_at_threshold_) / detections_at_threshold_
                    : 0.0;
  m.recall = total_truth ? double(true_positives_at_threshold_) / total_truth : 0.0;
  int cum = 0;
  for (std::size_t i = 0; i < sorted.size(); ++i) {
    cum += sorted[i].true_positive;
    m.pr_recall.push_back(total_truth ? double(cum) / total_truth : 0.0);
    m.pr_precision.push_back(double(cum) / (i + 1));
  }
  const auto& edges = options_.height_bin_edges;
  // An empty bin reports zero, as the JSON always has.
  const auto median = [](std::vector<double> v) {
    return v.empty() ? 0.0 : core::upper_median(std::move(v));
  };
  for (std::size_t b = 0; b + 1 < edges.size(); ++b) {
    std::vector<double> ious, dx, dy, dw, dh;
    for (const auto& mb : matched_) {
      if (mb.height < edges[b] || mb.height >= edges[b + 1]) continue;
      ious.push_back(mb.iou);
      dx.push_back(mb.dx);
      dy.push_back(mb.dy);
      dw.push_back(mb.dw);
      dh.push_back(mb.dh);
    }
    HeightBin bin;
    bin.lo_px = edges[b];
    bin.hi_px = edges[b + 1];
    bin.n = static_cast<int>(ious.size());
    bin.median_iou = median(ious);
    bin.median_dx_px = median(dx);
    bin.median_dy_px = median(dy);
    bin.median_dw_px = median(dw);
    bin.median_dh_px = median(dh);
    bin.truth =
        static_cast<int>(std::count_if(truth_heights_.begin(), truth_heights_.end(), [&](double h) {
          return h >= edges[b] && h < edges[b + 1];
        }));
    bin.recall = bin.truth ? static_cast<double>(bin.n) / bin.truth : 0.0;
    for (const auto& fp : false_positives_by_height_) {
      if (fp.height < edges[b] || fp.height >= edges[b + 1]) continue;
      ++bin.false_positives;
      bin.false_positives_background += fp.background;
    }
    m.median_iou_by_height.push_back(bin);
  }
  return m;
}

nlohmann::json to_json(const DetectionMetrics& m) {
  nlohmann::json per_class = nlohmann::json::object();
  for (int c = 0; c < core::kNumConeClasses; ++c)
    per_class[std::string(core::cone_class_name(static_cast<core::ConeClass>(c)))] = m.ap[c];
  nlohmann::json bins = nlohmann::json::array(), errors = nlohmann::json::array(),
                 recalls = nlohmann::json::array(), fps = nlohmann::json::array();
  for (const auto& b : m.median_iou_by_height) {
    bins.push_back(
        {{"lo_px", b.lo_px}, {"hi_px", b.hi_px}, {"n", b.n}, {"median_iou", b.median_iou}});
    errors.push_back({{"lo_px", b.lo_px},
                      {"hi_px", b.hi_px},
                      {"n", b.n},
                      {"dx_px", b.median_dx_px},
                      {"dy_px", b.median_dy_px},
                      {"dw_px", b.median_dw_px},
                      {"dh_px", b.median_dh_px}});
    recalls.push_back({{"lo_px", b.lo_px},
                       {"hi_px", b.hi_px},
                       {"truth", b.truth},
                       {"found", b.n},
                       {"recall", b.recall}});
    fps.push_back({{"lo_px", b.lo_px},
                   {"hi_px", b.hi_px},
                   {"false_positives", b.false_positives},
                   {"background", b.false_positives_background}});
  }
  nlohmann::json confusion = nlohmann::json::object();
  for (int t = 0; t < core::kNumConeClasses; ++t) {
    nlohmann::json row = {{"missed", m.missed[t]}};
    for (int d = 0; d < core::kNumConeClasses; ++d) {
      if (d != t)
        row[std::string(core::cone_class_name(static_cast<core::ConeClass>(d)))] = m.confused[t][d];
    }
    confusion[std::string(core::cone_class_name(static_cast<core::ConeClass>(t)))] = row;
  }
  const auto& fp = m.false_positives;
  return {{"map50", m.map50},
          {"confusion", confusion},
          {"false_positives",
           {{"duplicate", fp.duplicate},
            {"wrong_class", fp.wrong_class},
            {"poorly_placed", fp.poorly_placed},
            {"background", fp.background}}},
          {"precision", m.precision},
          {"recall", m.recall},
          {"per_class", per_class},
          {"median_iou_by_height", bins},
          {"median_box_error_by_height", errors},
          {"recall_by_height", recalls},
          {"false_positives_by_height", fps}};
}

}  // namespace conesight::eval

namespace conesight::eval {

std::string DetectorInputOptions::validate() const {
  for (const auto& [name, v] : {std::pair{"scale_x", scale_x}, std::pair{"scale_y", scale_y}}) {
    if (!(v > 0 && v <= 8)) {
      return std::string(name) + " must lie in (0, 8], got " + std::to_string(v);
    }
  }
  if (std::string why = ignore_mask_options.validate(); !why.empty()) return "ignore mask: " + why;
  return {};
}

DetectorEvalReport evaluate_detector(
    detect::Detector& detector, const std::vector<io::YoloDataset>& datasets,
    const DetectionMetricsOptions& options, const std::function<void(const std::string&)>& log,
    const std::function<void(const io::YoloSample&, const std::vector<detect::Detection>&)>& draw,
    const DetectorInputOptions& input) {
  if (std::string err = input.validate(); !err.empty()) {
    throw std::invalid_argument("evaluate_detector: " + err);
  }
  const bool rescale = input.scale_x != 1 || input.scale_y != 1;
  DetectorEvalReport r;
  DetectionEvaluator ev(options);
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t total = 0;
  for (const auto& d : datasets) total += d.images.size();
  for (const auto& d : datasets) {
    for (std::size_t i = 0; i < d.images.size(); ++i) {
      auto s = io::load_yolo_sample(d, i);
      if (!s) {
        log("skipping: " + s.error().message);
        ++r.skipped;
        continue;
      }
      auto dets = [&]() -> core::Result<std::vector<detect::Detection>> {
        if (!rescale) return detector.detect(s->image);
        cv::Mat resized;
        cv::resize(s->image, resized, cv::Size(), input.scale_x, input.scale_y,
                   input.scale_x * input.scale_y < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
        auto found = detector.detect(resized);
        if (!found) return found;
        // Back by the true factors of the whole-pixel sizes, not the requested ones.
        const double sx = static_cast<double>(s->image.cols) / resized.cols;
        const double sy = static_cast<double>(s->image.rows) / resized.rows;
        std::vector<detect::Detection> mapped = std::move(found).value();
        for (auto& det : mapped) det.box = core::resized_box(det.box, sx, sy);
        return mapped;
      }();
      if (!dets) {
        log("skipping " + (d.root / s->image_path).string() + ": " + dets.error().message);
        ++r.skipped;
        continue;
      }
      std::vector<TruthBox> truth;
      if (input.ignore_mask) {
        const cv::Size size = s->image.size();
        int removed = 0;
        auto kept =
            input.ignore_mask->keep_unmasked(*dets, size, input.ignore_mask_options, &removed);
        if (!kept) {
          log("skipping " + (d.root / s->image_path).string() + ": " + kept.error().message);
          ++r.skipped;
          continue;
        }
        dets = std::move(kept).value();
        r.masked_detections += removed;
        for (const auto& b : s->boxes) {
          // The same aspect ratio was checked on the detections just now.
          if (*input.ignore_mask->covered_fraction(b.box, size) >=
              input.ignore_mask_options.max_covered_fraction) {
            ++r.masked_truth;
          } else {
            truth.push_back({b.cone_class, b.box});
          }
        }
      } else {
        for (const auto& b : s->boxes) truth.push_back({b.cone_class, b.box});
      }
      ev.add_image(*dets, truth);
      if (draw) draw(*s, *dets);
      ++r.images;
      if (r.images % 50 == 0) {
        const double sec =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        log("image " + std::to_string(r.images + r.skipped) + "/" + std::to_string(total) + " (" +
            std::to_string(static_cast<int>(r.images / std::max(sec, 1e-9))) + " images/s)");
      }
    }
  }
  r.metrics = ev.compute();
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

cv::Mat draw_detections(const cv::Mat& image, const std::vector<io::YoloBox>& truth,
                        const std::vector<detect::Detection>& detections, double score_threshold) {
  cv::Mat out = image.clone();
  auto rect = [](const core::Box& b) {
    return cv::Rect(cv::Point(static_cast<int>(std::lround(b.x_min + 0.5)),
                              static_cast<int>(std::lround(b.y_min + 0.5))),
                    cv::Point(static_cast<int>(std::lround(b.x_max - 0.5)),
                              static_cast<int>(std::lround(b.y_max - 0.5))));
  };
  const cv::Scalar colours[core::kNumConeClasses] = {
      {255, 120, 0}, {0, 230, 255}, {0, 140, 255}, {60, 60, 255}};
  for (const auto& t : truth) cv::rectangle(out, rect(t.box), cv::Scalar(255, 255, 255), 1);
  for (const auto& d : detections) {
    if (d.score < score_threshold) continue;
    const cv::Rect r = rect(d.box);
    cv::rectangle(out, r, colours[static_cast<int>(d.cone_class)], 2);
    cv::putText(out, std::to_string(static_cast<int>(d.score * 100)), r.tl() + cv::Point(0, -2),
                cv::FONT_HERSHEY_PLAIN, 0.8, colours[static_cast<int>(d.cone_class)], 1);
  }
  return out;
}

Plot pr_curve_plot(const DetectionMetrics& m, const std::string& title) {
  Plot p;
  p.title = title + " - precision vs recall (all classes), mAP@0.5 " +
            std::to_string(m.map50).substr(0, 5);
  p.x_label = "recall";
  p.y_label = "precision";
  p.x_min = 0;
  p.x_max = 1;
  p.y_min = 0;
  p.y_max = 1.02;
  Series s;
  s.label = "PR";
  s.x = m.pr_recall;
  s.y = m.pr_precision;
  s.markers = false;
  p.series.push_back(s);
  return p;
}

Plot iou_by_height_plot(const DetectionMetrics& m, const std::string& title) {
  Plot p;
  p.title = title + " - median IoU of matched boxes by box height";
  p.x_label = "box height, px (bin centre)";
  p.y_label = "median IoU";
  p.y_min = 0;
  p.y_max = 1;
  Series s;
  s.label = "median IoU";
  for (const auto& b : m.median_iou_by_height) {
    if (b.n == 0) continue;
    const double hi = b.hi_px > 500 ? b.lo_px * 1.5 : b.hi_px;
    s.x.push_back((b.lo_px + hi) / 2);
    s.y.push_back(b.median_iou);
  }
  p.series.push_back(s);
  p.references.push_back({"0.85 (target above 30 px)", 0.85});
  return p;
}

}  // namespace conesight::eval
