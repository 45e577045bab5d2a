// The floor pass of `skyreg bench detect` sums exactly what it was given: against the integer
// sum (independent: 64-bit integer arithmetic) on odd lengths, maximal values and many threads.
#include "eval/bench/floor_pass.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

namespace skyreg::bench {
namespace {

TEST(BenchFloorPass, SumsEveryPixelExactly) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> value(0, 65535);
  // 1 Mpx + 13 (not a multiple of 32 or of the thread count), random values.
  std::vector<uint16_t> pixels(1000013);
  uint64_t truth = 0;
  for (uint16_t& p : pixels) {
    p = static_cast<uint16_t>(value(rng));
    truth += p;
  }
  for (int threads : {1, 2, 3, 7}) {
    EXPECT_EQ(StreamingFloorSum(pixels.data(), pixels.size(), threads), double(truth)) << threads;
  }
  // All at the maximum: the float partial sums are at their largest (256 x 65535 per lane).
  std::vector<uint16_t> full(3 * 8192 + 31, 65535);
  EXPECT_EQ(StreamingFloorSum(full.data(), full.size(), 1), 65535.0 * full.size());
  EXPECT_EQ(StreamingFloorSum(full.data(), 5, 2), 65535.0 * 5);
  EXPECT_EQ(StreamingFloorSum(full.data(), 0, 2), 0.0);
}

}  // namespace
}  // namespace skyreg::bench
