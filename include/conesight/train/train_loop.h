#pragma once
/// @file
/// The options both trainers (detector, keypoints) share: data, output directory, schedule,
/// checkpoints and determinism. A trainer's options derive from TrainLoopOptions and add the
/// network, the loss and the augmentation.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace conesight::train {

/// What both trainers (detector, keypoints) share: data, schedule, checkpoints, seed. The fields
/// from learning_rate to threads are also keys of the trainers' YAML files, with the same names.
struct TrainLoopOptions {
  std::vector<std::filesystem::path> train_data;  ///< training datasets
  std::vector<std::filesystem::path> val_data;    ///< optional; scored after every epoch
  std::filesystem::path out;                      ///< output directory
  /// Initial weights (fine-tuning): a conesight .pt model of the same kind.
  std::filesystem::path init_model;
  double learning_rate = 1e-3;  ///< peak; linear warm-up, then cosine to 5 % of it
  double weight_decay = 0;      ///< L2 on all weights
  int warmup_steps = 100;       ///< optimizer steps of the linear warm-up; 0 = none
  int epochs = 30;              ///< passes over the data, each without its last partial batch
  int batch_size = 8;           ///< samples per optimizer step (CLI --batch)
  int checkpoint_every = 200;   ///< steps
  int log_every = 20;           ///< steps between progress lines
  std::uint64_t seed = 1;       ///< initialisation, sample order and augmentation
  int threads = 2;              ///< intra-op threads of libtorch
  bool resume = false;          ///< continue from out/checkpoint
  /// Stop (with a checkpoint, without model.pt) once this many steps are done in total; 0 =
  /// run all epochs. For time-boxed sessions: --resume continues.
  int stop_after_steps = 0;
  /// Empty when the shared options are valid, otherwise "key: reason".
  std::string validate_loop() const;
};

}  // namespace conesight::train
