// Benchmarks of the calibration and the WCS fit on the paper set-up (4608 x 3702 px, 150
// stars, 0.1 px centroid noise). The whole solve (detection to WCS) targets < 300 ms on 2
// cores (issue 6); these are the calibration's and the WCS's shares.
#include <benchmark/benchmark.h>

#include "eval/testing/calibrate_synthetic.h"
#include "skyreg/calibrate/calibrate.h"
#include "skyreg/calibrate/wcs.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

void BM_CalibratePaper(benchmark::State& state) {
  auto spec = calibrate_synthetic::PaperSpec();
  spec.n_stars = static_cast<int>(state.range(0));
  calibrate_synthetic::SyntheticTruth truth;
  CalibrationProblem problem = calibrate_synthetic::MakeProblem(spec, 1, &truth);
  if (state.range(1)) problem.stars[5].uv_px += Eigen::Vector2d(4, -3);  // a blended double
  for (auto _ : state) benchmark::DoNotOptimize(Calibrate(problem));
  const CalibrationResult result = Calibrate(problem);
  state.counters["solves"] = result.summary.solves;
  state.counters["iterations"] = result.summary.iterations;
  state.counters["outliers"] = result.summary.n_outliers;
}
BENCHMARK(BM_CalibratePaper)
    ->Args({150, 0})
    ->Args({150, 1})
    ->Args({50, 0})
    ->Args({500, 0})
    ->Unit(benchmark::kMillisecond);

void BM_CalibrateWideAllParameters(benchmark::State& state) {
  calibrate_synthetic::SyntheticSpec spec;
  spec.truth = Intrinsics::FromNominal(35.2, 6.5, 4608, 3702);
  spec.truth.k1 = -0.08;
  spec.truth.k2 = 0.02;
  spec.initial = Intrinsics::FromNominal(35.0, 6.5, 4608, 3702);
  spec.pointing = {30 * kDegToRad, 50 * kDegToRad, 10 * kDegToRad};
  spec.n_stars = 300;
  spec.attitude_error_rad = 1e-3;
  calibrate_synthetic::SyntheticTruth truth;
  const CalibrationProblem problem = calibrate_synthetic::MakeProblem(spec, 2, &truth);
  for (auto _ : state) benchmark::DoNotOptimize(Calibrate(problem));
}
BENCHMARK(BM_CalibrateWideAllParameters)->Unit(benchmark::kMillisecond);

void BM_FitTanSipPaper(benchmark::State& state) {
  const auto spec = calibrate_synthetic::PaperSpec();
  Site site;
  site.lon_rad = 116.4075 * kDegToRad;
  site.lat_rad = 39.904 * kDegToRad;
  Weather weather;
  weather.pressure_hpa = 1010;
  const ObservedFrame frame(site, ParseIsoUtc("2016-12-20T15:30:00Z"), weather);
  const Eigen::Quaterniond cam_from_enu = CamFromEnuFromMount(spec.pointing);
  WcsFitOptions options;
  options.grid_u = static_cast<int>(state.range(0));
  options.grid_v = static_cast<int>(state.range(1));
  for (auto _ : state)
    benchmark::DoNotOptimize(FitTanSip(spec.truth, cam_from_enu, frame, options));
}
BENCHMARK(BM_FitTanSipPaper)->Args({33, 27})->Args({17, 14})->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace skyreg
