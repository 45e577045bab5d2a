// The predicted star map of a 5 x 5 degree field (the paper's sensor, 4608 x 3702 px of 6.5 um
// with a 300 mm lens: 5.7 x 4.6 deg) on the default catalogue, refraction on. Target (issue 3):
// < 2 ms per map. The ObservedFrame is built once outside the loop, as a solver loop would.
#include <benchmark/benchmark.h>

#include "skyreg/camera/pointing.h"
#include "skyreg/predict/predicted_map.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

void BM_PredictStarMap5Deg(benchmark::State& state) {
  static const Catalog catalog = LoadDefaultCatalog();
  Site site{116.4075 * kDegToRad, 39.904 * kDegToRad, 50};
  Weather weather;
  weather.pressure_hpa = 1010;
  const ObservedFrame frame(site, ParseIsoUtc("2016-12-07T15:09:29Z"), weather);
  const Intrinsics intrinsics = Intrinsics::FromNominal(300, 6.5, 4608, 3702);
  const Eigen::Quaterniond cam_from_enu = CamFromEnuFromMount(
      MountPointing{146.3578 * kDegToRad, 43.5525 * kDegToRad, -24.3 * kDegToRad});
  PredictedMapOptions options;
  size_t kept = 0;
  for (auto _ : state) {
    PredictedMap map = PredictStarMap(catalog, frame, intrinsics, cam_from_enu, options);
    kept = map.stars.size();
    benchmark::DoNotOptimize(map.stars.data());
  }
  state.counters["stars"] = static_cast<double>(kept);
}
BENCHMARK(BM_PredictStarMap5Deg)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace skyreg
