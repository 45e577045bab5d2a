// The column pattern and hot-pixel rejection against the simulator's truth (simulate/render.h:
// its column offsets and hot/warm pixel map), on star-tracker-like frames (issue 21 section 2).
#include "skyreg/detect/column_pattern.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "skyreg/detect/detect.h"
#include "skyreg/simulate/render.h"

namespace skyreg {
namespace {

// The star-tracker scenario's sensor (simulate/scenarios.cc StarTrackerImage) on 700 x 500 px:
// 8-bit, 8 e-/ADU, Gaussian FWHM 1.5 px, 2e-4 hot + 5e-4 warm pixels, column noise 12 e-.
simulate::ImageModel TrackerModel(double column_noise_e) {
  simulate::ImageModel m;
  m.psf = simulate::PsfType::kGaussian;
  m.fwhm_px = 1.5;
  m.exposure_s = 0.1;
  m.sky_e_per_px_s = 800;
  m.read_noise_e = 12;
  m.gain_e_per_adu = 8;
  m.bias_adu = 10;
  m.full_well_e = 18000;
  m.adc_bits = 8;
  m.hot_pixel_fraction = 2e-4;
  m.hot_pixel_e = 1600;
  m.warm_pixel_fraction = 5e-4;
  m.warm_pixel_e = 300;
  m.column_noise_e = column_noise_e;
  m.vignetting_corner_loss = 0.35;
  return m;
}

// 40 stars on a jittered grid (never within 30 px of each other), 400-20000 e-: SNR ~6-150.
std::vector<simulate::RenderSource> TrackerStars() {
  std::vector<simulate::RenderSource> stars;
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> jitter(-10, 10), log_flux(std::log(400.0), std::log(20000.0));
  for (int i = 0; i < 8; ++i) {
    for (int j = 0; j < 5; ++j) {
      stars.push_back({45.0 + 87.0 * i + jitter(rng), 50.0 + 100.0 * j + jitter(rng), std::exp(log_flux(rng))});
    }
  }
  return stars;
}

TEST(ColumnPattern, MeasuresTheSimulatedOffsets) {
  const simulate::RenderResult r = simulate::Render(700, 500, TrackerStars(), TrackerModel(12.0), 5);
  const BackgroundMap bkg = EstimateBackground(r.image);
  const detect_internal::ColumnPattern p = detect_internal::MeasureColumnPattern(r.image, bkg, 255.0);
  ASSERT_TRUE(p.significant);
  ASSERT_EQ(p.offset_adu.size(), 700u);
  // Truth in ADU, less its median as the measurement is.
  std::vector<double> truth(700);
  for (int u = 0; u < 700; ++u) truth[u] = r.column_offset_e[u] / 8.0;
  std::vector<double> sorted = truth;
  std::nth_element(sorted.begin(), sorted.begin() + 350, sorted.end());
  const double median = sorted[350];
  double err2 = 0;
  for (int u = 0; u < 700; ++u) err2 += std::pow(p.offset_adu[u] - (truth[u] - median), 2);
  // Each offset is a clipped mean of ~500 pixels of ~1.9 ADU noise (8-bit rounding included):
  // 0.085 ADU; the median's own error adds ~0.1 ADU to every column. 0.2 ADU rms, against a
  // pattern of 1.5 ADU rms.
  EXPECT_LT(std::sqrt(err2 / 700), 0.2);
  EXPECT_NEAR(p.rms_adu, 1.5, 0.2);
}

TEST(ColumnPattern, NoneOnASensorWithout) {
  const simulate::RenderResult r = simulate::Render(700, 500, TrackerStars(), TrackerModel(0.0), 5);
  const BackgroundMap bkg = EstimateBackground(r.image);
  const detect_internal::ColumnPattern p = detect_internal::MeasureColumnPattern(r.image, bkg, 255.0);
  // chi^2 per column of pure noise is ~1 (+-0.05 for 700 columns; the 8-bit rounding and the
  // background mesh's own error add a little).
  EXPECT_FALSE(p.significant) << "chi2/column " << p.chi2_per_column << ", rms " << p.rms_adu;
  const DetectionResult d = DetectStars(r.image);
  EXPECT_FALSE(d.summary.column_pattern_removed);
}

// Every kept detection is one of the rendered stars: none of the 245 hot and warm pixels of
// the simulator's map (single pixels, sharper than the PSF the frame's stars measure) and no
// column streak survives; the stars above SNR ~10 are all found and the PSF is measured from
// them (not left at the 2.5 px first guess).
TEST(DetectStars, RejectsTheSimulatedHotPixelsAndColumnPattern) {
  const std::vector<simulate::RenderSource> stars = TrackerStars();
  const simulate::RenderResult r = simulate::Render(700, 500, stars, TrackerModel(12.0), 5);
  ASSERT_EQ(r.hot_pixels.size(), 245u);  // 0.0007 x 350000, rounded per population
  const DetectionResult d = DetectStars(r.image);
  EXPECT_TRUE(d.summary.column_pattern_removed);
  EXPECT_NEAR(d.summary.psf_fwhm_px, 1.5, 0.3);  // window-corrected moments on 8-bit pixels
  int false_detections = 0;
  for (const DetectedStar& s : d.stars) {
    double nearest = 1e9;
    for (const simulate::RenderSource& t : stars) nearest = std::min(nearest, std::hypot(t.u_px - s.u_px, t.v_px - s.v_px));
    false_detections += nearest > 1.5;
  }
  EXPECT_EQ(false_detections, 0) << d.summary.BriefReport();
  int bright = 0, found = 0;
  for (size_t i = 0; i < stars.size(); ++i) {
    // Flux 1500 e- = 190 ADU in total: matched-filter SNR ~30 through the 0.65 corner vignetting.
    if (r.sources[i].flux_e < 1500) continue;
    ++bright;
    for (const DetectedStar& s : d.stars) {
      if (std::hypot(stars[i].u_px - s.u_px, stars[i].v_px - s.v_px) < 1.0) {
        ++found;
        break;
      }
    }
  }
  EXPECT_GT(bright, 20);
  EXPECT_EQ(found, bright) << d.summary.BriefReport();
}

}  // namespace
}  // namespace skyreg
