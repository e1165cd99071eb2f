#pragma once
// Pieces both trainers share (internal): number and duration formatting, the learning-rate
// schedule, and the atomic checkpoint directory swap.

#include <torch/torch.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "conesight/core/result.h"
#include "conesight/train/train_loop.h"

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

/// Reads `key` into `options` when it is one of the shared keys (learning_rate, weight_decay,
/// warmup_steps, epochs, batch_size, checkpoint_every, log_every, seed, threads); returns
/// false for any other key. Throws core::ConfigError for a value of the wrong type.
bool read_loop_key(const std::string& key, const YAML::Node& value, const std::string& file,
                   TrainLoopOptions& options);

/// The decay of the weights' moving average at optimizer step `step` (0-based): `decay`, but
/// (1 + step) / (10 + step) while that is smaller, so that the average of a run's first
/// steps is not held at its initial weights (TensorFlow's ExponentialMovingAverage rule).
double average_decay_at(double decay, int step);
/// average = d * average + (1 - d) * live for every parameter and floating-point buffer
/// (batch-norm statistics); other buffers are copied. Both modules must have the same
/// structure (same parameter and buffer shapes, in order); throws std::invalid_argument
/// otherwise.
void update_average(torch::nn::Module& average, const torch::nn::Module& live, double d);

/// Where a run stands; saved as state.json in every checkpoint, with the epoch records.
struct TrainPosition {
  int epoch = 0;          ///< the epoch in progress (0-based)
  int step_in_epoch = 0;  ///< batches of it already done
  int global_step = 0;
  double seconds = 0;  ///< training time so far, over all resumed runs
};

/// Writes out/checkpoint/ (model through `write_model`, optimizer.pt, state.json with
/// `position` and `records`) atomically (write_checkpoint_dir).
void save_train_checkpoint(const std::filesystem::path& out,
                           const std::function<void(const std::filesystem::path&)>& write_model,
                           torch::optim::Optimizer& optimizer, const TrainPosition& position,
                           const nlohmann::json& records);
/// Reads `checkpoint_dir`/state.json: the position, and the epoch records into `records`.
/// Throws std::runtime_error naming the directory when there is no checkpoint.
TrainPosition load_position(const std::filesystem::path& checkpoint_dir, nlohmann::json& records);
/// Restores the optimizer's state from `checkpoint_dir`/optimizer.pt when it is there.
void load_optimizer(const std::filesystem::path& checkpoint_dir,
                    torch::optim::Optimizer& optimizer);

}  // namespace conesight::train::internal
