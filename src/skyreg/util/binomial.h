// skyreg/util/binomial.h: the one binomial tail of the project, in log units.
//
// -ln P(K >= k) for K ~ Binomial(n, p): the evidence that k successes of n are more than chance
// at rate p. Identification's false-positive argument is built on it (identify/chance.h, hinted
// and blind), and so is the night's test of an obstructed sky cell (night/sky_obstruction.h:
// few stars found where many were predicted, as the tail of the misses).
#pragma once

namespace skyreg {

// -ln P(K >= k) for K ~ Binomial(n, p) (n >= 0), summed term by term in log space (lgamma), so
// it stays finite and accurate for tails far below the smallest double's reach of a direct sum:
// 0 when k <= 0 or p >= 1; 745 (-ln of the smallest double, a cap) when k > n; p is clamped to
// at least 1e-300. InternalError when n < 0.
double BinomialTailLogOdds(int n, int k, double p);

}  // namespace skyreg
