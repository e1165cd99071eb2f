#pragma once
// Repeat-factor sampling (internal): images holding a rare class are shown more often.

#include <cstdint>
#include <vector>

#include "conesight/core/random.h"

namespace conesight::train::internal {

/// Per image, how often an epoch shows it (Gupta et al., "LVIS", 2019): with f(c) the fraction
/// of the images that hold class c, r(c) = max(1, sqrt(threshold / f(c))), and an image's
/// factor is the largest of its classes' (1 without boxes). `class_masks[i]` has bit c set when
/// image i holds class c (c < num_classes). threshold <= 0: every factor 1.
/// Why: the orange classes stand at the start and on skidpad only, in a few per cent of the
/// training images, and their AP trails the blue and yellow cones'.
std::vector<double> repeat_factors(const std::vector<std::uint32_t>& class_masks, int num_classes,
                                   double threshold);

/// The per-class factors r(c) of `repeat_factors` (for the log).
std::vector<double> class_repeat_factors(const std::vector<std::uint32_t>& class_masks,
                                         int num_classes, double threshold);

/// One epoch's order of image indices: image i appears floor(r_i) or ceil(r_i) times
/// (systematic sampling over the cumulated factors, offset drawn from `offset_rng`), in all
/// round(sum r_i) entries, then shuffled with `shuffle_rng` (Fisher-Yates). With every factor 1
/// it is exactly the shuffle of 0..n-1 and `offset_rng` is not drawn from, so runs without
/// repeats are the same as before the option existed.
std::vector<int> epoch_order(const std::vector<double>& repeat, core::Rng& offset_rng,
                             core::Rng& shuffle_rng);

}  // namespace conesight::train::internal
