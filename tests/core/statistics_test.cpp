// Scope: core::upper_median and core::median on odd, even, unsorted and empty inputs.
#include "conesight/core/statistics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace conesight::core {
namespace {

TEST(Statistics, AnOddCountHasOneMedianWhateverTheOrder) {
  const std::vector<double> v = {9, -1, 4, 7, 2};
  EXPECT_EQ(upper_median(v), 4);
  EXPECT_EQ(median(v), 4);
}

TEST(Statistics, AnEvenCountsUpperMedianIsAValueTheMedianTheMeanOfTheMiddleTwo) {
  const std::vector<double> v = {10, 1, 3, 8};  // sorted: 1 3 8 10
  EXPECT_EQ(upper_median(v), 8);
  EXPECT_EQ(median(v), 5.5);
  EXPECT_EQ(upper_median(std::vector<float>{2.5f, 0.5f}), 2.5f);
  EXPECT_EQ(median(std::vector<float>{2.5f, 0.5f}), 1.5f);
}

TEST(Statistics, RepeatedValuesAndOneValue) {
  EXPECT_EQ(median(std::vector<double>{3, 3, 1, 3}), 3);
  EXPECT_EQ(upper_median(std::vector<double>{-2}), -2);
  EXPECT_EQ(median(std::vector<double>{-2}), -2);
}

TEST(Statistics, AnEmptySetHasNoMedian) {
  EXPECT_TRUE(std::isnan(upper_median(std::vector<double>{})));
  EXPECT_TRUE(std::isnan(median(std::vector<float>{})));
}

}  // namespace
}  // namespace conesight::core
