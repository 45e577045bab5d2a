// eval/testing/synthetic_field.h: star fields with known truth for the detection tests and
// the detection benchmark (test support; the full simulator lives in skyreg/simulate).
//
// Model (electrons): each pixel's mean is background_e + sum over stars of
//   flux_e * Px(u) * Py(v),  Px(u) = integral over [u - 1/2, u + 1/2] of N(x_star, sigma^2),
// i.e. a Gaussian PSF integrated over square pixels (conventions.md pixel centres). The pixel
// value is Poisson(mean) + Normal(0, read_noise_e), divided by the gain, plus a bias, rounded
// and clipped to [0, saturation_adu] as a 16-bit camera would. Hot pixels add a fixed charge to
// one pixel. Everything is seeded.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "skyreg/image/image.h"

namespace skyreg::testing {

struct SyntheticStar {
  double u_px = 0.0;
  double v_px = 0.0;
  double flux_e = 0.0;
};

struct HotPixel {
  int u = 0;
  int v = 0;
  double charge_e = 0.0;
};

struct SyntheticFieldOptions {
  int width = 256;
  int height = 256;
  double psf_sigma_px = 1.1;        // Gaussian sigma before pixel integration
  double background_e = 200.0;      // sky per pixel
  double read_noise_e = 5.0;
  double gain_e_per_adu = 1.0;
  double bias_adu = 100.0;
  double saturation_adu = 65535.0;  // clip level (16-bit)
  bool noise = true;                // false: the noiseless mean image (still quantised)
  uint32_t seed = 1;
};

struct SyntheticField {
  Image image;  // ADU
  std::vector<SyntheticStar> stars;
  std::vector<HotPixel> hot_pixels;
};

SyntheticField RenderField(const SyntheticFieldOptions& options,
                           const std::vector<SyntheticStar>& stars,
                           const std::vector<HotPixel>& hot_pixels = {});

// Integral of N(centre, sigma^2) over pixel k ([k - 1/2, k + 1/2]).
double PixelFraction(int k, double centre, double sigma);

// Optimal (PSF-weighted) SNR of a star: sqrt(sum_i m_i^2 / (m_i + b + r^2)), m_i = flux * P_i.
double OptimalSnr(double flux_e, double u_px, double v_px, const SyntheticFieldOptions& options);

// Flux (e-) giving an optimal SNR `snr` for a star centred on a pixel (bisection on OptimalSnr).
double FluxForSnr(double snr, const SyntheticFieldOptions& options);

// Cramer-Rao bound (1-sigma, px) on the u and v position of one star with unknown
// (u, v, flux, background) and Poisson + read noise, from the Fisher information
// F_jk = sum_i (dm_i/dtheta_j)(dm_i/dtheta_k) / (m_i + b + r^2) over a 2 x 5 sigma box.
struct PositionCrb {
  double sigma_u_px = 0.0;
  double sigma_v_px = 0.0;
};
PositionCrb CentroidCrb(double flux_e, double u_px, double v_px,
                        const SyntheticFieldOptions& options);

}  // namespace skyreg::testing
