#include "eval/bench/floor_pass.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include "skyreg/util/threads.h"

// The vectors are passed by value only in always-inlined code, so GCC's -Wpsabi note (about the
// ABI of AVX vectors in a translation unit built without AVX; reported at its end) is moot.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace skyreg::bench {
namespace {

// GCC/Clang vector types: 8 uint16 (one SSE register) widened to 8 floats (one AVX register).
typedef uint16_t U16x8 __attribute__((vector_size(16)));
typedef float F32x8 __attribute__((vector_size(32)));

[[gnu::always_inline]] inline F32x8 Widen(const uint16_t* p) {
  U16x8 x;
  std::memcpy(&x, p, sizeof x);
  return __builtin_convertvector(x, F32x8);
}

// Sum of p[0 .. n): four 8-float accumulators (32 pixels an iteration), flushed into a double
// every 256 iterations while their float sums are still exact. Compiled for AVX2 and the
// baseline, chosen at load time, like the detection's own hot loops (detect/simd.h).
#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target_clones("avx2", "default")))
#endif
double SumChunk(const uint16_t* p, size_t n) {
  double total = 0.0;
  size_t i = 0;
  constexpr size_t kBlock = 256 * 32;
  while (i + 32 <= n) {
    F32x8 a0 = {}, a1 = {}, a2 = {}, a3 = {};
    const size_t end = i + kBlock <= n ? i + kBlock : n - (n - i) % 32;
    for (; i < end; i += 32) {
      a0 += Widen(p + i);
      a1 += Widen(p + i + 8);
      a2 += Widen(p + i + 16);
      a3 += Widen(p + i + 24);
    }
    // Each lane holds <= 256 x 65535 < 2^24, exact in float; their sums need a double.
    for (int j = 0; j < 8; ++j) {
      total += (double(a0[j]) + double(a1[j])) + (double(a2[j]) + double(a3[j]));
    }
  }
  for (; i < n; ++i) total += p[i];
  return total;
}

}  // namespace

double StreamingFloorSum(const uint16_t* pixels, size_t n, int threads) {
  threads = std::max(1, threads);
  std::vector<double> partial(static_cast<size_t>(threads), 0.0);
  ParallelFor(threads, threads, [&](long long begin, long long end, int) {
    for (long long t = begin; t < end; ++t) {
      const size_t b = n * static_cast<size_t>(t) / threads;
      const size_t e = n * static_cast<size_t>(t + 1) / threads;
      partial[static_cast<size_t>(t)] = SumChunk(pixels + b, e - b);
    }
  });
  double sum = 0.0;
  for (double s : partial) sum += s;
  return sum;
}

}  // namespace skyreg::bench
