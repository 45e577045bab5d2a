// identify_benchmark: star identification from a star list (no image), per frame.
//
// Frames from identify_synthetic.h (the paper set-up: 4608 x 3702 px, f = 61538 px, ~250
// catalogue stars per field). Each iteration identifies one frame, cycling over a fixed set;
// counters report the median wall time per frame (from IdentifyResult::timings), the median
// CPU time of the calling thread (the fair figure on a shared machine), and the identification
// figures, so one run gives speed and quality together.
//   build-identify/bench/identify_benchmark --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <algorithm>
#include <ctime>
#include <random>
#include <vector>

#include "eval/testing/identify_synthetic.h"
#include "eval/testing/test_util.h"
#include "skyreg/identify/identify.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using identify_synthetic::Frame;
using identify_synthetic::FrameSpec;

enum class Scenario { kPaper, kWide, kRandom, kRandomWide };

double ThreadCpuMs() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

struct Set {
  std::vector<Frame> frames;
  IdentifyOptions options;
};

Set MakeSet(Scenario scenario, int n) {
  std::mt19937_64 sky_rng(1);
  const auto sky = identify_synthetic::MakeSky(5240, 10 * kDegToRad, 10.0, sky_rng);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> uni(0, 1);
  Set set;
  const bool wide = scenario == Scenario::kWide || scenario == Scenario::kRandomWide;
  const bool random = scenario == Scenario::kRandom || scenario == Scenario::kRandomWide;
  set.options.pointing_tolerance_rad = (wide ? 2.0 : 0.05) * kDegToRad;
  set.options.focal_tolerance = wide ? 0.10 : 0.05;
  for (int i = 0; i < n; ++i) {
    FrameSpec spec;
    spec.focal_error = wide ? -0.1 + 0.2 * uni(rng) : -0.02 + 0.04 * uni(rng);
    spec.pointing_error_rad = (wide ? 2.0 : 0.05) * kDegToRad * uni(rng);
    spec.widen_rad = (wide ? 2.0 : 0.1) * kDegToRad;
    spec.roll_rad = 2 * kPi * uni(rng);
    spec.roll_error_rad = 2 * kPi * uni(rng);
    spec.parity = i % 4 == 3 ? -1 : 1;
    spec.centroid_sigma_px = 0.3;
    Frame f = identify_synthetic::MakeFrame(sky, spec, (wide ? 1.0 : 3.0) * kDegToRad, rng);
    if (random) {
      identify_synthetic::ReplaceObservedByRandom(&f, 50 + static_cast<int>(200 * uni(rng)), rng);
    }
    set.frames.push_back(std::move(f));
  }
  return set;
}

void BM_Identify(benchmark::State& state, Scenario scenario, int n_frames) {
  const Set set = MakeSet(scenario, n_frames);
  const bool random = scenario == Scenario::kRandom || scenario == Scenario::kRandomWide;
  std::vector<double> ms, cpu_ms;
  int identified = 0, correct = 0, with_counterpart = 0, wrong = 0, false_frames = 0;
  size_t i = 0;
  for (auto _ : state) {
    const Frame& f = set.frames[i % set.frames.size()];
    const double cpu0 = ThreadCpuMs();
    IdentifyResult r = IdentifyStars(f.observed, f.reference, f.camera, set.options);
    const double cpu1 = ThreadCpuMs();
    benchmark::DoNotOptimize(r);
    if (i < set.frames.size()) {  // figures over one pass of the set
      ms.push_back(r.timings.total_ms);
      cpu_ms.push_back(cpu1 - cpu0);
      if (r.identified) {
        const auto s = identify_synthetic::ScoreMatches(f, r);
        const bool good =
            !random && testing::RotationAngleRad(
                           r.ref_cam_from_obs_cam, f.ref_cam_from_obs_cam) < 60 * kArcsecToRad;
        identified += good;
        false_frames += !good;
        correct += s.correct;
        wrong += s.wrong;
        with_counterpart += s.with_counterpart;
      }
    }
    ++i;
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu_ms.begin(), cpu_ms.end());
  const int n = static_cast<int>(ms.size());
  state.counters["frames"] = n;
  state.counters["median_ms"] = n ? ms[n / 2] : 0;
  state.counters["p90_ms"] = n ? ms[(9 * n) / 10] : 0;
  state.counters["median_cpu_ms"] = n ? cpu_ms[n / 2] : 0;
  state.counters["identified"] = identified;
  state.counters["false_frames"] = false_frames;
  state.counters["star_rate"] = with_counterpart ? double(correct) / with_counterpart : 0;
  state.counters["wrong_frac"] = correct + wrong ? double(wrong) / (correct + wrong) : 0;
}

BENCHMARK_CAPTURE(BM_Identify, paper_envelope, Scenario::kPaper, 200)
    ->Iterations(200)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Identify, wide_prior_2deg_10pct, Scenario::kWide, 200)
    ->Iterations(200)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Identify, random_positions, Scenario::kRandom, 1000)
    ->Iterations(1000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Identify, random_positions_wide_prior, Scenario::kRandomWide, 100)
    ->Iterations(100)
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace skyreg
