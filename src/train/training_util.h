#pragma once
// Pieces both trainers share (internal): number and duration formatting, the learning-rate
// schedule, and the atomic checkpoint directory swap.

#include <torch/torch.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <functional>
#include <string>

#include "conesight/core/result.h"

namespace conesight::train::internal {

/// Fixed-point text of `v`.
std::string fmt(double v, int precision = 4);
/// "12m34s" or "1h05m".
std::string duration(double seconds);
/// Linear warm-up over `warmup` steps, then cosine from `peak` to 5 % of it at `total`.
double learning_rate_at(double peak, int warmup, int step, int total);
/// Sets the learning rate of every parameter group.
void set_lr(torch::optim::Optimizer& optimizer, double lr);
/// Writes a checkpoint into out/checkpoint.tmp with `write` and swaps it for out/checkpoint,
/// so that a kill at any moment leaves one complete checkpoint.
void write_checkpoint_dir(const std::filesystem::path& out,
                          const std::function<void(const std::filesystem::path&)>& write);
/// Writes `text` to `path` through a temporary file. Throws std::runtime_error naming it.
void write_text_atomic(const std::filesystem::path& path, const std::string& text);

/// A YAML scalar as T; throws core::ConfigError(file, key, "wrong type") otherwise.
template <typename T>
T yaml_scalar(const YAML::Node& n, const std::string& file, const std::string& key) {
  try {
    return n.as<T>();
  } catch (const YAML::Exception&) {
    throw core::ConfigError(file, key, "wrong type");
  }
}

/// Reads a YAML file that must be a mapping; throws core::ConfigError naming the file.
YAML::Node load_yaml_mapping(const std::string& file);

}  // namespace conesight::train::internal
