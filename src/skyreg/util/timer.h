// skyreg/util/timer.h: the one wall-clock stopwatch (std::chrono::steady_clock, monotonic) for
// the per-stage timings that results, batch lines, benchmarks and progress bars report.
// (Timings are reported, never asserted: tests do not time anything.)
#pragma once

#include <chrono>

namespace skyreg {

class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  void Restart() { start_ = std::chrono::steady_clock::now(); }
  double ElapsedMs() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_)
        .count();
  }
  double ElapsedS() const { return ElapsedMs() / 1000.0; }

 private:
  std::chrono::steady_clock::time_point start_;
};

}  // namespace skyreg
