// `conesight train keypoints`: trains the cone keypoint network on keypoint crop datasets.

#include <iostream>
#include <memory>

#include "commands.h"
#include "conesight/train/keypoint_training.h"

namespace conesight::cli {
namespace {

struct TrainKeypointFlags {
  std::vector<std::string> data, val;
  std::string out, config, preset, init;
  std::optional<int> epochs, batch, threads, checkpoint_every, stop_after;
  std::optional<double> learning_rate;
  std::optional<std::uint64_t> seed;
  bool resume = false, no_augment = false, quiet = false;
};

void run_train_keypoints(const TrainKeypointFlags& f) {
  train::KeypointTrainOptions o;
  // The config file first: flags on the command line override it.
  if (!f.config.empty()) train::load_keypoint_train_config(f.config, o);
  if (!f.preset.empty()) {
    try {
      o.network = keypoints::keypoint_network_preset(f.preset);
    } catch (const std::invalid_argument& e) {
      throw UserError(std::string("--network: ") + e.what());
    }
  }
  for (const auto& d : f.data) o.train_data.push_back(d);
  for (const auto& d : f.val) o.val_data.push_back(d);
  o.out = f.out;
  if (!f.init.empty()) o.init_model = f.init;
  if (f.epochs) o.epochs = *f.epochs;
  if (f.batch) o.batch_size = *f.batch;
  if (f.threads) o.threads = *f.threads;
  if (f.checkpoint_every) o.checkpoint_every = *f.checkpoint_every;
  if (f.stop_after) o.stop_after_steps = *f.stop_after;
  if (f.learning_rate) o.learning_rate = *f.learning_rate;
  if (f.seed) o.seed = *f.seed;
  o.resume = f.resume;
  if (f.no_augment) o.augment.enabled = false;
  if (std::string why = o.validate(); !why.empty()) throw UserError("train keypoints: " + why);
  const bool quiet = f.quiet;
  train::train_keypoints(o, [quiet](const std::string& line) {
    if (!quiet || line.rfind("wrote", 0) == 0) {
      std::cerr << "train keypoints: " << line << std::endl;
    }
  });
}

}  // namespace

void add_train_keypoints_command(CLI::App& train) {
  auto f = std::make_shared<TrainKeypointFlags>();
  CLI::App* kp = train.add_subcommand(
      "keypoints",
      "Train the ReKTNet-style keypoint network (heatmaps, soft-argmax, MSE + the paper's "
      "geometric terms, Adam) on keypoint crops: RektNet CSV (what `dataset export --format "
      "keypoints` writes) or Label Studio ann.json. Writes OUT/model.pt, OUT/log.csv "
      "(validation error per epoch) and OUT/checkpoint/ (--resume).");
  kp->add_option("--data", f->data, "Training crops (directory or file; repeat the flag)")
      ->required()
      ->check(CLI::ExistingPath);
  kp->add_option("--val", f->val, "Validation crops for the error of each epoch")
      ->check(CLI::ExistingPath);
  kp->add_option("--out", f->out, "Output directory")->required();
  kp->add_option("--config", f->config,
                 "Training YAML (network, learning_rate, epochs, loss gains, augment; see "
                 "configs/train/keypoints.yaml)")
      ->check(CLI::ExistingFile);
  kp->add_option("--network", f->preset,
                 "Network preset: compact (default, 64x64), rektnet (80x80)");
  kp->add_option("--init", f->init, "Start from this .pt keypoint model (fine-tuning)")
      ->check(CLI::ExistingFile);
  kp->add_option("--epochs", f->epochs, "Epochs (default 20)");
  kp->add_option("--batch", f->batch, "Batch size (default 32)");
  kp->add_option("--learning-rate", f->learning_rate, "Peak learning rate (default 2e-3)");
  kp->add_option("--threads", f->threads, "libtorch threads (default 2)");
  kp->add_option("--checkpoint-every", f->checkpoint_every, "Steps between checkpoints (200)");
  kp->add_option("--stop-after", f->stop_after,
                 "Stop with a checkpoint after this many steps in all (time-boxed runs)");
  kp->add_option("--seed", f->seed, "Seed of initialisation, order and augmentation (1)");
  kp->add_flag("--resume", f->resume, "Continue from OUT/checkpoint");
  kp->add_flag("--no-augment", f->no_augment, "Train without augmentation");
  kp->add_flag("-q,--quiet", f->quiet, "Only the final line");
  kp->callback([f] { run_train_keypoints(*f); });
}

}  // namespace conesight::cli
