// Tests of the asinh preview and the overlay writer.
#include "skyreg/image/preview.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"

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

// A display-size picture: the preview is the block mean shrunk `bin` times, and an overlay drawn
// in the image's own pixels lands where those pixels are in it ((u + 0.5) / bin - 0.5).
TEST(Overlay, BinnedPictureKeepsTheImagesCoordinates) {
  Image image(400, 302, 100.0f);  // 302: the last partial row of 4 x 4 blocks is dropped
  for (int v = 0; v < 4; ++v)
    for (int u = 0; u < 4; ++u) image.at(40 + u, 80 + v) = 100.0f + 16 * (u + 4 * v);  // block (10, 20)
  PreviewOptions o;
  o.bin = 4;
  const Raster8 preview = AsinhPreview(image, o);
  ASSERT_EQ(preview.width, 100);
  ASSERT_EQ(preview.height, 75);
  // Only the block (10, 20) holds the bright pixels (mean 220 over a sky of 100).
  EXPECT_GT(preview.data[20 * 100 + 10], preview.data[20 * 100 + 11] + 50);
  EXPECT_EQ(preview.data[20 * 100 + 11], preview.data[21 * 100 + 10]);
  Raster8 black(100, 75, 1);
  Overlay overlay(black, 4);
  overlay.Circle(200, 150, 20, kOverlayGreen, 4);  // image pixels: (50.125 - 0.5, 37.625 - 0.5), r 5
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("skyreg_overlay_bin_" + std::to_string(getpid()) + ".png");
  overlay.WritePng(path);
  const Image back = ReadImage(path);
  std::filesystem::remove(path);
  ASSERT_EQ(back.width, 100);
  EXPECT_GT(back.at(55, 37), 50.0f);  // on the circle: 49.6 + 5
  EXPECT_GT(back.at(44, 37), 50.0f);  // 49.6 - 5
  EXPECT_GT(back.at(50, 32), 50.0f);  // 37.1 - 5
  EXPECT_LT(back.at(50, 37), 5.0f);   // the centre stays black
  EXPECT_LT(back.at(60, 37), 5.0f);   // beyond it too
  EXPECT_THROW(AsinhPreview(image, PreviewOptions{1.0, 4.0, 0.9995, 0}), InputError);
}

}  // namespace
}  // namespace skyreg
