// eval/bench/floor_pass.h: the hardware's floor for detection (issue 24 section 1): one
// vectorised streaming pass over a frame's 16-bit pixels that converts each to float and sums
// them, on the same threads as the detection it is compared with. A detector must read every
// pixel at least once, so no detection of the frame can be faster than this pass;
// `skyreg bench detect` reports detection time / this pass's time, measured in the same run.
#pragma once

#include <cstddef>
#include <cstdint>

namespace skyreg::bench {

// The sum of pixels[0 .. n) as floats, on `threads` threads (contiguous chunks, >= 1; one
// started per chunk after the first, as util/threads.h's ParallelFor does for the detection).
// Exact: the float partial sums hold at most 256 values per lane (256 x 65535 < 2^24) before
// they are added into a double.
double StreamingFloorSum(const uint16_t* pixels, size_t n, int threads);

}  // namespace skyreg::bench
