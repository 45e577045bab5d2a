// Registration of the paper's rig: three 4608 x 3702 cameras (simulated once), from images in
// memory (detection, identification, calibration of every camera, joint fit, pairs), from
// already solved views (joint fit and pairs only), and one camera's resampling for the stack.
// Issue 7 target: register three 4608 x 3702 cameras in < 1 s wall on 2 cores.
#include <benchmark/benchmark.h>

#include "skyreg/register/register.h"
#include "skyreg/register/stack.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"

namespace skyreg {
namespace {

struct Fixture {
  Catalog catalog;
  simulate::SimulationResult sim;
  std::vector<Image> images;
  RegistrationResult solved;
};

const Fixture& PaperOrion() {
  static const Fixture* fixture = [] {
    auto* f = new Fixture;
    f->catalog = LoadDefaultCatalog();
    const Rig input = ParseRig(simulate::ScenarioRig("paper-orion"), "paper-orion");
    f->sim = simulate::SimulateRig(input, f->catalog);
    for (const simulate::SimulatedImage& image : f->sim.images)
      f->images.push_back(image.render.image);
    f->solved = RegisterImages(f->sim.user_rig, f->images, f->catalog);
    return f;
  }();
  return *fixture;
}

void BM_RegisterImagesPaperOrion(benchmark::State& state) {
  const Fixture& f = PaperOrion();
  RegisterOptions options;
  options.num_threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    RegistrationResult r = RegisterImages(f.sim.user_rig, f.images, f.catalog, options);
    benchmark::DoNotOptimize(r.summary.success);
    state.counters["solve_ms"] = r.timings.solve_ms;
    state.counters["joint_ms"] = r.timings.joint_ms;
    state.counters["pairs_ms"] = r.timings.pairs_ms;
    state.counters["detect_ms_cam0"] = r.views[0].solve.timings.detect_ms;
  }
}
BENCHMARK(BM_RegisterImagesPaperOrion)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_RegisterSolvedPaperOrion(benchmark::State& state) {
  const Fixture& f = PaperOrion();
  for (auto _ : state) {
    RegistrationResult r = RegisterSolved(f.sim.user_rig, f.solved.views, f.catalog);
    benchmark::DoNotOptimize(r.summary.success);
    state.counters["joint_ms"] = r.timings.joint_ms;
    state.counters["pairs_ms"] = r.timings.pairs_ms;
  }
}
BENCHMARK(BM_RegisterSolvedPaperOrion)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ResampleOneCameraPaperOrion(benchmark::State& state) {
  const Fixture& f = PaperOrion();
  StackOptions options;
  options.kernel = state.range(0) == 0 ? ResampleKernel::kLanczos3 : ResampleKernel::kBilinear;
  for (auto _ : state) {
    Image out =
        ResampleToCamera(f.images[1], f.solved.views[1].model, f.solved.views[0].model, options);
    benchmark::DoNotOptimize(out.pixels.data());
  }
}
BENCHMARK(BM_ResampleOneCameraPaperOrion)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace skyreg
