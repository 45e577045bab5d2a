#include "eval/testing/synthetic_field.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace skyreg::testing {

double PixelFraction(int k, double centre, double sigma) {
  const double s = sigma * std::sqrt(2.0);
  return 0.5 * (std::erf((k + 0.5 - centre) / s) - std::erf((k - 0.5 - centre) / s));
}

SyntheticField RenderField(const SyntheticFieldOptions& options,
                           const std::vector<SyntheticStar>& stars,
                           const std::vector<HotPixel>& hot_pixels) {
  SyntheticField field;
  field.stars = stars;
  field.hot_pixels = hot_pixels;
  const int w = options.width, h = options.height;
  std::vector<double> mean(size_t(w) * h, options.background_e);
  const double sigma = options.psf_sigma_px;
  const int radius = static_cast<int>(std::ceil(6.0 * sigma)) + 1;
  std::vector<double> px(2 * radius + 1), py(2 * radius + 1);
  for (const SyntheticStar& star : stars) {
    const int cu = static_cast<int>(std::lround(star.u_px));
    const int cv = static_cast<int>(std::lround(star.v_px));
    for (int k = -radius; k <= radius; ++k) {
      px[k + radius] = PixelFraction(cu + k, star.u_px, sigma);
      py[k + radius] = PixelFraction(cv + k, star.v_px, sigma);
    }
    for (int j = -radius; j <= radius; ++j) {
      const int v = cv + j;
      if (v < 0 || v >= h) continue;
      for (int i = -radius; i <= radius; ++i) {
        const int u = cu + i;
        if (u < 0 || u >= w) continue;
        mean[size_t(v) * w + u] += star.flux_e * px[i + radius] * py[j + radius];
      }
    }
  }
  for (const HotPixel& hot : hot_pixels) {
    if (hot.u >= 0 && hot.v >= 0 && hot.u < w && hot.v < h) {
      mean[size_t(hot.v) * w + hot.u] += hot.charge_e;
    }
  }
  field.image = Image(w, h);
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> read(0.0, options.read_noise_e);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (size_t i = 0; i < mean.size(); ++i) {
    double electrons = mean[i];
    if (options.noise) {
      if (electrons < 1e7) {
        std::poisson_distribution<long long> poisson(electrons);
        electrons = static_cast<double>(poisson(rng));
      } else {
        electrons += std::sqrt(electrons) * unit(rng);  // Poisson's normal limit
      }
      electrons += read(rng);
    }
    const double adu = std::round(electrons / options.gain_e_per_adu + options.bias_adu);
    field.image.pixels[i] = static_cast<float>(std::clamp(adu, 0.0, options.saturation_adu));
  }
  return field;
}

double OptimalSnr(double flux_e, double u_px, double v_px, const SyntheticFieldOptions& o) {
  const int radius = static_cast<int>(std::ceil(5.0 * o.psf_sigma_px)) + 1;
  const int cu = static_cast<int>(std::lround(u_px)), cv = static_cast<int>(std::lround(v_px));
  const double floor = o.background_e + o.read_noise_e * o.read_noise_e;
  double snr2 = 0.0;
  for (int j = cv - radius; j <= cv + radius; ++j) {
    const double fy = PixelFraction(j, v_px, o.psf_sigma_px);
    for (int i = cu - radius; i <= cu + radius; ++i) {
      const double m = flux_e * PixelFraction(i, u_px, o.psf_sigma_px) * fy;
      snr2 += m * m / (m + floor);
    }
  }
  return std::sqrt(snr2);
}

double FluxForSnr(double snr, const SyntheticFieldOptions& options) {
  double lo = 0.0, hi = 1.0;
  while (OptimalSnr(hi, 0.0, 0.0, options) < snr) hi *= 2.0;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (OptimalSnr(mid, 0.0, 0.0, options) < snr ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

PositionCrb CentroidCrb(double flux_e, double u_px, double v_px, const SyntheticFieldOptions& o) {
  const double s = o.psf_sigma_px;
  const int radius = static_cast<int>(std::ceil(5.0 * s)) + 1;
  const int cu = static_cast<int>(std::lround(u_px)), cv = static_cast<int>(std::lround(v_px));
  // d/dx of the pixel fraction: (phi(k - 1/2 - x) - phi(k + 1/2 - x)) / sigma... written out:
  auto dfrac = [s](int k, double x) {
    const double a = (k - 0.5 - x) / s, b = (k + 0.5 - x) / s;
    return (std::exp(-0.5 * a * a) - std::exp(-0.5 * b * b)) / (s * std::sqrt(2.0 * M_PI));
  };
  Eigen::Matrix4d fisher = Eigen::Matrix4d::Zero();  // (u, v, flux, background)
  const double floor = o.background_e + o.read_noise_e * o.read_noise_e;
  for (int j = cv - radius; j <= cv + radius; ++j) {
    const double fy = PixelFraction(j, v_px, s), dfy = dfrac(j, v_px);
    for (int i = cu - radius; i <= cu + radius; ++i) {
      const double fx = PixelFraction(i, u_px, s), dfx = dfrac(i, u_px);
      const double m = flux_e * fx * fy;
      Eigen::Vector4d g(flux_e * dfx * fy, flux_e * fx * dfy, fx * fy, 1.0);
      fisher += g * g.transpose() / (m + floor);
    }
  }
  const Eigen::Matrix4d cov = fisher.inverse();
  return {std::sqrt(cov(0, 0)), std::sqrt(cov(1, 1))};
}

}  // namespace skyreg::testing
