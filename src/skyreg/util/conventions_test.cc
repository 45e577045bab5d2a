// util/median.h against numpy.median (values printed by /usr/bin/python3 with numpy, 2026-12-23)
// and hand values; util/luminance.h against the Rec. 709 weights; util/timer.h.
#include "skyreg/util/median.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "skyreg/util/luminance.h"
#include "skyreg/util/timer.h"

namespace skyreg {
namespace {

TEST(Median, MatchesNumpyOnOddAndEvenCounts) {
  EXPECT_EQ(Median({3, 1, 2}), 2.0);                    // np.median([3, 1, 2])
  EXPECT_EQ(Median({4, 1, 3, 2}), 2.5);                 // np.median([4, 1, 3, 2])
  EXPECT_EQ(Median({5.5, -1, 2, 2, 7, 100}), 3.75);     // np.median(...) = (2 + 5.5) / 2
  EXPECT_EQ(Median({1e300, -1e300}), 0.0);              // no overflow in the mean of the two
  EXPECT_DOUBLE_EQ(Median({0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8}), 0.45);
  std::vector<double> even, odd;
  for (int i = 1; i <= 1000; ++i) even.push_back(std::sin(i));
  for (int i = 1; i <= 999; ++i) odd.push_back(std::sin(i));
  EXPECT_NEAR(Median(even), 1.5072176666048407e-05, 1e-15);   // np.median(np.sin(np.arange(1, 1001)))
  EXPECT_NEAR(Median(odd), -3.014435335948845e-05, 1e-15);    // np.median(np.sin(np.arange(1, 1000)))
}

TEST(Median, EmptyGivesTheCallersValueAndFloatsMatchDoubles) {
  EXPECT_TRUE(std::isnan(Median({})));
  EXPECT_EQ(Median({}, 0.0), 0.0);
  std::vector<float> f = {4, 1, 3, 2};
  EXPECT_EQ(MedianInPlace(f), 2.5);
  std::vector<float> none;
  EXPECT_TRUE(std::isnan(MedianInPlace(none)));
}

TEST(UpperMedian, IsElementHalfNOfTheSortedValues) {
  std::vector<double> even = {4, 1, 3, 2};
  EXPECT_EQ(UpperMedianInPlace(even), 3.0);  // sorted [1, 2, 3, 4][2]
  std::vector<float> odd = {9, -2, 5, 5, 0};
  EXPECT_EQ(UpperMedianInPlace(odd), 5.0f);  // sorted [-2, 0, 5, 5, 9][2]
  std::vector<float> one = {7};
  EXPECT_EQ(UpperMedianInPlace(one), 7.0f);
}

TEST(Luminance, IsRec709OfTheStoredValues) {
  EXPECT_FLOAT_EQ(Luminance(1, 0, 0), 0.2126f);
  EXPECT_FLOAT_EQ(Luminance(0, 1, 0), 0.7152f);
  EXPECT_FLOAT_EQ(Luminance(0, 0, 1), 0.0722f);
  EXPECT_FLOAT_EQ(Luminance(255, 255, 255), 255.0f);  // the weights sum to 1: grey stays grey
  EXPECT_FLOAT_EQ(Luminance(10, 20, 30), 2.126f + 14.304f + 2.166f);
}

TEST(Stopwatch, CountsForwardInMillisecondsAndSeconds) {
  const Stopwatch watch;
  const double ms = watch.ElapsedMs();
  const double s = watch.ElapsedS();
  EXPECT_GE(ms, 0.0);
  EXPECT_GE(s * 1000.0, ms);  // read later, so not smaller
}

}  // namespace
}  // namespace skyreg
