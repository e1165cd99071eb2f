#pragma once
/// @file
/// Training the cone detector (paper V-B): the five-term YOLO loss, Adam (or SGD, to repeat
/// the paper's comparison), augmentation, checkpoints with resume, a CSV log with the
/// validation mAP of every epoch. Deterministic for a fixed seed and thread count.
///
/// Output directory: `model.pt` (the final model: the weights' moving average when
/// `ema_decay` is set), `checkpoint/` (latest state, for --resume), `log.csv` (one row per
/// epoch), `options.json` (the resolved options).

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "conesight/detect/network.h"
#include "conesight/train/augment.h"
#include "conesight/train/train_loop.h"

namespace conesight::train {

/// The gains of the loss terms. Defaults: the paper's tuned values for background,
/// foreground, x/y and w/h; the class gain is conesight's choice (1.0: class errors are rare
/// and cheap to learn once a cone is found, and a larger gain slowed objectness).
struct LossGains {
  double cls = 1.0;         ///< g_cls: cross entropy of the positives' class (YAML loss.cls)
  double bg = 25.41;        ///< g_BG: BCE of background anchors' objectness, target 0 (loss.bg)
  double fg = 0.09;         ///< g_FG: BCE of the positives' objectness, target 1 or IoU (loss.fg)
  double xy = 1.92;         ///< g_xy: MSE x + MSE y of the centre offsets in cells (loss.xy)
  double wh = 1.33;         ///< g_wh: MSE w + MSE h of the log size ratios to the anchor (loss.wh)
  double ignore_iou = 0.5;  ///< a predicted box overlapping a cone this much is not background
  /// Besides its best anchor, a cone also trains every anchor (any head) whose shape fits it
  /// by at least this size IoU; 0 = the best anchor only (YOLOv3's rule).
  double extra_anchor_iou = 0.2;
  /// Gain of a sixth term, not the paper's: the mean of 1 - CIoU (complete IoU, Zheng et al.
  /// 2020: IoU less the centres' distance and the aspects' mismatch) between each positive's
  /// predicted box and its cone, the overlap the evaluation scores. 0 = off (the paper's loss).
  double iou = 0;
  /// Not the paper's rule (YOLOv5's): each cone also trains the same anchors at the two
  /// neighbouring cells nearest its centre, one beside and one above or below, so that three
  /// cells learn it. Their centre offsets lie in (-0.5, 1.5), so training sets the network's
  /// `xy_scale` to 2 (detect::NetworkConfig) when it is lower.
  bool neighbour_cells = false;
  /// Not the paper's target (YOLOv5's): the foreground term's target for each positive is the
  /// IoU of its predicted box with its cone (no gradient through it) instead of 1, so that the
  /// score ranks a well-placed box above a poorly placed one of the same cone.
  bool iou_objectness = false;
};

/// Options of train_detector, as load_train_config's YAML keys and `train detector` flags set.
struct DetectorTrainOptions : TrainLoopOptions {
  /// A new model's network (--network preset); init_model and resume bring their own.
  detect::NetworkConfig network = detect::compact_network();
  bool anchors_from_data = true;  ///< k-means (k = heads x anchors) on the training boxes
  /// k-means sees only training boxes at least this tall (px, after scaling). Far cones of a
  /// few pixels are the bulk of a track's boxes; left in, they pull the finest head's anchors
  /// down to 2-5 px and push the 10-30 px cones, whose boxes the car needs precisely, to the
  /// coarse heads. Smaller boxes still train, on the smallest anchor.
  double anchor_min_height_px = 8;
  std::string optimizer = "adam";  ///< "adam" or "sgd" (momentum 0.9, Nesterov)
  double val_min_height_px = 0;    ///< validation ignores smaller boxes (both sides)
  /// Decay of an exponential moving average of the weights (Polyak averaging, as YOLOv5's
  /// ModelEMA), updated after every optimizer step; validation scores it and `model.pt` is
  /// it. 0 = off (the last step's weights). 0.999 averages over about the last 1000 steps.
  /// It steadies the mid-run validation (and a run stopped early); at the end of a cosine
  /// schedule, whose last steps are small anyway, it gained nothing on the recipe's
  /// fine-tuning (docs/detector.md), so the recipe does not use it. Must be in [0, 1).
  double ema_decay = 0;
  LossGains gains;         ///< YAML `loss:`
  AugmentOptions augment;  ///< YAML `augment:`; --no-augment turns it off
  /// Empty when valid, otherwise what is wrong.
  std::string validate() const;
};

/// One epoch's summary (also a row of log.csv).
struct EpochRecord {
  int epoch = 0, step = 0;  ///< epoch from 1; optimizer steps done in total at its end
  double seconds = 0, learning_rate = 0;  ///< training time so far, s; its last step's rate
  /// Means over the epoch's steps (those since the resume, for an epoch resumed midway):
  /// loss the gained total, the others each term before its gain.
  double loss = 0, loss_xy = 0, loss_wh = 0, loss_cls = 0, loss_fg = 0, loss_bg = 0;
  double loss_iou = 0;  ///< the CIoU term before its gain (computed even when its gain is 0)
  double val_map50 = -1, val_precision = -1, val_recall = -1;  ///< -1 without validation
};

/// What a run gave. stop_after_steps ending it early leaves `model` empty (no model.pt).
struct TrainResult {
  std::filesystem::path model;      ///< out/model.pt
  std::vector<EpochRecord> epochs;  ///< every finished epoch, resumed runs' ones too
  int steps = 0;                    ///< optimizer steps in total, over all resumed runs
  double seconds = 0;               ///< training time over all resumed runs, s
};

/// Trains. `log` receives progress lines (loss terms, rate, ETA). Throws std::invalid_argument
/// for invalid options, std::runtime_error naming the file for unreadable datasets or a
/// checkpoint that does not match the options. Images that fail to load are skipped with a
/// message.
TrainResult train_detector(const DetectorTrainOptions& options,
                           const std::function<void(const std::string&)>& log);

/// Reads a training configuration YAML over `options` (keys as in DetectorTrainOptions:
/// `network: {preset, stem_channels, stages: [[c, blocks], ...], neck_convs, ...}`,
/// `optimizer`, `learning_rate`, `epochs`, `batch_size`, ..., `loss: {cls, bg, fg, xy, wh}`,
/// `augment: {...}`). Throws core::ConfigError with the file, the key and the reason for an
/// unknown key or a bad value.
void load_train_config(const std::filesystem::path& file, DetectorTrainOptions& options);

/// Writes a randomly initialised model of `network` (for benchmarks and tests).
void write_untrained_model(const detect::NetworkConfig& network, std::uint64_t seed,
                           const std::filesystem::path& path);

}  // namespace conesight::train
