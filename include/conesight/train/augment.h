#pragma once
/// @file
/// Training augmentation for cone detection: geometry (scale, aspect, translation, flips) and
/// photometry that keeps a cone's colour class (a small hue shift only, so blue stays blue and
/// yellow yellow), blur, sensor noise, JPEG artefacts and partial occlusion. Deterministic:
/// the same Rng state gives the same output.

#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "conesight/core/random.h"
#include "conesight/io/yolo_dataset.h"

namespace conesight::train {

/// The detector's augmentation (the keypoint trainer uses its photometry). Its fields but
/// min_visible_fraction and min_box_height_px are `augment:` keys of load_train_config.
struct AugmentOptions {
  /// Off (train --no-augment): no random draw; the image unscaled at the canvas's top-left.
  bool enabled = true;
  double scale_min = 0.6, scale_max = 1.7;  ///< uniform zoom, drawn log-uniformly
  /// Horizontal stretch x (1 +- aspect): real datasets are often exported stretched (the
  /// public FS set is 16:9 squeezed to 1:1).
  double aspect = 0.25;
  double flip_probability = 0.5;       ///< horizontal flip (a single cone is symmetric)
  double hue_shift_deg = 4;            ///< +- (OpenCV hue is 2 degrees per unit)
  double saturation = 0.35;            ///< scale in 1 +- this
  double value = 0.4;                  ///< brightness scale in 1 +- this
  double blur_probability = 0.2;       ///< Gaussian blur, sigma 0.4..1.2 px
  double noise_probability = 0.3;      ///< Gaussian noise, sigma 2..7 grey levels
  double jpeg_probability = 0.3;       ///< re-compression at quality 35..90
  double occlusion_probability = 0.3;  ///< per image: cover 15..40% of up to 2 cones
  /// Per image: draw 1..max_distractors things that are not cones, away from every cone box
  /// (add_distractors). Real onboard frames carry what the simulator's scenes do not: drawn-on
  /// overlays (a track map, lap times), the car's own cockpit (buttons, gloves), signs and
  /// posters. 0 (the default) leaves the random stream as it was, so runs without it repeat.
  double distractor_probability = 0;
  int max_distractors = 6;  ///< at most this many per image, 1..50
  /// Per image: blend toward a bright, near-neutral airlight, most at the top row and not at
  /// all at the bottom (add_haze). Far cones, which stand near the horizon, then lose contrast
  /// and colour as they do on sunny or hazy onboard video (the public set's far orange cones
  /// are pale pink); near ones keep theirs. 0 (the default) leaves the random stream as it was.
  double haze_probability = 0;
  double haze_strength = 0.45;  ///< largest blend weight, at the top row, in [0, 1)
  /// Per image: a 2x2 mosaic of four training images instead of one (augment_mosaic; YOLOv4's
  /// mosaic), so that a batch shows four scenes' backgrounds around the cones, at the cones'
  /// own scale. Drawn by the trainer, which picks the other three images. 0 (the default)
  /// leaves the random stream as it was.
  double mosaic_probability = 0;
  /// Per image: another camera's response (add_camera_response): a white balance (each of B, G,
  /// R scaled by its own gain in 1 +- white_balance) and a tone curve (gamma drawn
  /// log-uniformly in [1 / max_gamma, max_gamma]). The simulator renders with one camera's
  /// colours; real teams' cameras differ in both. 0 (the default) leaves the random stream as
  /// it was.
  double camera_response_probability = 0;
  double white_balance = 0.05;  ///< per-channel gain spread, in [0, 0.2] (more turns yellow orange)
  double max_gamma = 1.4;       ///< tone curve exponents up to this and down to its inverse, >= 1
  /// Per image: a straight motion blur (add_motion_blur) along a direction within 20 degrees of
  /// the horizontal, 3..max_motion_blur_px long (odd lengths): a car's yaw in a corner smears a
  /// frame sideways over an exposure longer than the simulator's 2 ms. 0 (the default) leaves the
  /// random stream as it was.
  double motion_blur_probability = 0;
  int max_motion_blur_px = 7;  ///< longest blur, in canvas pixels, 3..31
  /// After the geometry, a clipped box is kept when this much of its area stayed in the image
  /// and it is still at least min_box_height_px tall (canvas pixels).
  double min_visible_fraction = 0.4;
  double min_box_height_px = 2.5;  ///< canvas pixels; see min_visible_fraction
  /// Empty when valid, otherwise what is wrong.
  std::string validate() const;
};

/// An image and its boxes at the network input size.
struct AugmentedSample {
  cv::Mat image;                   ///< CV_8UC3 BGR, out_width x out_height
  std::vector<io::YoloBox> boxes;  ///< canvas pixel edges; clipped, flipped with the image
};

/// Places `image` (with `boxes`, pixel edges) on an out_width x out_height canvas. With
/// options.enabled false: no change but padding/cropping at the top-left (validation).
AugmentedSample augment(const cv::Mat& image, const std::vector<io::YoloBox>& boxes, int out_width,
                        int out_height, const AugmentOptions& options, core::Rng& rng);

/// A 2x2 mosaic: the out_width x out_height canvas is cut at a random point (in the middle half
/// of each axis) into four rectangles, and rectangle k (top-left, top-right, bottom-left,
/// bottom-right) is augment() of images[k] with boxes[k] at that rectangle's size, so each shows
/// a random crop of its image at the usual zoom and photometry. Boxes are clipped to their own
/// rectangle by augment()'s rule (kept when at least min_visible_fraction of them is in it).
/// Deterministic in `rng`. mosaic_probability is not read here.
AugmentedSample augment_mosaic(const std::array<cv::Mat, 4>& images,
                               const std::array<std::vector<io::YoloBox>, 4>& boxes, int out_width,
                               int out_height, const AugmentOptions& options, core::Rng& rng);

/// Draws 1..options.max_distractors random non-cone things on `image` (BGR 8-bit): overlay
/// curves and text in cone colours among others, filled ellipses, rectangles and irregular
/// polygons (never a tapered triangle), opaque or see-through. No pixel of a box in `boxes`
/// (pixel edges, conesight's box convention), grown by 2 px, is touched, so the labels stay
/// true.
void add_distractors(cv::Mat& image, const std::vector<io::YoloBox>& boxes,
                     const AugmentOptions& options, core::Rng& rng);

/// Blends `image` (BGR 8-bit) toward one bright airlight grey (150..240, each channel within
/// +-6 of it), with weight w(y) = s * (1 - y / rows) for a strength s drawn from
/// [0.4, 1] * options.haze_strength: the farther up a row (the farther away, on a road seen
/// from a car), the more of its contrast and saturation go. Boxes stay true (nothing moves).
void add_haze(cv::Mat& image, const AugmentOptions& options, core::Rng& rng);

/// Scales each channel of `image` (BGR 8-bit) by its own gain in 1 +- options.white_balance,
/// then applies the tone curve 255 (v / 255)^g with g drawn log-uniformly in [1 / max_gamma,
/// max_gamma]: another camera's colours and contrast. Boxes stay true (nothing moves).
void add_camera_response(cv::Mat& image, const AugmentOptions& options, core::Rng& rng);

/// Smears `image` (BGR 8-bit) along a straight line within 20 degrees of the horizontal, of an odd
/// length in 3..options.max_motion_blur_px pixels (the mean over the line, centred on each pixel,
/// so a box's centre stays where it was; its edges soften by half the length). Only odd lengths:
/// an even line cannot be centred on the pixel grid and would shift the image by half a pixel.
void add_motion_blur(cv::Mat& image, const AugmentOptions& options, core::Rng& rng);

/// The colour-safe photometric part of augment() alone, in place on a BGR 8-bit image: hue,
/// saturation, value, blur, noise and JPEG as `options` say (geometry and occlusion are not
/// touched). Used for keypoint crops, whose geometry has its own jitter.
void augment_photometric(cv::Mat& image, const AugmentOptions& options, core::Rng& rng);

}  // namespace conesight::train
