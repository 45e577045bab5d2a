// skyreg/identify/chance.h: THE false-positive argument of skyreg's star identification, in
// one place for review (internal header of identify; used by identify/verify.cc for hinted
// identification and by blind/blind.cc for blind identification).
//
// A camera hypothesis (an alignment of the observed stars with catalogue stars, from any
// candidate source of identify/hypothesis.h) is accepted only through this argument:
//
// 1. The null hypothesis: "the alignment is wrong". Then the observed stars fall at positions
//    unrelated to the predicted catalogue stars; each tested star lands within the gate radius
//    g of some catalogue star with probability p = 1 - exp(-rho pi g^2) (Poisson positions of
//    density rho; ChanceMatchProbability), independently, so the number of chance matches K is
//    Binomial(n, p). The evidence of a pass that matched k of n is
//      log_odds = -ln P(K >= k | Binomial(n, p))   (BinomialTailLogOdds),
//    the false-positive probability of the test in log units.
// 2. What is counted. The stars that made the hypothesis (its 4 pairs) are neither tested nor
//    counted (they match by construction). When the pass that decides follows a refit that
//    freed parameters the hypothesis did not fit from its 4 pairs, each freed parameter can pull
//    in about one chance match: n and k are both reduced by their number (DiscountedLogOdds).
//    Hinted (verify.h): the decisive pass is before the refit (the final pass after it must
//    pass too), nothing to discount. Blind (blind.h): the decisive pass follows the refit of
//    the focal length (and k1 on wide fields): 1 or 2 discounted.
// 3. Look-elsewhere. A search tries many hypotheses; by the union bound the probability of
//    accepting a wrong one in a frame is at most sum_h P(chance hypothesis h passes)
//    <= sum_h exp(-t_h) for the thresholds t_h used. Two policies keep that sum small:
//    - a fixed threshold t with a hypothesis budget H: <= H exp(-t). Hinted: t = ln 1e9
//      (IdentifyOptions::log_odds_threshold, astrometry.net's default odds; Lang, Hogg, Mierle,
//      Blanton & Roweis 2010, AJ 139, 1782, section 2.3), H = max_hypotheses = 4000: <= 4e-6;
//    - a threshold growing with the hypotheses tried so far, t_h = t0 + ln h
//      (LookElsewhereThreshold): sum_h exp(-t0) / h <= exp(-t0) (1 + ln H) for any budget.
//      Blind: t0 = ln 1e9 (BlindOptions::accept_log_odds), H = max_hypotheses = 50000:
//      <= 1.2e-8. Without it one of 200 simulated sky fields got a false solution (11 stars,
//      rms 3.5 px, log-odds 21.3 after 1522 hypotheses; docs/blind.md).
// 4. Tight gates from the measured residuals (frames of few stars). A pass's gate is a few
//    pixels (it must hold the worst centroids and what the hypothesis's camera does not
//    model), which spends the evidence of a frame whose true residuals are 0.1-0.2 px: a star
//    tracker's 7 stars at a 1.5 px gate are 16 in log-odds, short of ln 1e9. Each matched
//    pair's leave-one-out residual (refit.h LeaveOneOutResidualsPx: its star predicted by the
//    refit on all the other pairs) does not depend on the pair's own position, so under the
//    null it lands within g of its star with probability p(g) whatever the refit freed (no
//    discount). With k(g) of the n tested stars within g, for the gates g_j = wide / 2^j,
//    j = 0 .. J-1, down to min_gate, the evidence is
//      max_j BinomialTailLogOdds(n, k(g_j), p(g_j)) - ln(2 J)       (TightGateLogOdds):
//    by the union bound over the J gates it is at least as strict as a single test at the
//    threshold, and the ln 2 keeps this test and the standard one it only ever follows within
//    1.5 exp(-t) together. Both verifications (hinted and blind) try it when their standard
//    test fails with few pairs (kTightGateMaxPairs); the random-field runs check it as well.
// The binomial is the astrometry.net form with Poisson positions; the bound assumes the tests
// of different hypotheses are no worse than independent, which the random-field runs check
// (0 false in 1000 random fields: `skyreg index selftest`; `skyreg experiment identify
// --preset random`).
#pragma once

#include <span>

#include "skyreg/util/binomial.h"

namespace skyreg::identify_internal {

// Item 1's tail, -ln P(K >= k | Binomial(n, p)): its home is util/binomial.h (the night's sky
// mask uses it too); named here as well for identify's callers.
using ::skyreg::BinomialTailLogOdds;

// P(one random position lies within gate_radius of a reference star), `density` in stars per
// unit area (same length unit as the radius).
double ChanceMatchProbability(double density, double gate_radius);

// Item 2: the evidence of k = n_matched of n_tested after a refit that freed n_freed
// parameters: BinomialTailLogOdds(n_tested - n_freed, n_matched - n_freed, p), 0 when either
// count is not positive.
double DiscountedLogOdds(int n_tested, int n_matched, int n_freed, double p);

// Item 3, the growing policy: the log-odds a hypothesis needs when it is the
// hypotheses_tried-th of the search (counting itself): base_log_odds + ln(max(1, tried)).
double LookElsewhereThreshold(double base_log_odds, long hypotheses_tried);

// Item 4. The tight-gate test is tried only on hypotheses of at most this many matched pairs
// (one refit per pair; with more, a gate of a few pixels already carries the evidence).
inline constexpr int kTightGateMaxPairs = 40;
// ... and its smallest gate, pixels (blind grows it with a PSF wider than its reference): below
// the best centroids' error a gate only loses matches.
inline constexpr double kTightGateMinPx = 0.1;

struct TightGateEvidence {
  double log_odds = 0;  // the best gate's evidence, less ln(2 gates)
  double gate_px = 0;   // that gate
  int n_matched = 0;    // leave-one-out residuals within it
  int gates = 0;        // J, the gates tried
  bool leave_one_out = true;  // false: an optimistic bound from the plain residuals (verify.h TightGateTest)
};

// Item 4: the evidence of `loo_residuals_px` (one per matched tested star; the tested stars
// without a match count as misses) of n_tested stars, over the gates wide_gate / 2^j >=
// min_gate (at least the wide gate), with the chance of a match p(g) from density (per
// pixel^2, ChanceMatchProbability).
TightGateEvidence TightGateLogOdds(int n_tested,
                                   std::span<const double> loo_residuals_px,
                                   double wide_gate_px,
                                   double min_gate_px,
                                   double density);

}  // namespace skyreg::identify_internal
