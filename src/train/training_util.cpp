#include "training_util.h"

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

}  // namespace conesight::train::internal
