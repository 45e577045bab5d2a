#include "skyreg/util/binomial.h"

#include <algorithm>
#include <cmath>

#include "skyreg/util/error.h"

namespace skyreg {

double BinomialTailLogOdds(int n, int k, double p) {
  SKYREG_CHECK(n >= 0, "n = " << n);
  if (k <= 0) return 0.0;
  if (k > n) return 745.0;  // impossible under the null: the smallest double's -ln, as a cap
  p = std::clamp(p, 1e-300, 1.0);
  if (p >= 1.0) return 0.0;
  const double log_p = std::log(p), log_q = std::log1p(-p);
  // ln P(K = j) = lnC(n, j) + j ln p + (n - j) ln q, summed for j = k..n in log space.
  auto log_term = [&](int j) {
    return std::lgamma(n + 1.0) - std::lgamma(j + 1.0) - std::lgamma(n - j + 1.0) + j * log_p +
           (n - j) * log_q;
  };
  double max_term = -INFINITY;
  for (int j = k; j <= n; ++j) max_term = std::max(max_term, log_term(j));
  double sum = 0;
  for (int j = k; j <= n; ++j) sum += std::exp(log_term(j) - max_term);
  return std::max(0.0, -(max_term + std::log(sum)));
}

}  // namespace skyreg
