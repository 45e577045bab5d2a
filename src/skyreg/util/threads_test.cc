// util/threads.h: thread counts are clamped, and a thread that cannot start does not end the
// process (issue 25: `--threads 5000` under `ulimit -v` was std::terminate).
#include "skyreg/util/threads.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <stdexcept>
#include <thread>
#include <vector>

namespace skyreg {
namespace {

TEST(ClampThreads, StaysWithinFourPerHardwareThreadAnd256) {
  const int hardware = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  EXPECT_EQ(ClampThreads(0), hardware);
  EXPECT_EQ(ClampThreads(-7), hardware);
  EXPECT_EQ(ClampThreads(1), 1);
  EXPECT_EQ(ClampThreads(5000), std::min(256, 4 * hardware));
  EXPECT_EQ(ClampThreads(100000), std::min(256, 4 * hardware));
}

TEST(ParallelFor, CoversTheRangeOnceInContiguousChunks) {
  for (int threads : {1, 3, 8}) {
    std::vector<std::atomic<int>> hits(100);
    ParallelFor(100, threads, [&](long long begin, long long end, int) {
      EXPECT_LE(begin, end);
      for (long long i = begin; i < end; ++i) ++hits[static_cast<size_t>(i)];
    });
    for (const std::atomic<int>& h : hits) EXPECT_EQ(h.load(), 1);
  }
  int calls = 0;
  ParallelFor(0, 4, [&](long long, long long, int) { ++calls; });
  EXPECT_EQ(calls, 0);
}

TEST(ParallelForEach, CallsEveryIndexOnceAndRethrows) {
  std::vector<std::atomic<int>> hits(37);
  ParallelForEach(37, 5, [&](int i) { ++hits[static_cast<size_t>(i)]; });
  for (const std::atomic<int>& h : hits) EXPECT_EQ(h.load(), 1);
  EXPECT_THROW(ParallelForEach(10, 3, [](int i) {
                 if (i == 7) throw std::runtime_error("seven");
               }),
               std::runtime_error);
}

TEST(RunOnThreads, RunsEveryWorkerOnceAndRethrowsAfterJoining) {
  std::atomic<int> sum{0};
  EXPECT_EQ(RunOnThreads(5, [&](int t) { sum += 1 << t; }), 5);
  EXPECT_EQ(sum.load(), 31);
  std::atomic<int> ran{0};
  EXPECT_THROW(RunOnThreads(4,
                            [&](int t) {
                              ++ran;
                              if (t == 2) throw std::runtime_error("worker 2");
                            }),
               std::runtime_error);
  EXPECT_EQ(ran.load(), 4);  // every worker ran, all joined, then the throw
}

#if !defined(__SANITIZE_ADDRESS__)
// Under an address-space limit that leaves room for only a few 8 MiB stacks, 64 workers all
// run (the ones whose thread could not start run on the caller), and the process lives.
void RunSixtyFourWorkersUnderALimit() {
  long pages = 0;
  std::ifstream("/proc/self/statm") >> pages;
  const rlim_t limit = static_cast<rlim_t>(pages) * sysconf(_SC_PAGESIZE) + (40u << 20);
  const rlimit r{limit, limit};
  setrlimit(RLIMIT_AS, &r);
  std::atomic<int> ran{0};
  const int threads = RunOnThreads(64, [&](int) { ++ran; });
  std::_Exit(ran.load() == 64 && threads >= 1 && threads < 64 ? 0 : 1);
}

TEST(RunOnThreadsDeathTest, DegradesUnderAnAddressSpaceLimit) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(RunSixtyFourWorkersUnderALimit(), ::testing::ExitedWithCode(0), "");
}
#endif

}  // namespace
}  // namespace skyreg
