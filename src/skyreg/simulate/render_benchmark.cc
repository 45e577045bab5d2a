// Renders a full 4608 x 3702 frame (the paper's sensor) with 150 stars, sky, noise and hot
// pixels on one core. Target (issue 3): < 1 s.
#include <benchmark/benchmark.h>

#include <string>

#include "skyreg/simulate/random.h"
#include "skyreg/simulate/render.h"

namespace skyreg::simulate {
namespace {

std::vector<RenderSource> RandomStars(const ImageModel& model, int w, int h, int count) {
  RandomSampler r(123);
  std::vector<RenderSource> stars;
  for (int i = 0; i < count; ++i) {
    // Magnitudes 3..10 uniformly: a few saturated, mostly faint.
    stars.push_back({r.Uniform() * w, r.Uniform() * h, model.FluxFromMag(3 + 7 * r.Uniform())});
  }
  return stars;
}

void BM_RenderFullFrame(benchmark::State& state) {
  ImageModel model;
  model.psf = state.range(0) == 1 ? PsfType::kMoffat : PsfType::kGaussian;
  // Bright urban sky (Gaussian noise path) for Arg 0/1, a dark sky (exact Poisson) for Arg 2.
  model.sky_e_per_px_s = state.range(0) >= 2 ? 40 : 300;
  model.hot_pixel_fraction = 1e-5;
  // Vignetting makes every background pixel's mean different (no cached Poisson table).
  model.vignetting_corner_loss = state.range(0) == 3 ? 0.0 : 0.2;
  const auto stars = RandomStars(model, 4608, 3702, 150);
  uint64_t seed = 1;
  for (auto _ : state) {
    RenderResult r = Render(4608, 3702, stars, model, seed++);
    benchmark::DoNotOptimize(r.image.pixels.data());
  }
  state.SetLabel(std::string(PsfTypeName(model.psf)) +
                 (state.range(0) >= 2 ? ", sky 40 e-, exact Poisson" : ", sky 300 e-") +
                 (model.vignetting_corner_loss > 0 ? ", vignetted" : ", flat"));
}
BENCHMARK(BM_RenderFullFrame)->Arg(0)->Arg(1)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace skyreg::simulate
