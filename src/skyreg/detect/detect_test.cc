// Detection and centroiding on synthetic fields with known truth (synthetic_field.h): the
// issue's targets on completeness, false detections, hot pixels and the Cramer-Rao bound.
#include "skyreg/detect/detect.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "eval/testing/synthetic_field.h"

namespace skyreg {
namespace {

using testing::SyntheticFieldOptions;
using testing::SyntheticStar;

// Stars on a square grid (spacing px, clear of the edges) with random sub-pixel positions.
std::vector<SyntheticStar> Grid(const SyntheticFieldOptions& o, int spacing, double flux_lo,
                                double flux_hi, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.5, 0.5), unit(0.0, 1.0);
  std::vector<SyntheticStar> stars;
  for (int v = spacing; v <= o.height - spacing; v += spacing) {
    for (int u = spacing; u <= o.width - spacing; u += spacing) {
      // Log-uniform flux.
      const double flux = flux_lo * std::pow(flux_hi / flux_lo, unit(rng));
      stars.push_back({u + jitter(rng), v + jitter(rng), flux});
    }
  }
  return stars;
}

// The detection nearest to (u, v) within `radius` px, or nullptr.
const DetectedStar* Nearest(const std::vector<DetectedStar>& stars, double u, double v,
                            double radius) {
  const DetectedStar* best = nullptr;
  double best_d2 = radius * radius;
  for (const DetectedStar& s : stars) {
    const double d2 = (s.u_px - u) * (s.u_px - u) + (s.v_px - v) * (s.v_px - v);
    if (d2 < best_d2) {
      best_d2 = d2;
      best = &s;
    }
  }
  return best;
}

TEST(DetectStars, CompleteAboveSnr10) {
  SyntheticFieldOptions o;
  o.width = o.height = 640;
  o.seed = 11;
  // SNR 8 .. 40 (optimal SNR), spacing 20 px (~8 FWHM): isolated stars.
  const double lo = testing::FluxForSnr(8.0, o), hi = testing::FluxForSnr(40.0, o);
  testing::SyntheticField field = testing::RenderField(o, Grid(o, 20, lo, hi, 5));
  DetectionResult result = DetectStars(field.image);
  int total = 0, found = 0;
  for (const SyntheticStar& s : field.stars) {
    if (testing::OptimalSnr(s.flux_e, s.u_px, s.v_px, o) < 10.0) continue;
    ++total;
    if (Nearest(result.stars, s.u_px, s.v_px, 1.5)) ++found;
  }
  ASSERT_GT(total, 500);
  const double completeness = double(found) / total;
  RecordProperty("completeness", std::to_string(completeness));
  EXPECT_GE(completeness, 0.99) << found << " of " << total << "; " << result.summary.BriefReport();
  // The PSF width was estimated: sigma 1.1 integrated over pixels has FWHM
  // 2.3548 sqrt(1.1^2 + 1/12) = 2.68 px; the moment estimate is good to a few percent.
  EXPECT_NEAR(result.summary.psf_fwhm_px, 2.68, 0.15);
}

TEST(DetectStars, FewFalseDetectionsOnPureNoise) {
  // 4 Mpx of noise only (four seeds): the target is < 0.1 per Mpx, i.e. < 0.4 expected here.
  // With a 5-sigma matched-filter threshold the Gaussian expectation is ~0.02 per Mpx, so more
  // than one false detection in 4 Mpx would mean the noise model is wrong.
  int false_detections = 0;
  for (uint32_t seed = 1; seed <= 4; ++seed) {
    SyntheticFieldOptions o;
    o.width = o.height = 1024;
    o.seed = seed;
    DetectionOptions options;
    options.psf_fwhm_px = 2.68;  // nothing to estimate it from
    false_detections += static_cast<int>(DetectStars(testing::RenderField(o, {}).image, options)
                                             .stars.size());
  }
  EXPECT_LE(false_detections, 1);
}

TEST(DetectStars, RejectsHotPixels) {
  SyntheticFieldOptions o;
  o.width = o.height = 512;
  o.seed = 21;
  const double lo = testing::FluxForSnr(10.0, o), hi = testing::FluxForSnr(500.0, o);
  std::vector<SyntheticStar> stars = Grid(o, 32, lo, hi, 8);
  // Hot pixels between the stars, from barely detectable (matched-filter ~5 sigma needs about
  // 10 pixel sigma) to 2000 sigma.
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double pixel_sigma = std::sqrt(o.background_e + o.read_noise_e * o.read_noise_e);
  std::vector<testing::HotPixel> hot;
  for (int v = 16; v < o.height - 8; v += 32)
    for (int u = 16; u < o.width - 8; u += 32)
      hot.push_back({u, v, pixel_sigma * 8.0 * std::pow(250.0, unit(rng))});
  testing::SyntheticField field = testing::RenderField(o, stars, hot);
  DetectionResult result = DetectStars(field.image);
  int reported = 0;
  for (const testing::HotPixel& h : hot) {
    if (Nearest(result.stars, h.u, h.v, 1.5)) ++reported;
  }
  EXPECT_LE(reported, static_cast<int>(0.01 * hot.size())) << reported << " of " << hot.size()
                                                            << " hot pixels reported";
  int found = 0;
  for (const SyntheticStar& s : stars) found += Nearest(result.stars, s.u_px, s.v_px, 1.5) ? 1 : 0;
  // All stars here have SNR >= 10: the sharpness test must not eat them.
  EXPECT_GE(found, static_cast<int>(0.99 * stars.size())) << result.summary.BriefReport();
  // The faintest hot pixels (8 pixel sigma) fall below the detection threshold: most, not
  // all, are ever candidates.
  EXPECT_GT(result.summary.rejected_sharp, static_cast<int>(0.8 * hot.size()));
}

// RMS centroid error over stars of one SNR against the mean Cramer-Rao bound.
struct CrbRow {
  double snr = 0, rms_px = 0, crb_px = 0;
  int n = 0;
};

CrbRow MeasureCrbRow(double snr, CentroidMethod method, uint32_t seed) {
  SyntheticFieldOptions o;
  o.width = o.height = 384;
  o.seed = seed;
  const double flux = testing::FluxForSnr(snr, o);
  std::vector<SyntheticStar> stars = Grid(o, 16, flux, flux, seed + 100);
  testing::SyntheticField field = testing::RenderField(o, stars);
  DetectionOptions options;
  options.centroid = method;
  options.gain_e_per_adu = o.gain_e_per_adu;
  DetectionResult result = DetectStars(field.image, options);
  CrbRow row;
  row.snr = snr;
  double sum2 = 0, crb2 = 0;
  for (const SyntheticStar& s : stars) {
    const DetectedStar* d = Nearest(result.stars, s.u_px, s.v_px, 2.0);
    if (d == nullptr) continue;
    const testing::PositionCrb crb = testing::CentroidCrb(s.flux_e, s.u_px, s.v_px, o);
    sum2 += std::pow(d->u_px - s.u_px, 2) + std::pow(d->v_px - s.v_px, 2);
    crb2 += crb.sigma_u_px * crb.sigma_u_px + crb.sigma_v_px * crb.sigma_v_px;
    ++row.n;
  }
  row.rms_px = std::sqrt(sum2 / std::max(1, row.n));
  row.crb_px = std::sqrt(crb2 / std::max(1, row.n));
  return row;
}

TEST(DetectStars, CentroidsNearTheCramerRaoBound) {
  // ~530 stars per SNR (both axes pooled): the RMS itself is known to sqrt(1/(2n)) ~ 3 %, so a
  // 1.2 x target leaves room for about 0.15 of real inefficiency.
  for (double snr : {20.0, 50.0, 100.0, 300.0}) {  // SNR 300: peak ~ 2e4 e-, unsaturated
    const CrbRow row = MeasureCrbRow(snr, CentroidMethod::kAuto, static_cast<uint32_t>(snr));
    std::cout << "SNR " << snr << ": n = " << row.n << ", rms " << row.rms_px << " px, CRB "
              << row.crb_px << " px, ratio " << row.rms_px / row.crb_px << "\n";
    EXPECT_GT(row.n, 500);
    EXPECT_LE(row.rms_px / row.crb_px, 1.2) << "SNR " << snr;
  }
}

TEST(DetectStars, SplitsClosePairsAndFlagsThem) {
  SyntheticFieldOptions o;
  o.width = o.height = 96;
  const double flux = testing::FluxForSnr(200.0, o);
  // 2.5 FWHM apart (6.7 px): two stars, both flagged blended.
  testing::SyntheticField field =
      testing::RenderField(o, {{40.2, 48.0, flux}, {46.9, 48.3, 0.6 * flux}});
  DetectionResult result = DetectStars(field.image);
  ASSERT_EQ(result.stars.size(), 2u) << result.summary.BriefReport();
  for (const DetectedStar& s : result.stars) EXPECT_TRUE(s.Has(kDetectBlended));
  // Brightest first; each within 0.3 px (the neighbour's wing pulls the window a little).
  EXPECT_NEAR(result.stars[0].u_px, 40.2, 0.3);
  EXPECT_NEAR(result.stars[1].u_px, 46.9, 0.3);
}

TEST(DetectStars, FindsAndFlagsSaturatedStars) {
  SyntheticFieldOptions o;
  o.width = o.height = 128;
  // 3e7 e-: peak ~ 4e6 e- per pixel, far above 65535: a clipped plateau a few pixels wide.
  testing::SyntheticField field = testing::RenderField(
      o, {{64.3, 60.7, 3e7}, {30.0, 30.0, testing::FluxForSnr(100.0, o)}});
  DetectionResult result = DetectStars(field.image);
  ASSERT_EQ(result.stars.size(), 2u) << result.summary.BriefReport();
  EXPECT_TRUE(result.stars[0].Has(kDetectSaturated));
  EXPECT_FALSE(result.stars[1].Has(kDetectSaturated));
  // The unclipped wings place the star (the plateau's centre alone is off by up to ~0.3 px).
  EXPECT_NEAR(result.stars[0].u_px, 64.3, 0.05);
  EXPECT_NEAR(result.stars[0].v_px, 60.7, 0.05);
  EXPECT_EQ(result.summary.saturation_adu, 65535.0);
}

// Saturated stars of several brightnesses and sub-pixel phases, against the truth.
TEST(DetectStars, SaturatedCentroidsFromTheWings) {
  SyntheticFieldOptions o;
  o.width = o.height = 256;
  std::vector<testing::SyntheticStar> truth;
  const double fluxes[] = {2e6, 5e6, 1e7, 3e7};
  for (int k = 0; k < 16; ++k) {
    truth.push_back({32.0 + 60.0 * (k % 4) + 0.13 * k, 32.0 + 60.0 * (k / 4) + 0.41 * (k % 3),
                     fluxes[k % 4]});
  }
  testing::SyntheticField field = testing::RenderField(o, truth);
  DetectionResult result = DetectStars(field.image);
  ASSERT_EQ(result.stars.size(), truth.size()) << result.summary.BriefReport();
  double sum_sq = 0;
  for (const testing::SyntheticStar& t : truth) {
    const DetectedStar* best = nullptr;
    for (const DetectedStar& s : result.stars) {
      if (best == nullptr || std::hypot(s.u_px - t.u_px, s.v_px - t.v_px) <
                                 std::hypot(best->u_px - t.u_px, best->v_px - t.v_px)) {
        best = &s;
      }
    }
    EXPECT_TRUE(best->Has(kDetectSaturated));
    const double err = std::hypot(best->u_px - t.u_px, best->v_px - t.v_px);
    EXPECT_LT(err, 0.1) << t.u_px << "," << t.v_px << " flux " << t.flux_e;
    sum_sq += err * err;
  }
  EXPECT_LT(std::sqrt(sum_sq / truth.size()), 0.05);
}

TEST(DetectStars, FlagsEdgeStarsAndMeasuresShape) {
  SyntheticFieldOptions o;
  o.width = o.height = 128;
  const double flux = testing::FluxForSnr(300.0, o);
  testing::SyntheticField field = testing::RenderField(o, {{1.2, 70.0, flux}, {64.0, 64.0, flux}});
  DetectionOptions options;
  options.psf_fwhm_px = 2.68;
  DetectionResult result = DetectStars(field.image, options);
  ASSERT_EQ(result.stars.size(), 2u);
  const DetectedStar& edge = result.stars[0].u_px < 10 ? result.stars[0] : result.stars[1];
  const DetectedStar& inner = result.stars[0].u_px < 10 ? result.stars[1] : result.stars[0];
  EXPECT_TRUE(edge.Has(kDetectEdge));
  EXPECT_FALSE(inner.Has(kDetectEdge));
  // FWHM of the pixel-integrated PSF 2.68 px; window correction leaves a few % at SNR 300.
  EXPECT_NEAR(inner.fwhm_px, 2.68, 0.12);
  EXPECT_LT(inner.ellipticity, 0.05);  // a round star
  // Aperture of radius 1.5 FWHM holds 1 - exp(-(1.5*2.68)^2/(2*1.18^2)) ~ 99.7 % of the flux.
  EXPECT_NEAR(inner.flux_adu / flux, 0.997, 0.02);
}

TEST(DetectStars, ThreadsGiveTheSameAnswer) {
  SyntheticFieldOptions o;
  o.width = 300;
  o.height = 220;
  testing::SyntheticField field =
      testing::RenderField(o, Grid(o, 25, testing::FluxForSnr(10, o), testing::FluxForSnr(300, o), 2));
  DetectionOptions one, two;
  one.num_threads = 1;
  two.num_threads = 2;
  DetectionResult a = DetectStars(field.image, one), b = DetectStars(field.image, two);
  ASSERT_EQ(a.stars.size(), b.stars.size());
  for (size_t i = 0; i < a.stars.size(); ++i) {
    EXPECT_EQ(a.stars[i].u_px, b.stars[i].u_px);
    EXPECT_EQ(a.stars[i].flux_adu, b.stars[i].flux_adu);
  }
}

TEST(DetectStars, EmptySkyIsAValueNotAnError) {
  DetectionOptions options;
  options.psf_fwhm_px = 2.5;
  DetectionResult result = DetectStars(Image(64, 64, 100.0f), options);
  EXPECT_TRUE(result.stars.empty());
  EXPECT_FALSE(result.summary.message.empty());
  EXPECT_THROW(DetectStars(Image()), InputError);
  options.threshold_sigma = -1;
  EXPECT_THROW(DetectStars(Image(8, 8), options), InputError);
}

// Flat noiseless frames hold no source: float rounding of the filter at a high level (65535,
// 30000.5) must not become zero-flux "stars" (issue 15 found 2-6 of them).
TEST(DetectStars, FlatNoiselessFramesHaveNoStars) {
  for (float level : {65535.0f, 4095.0f, 30000.5f, 1.0f, 0.0f}) {
    for (int threads : {1, 2}) {
      DetectionOptions options;
      options.num_threads = threads;
      options.keep_rejected = true;
      const DetectionResult result = DetectStars(Image(300, 200, level), options);
      EXPECT_EQ(result.stars.size(), 0u) << "level " << level << ", " << threads << " threads";
    }
  }
}

// Degenerate frames (a few pixels, one row or column, all NaN, all saturated, smaller than
// the filter) give an answer or a clear "no stars", never a crash; threads agree on them.
TEST(DetectStars, DegenerateFramesAreHandled) {
  struct Case {
    int w, h;
    float fill;
  };
  for (const Case& c : {Case{1, 1, 10.0f}, Case{3, 500, 10.0f}, Case{500, 3, 10.0f},
                        Case{7, 7, 10.0f}, Case{64, 64, NAN}, Case{64, 64, 65535.0f}}) {
    Image image(c.w, c.h, c.fill);
    for (int threads : {1, 2}) {
      DetectionOptions options;
      options.num_threads = threads;
      const DetectionResult r = DetectStars(image, options);
      EXPECT_TRUE(r.stars.empty()) << c.w << "x" << c.h << " fill " << c.fill;
      EXPECT_FALSE(r.summary.message.empty());
    }
  }
  // One star in a frame narrower than the filter ring and the band split.
  SyntheticFieldOptions o;
  o.width = 40;
  o.height = 9;
  testing::SyntheticField field = testing::RenderField(o, {{20.3, 4.4, testing::FluxForSnr(200, o)}});
  for (int threads : {1, 2}) {
    DetectionOptions options;
    options.num_threads = threads;
    const DetectionResult r = DetectStars(field.image, options);
    ASSERT_EQ(r.stars.size(), 1u) << r.summary.BriefReport();
    EXPECT_NEAR(r.stars[0].u_px, 20.3, 0.1);
    EXPECT_NEAR(r.stars[0].v_px, 4.4, 0.1);
  }
}

}  // namespace
}  // namespace skyreg
