// Background and noise maps on fields of known level, gradient and noise.
#include "skyreg/detect/background.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "eval/testing/synthetic_field.h"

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
  const Image background = map.RenderBackground(), noise = map.RenderRms();
  for (size_t i = 0; i < background.pixels.size(); i += 97) {
    ASSERT_NEAR(background.pixels[i], 400.0, 4.0);
    sum += background.pixels[i];
    ++n;
    // The clipped rms of a Gaussian is 0.987 sigma (3-sigma clip); cell scatter ~1.1 %.
    ASSERT_NEAR(noise.pixels[i] / rms, 0.987, 0.04);
    // Point evaluation agrees with the row sweep.
    const int u = static_cast<int>(i % background.width), v = static_cast<int>(i / background.width);
    ASSERT_FLOAT_EQ(map.Background(u, v), background.pixels[i]);
    ASSERT_FLOAT_EQ(map.Rms(u, v), noise.pixels[i]);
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
      ASSERT_NEAR(map.Background(u, v), 1000.0 + 0.5 * u + 0.25 * v, 3.0) << u << "," << v;
    }
  }
  // The cell rms includes the gradient across a 64 x 64 cell (32 and 16 ADU ramps, variance
  // ramp^2 / 12) on top of the 10 ADU noise.
  EXPECT_NEAR(map.global_rms(), std::sqrt(100.0 + 32.0 * 32.0 / 12 + 16.0 * 16.0 / 12), 0.6);
}

// Integer-valued data (ADU counts) go through 1-ADU bins: the median interpolated within a
// tied integer must still follow a level between the integers.
TEST(EstimateBackground, IntegerDataFollowAFractionalLevel) {
  const int w = 1024, h = 1024;
  // fractional_share: part of the pixels off the integers by +-0.3 (as 8-bit colour converted
  // to luminance: grey pixels stay whole, coloured ones do not).
  for (double fractional_share : {0.0, 0.3})
  for (double level : {500.0, 500.3, 500.5, 500.8}) {
    Image image(w, h);
    std::mt19937 rng(11);
    std::normal_distribution<double> noise(0.0, 5.0);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    for (float& p : image.pixels) {
      p = static_cast<float>(std::nearbyint(level + noise(rng)));
      if (unit(rng) < fractional_share) p += unit(rng) < 0.5 ? 0.3f : -0.3f;
    }
    BackgroundMap map = EstimateBackground(image);
    const Image background = map.RenderBackground();
    double sum = 0.0;
    for (float b : background.pixels) sum += b;
    // 256 cells, each good to ~0.1 ADU: the mean is good to ~0.01 ADU (whole-ADU steps would
    // be off by up to 0.5).
    EXPECT_NEAR(sum / background.pixels.size(), level, 0.04) << level << " " << fractional_share;
    // Rounding adds 1/12 ADU^2; the 3-sigma clip keeps 0.987 of sigma.
    EXPECT_NEAR(map.global_rms(), 0.987 * std::sqrt(25.0 + 1.0 / 12.0), 0.06) << level;
  }
}

// Cells without finite values take their neighbours' level.
TEST(EstimateBackground, FillsCellsWithoutData) {
  Image image(256, 256, 100.0f);
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.0f, 2.0f);
  for (float& p : image.pixels) p += noise(rng);
  for (int v = 0; v < 64; ++v)
    for (int u = 0; u < 64; ++u) image.at(u, v) = NAN;
  BackgroundMap map = EstimateBackground(image);
  EXPECT_NEAR(map.Background(10, 10), 100.0, 0.5);
  EXPECT_NEAR(map.Rms(10, 10), 0.987 * 2.0, 0.2);
}

TEST(EstimateBackground, RejectsBadOptions) {
  BackgroundOptions options;
  options.mesh_px = 2;
  EXPECT_THROW(EstimateBackground(Image(10, 10), options), InputError);
}

}  // namespace
}  // namespace skyreg
