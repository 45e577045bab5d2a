// Tests of the asinh preview and the overlay writer.
#include "skyreg/image/preview.h"

#include <gtest/gtest.h>
#include <unistd.h>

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
