// The fast paths of detection give what the reference path gives (issue 24 section 1):
// DetectStars (measurement from each candidate's PixelCache) against
// detect_internal::DetectStarsOnPath(..., reference_path = true) (every background-subtracted
// pixel computed where it is read), on simulated frames with saturated stars, stars on the
// frame edges, blank (NaN) and infinite pixels, hot pixels, 8-bit and 16-bit data; and the
// background's one-pass maximum and its count against a plain count over the pixels.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "eval/testing/synthetic_field.h"
#include "skyreg/detect/background.h"
#include "skyreg/detect/detect.h"
#include "skyreg/detect/measure.h"

namespace skyreg {
namespace {

using testing::SyntheticFieldOptions;
using testing::SyntheticStar;

// Stars at random positions, some within 2 px of an edge or a corner, log-uniform in flux
// from near the threshold to well beyond saturation; and a few hot pixels.
testing::SyntheticField Field(const SyntheticFieldOptions& o, int count, double flux_hi_e) {
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<SyntheticStar> stars;
  const double lo = testing::FluxForSnr(6.0, o);
  for (int i = 0; i < count; ++i) {
    stars.push_back({2 + unit(rng) * (o.width - 4), 2 + unit(rng) * (o.height - 4),
                     lo * std::pow(flux_hi_e / lo, unit(rng))});
  }
  for (double f : {0.3, 1.4, 3.0}) {  // at the edges: 0.3 px is on the first pixel's centre side
    stars.push_back({f, o.height * 0.3, 200 * lo});
    stars.push_back({o.width - 1 - f, o.height * 0.6, 200 * lo});
    stars.push_back({o.width * 0.4, f, 200 * lo});
    stars.push_back({o.width * 0.7, o.height - 1 - f, 200 * lo});
  }
  stars.push_back({0.8, 1.1, 500 * lo});  // a corner
  std::vector<testing::HotPixel> hot;
  for (int i = 0; i < 12; ++i) {
    hot.push_back({static_cast<int>(unit(rng) * o.width), static_cast<int>(unit(rng) * o.height),
                   2e4});
  }
  return testing::RenderField(o, stars, hot);
}

// Same count; star by star (both sorted by flux) the same position within 1e-3 px, flags,
// flux and SNR; the same summary counts.
void ExpectSameDetections(const Image& image, DetectionOptions options, const char* what) {
  SCOPED_TRACE(what);
  for (bool keep_rejected : {false, true}) {
    options.keep_rejected = keep_rejected;
    const DetectionResult fast = DetectStars(image, options);
    const DetectionResult reference = detect_internal::DetectStarsOnPath(image, options, true);
    ASSERT_EQ(fast.stars.size(), reference.stars.size()) << "keep_rejected " << keep_rejected;
    ASSERT_GT(fast.stars.size(), 5u);
    for (size_t i = 0; i < fast.stars.size(); ++i) {
      const DetectedStar& a = fast.stars[i];
      const DetectedStar& b = reference.stars[i];
      ASSERT_NEAR(a.u_px, b.u_px, 1e-3) << i;
      ASSERT_NEAR(a.v_px, b.v_px, 1e-3) << i;
      ASSERT_EQ(a.flags, b.flags) << i;
      ASSERT_DOUBLE_EQ(a.flux_adu, b.flux_adu) << i;
      ASSERT_DOUBLE_EQ(a.snr, b.snr) << i;
      ASSERT_DOUBLE_EQ(a.fwhm_px, b.fwhm_px) << i;
    }
    EXPECT_EQ(fast.summary.candidates, reference.summary.candidates);
    EXPECT_EQ(fast.summary.rejected_small, reference.summary.rejected_small);
    EXPECT_EQ(fast.summary.rejected_sharp, reference.summary.rejected_sharp);
    EXPECT_EQ(fast.summary.rejected_masked, reference.summary.rejected_masked);
    EXPECT_EQ(fast.summary.saturated, reference.summary.saturated);
    EXPECT_DOUBLE_EQ(fast.summary.psf_fwhm_px, reference.summary.psf_fwhm_px);
  }
}

TEST(DetectPaths, SixteenBitFramesWithSaturatedAndEdgeStars) {
  SyntheticFieldOptions o;
  o.width = 700;
  o.height = 523;  // neither a multiple of 8 nor of the mesh
  o.seed = 3;
  const testing::SyntheticField field = Field(o, 300, 3e6);
  DetectionOptions options;
  ExpectSameDetections(field.image, options, "16-bit, PSF estimated");
  const DetectionResult check = DetectStars(field.image, options);
  EXPECT_GT(check.summary.saturated, 0);  // the case is exercised
  int edge = 0;
  for (const DetectedStar& s : check.stars) edge += s.Has(kDetectEdge);
  EXPECT_GT(edge, 0);
  options.psf_fwhm_px = 2.7;
  options.centroid = CentroidMethod::kGaussianFit;
  options.gain_e_per_adu = o.gain_e_per_adu;
  options.num_threads = 2;
  ExpectSameDetections(field.image, options, "16-bit, FWHM given, every star fitted, 2 threads");
  options.centroid = CentroidMethod::kWindowed;
  ExpectSameDetections(field.image, options, "16-bit, windowed centroids");
}

TEST(DetectPaths, BlankAndInfinitePixels) {
  SyntheticFieldOptions o;
  o.width = 512;
  o.height = 400;
  o.seed = 8;
  testing::SyntheticField field = Field(o, 250, 1e6);
  Image& image = field.image;
  // A blank column, a blank block, blank pixels in the cores of some stars and a few
  // infinities.
  for (int v = 0; v < image.height; ++v) image.at(137, v) = NAN;
  for (int v = 40; v < 60; ++v)
    for (int u = 300; u < 333; ++u) image.at(u, v) = NAN;
  for (size_t i = 0; i < field.stars.size(); i += 7) {
    const int u = static_cast<int>(std::lround(field.stars[i].u_px));
    const int v = static_cast<int>(std::lround(field.stars[i].v_px)) + (i % 2 ? 2 : 0);
    if (image.Contains(u, v)) image.at(u, v) = NAN;
  }
  image.at(10, 390) = INFINITY;
  image.at(400, 200) = -INFINITY;
  DetectionOptions options;
  ExpectSameDetections(image, options, "NaN and inf pixels");
  EXPECT_GT(DetectStars(image, options).summary.rejected_masked, 0);
}

TEST(DetectPaths, EightBitFrames) {
  SyntheticFieldOptions o;
  o.width = 480;
  o.height = 360;
  o.seed = 21;
  o.gain_e_per_adu = 25.0;  // sky 200 e- = 8 ADU, noise ~0.6 ADU: coarse 8-bit steps
  o.bias_adu = 10.0;
  o.saturation_adu = 255.0;
  const testing::SyntheticField field = Field(o, 200, 2e5);
  DetectionOptions options;
  ExpectSameDetections(field.image, options, "8-bit");
  EXPECT_GT(DetectStars(field.image, options).summary.saturated, 0);
}

// The background's maximum and its count, from the one pass that also fills the histogram,
// against a plain count over the pixels: 16-bit data with a clipped plateau, float data
// (1/16-sigma bins: the other pass), NaN and infinities, and cells whose width is no multiple
// of 8 (the scalar tail).
TEST(DetectPaths, BackgroundMaximumAndItsCountInOnePass) {
  SyntheticFieldOptions o;
  o.width = 203;
  o.height = 150;
  o.seed = 5;
  const testing::SyntheticField field = Field(o, 40, 3e6);
  auto plain = [](const Image& image, float& maximum, long long& count) {
    maximum = -INFINITY;
    count = 0;
    for (float x : image.pixels) maximum = x > maximum ? x : maximum;
    for (float x : image.pixels) count += x == maximum;
  };
  // Cells of 67, 68 and 68 columns: columns 64-66, 135-136 and 202 are read in the tails.
  Image sixteen = field.image;
  for (int v = 10; v < 13; ++v) sixteen.at(66, v) = 65535.0f;
  sixteen.at(202, 20) = 65535.0f;
  Image floats = sixteen, blank = sixteen;
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> frac(-0.5f, 0.5f);
  for (float& x : floats.pixels) x = x < 65535.0f ? x + frac(rng) : x;  // the plateau kept
  blank.at(202, 149) = NAN;
  blank.at(7, 3) = INFINITY;  // the largest value, twice (once in a tail)
  blank.at(66, 100) = INFINITY;
  Image all_blank(90, 70, NAN);
  for (int u = 0; u < 90; u += 3) all_blank.at(u, 5) = -INFINITY;
  for (const Image* image : {&sixteen, &floats, &blank, &all_blank}) {
    float maximum = 0;
    long long count = 0;
    plain(*image, maximum, count);
    const BackgroundMap map = EstimateBackground(*image);
    EXPECT_EQ(map.pixel_maximum(), maximum);
    EXPECT_EQ(map.pixel_maximum_count(), count);
  }
  float maximum = 0;
  long long count = 0;
  plain(sixteen, maximum, count);
  EXPECT_EQ(maximum, 65535.0f);
  EXPECT_GT(count, 2);  // a clipped plateau: the automatic saturation level's case
}

}  // namespace
}  // namespace skyreg
