// skyreg/detect/parallel.h: a tiny std::thread fork-join over index ranges (internal header of detect).
#pragma once

#include <algorithm>

#include "skyreg/util/threads.h"

namespace skyreg::detect_internal {

// Threads to use for `requested` (0 = all hardware threads; at most ClampThreads' limit), never
// more than `work_items`.
inline int ResolveThreads(int requested, long long work_items) {
  const int n = ClampThreads(requested);
  return static_cast<int>(std::max<long long>(1, std::min<long long>(n, work_items)));
}

// Calls body(begin, end, thread_index) on `threads` contiguous chunks of [0, count) and joins
// (RunOnThreads: a chunk whose thread cannot be started runs on the caller). The first
// exception thrown by any chunk is rethrown here.
template <typename Body>
void ParallelFor(long long count, int threads, Body&& body) {
  if (count <= 0) return;
  threads = ResolveThreads(threads, count);
  if (threads == 1) {
    body(0LL, count, 0);
    return;
  }
  RunOnThreads(threads, [&](int t) {
    body(count * t / threads, count * (t + 1) / threads, t);
  });
}

}  // namespace skyreg::detect_internal
