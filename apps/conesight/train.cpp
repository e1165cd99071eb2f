// `conesight train detector`: trains the cone detector on YOLO datasets.

#include <iostream>
#include <memory>

#include "commands.h"
#include "conesight/core/result.h"
#include "conesight/train/detector_training.h"

namespace conesight::cli {
namespace {

struct TrainFlags {
  std::vector<std::string> data, val;
  std::string out, config, preset, optimizer, init;
  std::optional<int> epochs, batch, threads, checkpoint_every;
  std::optional<double> learning_rate, val_min_height, ema_decay;
  std::optional<std::uint64_t> seed;
  bool resume = false, no_augment = false, quiet = false;
};

void run_train_detector(const TrainFlags& f) {
  train::DetectorTrainOptions o;
  // The config file first: flags on the command line override it.
  if (!f.config.empty()) train::load_train_config(f.config, o);
  if (!f.preset.empty()) {
    try {
      o.network = detect::network_preset(f.preset);
    } catch (const std::invalid_argument& e) {
      throw UserError(std::string("--network: ") + e.what());
    }
  }
  for (const auto& d : f.data) o.train_data.push_back(d);
  for (const auto& d : f.val) o.val_data.push_back(d);
  o.out = f.out;
  if (!f.optimizer.empty()) o.optimizer = f.optimizer;
  if (!f.init.empty()) o.init_model = f.init;
  if (f.epochs) o.epochs = *f.epochs;
  if (f.batch) o.batch_size = *f.batch;
  if (f.threads) o.threads = *f.threads;
  if (f.checkpoint_every) o.checkpoint_every = *f.checkpoint_every;
  if (f.learning_rate) o.learning_rate = *f.learning_rate;
  if (f.val_min_height) o.val_min_height_px = *f.val_min_height;
  if (f.seed) o.seed = *f.seed;
  if (f.ema_decay) o.ema_decay = *f.ema_decay;
  o.resume = f.resume;
  if (f.no_augment) o.augment.enabled = false;
  if (std::string why = o.validate(); !why.empty()) throw UserError("train detector: " + why);
  const bool quiet = f.quiet;
  train::train_detector(o, [quiet](const std::string& line) {
    if (!quiet || line.rfind("wrote", 0) == 0) std::cerr << "train detector: " << line << std::endl;
  });
}

}  // namespace

void add_train_command(CLI::App& app) {
  CLI::App* tr = app.add_subcommand("train", "Train the networks.");
  tr->require_subcommand(1);
  auto f = std::make_shared<TrainFlags>();
  CLI::App* det = tr->add_subcommand(
      "detector",
      "Train the YOLOv3-family cone detector (five-term loss, Adam) on YOLO datasets. Writes "
      "OUT/model.pt, OUT/log.csv (validation mAP per epoch) and OUT/checkpoint/ (--resume).");
  det->add_option("--data", f->data, "Training dataset(s): YOLO layout (repeat the flag)")
      ->required()
      ->check(CLI::ExistingDirectory);
  det->add_option("--val", f->val, "Validation dataset(s) for the mAP of each epoch")
      ->check(CLI::ExistingDirectory);
  det->add_option("--out", f->out, "Output directory")->required();
  det->add_option("--config", f->config,
                  "Training YAML (network, optimizer, learning_rate, epochs, loss gains, augment; "
                  "see configs/train/detector.yaml)")
      ->check(CLI::ExistingFile);
  det->add_option("--network", f->preset, "Network preset: compact (CPU default), yolov3, tiny");
  det->add_option("--optimizer", f->optimizer, "adam (default) or sgd");
  det->add_option("--init", f->init, "Start from this .pt model (fine-tuning)")
      ->check(CLI::ExistingFile);
  det->add_option("--epochs", f->epochs, "Epochs (default 30)");
  det->add_option("--batch", f->batch, "Batch size (default 8)");
  det->add_option("--learning-rate", f->learning_rate, "Peak learning rate (default 1e-3)");
  det->add_option("--threads", f->threads, "libtorch threads (default 2)");
  det->add_option("--checkpoint-every", f->checkpoint_every, "Steps between checkpoints (200)");
  det->add_option("--val-min-height", f->val_min_height,
                  "Validation ignores boxes lower than this, px (0)");
  det->add_option("--seed", f->seed, "Seed of initialisation, order and augmentation (1)");
  det->add_option("--ema-decay", f->ema_decay,
                  "Keep a moving average of the weights with this decay (e.g. 0.999); validation "
                  "scores it and OUT/model.pt is it (default 0: off)");
  det->add_flag("--resume", f->resume, "Continue from OUT/checkpoint");
  det->add_flag("--no-augment", f->no_augment, "Train without augmentation");
  det->add_flag("-q,--quiet", f->quiet, "Only the final line");
  det->callback([f] { run_train_detector(*f); });
  add_train_keypoints_command(*tr);
}

}  // namespace conesight::cli
