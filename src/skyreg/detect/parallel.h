// skyreg/detect/parallel.h: a tiny std::thread fork-join over index ranges (internal header of detect).
#pragma once

#include <algorithm>
#include <exception>
#include <thread>
#include <vector>

namespace skyreg::detect_internal {

// Threads to use for `requested` (0 = all hardware threads), never more than `work_items`.
inline int ResolveThreads(int requested, long long work_items) {
  int n = requested > 0 ? requested : static_cast<int>(std::thread::hardware_concurrency());
  n = std::max(1, n);
  return static_cast<int>(std::max<long long>(1, std::min<long long>(n, work_items)));
}

// Calls body(begin, end, thread_index) on `threads` contiguous chunks of [0, count) and joins.
// The first exception thrown by any chunk is rethrown here.
template <typename Body>
void ParallelFor(long long count, int threads, Body&& body) {
  if (count <= 0) return;
  threads = ResolveThreads(threads, count);
  if (threads == 1) {
    body(0LL, count, 0);
    return;
  }
  std::vector<std::thread> pool;
  std::vector<std::exception_ptr> errors(threads);
  for (int t = 0; t < threads; ++t) {
    const long long begin = count * t / threads;
    const long long end = count * (t + 1) / threads;
    pool.emplace_back([&, begin, end, t]() {
      try {
        body(begin, end, t);
      } catch (...) {
        errors[t] = std::current_exception();
      }
    });
  }
  for (std::thread& thread : pool) thread.join();
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

}  // namespace skyreg::detect_internal
