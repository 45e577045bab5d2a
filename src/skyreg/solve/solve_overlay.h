// skyreg/solve/solve_overlay.h: a picture of a solve (the paper's Fig. 8 a-c).
#pragma once

#include <filesystem>

#include "skyreg/image/image.h"
#include "skyreg/solve/solve.h"

namespace skyreg {

struct SolveOverlayOptions {
  // Residual vectors are drawn this many times their length.
  double residual_magnification = 200.0;
  // Label identified stars brighter than this magnitude with their name or id.
  double label_mag_max = 7.5;
};

// Writes an asinh preview of `image` with: identified stars circled (green) and labelled,
// calibration outliers (red) with their reason, detections left unidentified (small yellow
// circles), the identifying quadrilateral's diagonals (cyan) and the residual vectors
// (magenta, magnified). Throws InputError when the PNG cannot be written.
void WriteSolveOverlay(const std::filesystem::path& path,
                       const Image& image,
                       const SolveResult& result,
                       const SolveOverlayOptions& options = {});

}  // namespace skyreg
