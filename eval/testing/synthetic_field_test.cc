// The test-support renderer and Cramer-Rao bound against textbook limits.
#include "eval/testing/synthetic_field.h"

#include <gtest/gtest.h>

#include <cmath>

namespace skyreg::testing {
namespace {

TEST(SyntheticField, PixelFractionsSumToOne) {
  double sum = 0.0;
  for (int k = -20; k <= 20; ++k) sum += PixelFraction(k, 0.3, 1.7);
  EXPECT_NEAR(sum, 1.0, 1e-12);  // the whole Gaussian, erf to double precision
}

TEST(SyntheticField, RendersFluxAndBackground) {
  SyntheticFieldOptions o;
  o.width = o.height = 64;
  o.noise = false;
  o.bias_adu = 0;
  o.background_e = 10;
  SyntheticField f = RenderField(o, {{30.3, 31.8, 10000.0}}, {{5, 5, 500.0}});
  double sum = 0.0;
  for (float x : f.image.pixels) sum += x - 10.0;
  // 10000 e- star + 500 e- hot pixel; each pixel rounded to an integer: error < 0.5 per pixel
  // touched by the PSF (~ 15 x 15 pixels) in the worst case, far less on average.
  EXPECT_NEAR(sum, 10500.0, 30.0);
  EXPECT_EQ(f.image.at(5, 5), 510.0f);
}

TEST(CentroidCrb, BackgroundLimitedMatchesKing1983) {
  // Background-dominated, well-sampled Gaussian: sigma_x = sqrt(8 pi) sigma^2 sigma_b / F
  // (King 1983, PASP 95, 163; Mendez et al. 2013, PASP 125, 580, eq. 28).
  SyntheticFieldOptions o;
  o.psf_sigma_px = 4.0;
  o.background_e = 1e6;
  o.read_noise_e = 0;
  const double flux = 2e4;
  const double expected = std::sqrt(8 * M_PI) * 16.0 * 1000.0 / flux;
  // Pixelisation adds 1/12 px^2 to sigma^2 (0.5 % at sigma = 4) and the source term is 1e-3.
  EXPECT_NEAR(CentroidCrb(flux, 0.2, 0.1, o).sigma_u_px / expected, 1.0, 0.015);
}

TEST(CentroidCrb, PhotonLimitedIsSigmaOverRootN) {
  // No background: sigma_x = sigma / sqrt(N) for a well-sampled Gaussian.
  SyntheticFieldOptions o;
  o.psf_sigma_px = 4.0;
  o.background_e = 1e-6;
  o.read_noise_e = 0;
  const double flux = 1e6;
  // The flux and background nuisance parameters cost nothing here; pixelisation < 1 %.
  EXPECT_NEAR(CentroidCrb(flux, 0.0, 0.0, o).sigma_v_px / (4.0 / 1000.0), 1.0, 0.01);
}

TEST(SyntheticField, FluxForSnrInvertsOptimalSnr) {
  SyntheticFieldOptions o;
  const double flux = FluxForSnr(25.0, o);
  EXPECT_NEAR(OptimalSnr(flux, 0, 0, o), 25.0, 1e-6);
}

}  // namespace
}  // namespace skyreg::testing
