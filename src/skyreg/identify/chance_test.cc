#include "skyreg/identify/chance.h"

#include <gtest/gtest.h>

#include <cmath>

#include "skyreg/util/units.h"

namespace skyreg::identify_internal {
namespace {

// Hand-computed binomial tails.
TEST(BinomialTailLogOdds, HandComputedTails) {
  // P(K >= 2 | n 3, p 1/2) = (3 + 1) / 8 = 1/2.
  EXPECT_NEAR(BinomialTailLogOdds(3, 2, 0.5), std::log(2.0), 1e-12);
  // P(K >= 10 | n 10, p 0.1) = 1e-10.
  EXPECT_NEAR(BinomialTailLogOdds(10, 10, 0.1), 10 * std::log(10.0), 1e-9);
  // P(K >= 1 | n 4, p 0.2) = 1 - 0.8^4 = 0.5904.
  EXPECT_NEAR(BinomialTailLogOdds(4, 1, 0.2), -std::log(0.5904), 1e-12);
  // Nothing matched: no evidence.
  EXPECT_EQ(BinomialTailLogOdds(100, 0, 0.01), 0.0);
}

// Astrometry.net-like regime: 150 stars, p = 0.005 (0.75 expected), 20 matched. Reference
// value from an independent sum in Python (math.lgamma over j = 20..150): 50.03476576826764;
// its first term alone is C(150,20) p^20 q^130 = e^(-50.07).
TEST(BinomialTailLogOdds, StrongEvidence) {
  EXPECT_NEAR(BinomialTailLogOdds(150, 20, 0.005), 50.03476576826764, 1e-9);  // rounding only
}

TEST(ChanceMatchProbability, PoissonDisc) {
  // density 1 per 100 px^2, gate 1 px: 1 - exp(-pi/100).
  EXPECT_NEAR(ChanceMatchProbability(0.01, 1.0), 1 - std::exp(-kPi / 100), 1e-15);
  EXPECT_EQ(ChanceMatchProbability(0.0, 5.0), 0.0);
}

TEST(DiscountedLogOdds, RemovesTheFreedParametersFromBothCounts) {
  // 12 of 40 matched after freeing 2 parameters = 10 of 38.
  EXPECT_EQ(DiscountedLogOdds(40, 12, 2, 0.01), BinomialTailLogOdds(38, 10, 0.01));
  EXPECT_EQ(DiscountedLogOdds(40, 12, 0, 0.01), BinomialTailLogOdds(40, 12, 0.01));
  EXPECT_EQ(DiscountedLogOdds(40, 2, 2, 0.01), 0.0);  // nothing left beyond the freed ones
  EXPECT_EQ(DiscountedLogOdds(1, 3, 2, 0.01), 0.0);
}

TEST(LookElsewhereThreshold, GrowsWithTheLogOfTheHypothesesTried) {
  const double t0 = std::log(1e9);
  EXPECT_EQ(LookElsewhereThreshold(t0, 1), t0);
  EXPECT_EQ(LookElsewhereThreshold(t0, 0), t0);
  EXPECT_NEAR(LookElsewhereThreshold(t0, 1522), std::log(1e9 * 1522), 1e-12);
  // The union bound over a search of H hypotheses: sum_h exp(-t_h) = exp(-t0) * H_H (the
  // harmonic number) <= exp(-t0) (1 + ln H).
  double sum = 0;
  const long h_max = 50000;
  for (long h = 1; h <= h_max; ++h) sum += std::exp(-LookElsewhereThreshold(t0, h));
  EXPECT_LE(sum, 1e-9 * (1 + std::log(double(h_max))));
  EXPECT_LT(sum, 1.2e-8);
}

}  // namespace
}  // namespace skyreg::identify_internal
