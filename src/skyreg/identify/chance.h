// skyreg/identify/chance.h: how improbable is a match count under random star positions?
// (internal header of identify, shared with blind/ as a leaf algorithm)
//
// Verification of a hypothesis (PAPER.md "No verification"). Under the null hypothesis
// "the alignment is wrong", the observed stars fall at positions unrelated to the reference
// stars; each tested star then lands within the gate radius g of some reference star with
// probability p = 1 - exp(-rho pi g^2) (Poisson positions of density rho), independently, so
// the number of chance matches is Binomial(n, p). The evidence for the hypothesis is
//   log_odds = -ln P(K >= k | Binomial(n, p)),
// and a hypothesis is accepted when it exceeds a threshold; astrometry.net accepts at odds
// 1e9 (ln 1e9 = 20.7; Lang, Hogg, Mierle, Blanton & Roweis 2010, AJ 139, 1782, section 2.3).
// With <= 1e4 hypotheses per frame this keeps false identifications below ~1e-5 per frame.
#pragma once

namespace skyreg::identify_internal {

// P(one random position lies within gate_radius of a reference star), `density` in stars per
// unit area (same length unit as the radius).
double ChanceMatchProbability(double density, double gate_radius);

// -ln P(K >= k) for K ~ Binomial(n, p); 0 when k <= 0; large but finite when p is tiny.
double BinomialTailLogOdds(int n, int k, double p);

}  // namespace skyreg::identify_internal
