// Tests of the renderer and its random samplers. Ground truth: the definitions themselves
// (a PSF centred at (u, v) has its first moment at (u, v) and integrates to its flux; Poisson
// and read noise have known mean and variance), never the renderer's own output re-read.
#include "skyreg/simulate/render.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "skyreg/simulate/random.h"
#include "skyreg/util/error.h"

namespace skyreg::simulate {
namespace {

// A noise-free, background-free model: the image is the sum of the PSFs.
ImageModel CleanModel(PsfType psf) {
  ImageModel m;
  m.psf = psf;
  m.fwhm_px = 2.5;
  m.sky_e_per_px_s = 0;
  m.read_noise_e = 0;
  m.bias_adu = 0;
  m.gain_e_per_adu = 1;
  m.full_well_e = 1e12;
  m.noise = false;
  m.quantize = false;
  return m;
}

struct Moment {
  double sum = 0, u = 0, v = 0;
};

// Plain first moment over a square window of half-width `half` around (u0, v0).
Moment FirstMoment(const Image& image, double u0, double v0, int half) {
  Moment m;
  const int uc = static_cast<int>(std::lround(u0)), vc = static_cast<int>(std::lround(v0));
  double su = 0, sv = 0;
  for (int v = vc - half; v <= vc + half; ++v) {
    for (int u = uc - half; u <= uc + half; ++u) {
      if (!image.Contains(u, v)) continue;
      const double f = image.at(u, v);
      m.sum += f;
      su += f * u;
      sv += f * v;
    }
  }
  m.u = su / m.sum;
  m.v = sv / m.sum;
  return m;
}

std::vector<RenderSource> IsolatedGrid(double flux_e) {
  // 5 x 4 sources 100 px apart with varied sub-pixel phases (none shared).
  std::vector<RenderSource> sources;
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 5; ++i) {
      RenderSource s;
      s.u_px = 60 + 100 * i + 0.137 * (i + 5 * j) - 0.5;
      s.v_px = 60 + 100 * j + 0.291 * ((3 * i + j) % 7) - 0.9;
      s.flux_e = flux_e * (1 + i + j);
      sources.push_back(s);
    }
  }
  return sources;
}

void ExpectCentroidsOnTruth(PsfType psf, int moment_half_px) {
  const ImageModel model = CleanModel(psf);
  const auto sources = IsolatedGrid(2e4);
  const RenderResult r = Render(560, 460, sources, model, 1);
  for (size_t i = 0; i < sources.size(); ++i) {
    const Moment m = FirstMoment(r.image, sources[i].u_px, sources[i].v_px, moment_half_px);
    // 0.001 px: the bound for ground truth; the pixel integration is exact (Gaussian)
    // or 5-point Gauss-Legendre (Moffat), both far better than that.
    EXPECT_NEAR(m.u, sources[i].u_px, 1e-3) << PsfTypeName(psf) << " source " << i;
    EXPECT_NEAR(m.v, sources[i].v_px, 1e-3) << PsfTypeName(psf) << " source " << i;
    // Flux: the window holds all but the far wings (Moffat beta 3 loses (alpha/R)^4 beyond R).
    EXPECT_NEAR(m.sum / r.sources[i].flux_e, 1.0, psf == PsfType::kGaussian ? 1e-5 : 2e-3);
  }
}

TEST(Render, GaussianCentroidOnTruth) { ExpectCentroidsOnTruth(PsfType::kGaussian, 15); }

TEST(Render, MoffatCentroidOnTruth) { ExpectCentroidsOnTruth(PsfType::kMoffat, 49); }

TEST(Render, GaussianPixelIntegralMatchesErf) {
  // One pixel's value by hand: F * (Phi(b_u) - Phi(a_u)) * (Phi(b_v) - Phi(a_v)).
  ImageModel model = CleanModel(PsfType::kGaussian);
  const RenderSource s{10.3, 12.8, 1000.0};
  const RenderResult r = Render(30, 30, {s}, model, 1);
  const double sigma = 2.5 / (2 * std::sqrt(2 * std::log(2.0)));
  auto phi = [&](double x) { return 0.5 * std::erfc(-x / (sigma * std::sqrt(2.0))); };
  const double expected = 1000.0 * (phi(11.5 - 10.3) - phi(10.5 - 10.3)) *
                          (phi(12.5 - 12.8) - phi(11.5 - 12.8));
  // float storage: 1e-6 relative.
  EXPECT_NEAR(r.image.at(11, 12), expected, 1e-6 * expected);
}

TEST(Render, SaturationClipsAtFullWell) {
  ImageModel model = CleanModel(PsfType::kGaussian);
  model.full_well_e = 50000;
  model.gain_e_per_adu = 2;
  model.bias_adu = 100;
  const RenderResult r = Render(40, 40, {{20, 20, 1e7}, {5, 5, 100}}, model, 1);
  EXPECT_TRUE(r.sources[0].saturated);
  EXPECT_FALSE(r.sources[1].saturated);
  // bias + full well / gain
  EXPECT_FLOAT_EQ(r.image.at(20, 20), 100 + 50000 / 2);
}

void ExpectBackgroundNoise(double sky_e, double vignetting_corner_loss) {
  ImageModel model;
  model.sky_e_per_px_s = sky_e;
  model.exposure_s = 1;
  model.read_noise_e = 6;
  model.gain_e_per_adu = 1;
  model.bias_adu = 1000;
  model.quantize = false;
  model.vignetting_corner_loss = vignetting_corner_loss;
  const int w = 300, h = 300;
  const RenderResult r = Render(w, h, {}, model, 7);
  // Normalised residuals (x - mean) / sqrt(variance) against the expected per-pixel law.
  double sum = 0, sum2 = 0;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const double mean = sky_e * Transmission(model, w, h, u, v);
      const double z = (r.image.at(u, v) - 1000 - mean) / std::sqrt(mean + 36);
      sum += z;
      sum2 += z * z;
    }
  }
  const double n = double(w) * h;
  // 90000 samples: the standard error of the mean of z is 1/300, of its variance
  // sqrt(2 / n) = 0.0047 (Gaussian) ; allow about 5 sigma.
  EXPECT_NEAR(sum / n, 0, 0.017) << sky_e;
  EXPECT_NEAR(sum2 / n, 1, 0.025) << sky_e;
}

TEST(Render, BackgroundNoiseHasPoissonPlusReadVariance) {
  ExpectBackgroundNoise(400, 0);    // Gaussian path (>= poisson_exact_below_e)
  ExpectBackgroundNoise(40, 0);     // exact Poisson, flat sky: cached inversion table
  ExpectBackgroundNoise(40, 0.5);   // exact Poisson, vignetted sky: PTRS per pixel
  ExpectBackgroundNoise(3, 0.5);    // exact Poisson, small means: sequential inversion
}

TEST(Render, SameSeedSameBytesDifferentSeedDifferentNoise) {
  ImageModel model;
  model.hot_pixel_fraction = 1e-3;
  const auto sources = IsolatedGrid(5e4);
  const RenderResult a = Render(300, 200, sources, model, 42);
  const RenderResult b = Render(300, 200, sources, model, 42);
  const RenderResult c = Render(300, 200, sources, model, 43);
  ASSERT_EQ(a.image.pixels.size(), b.image.pixels.size());
  EXPECT_EQ(std::memcmp(a.image.pixels.data(), b.image.pixels.data(),
                        a.image.pixels.size() * sizeof(float)),
            0);
  size_t differing = 0;
  for (size_t k = 0; k < a.image.pixels.size(); ++k) differing += a.image.pixels[k] != c.image.pixels[k];
  // Background 20 e- with 5 e- read noise: almost every pixel differs between seeds.
  EXPECT_GT(differing, a.image.pixels.size() * 8 / 10);
}

TEST(Render, HotPixelsAreWhereReported) {
  ImageModel model = CleanModel(PsfType::kGaussian);
  model.hot_pixel_fraction = 1e-3;
  model.hot_pixel_e = 1000;
  const RenderResult r = Render(200, 100, {}, model, 3);
  ASSERT_EQ(r.hot_pixels.size(), 20u);  // 1e-3 of 20000 pixels
  for (const HotPixel& h : r.hot_pixels) {
    EXPECT_GE(r.image.at(h.u, h.v), 200.0f);  // at least 0.2 x hot_pixel_e
  }
}

TEST(Render, CloudAndVignettingAttenuate) {
  ImageModel model = CleanModel(PsfType::kGaussian);
  model.vignetting_corner_loss = 0.3;
  model.cloud.extinction_mag = 2.5;   // a factor 10 deep inside
  model.cloud.direction_deg = 0;      // cloud on the right
  model.cloud.offset_px = 0;          // edge through the centre
  model.cloud.edge_width_px = 20;
  const int w = 201, h = 101;
  // Centre: half-way up the ramp, no vignetting: 10^(-0.4 * 2.5 * 0.5).
  EXPECT_NEAR(Transmission(model, w, h, 100, 50), std::pow(10.0, -0.5), 1e-12);
  // Left corner: clear sky, full corner loss.
  EXPECT_NEAR(Transmission(model, w, h, 0, 0), 0.7, 1e-12);
  // Right edge mid-height: vignetting 1 - 0.3 * 100^2 / (100^2 + 50^2), extinction 10.
  EXPECT_NEAR(Transmission(model, w, h, 200, 50), (1 - 0.3 * 1e4 / 1.25e4) * 0.1, 1e-12);
  const RenderResult r = Render(w, h, {{180, 50, 1e4}}, model, 1);
  EXPECT_NEAR(r.sources[0].flux_e, 1e4 * Transmission(model, w, h, 180, 50), 1e-6);
}

TEST(Render, RejectsBadModel) {
  ImageModel model;
  model.fwhm_px = -1;
  EXPECT_THROW(Render(10, 10, {}, model, 1), InputError);
  model = ImageModel();
  model.gain_e_per_adu = 0;
  EXPECT_THROW(model.Check(), InputError);
  EXPECT_THROW(ParsePsfType("airy", "psf"), InputError);
}

TEST(RandomSampler, PoissonMeanAndVariance) {
  // Alternating with a second mean forces the non-table paths; a constant mean the table.
  for (double mean : {0.7, 4.0, 15.0, 300.0, 2e4}) {
   for (bool alternate : {false, true}) {
    RandomSampler r(DeriveSeed(5, static_cast<uint64_t>(mean * 10)));
    const int n = 200000;
    double s = 0, s2 = 0;
    for (int i = 0; i < n; ++i) {
      if (alternate) r.Poisson(1.5);
      const double k = r.Poisson(mean);
      ASSERT_EQ(k, std::floor(k));
      s += k;
      s2 += k * k;
    }
    const double m = s / n, var = s2 / n - m * m;
    // Standard errors: sqrt(mean / n) for the mean, about mean * sqrt(2 / n) for the
    // variance; 5 sigma.
    EXPECT_NEAR(m, mean, 5 * std::sqrt(mean / n)) << mean;
    EXPECT_NEAR(var, mean, 5 * mean * std::sqrt(2.0 / n) + 5 * std::sqrt(mean / n)) << mean;
   }
  }
}

TEST(RandomSampler, NormalMoments) {
  RandomSampler r(DeriveSeed(9, 0));
  const int n = 200000;
  double s = 0, s2 = 0;
  for (int i = 0; i < n; ++i) {
    const double x = r.Normal();
    s += x;
    s2 += x * x;
  }
  // Standard errors 1 / sqrt(n) and sqrt(2 / n); 5 sigma.
  EXPECT_NEAR(s / n, 0, 5 / std::sqrt(double(n)));
  EXPECT_NEAR(s2 / n, 1, 5 * std::sqrt(2.0 / n));
}

TEST(RandomSampler, StreamsDiffer) {
  EXPECT_NE(DeriveSeed(1, 1), DeriveSeed(1, 2));
  EXPECT_NE(DeriveSeed(1, 1), DeriveSeed(2, 1));
  EXPECT_EQ(DeriveSeed(1, 1), DeriveSeed(1, 1));
}

}  // namespace
}  // namespace skyreg::simulate
