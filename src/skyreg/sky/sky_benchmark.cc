// Sky model throughput: 10,000 catalogue stars to observed az/el for one frame (target
// < 20 ms), at the J2000.0 fast path and at the Hipparcos epoch (eraPmsafe per star), plus the
// per-frame context set-up.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "skyreg/sky/observed.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

std::vector<Star> RandomStars(int count, double epoch_jyear) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<Star> stars(count);
  for (Star& s : stars) {
    s.ra_rad = uni(rng) * kTwoPi;
    s.dec_rad = std::asin(2 * uni(rng) - 1);
    s.epoch_jyear = epoch_jyear;
    s.pmra_masyr = (uni(rng) - 0.5) * 100;
    s.pmdec_masyr = (uni(rng) - 0.5) * 100;
    s.parallax_mas = uni(rng) * 20;
  }
  return stars;
}

ObservedFrame PaperFrame() {
  return ObservedFrame(Site{116.4075 * kDegToRad, 39.904 * kDegToRad, 50},
                       ParseIsoUtc("2016-12-07T15:09:29Z"),
                       Weather{1013.25, 10, 0.5, 0.55});
}

void BM_IcrsToObserved10k(benchmark::State& state) {
  const ObservedFrame frame = PaperFrame();
  const std::vector<Star> stars = RandomStars(10000, state.range(0) == 0 ? 2000.0 : 1991.25);
  for (auto _ : state) {
    std::vector<AzEl> out = frame.IcrsToObserved(stars);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(stars.size()));
  state.SetLabel(state.range(0) == 0 ? "epoch J2000.0" : "epoch J1991.25 (eraPmsafe)");
}
BENCHMARK(BM_IcrsToObserved10k)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_FrameSetUp(benchmark::State& state) {
  for (auto _ : state) {
    ObservedFrame frame = PaperFrame();
    benchmark::DoNotOptimize(&frame);
  }
}
BENCHMARK(BM_FrameSetUp)->Unit(benchmark::kMicrosecond);

void BM_ObservedToIcrs10k(benchmark::State& state) {
  const ObservedFrame frame = PaperFrame();
  for (auto _ : state) {
    for (int i = 0; i < 10000; ++i) {
      RaDec rd = frame.ObservedToIcrs(i * 0.000628, 0.3 + i * 0.0001);
      benchmark::DoNotOptimize(rd);
    }
  }
}
BENCHMARK(BM_ObservedToIcrs10k)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace skyreg
