#pragma once
/// @file
/// Training the cone keypoint network (paper V-C): soft-argmax coordinates against the
/// labelled points (MSE, as in the paper) plus the geometric terms that keep the points on
/// the cone's straight edges, Adam, crop jitter like the detector's boxes, checkpoints with
/// resume, a CSV log with the validation error of every epoch. Deterministic for a fixed seed
/// and thread count.
///
/// Output directory: `model.pt`, `checkpoint/` (for --resume), `log.csv` (one row per epoch),
/// `options.json` (the resolved options).

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "conesight/keypoints/keypoint_detector.h"
#include "conesight/train/augment.h"
#include "conesight/train/train_loop.h"

namespace conesight::train {

/// Gains of the loss: coordinate MSE (on points in fractions of the input) + horz * (2 -
/// V12.V34 - V34.V56) + vert * (4 - V01.V13 - V13.V35 - V02.V24 - V24.V46). Defaults: the
/// paper's.
struct KeypointLossGains {
  double horz = 0.055;  ///< g_horz: keeps the stripe edges parallel (YAML loss.horz)
  double vert = 0.038;  ///< g_vert: keeps the cone's flanks straight (YAML loss.vert)
};

/// Augmentation of keypoint crops.
struct KeypointAugmentOptions {
  /// Off (--no-augment, and for validation): the whole crop, no flip, no photometry.
  bool enabled = true;
  /// Each crop edge moves independently by a uniform amount in [-shrink, +grow] x the crop's
  /// size: the spread of a detector's box edges around the cone (median IoU ~0.84, i.e. edges
  /// off by ~5 % of the size), and the framing of hand-cut crops. With the export's margin of
  /// 0.2 of the box the cone keeps 0.09..0.37 of its size as margin.
  double crop_shrink = 0.08;      ///< the inward limit of that move, in [0, 0.3)
  double crop_grow = 0.12;        ///< the outward limit of that move, in [0, 1]
  double flip_probability = 0.5;  ///< mirror left-right (left and right keypoints swap)
  /// Colour-safe photometry (hue, saturation, value, blur, noise, JPEG); its geometric and
  /// occlusion fields are not used.
  AugmentOptions photometric;
  /// Empty when valid, otherwise what is wrong.
  std::string validate() const;
};

/// Options of train_keypoints (Adam), as load_keypoint_train_config and `train keypoints` set.
struct KeypointTrainOptions : TrainLoopOptions {
  /// The defaults of the shipped recipe where they differ from the detector's.
  KeypointTrainOptions() {
    learning_rate = 2e-3;
    epochs = 20;
    batch_size = 32;
    log_every = 50;
  }
  /// A new model's network (--network preset); init_model and resume bring their own.
  keypoints::KeypointNetworkConfig network;
  /// Crops larger than this many times the input are shrunk once at load (memory).
  double max_cached_scale = 2.0;
  KeypointLossGains gains;         ///< YAML `loss:`
  KeypointAugmentOptions augment;  ///< YAML `augment:`
  /// Empty when valid, otherwise what is wrong.
  std::string validate() const;
};

/// One epoch (a row of log.csv).
struct KeypointEpochRecord {
  int epoch = 0, step = 0;  ///< epoch from 1; optimizer steps done in total at its end
  double seconds = 0, learning_rate = 0;  ///< training time so far, s; its last step's rate
  /// Means over the epoch's steps (those since the resume, for an epoch resumed midway):
  /// loss the gained total, the others each term before its gain (coord in input fractions).
  double loss = 0, loss_coord = 0, loss_horz = 0, loss_vert = 0;
  double val_mean_error_norm = -1;  ///< mean point error / crop height; -1 without validation
  double val_pck05 = -1;            ///< fraction within 5 % of the crop height
};

/// What a run gave; a resumed run continues the epochs, steps and seconds of those before it.
struct KeypointTrainResult {
  std::filesystem::path model;              ///< out/model.pt (empty when stopped early)
  std::vector<KeypointEpochRecord> epochs;  ///< every finished epoch, resumed runs' ones too
  int steps = 0;                            ///< optimizer steps in total, over all resumed runs
  double seconds = 0;                       ///< training time over all resumed runs, s
};

/// Trains. `log` receives progress lines. Throws std::invalid_argument for invalid options,
/// std::runtime_error naming the file for unreadable datasets or a checkpoint that does not
/// exist. Crops that fail to load are skipped with a message.
KeypointTrainResult train_keypoints(const KeypointTrainOptions& options,
                                    const std::function<void(const std::string&)>& log);

/// Reads a YAML configuration over `options` (keys as in KeypointTrainOptions; `network:
/// {preset, input_width, input_height, stem_channels, stage_channels, blocks_per_stage,
/// heatmap_stride}`, `loss: {horz, vert}`, `augment: {enabled, crop_shrink, crop_grow,
/// flip_probability, hue_shift_deg, saturation, value, blur_probability, noise_probability,
/// jpeg_probability}`). Throws core::ConfigError with file, key and reason.
void load_keypoint_train_config(const std::filesystem::path& file, KeypointTrainOptions& options);

}  // namespace conesight::train
