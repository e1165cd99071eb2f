#include "training_util.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace conesight::train::internal {

namespace fs = std::filesystem;

std::string fmt(double v, int precision) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(precision) << v;
  return s.str();
}

std::string duration(double s) {
  const int m = static_cast<int>(s / 60);
  return m >= 60 ? std::to_string(m / 60) + "h" + std::to_string(m % 60) + "m"
                 : std::to_string(m) + "m" + std::to_string(static_cast<int>(s) % 60) + "s";
}

double learning_rate_at(double peak, int warmup, int step, int total) {
  if (step < warmup) return peak * (step + 1) / (warmup + 1);
  const double t = total > warmup ? static_cast<double>(step - warmup) / (total - warmup) : 1.0;
  return peak * (0.05 + 0.95 * 0.5 * (1 + std::cos(M_PI * std::min(1.0, t))));
}

void set_lr(torch::optim::Optimizer& opt, double lr) {
  for (auto& g : opt.param_groups()) g.options().set_lr(lr);
}

void write_checkpoint_dir(const fs::path& out, const std::function<void(const fs::path&)>& write) {
  const fs::path tmp = out / "checkpoint.tmp", dst = out / "checkpoint";
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  write(tmp);
  const fs::path old = out / "checkpoint.old";
  fs::remove_all(old);
  std::error_code ec;
  fs::rename(dst, old, ec);  // absent on the first checkpoint
  fs::rename(tmp, dst);
  fs::remove_all(old);
}

void write_text_atomic(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << text;
    if (!out) throw std::runtime_error(path.string() + ": cannot write");
  }
  fs::rename(tmp, path);
}

YAML::Node load_yaml_mapping(const std::string& f) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(f);
  } catch (const YAML::BadFile&) {
    throw core::ConfigError(f, "", "cannot read the file");
  } catch (const YAML::Exception& e) {
    throw core::ConfigError(f, "", std::string("not valid YAML: ") + e.what());
  }
  if (!root.IsMap()) throw core::ConfigError(f, "", "must be a mapping of keys");
  return root;
}

bool read_loop_key(const std::string& key, const YAML::Node& v, const std::string& f,
                   TrainLoopOptions& o) {
  if (key == "learning_rate")
    o.learning_rate = yaml_scalar<double>(v, f, key);
  else if (key == "weight_decay")
    o.weight_decay = yaml_scalar<double>(v, f, key);
  else if (key == "warmup_steps")
    o.warmup_steps = yaml_scalar<int>(v, f, key);
  else if (key == "epochs")
    o.epochs = yaml_scalar<int>(v, f, key);
  else if (key == "batch_size")
    o.batch_size = yaml_scalar<int>(v, f, key);
  else if (key == "checkpoint_every")
    o.checkpoint_every = yaml_scalar<int>(v, f, key);
  else if (key == "log_every")
    o.log_every = yaml_scalar<int>(v, f, key);
  else if (key == "seed")
    o.seed = yaml_scalar<std::uint64_t>(v, f, key);
  else if (key == "threads")
    o.threads = yaml_scalar<int>(v, f, key);
  else
    return false;
  return true;
}

double average_decay_at(double decay, int step) {
  return std::min(decay, (1.0 + step) / (10.0 + step));
}

void update_average(torch::nn::Module& average, const torch::nn::Module& live, double d) {
  torch::NoGradGuard no_grad;
  const auto blend = [d](std::vector<torch::Tensor> a, std::vector<torch::Tensor> b,
                         const char* what) {
    if (a.size() != b.size()) {
      throw std::invalid_argument(std::string("update_average: the modules' ") + what +
                                  " differ in number");
    }
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (!a[i].sizes().equals(b[i].sizes())) {
        throw std::invalid_argument(std::string("update_average: ") + what + " " +
                                    std::to_string(i) + " differs in shape");
      }
      if (a[i].is_floating_point()) {
        a[i].mul_(d).add_(b[i].detach(), 1.0 - d);
      } else {
        a[i].copy_(b[i]);
      }
    }
  };
  blend(average.parameters(), live.parameters(), "parameters");
  blend(average.buffers(), live.buffers(), "buffers");
}

void save_train_checkpoint(const fs::path& out,
                           const std::function<void(const fs::path&)>& write_model,
                           torch::optim::Optimizer& opt, const TrainPosition& p,
                           const nlohmann::json& records) {
  write_checkpoint_dir(out, [&](const fs::path& dir) {
    write_model(dir / "model.pt");
    torch::serialize::OutputArchive oa;
    opt.save(oa);
    oa.save_to((dir / "optimizer.pt").string());
    std::ofstream(dir / "state.json") << nlohmann::json{
        {"epoch", p.epoch},
        {"step_in_epoch", p.step_in_epoch},
        {"global_step", p.global_step},
        {"seconds", p.seconds},
        {"records", records}}.dump(2);
  });
}

TrainPosition load_position(const fs::path& dir, nlohmann::json& records) {
  if (!fs::exists(dir / "state.json")) {
    throw std::runtime_error(dir.string() + ": no checkpoint to resume from");
  }
  std::ifstream in(dir / "state.json");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
    TrainPosition p;
    p.epoch = j.at("epoch");
    p.step_in_epoch = j.at("step_in_epoch");
    p.global_step = j.at("global_step");
    p.seconds = j.at("seconds");
    records = j.at("records");
    return p;
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error((dir / "state.json").string() +
                             ": corrupt checkpoint state: " + e.what());
  }
}

void load_optimizer(const fs::path& dir, torch::optim::Optimizer& opt) {
  if (!fs::exists(dir / "optimizer.pt")) return;
  torch::serialize::InputArchive ia;
  ia.load_from((dir / "optimizer.pt").string());
  opt.load(ia);
}

}  // namespace conesight::train::internal

namespace conesight::train {

std::string TrainLoopOptions::validate_loop() const {
  if (train_data.empty()) return "train_data: at least one dataset is needed";
  if (out.empty()) return "out: an output directory is needed";
  if (!(learning_rate > 0)) return "learning_rate: must be positive";
  if (!(weight_decay >= 0)) return "weight_decay: must be >= 0";
  if (epochs < 1) return "epochs: must be at least 1";
  if (batch_size < 1) return "batch_size: must be at least 1";
  if (checkpoint_every < 1) return "checkpoint_every: must be at least 1";
  if (log_every < 1) return "log_every: must be at least 1";
  if (threads < 1) return "threads: must be at least 1";
  if (warmup_steps < 0) return "warmup_steps: must be >= 0";
  if (stop_after_steps < 0) return "stop_after_steps: must be >= 0";
  return {};
}

}  // namespace conesight::train
