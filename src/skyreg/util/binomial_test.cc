#include "skyreg/util/binomial.h"

#include <gtest/gtest.h>

#include <cmath>

namespace skyreg {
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

}  // namespace
}  // namespace skyreg
