// Registration cost against the number of cameras (issue 15: 10 cameras 6 s, 20 cameras 23 s,
// 40 cameras past 60 s before the sparse joint fit). Synthetic solved rigs (register_synthetic.h:
// star lists from known geometry, no rendering, detection or identification, whose cost is per
// camera anyway): N cameras on one mount in a grid 5 deg apart (7.3 x 5.5 deg fields, so each
// camera overlaps its 8 neighbours), 60 stars per camera, f,pp,k1 per camera. Timed:
// RegisterSolved = the joint fit (build, rejection rounds, final solve, covariance of the
// reported blocks) and the analysis of the overlapping pairs. Counters: joint_ms, pairs_ms,
// pairs, ms_per_camera. BM_RegisterSolvedDenseAllPairs forces the dense solver and every pair
// (the structure before issue 15) for comparison. Run:
//   cmake -S . -B build-x -DSKYREG_BUILD_BENCHMARKS=ON && cmake --build build-x --target
//   register_scaling_benchmark && build-x/src/skyreg/register/register_scaling_benchmark
#include <benchmark/benchmark.h>

#include <map>

#include "eval/testing/register_synthetic.h"
#include "skyreg/register/register.h"

namespace skyreg {
namespace {

const register_synthetic::SyntheticRig& Rig(int n_cameras) {
  static std::map<int, register_synthetic::SyntheticRig>* rigs =
      new std::map<int, register_synthetic::SyntheticRig>;
  auto found = rigs->find(n_cameras);
  if (found == rigs->end()) {
    register_synthetic::SyntheticRigSpec spec;
    spec.n_cameras = n_cameras;
    spec.seed = 42;
    found = rigs->emplace(n_cameras, register_synthetic::MakeSyntheticRig(spec)).first;
  }
  return found->second;
}

void Run(benchmark::State& state, const RegisterOptions& options) {
  const int n = static_cast<int>(state.range(0));
  const register_synthetic::SyntheticRig& rig = Rig(n);
  RegistrationResult r;
  for (auto _ : state) {
    r = RegisterSolved(rig.rig, rig.views, rig.catalog, options);
    benchmark::DoNotOptimize(r.summary.success);
  }
  if (!r.summary.success || !r.summary.covariance_ok) {
    state.SkipWithError((r.summary.message + " / " + r.summary.covariance_message).c_str());
    return;
  }
  state.counters["joint_ms"] = r.timings.joint_ms;
  state.counters["pairs_ms"] = r.timings.pairs_ms;
  state.counters["pairs"] = static_cast<double>(r.pairs.size());
  state.counters["joint_stars"] = r.summary.joint_stars;
  state.counters["ms_per_camera"] = r.timings.total_ms / n;
  state.SetComplexityN(n);
}
void BM_RegisterSolvedScaling(benchmark::State& state) {
  RegisterOptions options;
  options.num_threads = 1;
  Run(state, options);
}
BENCHMARK(BM_RegisterSolvedScaling)
    ->Arg(10)
    ->Arg(20)
    ->Arg(40)
    ->Arg(100)
    ->Arg(200)
    ->Arg(500)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Complexity();

// The structure before issue 15, for comparison: dense solver and dense covariance, every
// pair of cameras analysed.
void BM_RegisterSolvedDenseAllPairs(benchmark::State& state) {
  RegisterOptions options;
  options.num_threads = 1;
  options.joint_dense_max_parameters = 1 << 30;
  options.pairs = RegisterOptions::PairSelection::kAll;
  Run(state, options);
}
// 100 cameras take ~70 s of CPU this way: not in the default list.
BENCHMARK(BM_RegisterSolvedDenseAllPairs)
    ->Arg(10)
    ->Arg(20)
    ->Arg(40)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Complexity();

}  // namespace
}  // namespace skyreg
