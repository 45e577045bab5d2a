#include "skyreg/simulate/random.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "skyreg/util/error.h"

namespace skyreg::simulate {
namespace {

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// floor() without a libm call on baseline x86-64 (no SSE4.1 round instruction); exact for
// |x| < 2^62, which Poisson draws never approach.
inline double FastFloor(double x) {
  const double t = static_cast<double>(static_cast<int64_t>(x));
  return t > x ? t - 1.0 : t;
}

}  // namespace

uint64_t DeriveSeed(uint64_t seed, uint64_t stream) {
  return SplitMix64(SplitMix64(seed) ^ SplitMix64(stream + 0x5851F42D4C957F2Dull));
}

Xoshiro256StarStar::Xoshiro256StarStar(uint64_t seed) {
  // The SplitMix64 sequence seed + k * golden gamma (k = 1..4) fills the 256-bit state.
  for (int k = 0; k < 4; ++k) s_[k] = SplitMix64(seed + static_cast<uint64_t>(k) * 0x9E3779B97F4A7C15ull);
}

double RandomSampler::Uniform() {
  return static_cast<double>(engine_() >> 11) * 0x1.0p-53;
}

double RandomSampler::Normal() {
  if (has_spare_normal_) {
    has_spare_normal_ = false;
    return spare_normal_;
  }
  double x, y, s;
  do {
    // Both coordinates from the 32-bit halves of one engine output.
    const uint64_t bits = engine_();
    x = static_cast<double>(bits >> 32) * 0x1.0p-31 - 1.0;
    y = static_cast<double>(bits & 0xFFFFFFFFull) * 0x1.0p-31 - 1.0;
    s = x * x + y * y;
  } while (s >= 1.0 || s == 0.0);
  const double scale = std::sqrt(-2.0 * std::log(s) / s);
  spare_normal_ = y * scale;
  has_spare_normal_ = true;
  return x * scale;
}

double RandomSampler::Poisson(double mean) {
  SKYREG_CHECK(mean >= 0 && std::isfinite(mean), "Poisson mean must be finite and >= 0, got " << mean);
  if (mean == 0) return 0;
  const bool repeated = mean == last_mean_;
  last_mean_ = mean;
  if (repeated && mean < kTableMaxMean) return PoissonByTable(mean);
  if (mean < 10) {
    // Inversion: walk the cumulative distribution from k = 0.
    double p = std::exp(-mean);
    double cumulative = p;
    const double u = Uniform();
    double k = 0;
    while (u > cumulative && k < 1000) {
      k += 1;
      p *= mean / k;
      cumulative += p;
    }
    return k;
  }
  // PTRS (Hormann 1993), constants from the paper. The two uniforms come from the two 32-bit
  // halves of one engine output (2^-32 resolution is ample for an accept/reject test); the
  // logarithms are needed only on the slow path (~11 % of draws) and computed there.
  const double sqrt_mean = std::sqrt(mean);
  const double b = 0.931 + 2.53 * sqrt_mean;
  const double a = -0.059 + 0.02483 * b;
  const double v_r = 0.9277 - 3.6224 / (b - 2);
  while (true) {
    const uint64_t bits = engine_();
    const double u = static_cast<double>(bits >> 32) * 0x1.0p-32 - 0.5;
    const double v = (static_cast<double>(bits & 0xFFFFFFFFull) + 0.5) * 0x1.0p-32;
    const double us = 0.5 - std::fabs(u);
    if (us <= 0) continue;
    const double k = FastFloor((2 * a / us + b) * u + mean + 0.43);
    if (us >= 0.07 && v <= v_r) return k;
    if (k < 0 || (us < 0.013 && v > us)) continue;
    const double inv_alpha = 1.1239 + 1.1328 / (b - 3.4);
    if (std::log(v) + std::log(inv_alpha) - std::log(a / (us * us) + b) <=
        -mean + k * std::log(mean) - std::lgamma(k + 1)) {
      return k;
    }
  }
}

double RandomSampler::PoissonByTable(double mean) {
  if (mean != table_mean_) {
    // Cumulative probabilities up to far in the upper tail (mean + 15 sigma + 30).
    const int k_max = static_cast<int>(mean + 15 * std::sqrt(mean) + 30);
    table_cdf_.resize(k_max + 1);
    double log_p = -mean;  // log P(0)
    double cumulative = 0;
    for (int k = 0; k <= k_max; ++k) {
      if (k > 0) log_p += std::log(mean / k);
      cumulative += std::exp(log_p);
      table_cdf_[k] = cumulative;
    }
    table_mean_ = mean;
  }
  const double u = Uniform() * table_cdf_.back();  // renormalised: the cut tail is < 1e-40
  const auto it = std::upper_bound(table_cdf_.begin(), table_cdf_.end(), u);
  return static_cast<double>(std::min<ptrdiff_t>(it - table_cdf_.begin(),
                                                 static_cast<ptrdiff_t>(table_cdf_.size()) - 1));
}

uint64_t RandomSampler::Index(uint64_t n) {
  SKYREG_CHECK(n > 0, "Index needs n > 0");
  // Rejection to avoid modulo bias.
  const uint64_t limit = UINT64_MAX - UINT64_MAX % n;
  uint64_t x;
  do {
    x = engine_();
  } while (x >= limit);
  return x % n;
}

}  // namespace skyreg::simulate
