// skyreg/detect/simd.h: 8-float vectors for the module's hot loops (module-internal).
//
// Loops over pixel rows are written with GCC/Clang vector types of 8 floats (one AVX register,
// two SSE ones) where the compiler, left alone, vectorises the wrong loop (a short tap loop
// instead of the long pixel loop) or none. Functions marked SKYREG_DETECT_CLONES are compiled
// twice (target_clones: AVX2 where the CPU has it, else the baseline SSE2) and chosen at load
// time. Both clones perform the same float operations in the same order (no FMA contraction:
// each product is rounded before it is added), so results have the same bits on every x86-64
// machine.
#pragma once

#include <cstring>

// (Defined empty on the command line, -DSKYREG_DETECT_CLONES=, it builds the baseline only:
// how the claim of equal bits was checked.)
#ifndef SKYREG_DETECT_CLONES
#if defined(__x86_64__) && defined(__GNUC__)
#define SKYREG_DETECT_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SKYREG_DETECT_CLONES
#endif
#endif

namespace skyreg::detect_internal {

typedef float Floats8 __attribute__((vector_size(32)));
typedef int Ints8 __attribute__((vector_size(32)));

// Unaligned load and store. Always inlined, so the ABI of passing a 32-byte vector by value
// (GCC's -Wpsabi note for translation units without AVX) never applies.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"
[[gnu::always_inline]] inline Floats8 Load8(const float* p) {
  Floats8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
[[gnu::always_inline]] inline void Store8(float* p, const Floats8& v) {
  std::memcpy(p, &v, sizeof v);
}
#pragma GCC diagnostic pop

}  // namespace skyreg::detect_internal
