#pragma once
/// @file
/// The cone keypoint network (paper V-C, "ReKTNet"): a small residual fully convolutional
/// network predicts one heatmap per keypoint; the keypoint is the heatmap's soft-argmax.
/// Crops are cut from the full-resolution mono image around each detector box (grown by a
/// margin), resized to the network input, and all cones of a frame run as one batch. Points
/// come back in image pixels (docs/conventions.md) with a per-point spread as confidence.
///
/// libtorch stays inside the .cpp files (pimpl): this header is plain C++ and OpenCV.

#include <array>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "conesight/core/cone.h"
#include "conesight/core/geometry.h"
#include "conesight/core/labels.h"
#include "conesight/core/result.h"

namespace conesight::keypoints {

/// Architecture of the keypoint network, stored inside every model file.
struct KeypointNetworkConfig {
  /// Preset it came from ("compact", "rektnet"), for people; must not be empty.
  std::string name = "compact";
  int input_width = 64;    ///< crop size fed to the network, px
  int input_height = 64;   ///< crop size fed to the network, px
  int stem_channels = 16;  ///< 3x3 stride-2 stem
  /// Channels of the stages after the stem; each stage halves the resolution (3x3 stride-2
  /// conv) and adds `blocks_per_stage` residual blocks.
  std::vector<int> stage_channels = {32, 64};
  int blocks_per_stage = 1;  ///< residual blocks after each stage's stride-2 conv, 0..8
  /// The heatmaps come out at input / heatmap_stride: the deepest stage is upsampled and
  /// added to the matching shallower feature map until this stride is reached (1, 2, 4, ...).
  int heatmap_stride = 4;
  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
  /// Multiply-adds x 2 of one crop, MFLOP.
  double mflops() const;
  /// Stride of the deepest stage (stem x 2 per stage).
  int max_stride() const;
};

/// The preset architectures: "compact" (the default, ~5 ms for 20 crops on 2 CPU threads)
/// and "rektnet" (80x80 input, wider, as the paper's code). Throws std::invalid_argument
/// naming the known presets for another name.
KeypointNetworkConfig keypoint_network_preset(const std::string& name);

/// Inference options.
struct KeypointOptions {
  /// Box grown by this fraction of its width and height on each side before cropping;
  /// the training crops were framed the same way (`dataset export --format keypoints`).
  double margin = 0.2;
  int threads = 0;  ///< libtorch intra-op threads; 0 = leave libtorch's setting alone
  /// A box (or ready-cut crop) wider than tall may hold a cone lying on its side, which the
  /// network, trained on upright cones, does not know: its crop also runs turned about its
  /// centre (every turn_step_deg, turn_window()), and the version whose heatmaps are sharpest
  /// (lowest mean spread in network-input pixels, by turn_min_gain for a turn) wins, its
  /// points turned back. Lying cones'
  /// points then follow the cone's axis (apex first, left and right seen with the apex up).
  /// Costs 2 * (180 / step - 1) more crops per wide box (10 at 30 degrees); tall boxes never.
  /// docs/keypoints.md has the measurement.
  bool turn_wide_crops = true;
  /// The turns of a wide crop: +-step, +-2 step, ... short of 180 degrees, degrees in
  /// [5, 90]. 90 tries the two lying poses square to the image only.
  double turn_step_deg = 30;
  /// A turned version wins only when its mean spread is below (1 - turn_min_gain) times the
  /// unturned one's, in [0, 1). Measured on real crops: upright cones in wide crops sharpen
  /// by 2-7 % at their best turn, lying cones by 26-38 %; without the margin the spurious
  /// wins cost the pipeline's demo lap 2 % recall.
  double turn_min_gain = 0.15;
  /// Empty when valid, otherwise "key: reason".
  std::string validate() const;
};

/// The 7 keypoints of one cone (order of core::keypoint_name()).
struct ConeKeypoints {
  std::array<core::Vec2, core::kNumKeypoints> points{};  ///< image (or crop) pixels
  /// Standard deviation of each heatmap's softmax around its point, same pixels: small when
  /// the network is sure. A weight for PnP.
  std::array<double, core::kNumKeypoints> spread_px{};
};

/// A loaded keypoint model. Thread-compatible: one detector per thread, or calls serialised.
class KeypointDetector {
 public:
  /// Loads a conesight keypoint model (`.pt`, written by `conesight train keypoints`).
  /// Throws std::invalid_argument for invalid options and std::runtime_error naming the file
  /// for a missing file, a file that is not a keypoint model, or weights that do not match
  /// the stored architecture.
  static KeypointDetector load(const std::filesystem::path& model, KeypointOptions options = {});

  /// Move-only, as it owns the loaded network. A moved-from detector may only be destroyed
  /// or assigned to.
  KeypointDetector(KeypointDetector&&) noexcept;
  /// Releases this detector's network and takes the other's.
  KeypointDetector& operator=(KeypointDetector&&) noexcept;
  /// Defined in the .cpp, where Impl (libtorch) is complete; releases the network.
  ~KeypointDetector();

  /// Keypoints of each box (image pixels of `image`, BGR CV_8UC3: the full-resolution mono
  /// image) in one batch. One result per box, in order: a box without positive size or lying
  /// wholly outside the image fails with a message; an empty or non-BGR image fails all.
  std::vector<core::Result<ConeKeypoints>> detect(const cv::Mat& image,
                                                  const std::vector<core::Box>& boxes) const;

  /// Keypoints of ready-cut crops (BGR, any size: each is resized to the input), in crop
  /// pixels of each crop. Precondition: every crop non-empty CV_8UC3.
  std::vector<ConeKeypoints> detect_crops(const std::vector<cv::Mat>& crops) const;

  /// The architecture stored in the model file.
  const KeypointNetworkConfig& config() const;
  /// The options given to load(); fixed for the detector's life.
  const KeypointOptions& options() const;
  /// The mean keypoint layout of the crops the model was trained on, as fractions of the crop
  /// (edges at 0 and 1), when the model file stores it: the constant baseline of
  /// `eval keypoints`.
  std::optional<std::array<core::Vec2, core::kNumKeypoints>> mean_layout() const;

 private:
  struct Impl;
  explicit KeypointDetector(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// Writes a randomly initialised model of `config` (benchmarks and tests). Throws
/// std::runtime_error naming the file when it cannot be written.
void write_untrained_keypoint_model(const KeypointNetworkConfig& config, std::uint64_t seed,
                                    const std::filesystem::path& path);

}  // namespace conesight::keypoints
