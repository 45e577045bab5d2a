#include "skyreg/identify/chance.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "skyreg/util/units.h"

namespace skyreg::identify_internal {
namespace {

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

// Item 4 under its null hypothesis, by simulation: each of n tested stars has a leave-one-out
// residual to its nearest chance star of a Poisson field (P(r <= g) = 1 - exp(-rho pi g^2),
// drawn exactly; stars beyond the wide gate are misses). The test passes a threshold t no more
// often than exp(-t) / 2 (the union bound over its gates with the ln(2 J) it charges).
TEST(TightGateLogOdds, UnderTheNullPassesNoMoreOftenThanItsBound) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const double density = 2e-4, wide = 3.0;  // p(wide) = 0.0057 per star
  for (const int n : {6, 12, 40}) {
    for (const double t : {2.0, 3.0, 4.0}) {
      const int trials = 40000;
      int passed = 0;
      std::vector<double> r;
      for (int trial = 0; trial < trials; ++trial) {
        r.clear();
        for (int i = 0; i < n; ++i) {
          const double d = std::sqrt(-std::log(1.0 - uniform(rng)) / (density * kPi));
          if (d <= wide) r.push_back(d);
        }
        passed += TightGateLogOdds(n, r, wide, 0.1, density).log_odds >= t;
      }
      const double bound = 0.5 * std::exp(-t);
      // 3 binomial sigmas above the bound.
      EXPECT_LE(passed, trials * bound + 3 * std::sqrt(trials * bound)) << "n " << n << ", t " << t;
    }
  }
}

// Gates wide / 2^j down to min_gate; the best is the one where the residuals sit.
TEST(TightGateLogOdds, FindsTheGateOfTheResidualsAndChargesForTheGatesTried) {
  const double density = 5e-5, wide = 1.6;
  const std::vector<double> r = {0.08, 0.15, 0.19, 1.5};  // three within 0.2, one only within 1.6
  const TightGateEvidence e = TightGateLogOdds(10, r, wide, 0.09, density);
  EXPECT_EQ(e.gates, 5);  // 1.6, 0.8, 0.4, 0.2, 0.1
  EXPECT_DOUBLE_EQ(e.gate_px, 0.2);
  EXPECT_EQ(e.n_matched, 3);
  EXPECT_NEAR(e.log_odds,
              BinomialTailLogOdds(10, 3, ChanceMatchProbability(density, 0.2)) - std::log(10.0), 1e-12);
  // The standard test at the wide gate, with all four, has less evidence.
  EXPECT_LT(BinomialTailLogOdds(10, 4, ChanceMatchProbability(density, wide)), e.log_odds);
  // No residuals: no evidence, still one gate at least.
  const TightGateEvidence none = TightGateLogOdds(10, {}, 0.05, 0.1, density);
  EXPECT_EQ(none.gates, 1);
  EXPECT_LT(none.log_odds, 0.0);
}

}  // namespace
}  // namespace skyreg::identify_internal
