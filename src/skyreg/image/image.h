// skyreg/image/image.h: the in-memory image every stage works on.
//
// Pixels follow docs/conventions.md: 0-based, the centre of the first pixel at (u, v) = (0, 0),
// u (column) to the right, v (row) downward as displayed; row 0 is the first row of the file
// (FITS row 1). Values are linear intensities in ADU (or electrons) as float; colour inputs are
// converted to luminance by the readers.
#pragma once

#include <cstddef>
#include <vector>

#include "skyreg/image/pixel_buffer.h"
#include "skyreg/util/error.h"

namespace skyreg {

// Pixel storage: a std::vector with the huge-page allocator of pixel_buffer.h.
using PixelVector = std::vector<float, PixelAllocator<float>>;

struct Image {
  int width = 0;
  int height = 0;
  PixelVector pixels;  // row-major: pixels[v * width + u]

  Image() = default;
  Image(int w, int h, float fill = 0.0f)
      : width(w), height(h), pixels(static_cast<size_t>(w) * static_cast<size_t>(h), fill) {
    SKYREG_REQUIRE(w > 0 && h > 0, "image size must be positive, got " << w << " x " << h);
  }

  bool empty() const { return pixels.empty(); }
  float& at(int u, int v) { return pixels[static_cast<size_t>(v) * width + u]; }
  float at(int u, int v) const { return pixels[static_cast<size_t>(v) * width + u]; }
  bool Contains(int u, int v) const { return u >= 0 && v >= 0 && u < width && v < height; }
};

}  // namespace skyreg
