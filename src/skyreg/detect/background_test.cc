// Background and noise maps on fields of known level, gradient and noise.
#include "skyreg/detect/background.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "skyreg/detect/synthetic_field.h"

namespace skyreg {
namespace {

TEST(EstimateBackground, FlatNoiseLevelAndRms) {
  testing::SyntheticFieldOptions o;
  o.width = 300;
  o.height = 200;
  o.background_e = 400;
  o.read_noise_e = 3;
  o.bias_adu = 0;
  testing::SyntheticField f = testing::RenderField(o, {});
  BackgroundMap map = EstimateBackground(f.image);
  const double rms = std::sqrt(400.0 + 9.0);  // Poisson + read noise
  // Each 64 x 64 cell holds ~4000 values: the mean is good to rms / 64 ~ 0.3 ADU, the mode
  // estimator (2.5 med - 1.5 mean) to ~0.8 ADU; linear extrapolation half a cell beyond the
  // border nodes (1.5 y0 - 0.5 y1) makes that ~1.3 ADU at the edges. Allow 3 sigma of that,
  // 4 ADU = 0.2 pixel sigma, for the worst of the sampled pixels.
  double sum = 0.0;
  int n = 0;
  for (size_t i = 0; i < map.background.pixels.size(); i += 97) {
    ASSERT_NEAR(map.background.pixels[i], 400.0, 4.0);
    sum += map.background.pixels[i];
    ++n;
    // The clipped rms of a Gaussian is 0.987 sigma (3-sigma clip); cell scatter ~1.1 %.
    ASSERT_NEAR(map.rms.pixels[i] / rms, 0.987, 0.04);
  }
  // On average over the image: the mode of Poisson(400) is ~399.5 (skewness); the 15 cells'
  // noise averages to ~0.3 ADU.
  EXPECT_NEAR(sum / n, 399.7, 1.0);
}

TEST(EstimateBackground, FollowsAGradientAndIgnoresStars) {
  const int w = 512, h = 384;
  Image image(w, h);
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 10.0f);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) image.at(u, v) = 1000.0f + 0.5f * u + 0.25f * v + noise(rng);
  // Bright compact sources every 40 px.
  for (int v = 20; v < h; v += 40)
    for (int u = 20; u < w; u += 40)
      for (int dv = -2; dv <= 2; ++dv)
        for (int du = -2; du <= 2; ++du) image.at(u + du, v + dv) += 5000.0f;
  BackgroundMap map = EstimateBackground(image);
  for (int v = 0; v < h; v += 13) {
    for (int u = 0; u < w; u += 11) {
      // A plane is reproduced by the spline up to cell noise (~0.2 ADU) and the clipping bias
      // of the star pixels (25 of 4096 per cell, clipped): well under 0.3 sigma = 3 ADU.
      ASSERT_NEAR(map.background.at(u, v), 1000.0 + 0.5 * u + 0.25 * v, 3.0) << u << "," << v;
    }
  }
  // The cell rms includes the gradient across a 64 x 64 cell (32 and 16 ADU ramps, variance
  // ramp^2 / 12) on top of the 10 ADU noise.
  EXPECT_NEAR(map.global_rms, std::sqrt(100.0 + 32.0 * 32.0 / 12 + 16.0 * 16.0 / 12), 0.6);
}

TEST(EstimateBackground, RejectsBadOptions) {
  BackgroundOptions options;
  options.mesh_px = 2;
  EXPECT_THROW(EstimateBackground(Image(10, 10), options), InputError);
}

}  // namespace
}  // namespace skyreg
