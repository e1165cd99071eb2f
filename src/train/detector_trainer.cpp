#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <numeric>
#include <sstream>

#include "conesight/core/random.h"
#include "conesight/core/result.h"
#include "conesight/detect/detector.h"
#include "conesight/eval/detection_metrics.h"
#include "conesight/train/detector_training.h"
#include "detect/yolo_net.h"
#include "detector_loss.h"
#include "training_util.h"

namespace conesight::train {

namespace fs = std::filesystem;
using detect::internal::YoloNet;

std::string DetectorTrainOptions::validate() const {
  if (std::string why = validate_loop(); !why.empty()) return why;
  if (std::string why = network.validate_shape(); !why.empty()) return "network: " + why;
  if (std::string why = network.validate(); !why.empty() && !anchors_from_data) {
    return "network: " + why + " (anchors_from_data computes them for the heads)";
  }
  if (optimizer != "adam" && optimizer != "sgd") return "optimizer: must be 'adam' or 'sgd'";
  if (!(anchor_min_height_px >= 0)) return "anchor_min_height_px: must be >= 0";
  if (!(ema_decay >= 0 && ema_decay < 1)) return "ema_decay: must be in [0, 1) (0: off)";
  if (!(gains.extra_anchor_iou >= 0 && gains.extra_anchor_iou <= 1)) {
    return "loss.extra_anchor_iou: must be in 0..1 (0: the best anchor only)";
  }
  if (!(gains.cls >= 0 && gains.bg >= 0 && gains.fg >= 0 && gains.xy >= 0 && gains.wh >= 0 &&
        gains.iou >= 0)) {
    return "loss gains must be >= 0";
  }
  if (std::string why = augment.validate(); !why.empty()) return "augment: " + why;
  return {};
}

namespace {

struct SampleRef {
  std::size_t dataset = 0, index = 0;
};

struct Data {
  std::vector<io::YoloDataset> sets;
  std::vector<SampleRef> samples;
  std::size_t boxes = 0;
};

Data open_all(const std::vector<fs::path>& dirs, std::vector<detect::BoxSize>* sizes,
              const std::function<void(const std::string&)>& log) {
  Data d;
  for (const auto& dir : dirs) {
    d.sets.push_back(io::open_yolo_dataset(dir));
    const auto& ds = d.sets.back();
    for (std::size_t i = 0; i < ds.images.size(); ++i) {
      d.samples.push_back({d.sets.size() - 1, i});
      if (sizes != nullptr) {
        auto s = io::load_yolo_sample(ds, i, false);
        if (!s) {
          log("skipping: " + s.error().message);
          d.samples.pop_back();
          continue;
        }
        for (const auto& b : s->boxes) sizes->push_back({b.box.width(), b.box.height()});
        d.boxes += s->boxes.size();
      }
    }
  }
  return d;
}

using internal::duration;
using internal::fmt;
using internal::set_lr;

double learning_rate_at(const DetectorTrainOptions& o, int step, int total) {
  return internal::learning_rate_at(o.learning_rate, o.warmup_steps, step, total);
}

std::unique_ptr<torch::optim::Optimizer> make_optimizer(const DetectorTrainOptions& o,
                                                        YoloNet& net) {
  if (o.optimizer == "sgd") {
    return std::make_unique<torch::optim::SGD>(net->parameters(),
                                               torch::optim::SGDOptions(o.learning_rate)
                                                   .momentum(0.9)
                                                   .nesterov(true)
                                                   .weight_decay(o.weight_decay));
  }
  return std::make_unique<torch::optim::Adam>(
      net->parameters(), torch::optim::AdamOptions(o.learning_rate).weight_decay(o.weight_decay));
}

nlohmann::json record_json(const EpochRecord& r) {
  return {{"epoch", r.epoch},
          {"step", r.step},
          {"seconds", r.seconds},
          {"lr", r.learning_rate},
          {"loss", r.loss},
          {"loss_xy", r.loss_xy},
          {"loss_wh", r.loss_wh},
          {"loss_cls", r.loss_cls},
          {"loss_fg", r.loss_fg},
          {"loss_bg", r.loss_bg},
          {"loss_iou", r.loss_iou},
          {"val_map50", r.val_map50},
          {"val_precision", r.val_precision},
          {"val_recall", r.val_recall}};
}

EpochRecord record_from_json(const nlohmann::json& j) {
  EpochRecord r;
  r.epoch = j.at("epoch");
  r.step = j.at("step");
  r.seconds = j.at("seconds");
  r.learning_rate = j.at("lr");
  r.loss = j.at("loss");
  r.loss_xy = j.at("loss_xy");
  r.loss_wh = j.at("loss_wh");
  r.loss_cls = j.at("loss_cls");
  r.loss_fg = j.at("loss_fg");
  r.loss_bg = j.at("loss_bg");
  r.loss_iou = j.value("loss_iou", 0.0);  // absent from checkpoints written before it
  r.val_map50 = j.at("val_map50");
  r.val_precision = j.at("val_precision");
  r.val_recall = j.at("val_recall");
  return r;
}

void write_csv(const fs::path& path, const std::vector<EpochRecord>& rows) {
  std::ostringstream out;
  out << "epoch,step,seconds,lr,loss,loss_xy,loss_wh,loss_cls,loss_fg,loss_bg,val_map50,"
         "val_precision,val_recall,loss_iou\n";
  for (const auto& r : rows) {
    out << r.epoch << ',' << r.step << ',' << fmt(r.seconds, 1) << ',' << r.learning_rate << ','
        << fmt(r.loss, 5) << ',' << fmt(r.loss_xy, 5) << ',' << fmt(r.loss_wh, 5) << ','
        << fmt(r.loss_cls, 5) << ',' << fmt(r.loss_fg, 5) << ',' << fmt(r.loss_bg, 6) << ','
        << fmt(r.val_map50) << ',' << fmt(r.val_precision) << ',' << fmt(r.val_recall) << ','
        << fmt(r.loss_iou, 5) << '\n';
  }
  internal::write_text_atomic(path, out.str());
}

/// Where the run stands and what its epochs gave.
struct Checkpoint : internal::TrainPosition {
  std::vector<EpochRecord> records;
};

/// Beside the checkpoint's model.pt, the weights' moving average (when it is kept).
constexpr const char* kAverageFile = "ema.pt";

void save_checkpoint(const fs::path& out, YoloNet& net, YoloNet& average,
                     torch::optim::Optimizer& opt, const Checkpoint& c,
                     const nlohmann::json& meta) {
  nlohmann::json recs = nlohmann::json::array();
  for (const auto& r : c.records) recs.push_back(record_json(r));
  internal::save_train_checkpoint(
      out,
      [&](const fs::path& model) {
        detect::internal::save_model(net, meta, model);
        if (average)
          detect::internal::save_model(average, meta, model.parent_path() / kAverageFile);
      },
      opt, c, recs);
}

/// A second network of `net`'s shape holding a copy of its weights.
YoloNet copy_of(YoloNet& net) {
  YoloNet copy(net->config);
  internal::update_average(*copy, *net, 0.0);
  return copy;
}

/// Runs the network over a dataset and scores it.
eval::DetectionMetrics validate_model(YoloNet& net, const Data& data, double min_height,
                                      const std::function<void(const std::string&)>& log) {
  net->eval();
  c10::InferenceMode guard;
  eval::DetectionMetricsOptions mo;
  mo.min_height_px = min_height;
  const detect::DetectorOptions dopt;
  mo.score_threshold = dopt.score_threshold;
  eval::DetectionEvaluator ev(mo);
  for (const auto& ref : data.samples) {
    auto s = io::load_yolo_sample(data.sets[ref.dataset], ref.index);
    if (!s) {
      log("validation: skipping " + s.error().message);
      continue;
    }
    const torch::Tensor x = detect::internal::images_to_tensor({s->image}, net->config.max_stride())
                                .contiguous(torch::MemoryFormat::ChannelsLast);
    std::vector<torch::Tensor> heads = net->forward(x);
    std::vector<detect::HeadView> views;
    for (auto& h : heads) {
      h = h[0].contiguous();
      views.push_back({h.data_ptr<float>(), static_cast<int>(h.size(0)),
                       static_cast<int>(h.size(1)), static_cast<int>(h.size(2))});
    }
    detect::NmsOptions nms = dopt.nms();
    nms.min_score = 0.01;
    auto dets = detect::non_max_suppression(
        detect::decode_heads(views, net->config, nms.min_score, s->width, s->height), nms);
    std::vector<eval::TruthBox> truth;
    for (const auto& b : s->boxes) truth.push_back({b.cone_class, b.box});
    ev.add_image(dets, truth);
  }
  net->train();
  return ev.compute();
}

/// A mosaic of `first` and three more training samples drawn by `rng`. A sample that fails to
/// load is skipped with a message and `first` stands in for it, so one bad file does not stop
/// a run (the plain path skips it the same way).
AugmentedSample mosaic_sample(const Data& train, const io::YoloSample& first,
                              const detect::NetworkConfig& cfg, const AugmentOptions& o,
                              core::Rng& rng, const std::function<void(const std::string&)>& log) {
  const int n = static_cast<int>(train.samples.size());
  std::array<cv::Mat, 4> images{first.image, first.image, first.image, first.image};
  std::array<std::vector<io::YoloBox>, 4> boxes{first.boxes, first.boxes, first.boxes, first.boxes};
  for (int k = 1; k < 4; ++k) {
    const SampleRef& ref = train.samples[static_cast<std::size_t>(rng.uniform_int(0, n - 1))];
    auto s = io::load_yolo_sample(train.sets[ref.dataset], ref.index);
    if (!s) {
      log("skipping: " + s.error().message);
      continue;
    }
    images[k] = s->image;
    boxes[k] = std::move(s->boxes);
  }
  return augment_mosaic(images, boxes, cfg.input_width, cfg.input_height, o, rng);
}

}  // namespace

void write_untrained_model(const detect::NetworkConfig& network, std::uint64_t seed,
                           const fs::path& path) {
  torch::manual_seed(seed);
  YoloNet net(network);
  detect::internal::init_head_biases(net);
  detect::internal::save_model(net, {{"trained", false}}, path);
}

TrainResult train_detector(const DetectorTrainOptions& o,
                           const std::function<void(const std::string&)>& log) {
  if (std::string why = o.validate(); !why.empty()) {
    throw std::invalid_argument("train detector: " + why);
  }
  torch::set_num_threads(o.threads);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<detect::BoxSize> sizes;
  Data train = open_all(o.train_data, &sizes, log);
  if (train.samples.empty()) throw std::runtime_error("train detector: no training images");
  Data val;
  if (!o.val_data.empty()) val = open_all(o.val_data, nullptr, log);
  log("training data: " + std::to_string(train.samples.size()) + " images, " +
      std::to_string(train.boxes) + " boxes in " + std::to_string(train.sets.size()) +
      " datasets; validation: " + std::to_string(val.samples.size()) + " images");

  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec) throw std::runtime_error(o.out.string() + ": cannot create: " + ec.message());
  const fs::path ckpt_dir = o.out / "checkpoint";
  Checkpoint state;
  YoloNet net{nullptr};
  if (o.resume) {
    nlohmann::json records;
    static_cast<internal::TrainPosition&>(state) = internal::load_position(ckpt_dir, records);
    net = detect::internal::load_model(ckpt_dir / "model.pt").net;
    for (const auto& r : records) state.records.push_back(record_from_json(r));
    log("resuming from " + ckpt_dir.string() + " at epoch " + std::to_string(state.epoch + 1) +
        ", step " + std::to_string(state.global_step));
  } else if (!o.init_model.empty()) {
    net = detect::internal::load_model(o.init_model).net;
    log("initial weights from " + o.init_model.string() + " (" + net->config.name + ")");
  } else {
    detect::NetworkConfig cfg = o.network;
    if (o.anchors_from_data) {
      if (sizes.empty()) throw std::runtime_error("train detector: the training data has no boxes");
      std::vector<detect::BoxSize> tall;
      for (const auto& s : sizes)
        if (s.height >= o.anchor_min_height_px) tall.push_back(s);
      // A set of only tiny cones still gets anchors, from all of its boxes.
      if (tall.size() < sizes.size() / 10 + 1) tall = sizes;
      const auto a = detect::kmeans_anchors(tall, cfg.num_heads * cfg.anchors_per_head, o.seed);
      const int needed = cfg.num_heads * cfg.anchors_per_head;
      if (static_cast<int>(a.anchors.size()) == needed) {
        cfg.anchors = a.anchors;
      } else if (static_cast<int>(cfg.anchors.size()) != needed) {
        throw std::invalid_argument(
            "train detector: k-means found only " + std::to_string(a.anchors.size()) +
            " distinct box sizes in the training data for the " + std::to_string(needed) +
            " anchors of " + std::to_string(cfg.num_heads) +
            " heads; use more data or fewer heads (network.num_heads, network.anchors_per_head)");
      }
      std::string s;
      for (const auto& an : cfg.anchors) s += " " + fmt(an.width, 1) + "x" + fmt(an.height, 1);
      log("anchors (k-means, mean IoU " + fmt(a.mean_best_iou, 3) + "):" + s);
    }
    if (std::string why = cfg.validate(); !why.empty()) {
      throw std::invalid_argument("train detector: network: " + why);
    }
    torch::manual_seed(o.seed);
    net = YoloNet(cfg);
    detect::internal::init_head_biases(net);
  }
  if (o.gains.neighbour_cells && net->config.xy_scale < 2) {
    // A neighbour cell's target offset lies in (-0.5, 1.5), out of a narrower decoding's reach.
    net->config.xy_scale = 2;
    log("loss.neighbour_cells: centre offsets decoded in (-0.5, 1.5) (network xy_scale 2)");
  }
  net->train();
  // The moving average starts at the initial weights; on resume it is the checkpoint's.
  YoloNet average{nullptr};
  if (o.ema_decay > 0) {
    if (o.resume && fs::exists(ckpt_dir / kAverageFile)) {
      average = detect::internal::load_model(ckpt_dir / kAverageFile).net;
    } else {
      if (o.resume)
        log("the checkpoint has no " + std::string(kAverageFile) +
            ": the weights' moving average starts at its weights");
      average = copy_of(net);
    }
    average->train();
  }
  const detect::NetworkConfig& cfg = net->config;
  log("network '" + cfg.name + "': " + fmt(cfg.gflops(cfg.input_width, cfg.input_height), 2) +
      " GFLOP at " + std::to_string(cfg.input_width) + "x" + std::to_string(cfg.input_height));
  auto opt = make_optimizer(o, net);
  if (o.resume) internal::load_optimizer(ckpt_dir, *opt);
  {
    nlohmann::json j = {
        {"train_data", nlohmann::json::array()},
        {"val_data", nlohmann::json::array()},
        {"network", detect::to_json(cfg)},
        {"optimizer", o.optimizer},
        {"learning_rate", o.learning_rate},
        {"weight_decay", o.weight_decay},
        {"epochs", o.epochs},
        {"batch_size", o.batch_size},
        {"seed", o.seed},
        {"threads", o.threads},
        {"gains",
         {{"cls", o.gains.cls},
          {"bg", o.gains.bg},
          {"fg", o.gains.fg},
          {"xy", o.gains.xy},
          {"wh", o.gains.wh},
          {"iou", o.gains.iou},
          {"ignore_iou", o.gains.ignore_iou},
          {"extra_anchor_iou", o.gains.extra_anchor_iou},
          {"neighbour_cells", o.gains.neighbour_cells},
          {"iou_objectness", o.gains.iou_objectness}}},
        {"anchor_min_height_px", o.anchor_min_height_px},
        {"ema_decay", o.ema_decay},
        {"augment", o.augment.enabled},
        {"augment_distractor_probability", o.augment.distractor_probability},
        {"augment_haze_probability", o.augment.haze_probability},
        {"augment_mosaic_probability", o.augment.mosaic_probability},
        {"augment_camera_response_probability", o.augment.camera_response_probability},
        {"augment_white_balance", o.augment.white_balance},
        {"augment_max_gamma", o.augment.max_gamma},
        {"augment_motion_blur_probability", o.augment.motion_blur_probability},
        {"augment_max_motion_blur_px", o.augment.max_motion_blur_px}};
    for (const auto& d : o.train_data) j["train_data"].push_back(d.string());
    for (const auto& d : o.val_data) j["val_data"].push_back(d.string());
    internal::write_text_atomic(o.out / "options.json", j.dump(2));
  }

  const int n = static_cast<int>(train.samples.size());
  const int per_epoch = std::max(1, n / o.batch_size);  // drop the last partial batch
  const int total = per_epoch * o.epochs;
  const nlohmann::json meta = {{"trained", true}, {"train_images", n}};
  double run_start = state.seconds;
  auto elapsed = [&] {
    return run_start + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  int steps_this_run = 0;
  const auto rate_t0 = std::chrono::steady_clock::now();
  for (int epoch = state.epoch; epoch < o.epochs; ++epoch) {
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    core::Rng shuffle(core::Rng::derive(o.seed, 0x5417, static_cast<std::uint64_t>(epoch)));
    for (int i = n - 1; i > 0; --i) std::swap(order[i], order[shuffle.uniform_int(0, i)]);
    double sums[7] = {0, 0, 0, 0, 0, 0, 0};
    int counted = 0;
    for (int b = state.step_in_epoch; b < per_epoch; ++b) {
      std::vector<cv::Mat> images;
      std::vector<std::vector<io::YoloBox>> truth;
      for (int k = 0; k < o.batch_size; ++k) {
        const int si = order[b * o.batch_size + k];
        const SampleRef& ref = train.samples[si];
        auto s = io::load_yolo_sample(train.sets[ref.dataset], ref.index);
        if (!s) {
          log("skipping: " + s.error().message);
          continue;
        }
        core::Rng rng(core::Rng::derive(o.seed, static_cast<std::uint64_t>(epoch),
                                        static_cast<std::uint64_t>(si)));
        AugmentedSample a;
        if (o.augment.enabled && o.augment.mosaic_probability > 0 &&
            rng.bernoulli(o.augment.mosaic_probability)) {
          a = mosaic_sample(train, *s, cfg, o.augment, rng, log);
        } else {
          a = augment(s->image, s->boxes, cfg.input_width, cfg.input_height, o.augment, rng);
        }
        images.push_back(a.image);
        truth.push_back(std::move(a.boxes));
      }
      if (images.empty()) continue;
      const double lr = learning_rate_at(o, state.global_step, total);
      set_lr(*opt, lr);
      // Channels-last lets oneDNN skip a layout reorder at every convolution (~1.4x here).
      const torch::Tensor x = detect::internal::images_to_tensor(images, cfg.max_stride())
                                  .contiguous(torch::MemoryFormat::ChannelsLast);
      internal::LossTerms L = internal::yolo_loss(net->forward(x), truth, cfg, o.gains);
      opt->zero_grad();
      L.total.backward();
      opt->step();
      if (average) {
        internal::update_average(*average, *net,
                                 internal::average_decay_at(o.ema_decay, state.global_step));
      }
      const double vals[7] = {L.total.item<double>(), L.xy.item<double>(), L.wh.item<double>(),
                              L.cls.item<double>(),   L.fg.item<double>(), L.bg.item<double>(),
                              L.iou.item<double>()};
      if (!std::isfinite(vals[0])) {
        throw std::runtime_error("train detector: the loss diverged (not finite) at step " +
                                 std::to_string(state.global_step) + "; lower --learning-rate");
      }
      for (int t = 0; t < 7; ++t) sums[t] += vals[t];
      ++counted;
      ++state.global_step;
      ++steps_this_run;
      state.step_in_epoch = b + 1;
      if (state.global_step % o.log_every == 0 || state.global_step == total) {
        const double dt =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - rate_t0).count();
        const double sps = steps_this_run / std::max(dt, 1e-9);
        log("epoch " + std::to_string(epoch + 1) + "/" + std::to_string(o.epochs) + " step " +
            std::to_string(state.global_step) + "/" + std::to_string(total) + " loss " +
            fmt(vals[0]) + " (xy " + fmt(vals[1]) + " wh " + fmt(vals[2]) + " cls " + fmt(vals[3]) +
            " fg " + fmt(vals[4]) + " bg " + fmt(vals[5], 5) + " iou " + fmt(vals[6]) + ") lr " +
            fmt(lr, 6) + ", " + fmt(sps * o.batch_size, 1) + " img/s, ETA " +
            duration((total - state.global_step) / std::max(sps, 1e-9)));
      }
      if (o.stop_after_steps > 0 && state.global_step >= o.stop_after_steps &&
          state.global_step < total) {
        state.epoch = epoch;
        state.seconds = elapsed();
        save_checkpoint(o.out, net, average, *opt, state, meta);
        log("stopped after " + std::to_string(state.global_step) + " steps (checkpoint in " +
            (o.out / "checkpoint").string() + "; --resume continues)");
        TrainResult partial;
        partial.epochs = state.records;
        partial.steps = state.global_step;
        partial.seconds = elapsed();
        return partial;
      }
      if (state.global_step % o.checkpoint_every == 0) {
        state.epoch = epoch;
        state.seconds = elapsed();
        save_checkpoint(o.out, net, average, *opt, state, meta);
      }
    }
    EpochRecord r;
    r.epoch = epoch + 1;
    r.step = state.global_step;
    r.learning_rate = learning_rate_at(o, std::max(0, state.global_step - 1), total);
    if (counted > 0) {
      r.loss = sums[0] / counted;
      r.loss_xy = sums[1] / counted;
      r.loss_wh = sums[2] / counted;
      r.loss_cls = sums[3] / counted;
      r.loss_fg = sums[4] / counted;
      r.loss_bg = sums[5] / counted;
      r.loss_iou = sums[6] / counted;
    }
    if (!val.samples.empty()) {
      const eval::DetectionMetrics m =
          validate_model(average ? average : net, val, o.val_min_height_px, log);
      r.val_map50 = m.map50;
      r.val_precision = m.precision;
      r.val_recall = m.recall;
    }
    r.seconds = elapsed();
    state.records.push_back(r);
    log("epoch " + std::to_string(r.epoch) + " done: mean loss " + fmt(r.loss) +
        (r.val_map50 >= 0 ? ", validation mAP@0.5 " + fmt(r.val_map50, 3) + " (P " +
                                fmt(r.val_precision, 3) + ", R " + fmt(r.val_recall, 3) + ")"
                          : std::string()) +
        ", " + duration(r.seconds));
    write_csv(o.out / "log.csv", state.records);
    state.epoch = epoch + 1;
    state.step_in_epoch = 0;
    state.seconds = elapsed();
    save_checkpoint(o.out, net, average, *opt, state, meta);
  }
  TrainResult result;
  result.model = o.out / "model.pt";
  nlohmann::json final_meta = meta;
  final_meta["epochs"] = o.epochs;
  final_meta["steps"] = state.global_step;
  final_meta["seed"] = o.seed;
  if (!state.records.empty()) final_meta["val_map50"] = state.records.back().val_map50;
  if (average) final_meta["ema_decay"] = o.ema_decay;
  YoloNet& final_net = average ? average : net;
  final_net->eval();
  detect::internal::save_model(final_net, final_meta, result.model);
  result.epochs = state.records;
  result.steps = state.global_step;
  result.seconds = elapsed();
  log("wrote " + result.model.string() + " after " + std::to_string(result.steps) + " steps, " +
      duration(result.seconds));
  return result;
}

void load_train_config(const fs::path& file, DetectorTrainOptions& o) {
  using internal::yaml_scalar;
  const std::string f = file.string();
  const YAML::Node root = internal::load_yaml_mapping(f);
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    const YAML::Node& v = kv.second;
    if (key == "network") {
      if (!v.IsMap()) throw core::ConfigError(f, key, "must be a mapping");
      if (v["preset"]) {
        try {
          o.network =
              detect::network_preset(yaml_scalar<std::string>(v["preset"], f, "network.preset"));
        } catch (const std::invalid_argument& e) {
          throw core::ConfigError(f, "network.preset", e.what());
        }
      }
      for (const auto& nk : v) {
        const std::string k = nk.first.as<std::string>(), full = "network." + k;
        if (k == "preset") continue;
        if (k == "stem_channels")
          o.network.stem_channels = yaml_scalar<int>(nk.second, f, full);
        else if (k == "stem_stride")
          o.network.stem_stride = yaml_scalar<int>(nk.second, f, full);
        else if (k == "neck_convs")
          o.network.neck_convs = yaml_scalar<int>(nk.second, f, full);
        else if (k == "num_heads")
          o.network.num_heads = yaml_scalar<int>(nk.second, f, full);
        else if (k == "anchors_per_head")
          o.network.anchors_per_head = yaml_scalar<int>(nk.second, f, full);
        else if (k == "stages") {
          o.network.stages.clear();
          for (const auto& s : nk.second) {
            if (!s.IsSequence() || s.size() != 2) {
              throw core::ConfigError(f, full, "each stage is [channels, blocks]");
            }
            o.network.stages.push_back(
                {yaml_scalar<int>(s[0], f, full), yaml_scalar<int>(s[1], f, full)});
          }
        } else if (k == "input_width")
          o.network.input_width = yaml_scalar<int>(nk.second, f, full);
        else if (k == "input_height")
          o.network.input_height = yaml_scalar<int>(nk.second, f, full);
        else if (k == "xy_scale")
          o.network.xy_scale = yaml_scalar<double>(nk.second, f, full);
        else
          throw core::ConfigError(f, full, "unknown key");
      }
      // The anchors follow num_heads and anchors_per_head: k-means fills them
      // (anchors_from_data), and DetectorTrainOptions::validate says so when that is off.
      if (std::string why = o.network.validate_shape(); !why.empty()) {
        throw core::ConfigError(f, "network", why);
      }
    } else if (key == "loss") {
      for (const auto& lk : v) {
        const std::string k = lk.first.as<std::string>(), full = "loss." + k;
        if (k == "neighbour_cells") {
          o.gains.neighbour_cells = yaml_scalar<bool>(lk.second, f, full);
          continue;
        }
        if (k == "iou_objectness") {
          o.gains.iou_objectness = yaml_scalar<bool>(lk.second, f, full);
          continue;
        }
        const double x = yaml_scalar<double>(lk.second, f, full);
        if (!(x >= 0)) throw core::ConfigError(f, full, "must be >= 0");
        if (k == "cls")
          o.gains.cls = x;
        else if (k == "bg")
          o.gains.bg = x;
        else if (k == "fg")
          o.gains.fg = x;
        else if (k == "xy")
          o.gains.xy = x;
        else if (k == "wh")
          o.gains.wh = x;
        else if (k == "iou")
          o.gains.iou = x;
        else if (k == "ignore_iou")
          o.gains.ignore_iou = x;
        else if (k == "extra_anchor_iou")
          o.gains.extra_anchor_iou = x;
        else
          throw core::ConfigError(f, full, "unknown key");
      }
    } else if (key == "augment") {
      for (const auto& ak : v) {
        const std::string k = ak.first.as<std::string>(), full = "augment." + k;
        auto& a = o.augment;
        if (k == "enabled")
          a.enabled = yaml_scalar<bool>(ak.second, f, full);
        else if (k == "scale_min")
          a.scale_min = yaml_scalar<double>(ak.second, f, full);
        else if (k == "scale_max")
          a.scale_max = yaml_scalar<double>(ak.second, f, full);
        else if (k == "aspect")
          a.aspect = yaml_scalar<double>(ak.second, f, full);
        else if (k == "flip_probability")
          a.flip_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "hue_shift_deg")
          a.hue_shift_deg = yaml_scalar<double>(ak.second, f, full);
        else if (k == "saturation")
          a.saturation = yaml_scalar<double>(ak.second, f, full);
        else if (k == "value")
          a.value = yaml_scalar<double>(ak.second, f, full);
        else if (k == "blur_probability")
          a.blur_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "noise_probability")
          a.noise_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "jpeg_probability")
          a.jpeg_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "occlusion_probability")
          a.occlusion_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "distractor_probability")
          a.distractor_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "max_distractors")
          a.max_distractors = yaml_scalar<int>(ak.second, f, full);
        else if (k == "haze_probability")
          a.haze_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "haze_strength")
          a.haze_strength = yaml_scalar<double>(ak.second, f, full);
        else if (k == "mosaic_probability")
          a.mosaic_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "camera_response_probability")
          a.camera_response_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "white_balance")
          a.white_balance = yaml_scalar<double>(ak.second, f, full);
        else if (k == "max_gamma")
          a.max_gamma = yaml_scalar<double>(ak.second, f, full);
        else if (k == "motion_blur_probability")
          a.motion_blur_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "max_motion_blur_px")
          a.max_motion_blur_px = yaml_scalar<int>(ak.second, f, full);
        else
          throw core::ConfigError(f, full, "unknown key");
      }
      if (std::string why = o.augment.validate(); !why.empty()) {
        throw core::ConfigError(f, "augment", why);
      }
    } else if (key == "optimizer") {
      o.optimizer = yaml_scalar<std::string>(v, f, key);
      if (o.optimizer != "adam" && o.optimizer != "sgd") {
        throw core::ConfigError(f, key, "must be 'adam' or 'sgd'");
      }
    } else if (internal::read_loop_key(key, v, f, o)) {
      continue;
    } else if (key == "anchors_from_data")
      o.anchors_from_data = yaml_scalar<bool>(v, f, key);
    else if (key == "anchor_min_height_px")
      o.anchor_min_height_px = yaml_scalar<double>(v, f, key);
    else if (key == "val_min_height_px")
      o.val_min_height_px = yaml_scalar<double>(v, f, key);
    else if (key == "ema_decay") {
      o.ema_decay = yaml_scalar<double>(v, f, key);
      if (!(o.ema_decay >= 0 && o.ema_decay < 1)) {
        throw core::ConfigError(f, key, "must be in [0, 1) (0: off)");
      }
    } else
      throw core::ConfigError(f, key, "unknown key");
  }
  DetectorTrainOptions check = o;
  if (check.train_data.empty()) check.train_data = {"."};
  if (check.out.empty()) check.out = ".";
  if (std::string why = check.validate(); !why.empty()) throw core::ConfigError(f, "", why);
}

}  // namespace conesight::train
