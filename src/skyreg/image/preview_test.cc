// Tests of the asinh preview and the overlay writer.
#include "skyreg/image/preview.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "skyreg/image/image_io.h"

namespace skyreg {
namespace {

TEST(AsinhPreview, BackgroundDarkStarBrightMonotone) {
  Image image(64, 64, 100.0f);
  for (size_t i = 0; i < image.pixels.size(); ++i) image.pixels[i] += float(i % 7) - 3.0f;
  image.at(32, 32) = 5000.0f;
  image.at(10, 10) = 130.0f;
  Raster8 preview = AsinhPreview(image);
  ASSERT_EQ(preview.width, 64);
  ASSERT_EQ(preview.channels, 1);
  const int background = preview.data[0 * 64 + 5];
  EXPECT_LT(background, 80);                 // sky stays dark
  EXPECT_EQ(preview.data[32 * 64 + 32], 255);  // star core at white
  EXPECT_GT(preview.data[10 * 64 + 10], background);  // faint source visible above sky
}

// The stretch is Lupton et al.'s formula (preview.h) rounded to 255 levels, with black, soft and
// white computed here from the same robust statistics (a synthetic sky whose numbers are known:
// median 1000, Gaussian sigma 10, so MAD sigma ~10). The table search must give the formula's
// level at every pixel but those within rounding of a level's edge (one level off at most).
TEST(AsinhPreview, LevelsAreLuptonsFormulaRounded) {
  Image image(400, 300);
  uint64_t state = 12345;
  auto uniform = [&]() {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return ((state >> 11) + 0.5) / 9007199254740992.0;
  };
  for (float& p : image.pixels) {
    const double g = std::sqrt(-2 * std::log(uniform())) * std::cos(2 * M_PI * uniform());
    p = static_cast<float>(1000 + 10 * g + (uniform() < 0.01 ? 20000 * uniform() : 0.0));
  }
  image.pixels[7] = std::nanf("");
  const PreviewOptions o;
  const Raster8 preview = AsinhPreview(image, o);
  // The same statistics as preview.cc states them: median, 1.4826 MAD, the white quantile.
  std::vector<float> v(image.pixels.begin(), image.pixels.end());
  v.erase(std::remove_if(v.begin(), v.end(), [](float x) { return !std::isfinite(x); }), v.end());
  auto quantile = [](std::vector<float> w, double q) {
    const size_t k = std::min(w.size() - 1, static_cast<size_t>(q * (w.size() - 1)));
    std::nth_element(w.begin(), w.begin() + k, w.end());
    return w[k];
  };
  const float median = quantile(v, 0.5);
  std::vector<float> dev(v.size());
  for (size_t i = 0; i < v.size(); ++i) dev[i] = std::abs(v[i] - median);
  const double sigma = 1.4826 * quantile(dev, 0.5);
  EXPECT_NEAR(sigma, 10.0, 0.5);
  const double black = median - o.black_sigma * sigma, soft = o.soft_sigma * sigma;
  const double white = std::max<double>(quantile(v, o.white_quantile), black + 20 * sigma);
  int off = 0, far = 0;
  for (size_t i = 0; i < image.pixels.size(); ++i) {
    const double x = image.pixels[i];
    const double y = std::isfinite(x) ? std::asinh((x - black) / soft) / std::asinh((white - black) / soft) : 0.0;
    const int expected = static_cast<int>(std::clamp(y, 0.0, 1.0) * 255.0 + 0.5);
    const int got = preview.data[i];
    if (got != expected) ++off;
    if (std::abs(got - expected) > 1) ++far;
  }
  EXPECT_EQ(far, 0);
  EXPECT_LE(off, 3) << "of " << image.pixels.size();
  EXPECT_EQ(preview.data[7], 0);  // NaN is black
}

TEST(Overlay, DrawsAndWritesPng) {
  Raster8 grey(40, 30, 1);
  Overlay overlay(grey);
  overlay.Circle(20, 15, 5, kOverlayGreen);
  overlay.Cross(5, 5, 3, kOverlayRed);
  overlay.Line(0, 29, 39, 29, kOverlayYellow);
  overlay.Label(2, 12, "A", kOverlayCyan, 10);
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("skyreg_overlay_" + std::to_string(getpid()) + ".png");
  overlay.WritePng(path);
  Image back = ReadImage(path);
  EXPECT_EQ(back.width, 40);
  EXPECT_EQ(back.height, 30);
  // The circle of radius 5 around (20, 15) passes through (25, 15); the centre stays black.
  EXPECT_GT(back.at(25, 15), 50.0f);
  EXPECT_EQ(back.at(20, 15), 0.0f);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace skyreg
