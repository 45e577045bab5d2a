// skyreg/util/threads.h: how many threads skyreg starts, and starting them without dying.
//
// `--threads 5000` or `--jobs 100000` under an address-space limit (`ulimit -v`) ended in
// std::terminate: each std::thread reserves a stack (8 MiB by default), and a thread that cannot
// be started throws std::system_error from the std::thread constructor. So every place that
// starts threads asks ClampThreads for the count and starts them with RunOnThreads, which runs
// the work of a thread that could not be started on the calling thread instead. This is the one
// thread pool: ParallelFor (contiguous chunks) and ParallelForEach (one index at a time from a
// shared counter, for uneven work) are built on RunOnThreads.
#pragma once

#include <algorithm>
#include <atomic>
#include <exception>
#include <system_error>
#include <thread>
#include <vector>

namespace skyreg {

// The most threads skyreg starts for one pool: 4 per hardware thread (more never helps
// CPU-bound work and only adds stacks), and never more than kMaxThreads (256 stacks are 2 GiB of
// address space).
inline constexpr int kMaxThreads = 256;

// Threads to use for `requested` (<= 0 means one per hardware thread): at least 1, at most
// min(kMaxThreads, 4 x hardware threads).
inline int ClampThreads(int requested) {
  const int hardware = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const int most = std::min(kMaxThreads, 4 * hardware);
  const int wanted = requested > 0 ? requested : hardware;
  return std::clamp(wanted, 1, most);
}

// Runs worker(t) for every t in [0, n): t >= 1 each on a new thread, t = 0 on the caller, and
// joins them all. When a thread cannot be started (std::system_error: no address space for its
// stack, the process's thread limit), that worker and all after it run on the caller, one after
// the other, after worker(0): the same work on fewer threads. An exception thrown by a worker
// is rethrown here (the first one, by t) after every thread has been joined. Returns how many
// threads ran (1 + those started).
template <typename Worker>
int RunOnThreads(int n, Worker&& worker) {
  n = std::max(1, n);
  std::vector<std::exception_ptr> errors(static_cast<size_t>(n));
  auto guarded = [&](int t) {
    try {
      worker(t);
    } catch (...) {
      errors[static_cast<size_t>(t)] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  int started = 1;
  try {
    pool.reserve(static_cast<size_t>(n - 1));
    for (; started < n; ++started) pool.emplace_back(guarded, started);
  } catch (const std::system_error&) {
    // fewer threads: the rest run below on this one
  } catch (const std::bad_alloc&) {
  }
  const int threads = static_cast<int>(pool.size()) + 1;
  guarded(0);
  for (int t = started; t < n; ++t) guarded(t);
  for (std::thread& thread : pool) thread.join();
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  return threads;
}

// Threads to use for `requested` (<= 0 = one per hardware thread; at most ClampThreads' limit),
// never more than `work_items`.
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
  RunOnThreads(threads, [&](int t) { body(count * t / threads, count * (t + 1) / threads, t); });
}

// Calls body(i) for every i in [0, count) on up to `threads` threads, each taking the next index
// from a shared counter (for items of uneven cost), and joins; exceptions as RunOnThreads.
template <typename Body>
void ParallelForEach(int count, int threads, Body&& body) {
  if (count <= 0) return;
  std::atomic<int> next{0};
  RunOnThreads(ResolveThreads(threads, count), [&](int) {
    for (int i; (i = next.fetch_add(1)) < count;) body(i);
  });
}

}  // namespace skyreg
