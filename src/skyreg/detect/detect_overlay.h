// skyreg/detect/detect_overlay.h: a picture of a detection (`skyreg detect --overlay`).
#pragma once

#include <filesystem>

#include "skyreg/detect/detect.h"
#include "skyreg/image/image.h"

namespace skyreg {

struct DetectionOverlayOptions {
  // The brightest this many kept stars are numbered by rank (flux order).
  int numbered_stars = 20;
  void Check() const;
};

// Writes an asinh preview of `image` (same size) as an 8-bit RGB PNG with every star of `all`
// circled (green; yellow saturated, cyan blended, magenta edge) and the rejected candidates
// (too sharp / extended: pass a detection made with keep_rejected) as red crosses. Line widths
// and labels scale with the image (x max(1, longest side / 1000)). Throws InputError when the
// PNG cannot be written.
void WriteDetectionOverlay(const std::filesystem::path& path, const Image& image,
                           const DetectionResult& all,
                           const DetectionOverlayOptions& options = {});

}  // namespace skyreg
