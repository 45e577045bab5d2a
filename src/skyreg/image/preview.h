// skyreg/image/preview.h: display stretches and annotated overlays for humans to look at.
//
// AsinhPreview maps a linear Image to 8-bit grey with the asinh stretch of Lupton et al.
// (2004, PASP 116, 133): y = asinh((x - black) / soft) / asinh((white - black) / soft), with
// black/soft set from the robust background and noise (median, 1.4826 MAD) and white from a
// high quantile, so faint stars show while bright ones keep their cores.
//
// Overlay draws on such a preview with cairo (circles, crosses, lines, labels) and writes a PNG.
// Coordinates are Image pixels (docs/conventions.md: centre of the first pixel at (0, 0)).
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "skyreg/image/image.h"
#include "skyreg/image/image_io.h"

namespace skyreg {

struct PreviewOptions {
  // Black point: background minus this many noise sigmas.
  double black_sigma = 1.0;
  // asinh softening: the stretch is linear below about this many noise sigmas above black.
  double soft_sigma = 4.0;
  // White point: this quantile of the pixel values (bright star cores saturate above it).
  double white_quantile = 0.9995;
  // Shrink by this factor first (the mean of each bin x bin block of finite pixels; the last
  // partial row and column of blocks dropped): a display-size picture of a large frame.
  int bin = 1;
};

// 8-bit grey preview (channels = 1), width / bin x height / bin. An empty image gives an empty
// raster; a bin outside 1..4096 is an InputError.
Raster8 AsinhPreview(const Image& image, const PreviewOptions& options = {});

// An RGB colour, each channel in [0, 1].
struct OverlayColor {
  double r = 0.0;
  double g = 1.0;
  double b = 0.0;
};
inline constexpr OverlayColor kOverlayGreen{0.1, 0.95, 0.2};
inline constexpr OverlayColor kOverlayRed{1.0, 0.2, 0.15};
inline constexpr OverlayColor kOverlayYellow{1.0, 0.9, 0.1};
inline constexpr OverlayColor kOverlayCyan{0.2, 0.85, 1.0};
inline constexpr OverlayColor kOverlayMagenta{1.0, 0.3, 1.0};

// A drawing surface initialised from a grey or RGB preview.
class Overlay {
 public:
  // Coordinates are pixels of an image `background` shows shrunk `bin` times (AsinhPreview's
  // bin; 1: the image's own size), so that the same drawing serves a full-size picture and a
  // display-size one; sizes (radii, line widths, text) shrink with it.
  explicit Overlay(const Raster8& background, int bin = 1);
  ~Overlay();
  Overlay(const Overlay&) = delete;
  Overlay& operator=(const Overlay&) = delete;

  int width() const;
  int height() const;

  void Circle(double u, double v, double radius_px, OverlayColor color, double line_px = 1.5);
  void Cross(double u, double v, double half_size_px, OverlayColor color, double line_px = 1.5);
  void Line(double u0, double v0, double u1, double v1, OverlayColor color, double line_px = 1.5);
  // Text with its baseline starting at (u, v); drawn over a dark halo for legibility.
  void Label(double u, double v, const std::string& text, OverlayColor color,
             double size_px = 12.0);

  // Writes the annotated image as an 8-bit RGB PNG; throws InputError naming the path.
  void WritePng(const std::filesystem::path& path) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace skyreg
