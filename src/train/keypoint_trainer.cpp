// The keypoint network's trainer: crops cached in memory, jittered windows cut with the
// inference code's cut_crop, soft-argmax in the graph, the paper's loss, Adam.
#include <chrono>
#include <cmath>
#include <fstream>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "conesight/core/random.h"
#include "conesight/io/keypoint_dataset.h"
#include "conesight/keypoints/heatmap.h"
#include "conesight/train/keypoint_training.h"
#include "keypoint_loss.h"
#include "keypoints/keypoint_net.h"
#include "training_util.h"

namespace conesight::train {

namespace fs = std::filesystem;
using internal::duration;
using internal::fmt;
using keypoints::internal::KeypointNet;
using Points = std::array<core::Vec2, core::kNumKeypoints>;

std::string KeypointAugmentOptions::validate() const {
  if (!(crop_shrink >= 0 && crop_shrink < 0.3)) return "crop_shrink: must be in [0, 0.3)";
  if (!(crop_grow >= 0 && crop_grow <= 1)) return "crop_grow: must be in [0, 1]";
  if (!(flip_probability >= 0 && flip_probability <= 1)) {
    return "flip_probability: must be in [0, 1]";
  }
  return photometric.validate();
}

std::string KeypointTrainOptions::validate() const {
  if (std::string why = validate_loop(); !why.empty()) return why;
  if (std::string why = network.validate(); !why.empty()) return "network: " + why;
  if (!(max_cached_scale >= 1)) return "max_cached_scale: must be >= 1";
  if (!(gains.horz >= 0 && gains.vert >= 0)) return "loss gains must be >= 0";
  if (std::string why = augment.validate(); !why.empty()) return "augment: " + why;
  return {};
}

namespace {

struct Crop {
  cv::Mat image;
  Points points;                            // crop pixels of `image`
  int source_width = 0, source_height = 0;  // before any load-time shrink
};

std::vector<Crop> load_crops(const std::vector<fs::path>& dirs, double max_width, double max_height,
                             const std::function<void(const std::string&)>& log,
                             const std::string& what) {
  std::vector<Crop> crops;
  for (const auto& dir : dirs) {
    const io::KeypointDataset ds = io::open_keypoint_dataset(dir);
    for (std::size_t i = 0; i < ds.entries.size(); ++i) {
      auto s = io::load_keypoint_sample(ds, i);
      if (!s) {
        log(what + ": skipping " + s.error().message);
        continue;
      }
      Crop c;
      c.source_width = s->image.cols;
      c.source_height = s->image.rows;
      c.points = s->entry.points;
      const double f =
          std::min(1.0, std::min(max_width / s->image.cols, max_height / s->image.rows));
      if (f < 1.0) {
        const cv::Size size(std::max(1, static_cast<int>(std::lround(s->image.cols * f))),
                            std::max(1, static_cast<int>(std::lround(s->image.rows * f))));
        cv::resize(s->image, c.image, size, 0, 0, cv::INTER_AREA);
        const double fx = static_cast<double>(size.width) / s->image.cols;
        const double fy = static_cast<double>(size.height) / s->image.rows;
        for (auto& p : c.points) p = {(p.x() + 0.5) * fx - 0.5, (p.y() + 0.5) * fy - 0.5};
      } else {
        c.image = s->image;
      }
      crops.push_back(std::move(c));
    }
  }
  return crops;
}

/// A training (or, with augmentation off, validation) sample at the input size: image and
/// points in input pixels.
struct Sample {
  cv::Mat image;
  Points points;
};

Sample make_sample(const Crop& c, const keypoints::KeypointNetworkConfig& net,
                   const KeypointAugmentOptions& a, core::Rng& rng) {
  const double w = c.image.cols, h = c.image.rows;
  // Window edges (pixel-edge coordinates: the crop spans [0, w] x [0, h]).
  double x0 = 0, x1 = w, y0 = 0, y1 = h;
  if (a.enabled) {
    auto move = [&](double size) { return rng.uniform(-a.crop_shrink, a.crop_grow) * size; };
    x0 -= move(w);
    x1 += move(w);
    y0 -= move(h);
    y1 += move(h);
  }
  keypoints::CropWindow win;
  win.origin = {x0, y0};
  win.scale = {net.input_width / (x1 - x0), net.input_height / (y1 - y0)};
  Sample s;
  s.image = keypoints::cut_crop(c.image, win, net.input_width, net.input_height);
  for (int k = 0; k < core::kNumKeypoints; ++k) s.points[k] = win.to_input(c.points[k]);
  if (a.enabled && rng.bernoulli(a.flip_probability)) {
    cv::flip(s.image, s.image, 1);
    for (auto& p : s.points) p.x() = net.input_width - 1 - p.x();
    // Mirroring swaps the left and right points of each pair.
    for (int k = 1; k < core::kNumKeypoints; k += 2) std::swap(s.points[k], s.points[k + 1]);
  }
  if (a.enabled) augment_photometric(s.image, a.photometric, rng);
  return s;
}

/// [B, 7, 2] target in fractions of the input.
torch::Tensor targets(const std::vector<Sample>& batch, const keypoints::KeypointNetworkConfig& n) {
  torch::Tensor t = torch::empty({static_cast<long>(batch.size()), core::kNumKeypoints, 2});
  auto acc = t.accessor<float, 3>();
  for (std::size_t i = 0; i < batch.size(); ++i) {
    for (int k = 0; k < core::kNumKeypoints; ++k) {
      acc[i][k][0] = static_cast<float>(batch[i].points[k].x() / n.input_width);
      acc[i][k][1] = static_cast<float>(batch[i].points[k].y() / n.input_height);
    }
  }
  return t;
}

torch::Tensor predict(KeypointNet& net, const std::vector<Sample>& batch) {
  std::vector<cv::Mat> images;
  for (const auto& s : batch) images.push_back(s.image);
  const auto& c = net->config;
  const torch::Tensor x =
      keypoints::internal::crops_to_tensor(images, c.input_width, c.input_height);
  const torch::Tensor p =
      keypoints::internal::soft_argmax_tensor(net->forward(x), c.heatmap_stride);
  return p / torch::tensor({static_cast<float>(c.input_width), static_cast<float>(c.input_height)});
}

struct ValScore {
  double mean_error_norm = 0, pck05 = 0;
};

/// Mean point error over the validation crops, in fractions of each crop's height.
ValScore validate_model(KeypointNet& net, const std::vector<Crop>& crops) {
  net->eval();
  c10::InferenceMode guard;
  const auto& cfg = net->config;
  KeypointAugmentOptions none;
  none.enabled = false;
  core::Rng unused(0);
  double sum = 0;
  int n = 0, within = 0;
  for (std::size_t b = 0; b < crops.size(); b += 64) {
    std::vector<Sample> batch;
    for (std::size_t i = b; i < std::min(crops.size(), b + 64); ++i) {
      batch.push_back(make_sample(crops[i], cfg, none, unused));
    }
    const torch::Tensor p = predict(net, batch).contiguous();
    auto acc = p.accessor<float, 3>();
    for (std::size_t i = 0; i < batch.size(); ++i) {
      const Crop& c = crops[b + i];
      for (int k = 0; k < core::kNumKeypoints; ++k) {
        // Fractions of the input are fractions of the crop: back to crop pixels.
        const double dx = (acc[i][k][0] * cfg.input_width - batch[i].points[k].x()) * c.image.cols /
                          cfg.input_width;
        const double dy = (acc[i][k][1] * cfg.input_height - batch[i].points[k].y()) *
                          c.image.rows / cfg.input_height;
        const double e = std::hypot(dx, dy) / c.image.rows;
        sum += e;
        within += e <= 0.05;
        ++n;
      }
    }
  }
  net->train();
  return {n ? sum / n : 0.0, n ? static_cast<double>(within) / n : 0.0};
}

/// Mean keypoint layout of the crops, as fractions of the crop (edges at 0 and 1): the
/// constant baseline of `eval keypoints`.
nlohmann::json mean_layout(const std::vector<Crop>& crops) {
  std::vector<double> sx(core::kNumKeypoints, 0), sy(core::kNumKeypoints, 0);
  for (const auto& c : crops) {
    for (int k = 0; k < core::kNumKeypoints; ++k) {
      sx[k] += (c.points[k].x() + 0.5) / c.image.cols;
      sy[k] += (c.points[k].y() + 0.5) / c.image.rows;
    }
  }
  nlohmann::json j = nlohmann::json::array();
  for (int k = 0; k < core::kNumKeypoints; ++k) {
    j.push_back({sx[k] / std::max<std::size_t>(1, crops.size()),
                 sy[k] / std::max<std::size_t>(1, crops.size())});
  }
  return j;
}

nlohmann::json record_json(const KeypointEpochRecord& r) {
  return {{"epoch", r.epoch},
          {"step", r.step},
          {"seconds", r.seconds},
          {"lr", r.learning_rate},
          {"loss", r.loss},
          {"loss_coord", r.loss_coord},
          {"loss_horz", r.loss_horz},
          {"loss_vert", r.loss_vert},
          {"val_mean_error_norm", r.val_mean_error_norm},
          {"val_pck05", r.val_pck05}};
}

KeypointEpochRecord record_from_json(const nlohmann::json& j) {
  KeypointEpochRecord r;
  r.epoch = j.at("epoch");
  r.step = j.at("step");
  r.seconds = j.at("seconds");
  r.learning_rate = j.at("lr");
  r.loss = j.at("loss");
  r.loss_coord = j.at("loss_coord");
  r.loss_horz = j.at("loss_horz");
  r.loss_vert = j.at("loss_vert");
  r.val_mean_error_norm = j.at("val_mean_error_norm");
  r.val_pck05 = j.at("val_pck05");
  return r;
}

void write_csv(const fs::path& path, const std::vector<KeypointEpochRecord>& rows) {
  std::ostringstream out;
  out << "epoch,step,seconds,lr,loss,loss_coord,loss_horz,loss_vert,val_mean_error_norm,"
         "val_pck05\n";
  for (const auto& r : rows) {
    out << r.epoch << ',' << r.step << ',' << fmt(r.seconds, 1) << ',' << r.learning_rate << ','
        << fmt(r.loss, 7) << ',' << fmt(r.loss_coord, 7) << ',' << fmt(r.loss_horz, 6) << ','
        << fmt(r.loss_vert, 6) << ',' << fmt(r.val_mean_error_norm, 5) << ',' << fmt(r.val_pck05, 4)
        << '\n';
  }
  internal::write_text_atomic(path, out.str());
}

/// Where the run stands and what its epochs gave.
struct State : internal::TrainPosition {
  std::vector<KeypointEpochRecord> records;
};

void save_checkpoint(const fs::path& out, KeypointNet& net, torch::optim::Optimizer& opt,
                     const State& st, const nlohmann::json& meta) {
  nlohmann::json recs = nlohmann::json::array();
  for (const auto& r : st.records) recs.push_back(record_json(r));
  internal::save_train_checkpoint(
      out,
      [&](const fs::path& model) { keypoints::internal::save_keypoint_model(net, meta, model); },
      opt, st, recs);
}

}  // namespace

KeypointTrainResult train_keypoints(const KeypointTrainOptions& o,
                                    const std::function<void(const std::string&)>& log) {
  if (std::string why = o.validate(); !why.empty()) {
    throw std::invalid_argument("train keypoints: " + why);
  }
  torch::set_num_threads(o.threads);
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path ckpt_dir = o.out / "checkpoint";
  KeypointNet net{nullptr};
  State st;
  if (o.resume) {
    nlohmann::json records;
    static_cast<internal::TrainPosition&>(st) = internal::load_position(ckpt_dir, records);
    net = keypoints::internal::load_keypoint_model(ckpt_dir / "model.pt").net;
    for (const auto& r : records) st.records.push_back(record_from_json(r));
    log("resuming from " + ckpt_dir.string() + " at epoch " + std::to_string(st.epoch + 1) +
        ", step " + std::to_string(st.global_step));
  } else if (!o.init_model.empty()) {
    net = keypoints::internal::load_keypoint_model(o.init_model).net;
    log("initial weights from " + o.init_model.string() + " (" + net->config.name + ")");
  } else {
    torch::manual_seed(o.seed);
    net = KeypointNet(o.network);
  }
  const keypoints::KeypointNetworkConfig& cfg = net->config;
  const double cache_w = o.max_cached_scale * cfg.input_width;
  const double cache_h = o.max_cached_scale * cfg.input_height;
  std::vector<Crop> train = load_crops(o.train_data, cache_w, cache_h, log, "training data");
  if (train.empty()) throw std::runtime_error("train keypoints: no training crops");
  std::vector<Crop> val = load_crops(o.val_data, cache_w, cache_h, log, "validation data");
  log("training data: " + std::to_string(train.size()) +
      " crops; validation: " + std::to_string(val.size()) + " crops; network '" + cfg.name + "' " +
      fmt(cfg.mflops(), 1) + " MFLOP per " + std::to_string(cfg.input_width) + "x" +
      std::to_string(cfg.input_height) + " crop");
  net->train();

  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec) throw std::runtime_error(o.out.string() + ": cannot create: " + ec.message());
  torch::optim::Adam opt(net->parameters(),
                         torch::optim::AdamOptions(o.learning_rate).weight_decay(o.weight_decay));
  if (o.resume) internal::load_optimizer(ckpt_dir, opt);
  {
    nlohmann::json j = {{"train_data", nlohmann::json::array()},
                        {"val_data", nlohmann::json::array()},
                        {"network", keypoints::internal::to_json(cfg)},
                        {"learning_rate", o.learning_rate},
                        {"weight_decay", o.weight_decay},
                        {"epochs", o.epochs},
                        {"batch_size", o.batch_size},
                        {"seed", o.seed},
                        {"threads", o.threads},
                        {"gains", {{"horz", o.gains.horz}, {"vert", o.gains.vert}}},
                        {"augment",
                         {{"enabled", o.augment.enabled},
                          {"crop_shrink", o.augment.crop_shrink},
                          {"crop_grow", o.augment.crop_grow},
                          {"flip_probability", o.augment.flip_probability}}}};
    for (const auto& d : o.train_data) j["train_data"].push_back(d.string());
    for (const auto& d : o.val_data) j["val_data"].push_back(d.string());
    internal::write_text_atomic(o.out / "options.json", j.dump(2));
  }
  const nlohmann::json meta = {
      {"trained", true}, {"train_crops", train.size()}, {"mean_layout", mean_layout(train)}};

  const int n = static_cast<int>(train.size());
  const int per_epoch = std::max(1, n / o.batch_size);
  const int total = per_epoch * o.epochs;
  const double run_start = st.seconds;
  auto elapsed = [&] {
    return run_start + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  int steps_this_run = 0;
  const auto rate_t0 = std::chrono::steady_clock::now();
  for (int epoch = st.epoch; epoch < o.epochs; ++epoch) {
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    core::Rng shuffle(core::Rng::derive(o.seed, 0x6b70, static_cast<std::uint64_t>(epoch)));
    for (int i = n - 1; i > 0; --i) std::swap(order[i], order[shuffle.uniform_int(0, i)]);
    double sums[4] = {0, 0, 0, 0};
    int counted = 0;
    for (int b = st.step_in_epoch; b < per_epoch; ++b) {
      std::vector<Sample> batch;
      for (int k = 0; k < std::min(o.batch_size, n); ++k) {
        const int si = order[(b * o.batch_size + k) % n];
        core::Rng rng(core::Rng::derive(o.seed, static_cast<std::uint64_t>(epoch) + 0x100,
                                        static_cast<std::uint64_t>(si)));
        batch.push_back(make_sample(train[si], cfg, o.augment, rng));
      }
      const double lr =
          internal::learning_rate_at(o.learning_rate, o.warmup_steps, st.global_step, total);
      internal::set_lr(opt, lr);
      internal::KeypointLossTerms L =
          internal::keypoint_loss(predict(net, batch), targets(batch, cfg), o.gains);
      opt.zero_grad();
      L.total.backward();
      opt.step();
      const double vals[4] = {L.total.item<double>(), L.coord.item<double>(), L.horz.item<double>(),
                              L.vert.item<double>()};
      if (!std::isfinite(vals[0])) {
        throw std::runtime_error("train keypoints: the loss diverged (not finite) at step " +
                                 std::to_string(st.global_step) + "; lower --learning-rate");
      }
      for (int t = 0; t < 4; ++t) sums[t] += vals[t];
      ++counted;
      ++st.global_step;
      ++steps_this_run;
      st.step_in_epoch = b + 1;
      if (st.global_step % o.log_every == 0 || st.global_step == total) {
        const double dt =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - rate_t0).count();
        const double sps = steps_this_run / std::max(dt, 1e-9);
        // RMS point error in input pixels, from the coordinate MSE (fractions of the input).
        const double rms_px = std::sqrt(2 * vals[1]) * cfg.input_height;
        log("epoch " + std::to_string(epoch + 1) + "/" + std::to_string(o.epochs) + " step " +
            std::to_string(st.global_step) + "/" + std::to_string(total) + " loss " +
            fmt(vals[0], 6) + " (coord " + fmt(vals[1], 6) + " ~" + fmt(rms_px, 2) +
            " px rms, horz " + fmt(vals[2], 5) + " vert " + fmt(vals[3], 5) + ") lr " + fmt(lr, 6) +
            ", " + fmt(sps * o.batch_size, 0) + " crops/s, ETA " +
            duration((total - st.global_step) / std::max(sps, 1e-9)));
      }
      const bool stop =
          o.stop_after_steps > 0 && st.global_step >= o.stop_after_steps && st.global_step < total;
      if (stop || st.global_step % o.checkpoint_every == 0) {
        st.epoch = epoch;
        st.seconds = elapsed();
        save_checkpoint(o.out, net, opt, st, meta);
      }
      if (stop) {
        log("stopped after " + std::to_string(st.global_step) + " steps (checkpoint in " +
            ckpt_dir.string() + "; --resume continues)");
        KeypointTrainResult partial;
        partial.epochs = st.records;
        partial.steps = st.global_step;
        partial.seconds = elapsed();
        return partial;
      }
    }
    KeypointEpochRecord r;
    r.epoch = epoch + 1;
    r.step = st.global_step;
    r.learning_rate = internal::learning_rate_at(o.learning_rate, o.warmup_steps,
                                                 std::max(0, st.global_step - 1), total);
    if (counted > 0) {
      r.loss = sums[0] / counted;
      r.loss_coord = sums[1] / counted;
      r.loss_horz = sums[2] / counted;
      r.loss_vert = sums[3] / counted;
    }
    if (!val.empty()) {
      const ValScore v = validate_model(net, val);
      r.val_mean_error_norm = v.mean_error_norm;
      r.val_pck05 = v.pck05;
    }
    r.seconds = elapsed();
    st.records.push_back(r);
    log("epoch " + std::to_string(r.epoch) + " done: mean loss " + fmt(r.loss, 6) +
        (r.val_mean_error_norm >= 0 ? ", validation error " + fmt(r.val_mean_error_norm, 4) +
                                          " of the crop height (PCK@5% " + fmt(r.val_pck05, 3) + ")"
                                    : std::string()) +
        ", " + duration(r.seconds));
    write_csv(o.out / "log.csv", st.records);
    st.epoch = epoch + 1;
    st.step_in_epoch = 0;
    st.seconds = elapsed();
    save_checkpoint(o.out, net, opt, st, meta);
  }
  KeypointTrainResult result;
  result.model = o.out / "model.pt";
  nlohmann::json final_meta = meta;
  final_meta["epochs"] = o.epochs;
  final_meta["steps"] = st.global_step;
  final_meta["seed"] = o.seed;
  if (!st.records.empty())
    final_meta["val_mean_error_norm"] = st.records.back().val_mean_error_norm;
  net->eval();
  keypoints::internal::save_keypoint_model(net, final_meta, result.model);
  result.epochs = st.records;
  result.steps = st.global_step;
  result.seconds = elapsed();
  log("wrote " + result.model.string() + " after " + std::to_string(result.steps) + " steps, " +
      duration(result.seconds));
  return result;
}

void load_keypoint_train_config(const fs::path& file, KeypointTrainOptions& o) {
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
          o.network = keypoints::keypoint_network_preset(
              yaml_scalar<std::string>(v["preset"], f, "network.preset"));
        } catch (const std::invalid_argument& e) {
          throw core::ConfigError(f, "network.preset", e.what());
        }
      }
      for (const auto& nk : v) {
        const std::string k = nk.first.as<std::string>(), full = "network." + k;
        auto& n = o.network;
        if (k == "preset") continue;
        if (k == "input_width")
          n.input_width = yaml_scalar<int>(nk.second, f, full);
        else if (k == "input_height")
          n.input_height = yaml_scalar<int>(nk.second, f, full);
        else if (k == "stem_channels")
          n.stem_channels = yaml_scalar<int>(nk.second, f, full);
        else if (k == "stage_channels")
          n.stage_channels = yaml_scalar<std::vector<int>>(nk.second, f, full);
        else if (k == "blocks_per_stage")
          n.blocks_per_stage = yaml_scalar<int>(nk.second, f, full);
        else if (k == "heatmap_stride")
          n.heatmap_stride = yaml_scalar<int>(nk.second, f, full);
        else
          throw core::ConfigError(f, full, "unknown key");
      }
      if (std::string why = o.network.validate(); !why.empty()) {
        throw core::ConfigError(f, "network", why);
      }
    } else if (key == "loss") {
      for (const auto& lk : v) {
        const std::string k = lk.first.as<std::string>(), full = "loss." + k;
        const double x = yaml_scalar<double>(lk.second, f, full);
        if (!(x >= 0)) throw core::ConfigError(f, full, "must be >= 0");
        if (k == "horz")
          o.gains.horz = x;
        else if (k == "vert")
          o.gains.vert = x;
        else
          throw core::ConfigError(f, full, "unknown key");
      }
    } else if (key == "augment") {
      for (const auto& ak : v) {
        const std::string k = ak.first.as<std::string>(), full = "augment." + k;
        auto& a = o.augment;
        auto& p = o.augment.photometric;
        if (k == "enabled")
          a.enabled = yaml_scalar<bool>(ak.second, f, full);
        else if (k == "crop_shrink")
          a.crop_shrink = yaml_scalar<double>(ak.second, f, full);
        else if (k == "crop_grow")
          a.crop_grow = yaml_scalar<double>(ak.second, f, full);
        else if (k == "flip_probability")
          a.flip_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "hue_shift_deg")
          p.hue_shift_deg = yaml_scalar<double>(ak.second, f, full);
        else if (k == "saturation")
          p.saturation = yaml_scalar<double>(ak.second, f, full);
        else if (k == "value")
          p.value = yaml_scalar<double>(ak.second, f, full);
        else if (k == "blur_probability")
          p.blur_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "noise_probability")
          p.noise_probability = yaml_scalar<double>(ak.second, f, full);
        else if (k == "jpeg_probability")
          p.jpeg_probability = yaml_scalar<double>(ak.second, f, full);
        else
          throw core::ConfigError(f, full, "unknown key");
      }
      if (std::string why = o.augment.validate(); !why.empty()) {
        throw core::ConfigError(f, "augment", why);
      }
    } else if (internal::read_loop_key(key, v, f, o)) {
      continue;
    } else if (key == "max_cached_scale")
      o.max_cached_scale = yaml_scalar<double>(v, f, key);
    else
      throw core::ConfigError(f, key, "unknown key");
  }
  KeypointTrainOptions check = o;
  if (check.train_data.empty()) check.train_data = {"."};
  if (check.out.empty()) check.out = ".";
  if (std::string why = check.validate(); !why.empty()) throw core::ConfigError(f, "", why);
}

}  // namespace conesight::train
