#include "skyreg/identify/chance.h"

#include <algorithm>
#include <cmath>

#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::identify_internal {

double ChanceMatchProbability(double density, double gate_radius) {
  SKYREG_CHECK(density >= 0 && gate_radius >= 0, "density " << density << ", gate " << gate_radius);
  return -std::expm1(-density * kPi * gate_radius * gate_radius);
}

double DiscountedLogOdds(int n_tested, int n_matched, int n_freed, double p) {
  const int n = n_tested - n_freed, k = n_matched - n_freed;
  return k > 0 && n > 0 ? BinomialTailLogOdds(n, k, p) : 0.0;
}

double LookElsewhereThreshold(double base_log_odds, long hypotheses_tried) {
  return base_log_odds + std::log(static_cast<double>(std::max(1L, hypotheses_tried)));
}

TightGateEvidence TightGateLogOdds(int n_tested,
                                   std::span<const double> loo_residuals_px,
                                   double wide_gate_px,
                                   double min_gate_px,
                                   double density) {
  SKYREG_CHECK(wide_gate_px > 0 && min_gate_px > 0, "gates " << wide_gate_px << ", " << min_gate_px);
  TightGateEvidence best;
  double best_raw = -1;
  int gates = 0;
  for (double g = wide_gate_px; gates == 0 || g >= min_gate_px; g *= 0.5) {
    ++gates;
    int k = 0;
    for (double r : loo_residuals_px) k += r <= g;
    const double lo = BinomialTailLogOdds(n_tested, k, ChanceMatchProbability(density, g));
    if (lo > best_raw) {
      best_raw = lo;
      best.gate_px = g;
      best.n_matched = k;
    }
  }
  best.gates = gates;
  best.log_odds = best_raw - std::log(2.0 * gates);
  return best;
}

}  // namespace skyreg::identify_internal
