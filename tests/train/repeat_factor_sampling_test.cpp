// Scope: repeat-factor sampling of the detector's training images (src/train): the factors from
// the classes' image fractions, and the epoch order that shows each image that often.
#include "train/repeat_factor_sampling.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <numeric>

namespace conesight::train::internal {
namespace {

constexpr std::uint32_t kBlue = 1u << 0, kOrange = 1u << 2;

// 90 images of blue cones, 10 of blue and orange ones, 5 of none.
std::vector<std::uint32_t> skewed_set() {
  std::vector<std::uint32_t> m(90, kBlue);
  m.insert(m.end(), 10, kBlue | kOrange);
  m.insert(m.end(), 5, 0u);
  return m;
}

TEST(RepeatFactorSampling, ARareClassRepeatsItsImagesBySqrtOfThresholdOverFraction) {
  const auto masks = skewed_set();
  // f(blue) = 100/105, f(orange) = 10/105; threshold 0.4: r(orange) = sqrt(0.4 * 10.5) = 2.05.
  const auto rc = class_repeat_factors(masks, 4, 0.4);
  EXPECT_DOUBLE_EQ(rc[0], 1.0);
  EXPECT_NEAR(rc[2], std::sqrt(0.4 * 105 / 10), 1e-12);
  EXPECT_DOUBLE_EQ(rc[1], 1.0);  // a class no image holds
  const auto r = repeat_factors(masks, 4, 0.4);
  EXPECT_DOUBLE_EQ(r[0], 1.0);
  EXPECT_NEAR(r[95], rc[2], 1e-12);  // the rarest class decides
  EXPECT_DOUBLE_EQ(r[100], 1.0);     // no boxes
  for (double x : repeat_factors(masks, 4, 0.0)) EXPECT_EQ(x, 1.0);
}

TEST(RepeatFactorSampling, EachImageIsShownTheFloorOrCeilingOfItsFactor) {
  std::vector<double> r(40, 1.0);
  for (int i = 0; i < 10; ++i) r[i] = 2.0;   // exactly twice
  for (int i = 10; i < 20; ++i) r[i] = 1.5;  // once or twice, twice in half the epochs
  const double total = std::accumulate(r.begin(), r.end(), 0.0);  // 20 + 15 + 20 = 55
  std::map<int, int> twice;
  const int epochs = 400;
  for (int e = 0; e < epochs; ++e) {
    core::Rng offset(core::Rng::derive(7, 1, e)), shuffle(core::Rng::derive(7, 2, e));
    const std::vector<int> order = epoch_order(r, offset, shuffle);
    ASSERT_EQ(order.size(), static_cast<std::size_t>(std::lround(total)));
    std::vector<int> count(r.size(), 0);
    for (int i : order) ++count[i];
    for (std::size_t i = 0; i < r.size(); ++i) {
      ASSERT_GE(count[i], static_cast<int>(std::floor(r[i]))) << i;
      ASSERT_LE(count[i], static_cast<int>(std::ceil(r[i]))) << i;
      if (count[i] == 2) ++twice[static_cast<int>(i)];
    }
  }
  // The 1.5 images: twice in half of the epochs each (binomial sd over 400 epochs: 10).
  for (int i = 10; i < 20; ++i) EXPECT_NEAR(twice[i], epochs / 2, 50) << i;
}

TEST(RepeatFactorSampling, WithoutRepeatsTheOrderIsThePlainShuffleAndTheOffsetIsNotDrawn) {
  const std::vector<double> r(25, 1.0);
  core::Rng offset(11), shuffle(12), reference(12);
  const std::vector<int> order = epoch_order(r, offset, shuffle);
  std::vector<int> expected(25);
  std::iota(expected.begin(), expected.end(), 0);
  for (int i = 24; i > 0; --i) std::swap(expected[i], expected[reference.uniform_int(0, i)]);
  EXPECT_EQ(order, expected);
  core::Rng untouched(11);
  EXPECT_EQ(offset.next_u64(), untouched.next_u64());
}

}  // namespace
}  // namespace conesight::train::internal
