// Google Benchmark of blind identification from a star list (docs/blind.md).
//   BM_IdentifyBlindSky:    simulated sky fields (random pointing, roll, parity, fov 8..64 deg,
//                           k1 +-0.05 above 30 deg, 40 stars); counters: identified fraction,
//                           median / p99 ms per field over the set.
//   BM_IdentifyBlindRandom: 200 random star fields (uniform positions, 10..59 stars); counter
//                           false_solutions (target 0) and time per field.
// Uses the default catalogue and the cached default index (built on first use).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <filesystem>
#include <memory>
#include <random>

#include "eval/testing/blind_synthetic.h"
#include "skyreg/blind/blind.h"
#include "skyreg/blind/pattern_index.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/util/timer.h"

namespace skyreg {
namespace {

struct Fixture {
  Catalog catalog;
  PatternIndex index;
  std::vector<blind_test::TrueField> sky;
  std::vector<std::vector<Eigen::Vector2d>> random;
};

Fixture& Get() {
  static std::unique_ptr<Fixture> f = [] {
    auto f = std::make_unique<Fixture>();
    f->catalog = LoadDefaultCatalog();
    f->index = OpenOrBuildDefaultIndex(f->catalog);
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    for (int i = 0; i < 200; ++i) {
      blind_test::FieldSpec spec;
      spec.fov_deg = 8 * std::pow(8.0, uni(rng));
      spec.k1 = spec.fov_deg > 30 ? 0.05 * (2 * uni(rng) - 1) : 0;
      spec.parity = uni(rng) < 0.5 ? 1 : -1;
      f->sky.push_back(blind_test::MakeTrueField(f->catalog, spec, rng));
    }
    for (int i = 0; i < 1000; ++i) {
      std::vector<Eigen::Vector2d> uv;
      const int n = 10 + static_cast<int>(uni(rng) * 50);
      for (int k = 0; k < n; ++k) uv.push_back({uni(rng) * 1599, uni(rng) * 1199});
      f->random.push_back(uv);
    }
    return f;
  }();
  return *f;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

void BM_IdentifyBlindSky(benchmark::State& state) {
  Fixture& f = Get();
  std::vector<double> ms;
  size_t i = 0;
  int ok = 0, n = 0;
  for (auto _ : state) {
    const blind_test::TrueField& field = f.sky[i++ % f.sky.size()];
    Stopwatch w;
    const BlindResult r = IdentifyBlind(field.uv, 1600, 1200, f.index, f.catalog);
    ms.push_back(w.ElapsedMs());
    ok += r.identified;
    ++n;
    benchmark::DoNotOptimize(r);
  }
  state.counters["identified"] = static_cast<double>(ok) / n;
  state.counters["median_ms"] = Percentile(ms, 0.5);
  state.counters["p99_ms"] = Percentile(ms, 0.99);
}
BENCHMARK(BM_IdentifyBlindSky)->Iterations(200)->Unit(benchmark::kMillisecond);

void BM_IdentifyBlindRandom(benchmark::State& state) {
  Fixture& f = Get();
  std::vector<double> ms;
  size_t i = 0;
  int false_solutions = 0;
  for (auto _ : state) {
    const auto& uv = f.random[i++ % f.random.size()];
    Stopwatch w;
    const BlindResult r = IdentifyBlind(uv, 1600, 1200, f.index, f.catalog);
    ms.push_back(w.ElapsedMs());
    false_solutions += r.identified;
    benchmark::DoNotOptimize(r);
  }
  state.counters["false_solutions"] = false_solutions;
  state.counters["median_ms"] = Percentile(ms, 0.5);
  state.counters["p99_ms"] = Percentile(ms, 0.99);
}
BENCHMARK(BM_IdentifyBlindRandom)->Iterations(200)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace skyreg
