// skyreg/solve/solve_overlay.h: a picture of a solve (the paper's Fig. 8 a-c).
#pragma once

#include <filesystem>

#include "skyreg/catalog/catalog.h"
#include "skyreg/detect/sky_mask.h"
#include "skyreg/image/image.h"
#include "skyreg/solve/solve.h"

namespace skyreg {

struct SolveOverlayOptions {
  // Residual vectors are drawn this many times their length.
  double residual_magnification = 200.0;
  // Label identified stars brighter than this magnitude with their name or id.
  double label_mag_max = 7.5;
  // At most this many of them (the brightest; outliers are always labelled); -1 = no limit.
  int label_count_max = 60;
  // With a horizontal solution: the horizon, altitude circles every this many degrees (0 =
  // none) and the cardinal points.
  double altitude_step_deg = 10.0;
  // With a catalogue: the named catalogue stars brighter than this, marked where the solution
  // puts them (detected or not) and named.
  double named_star_mag_max = 2.5;
  // 0: the picture at the image's size; else shrunk by a whole factor (block means) so that its
  // larger side is at most this many pixels (a display picture: nova's annotated_display).
  int max_side_px = 0;
  // The sky mask the solve used (detect/sky_mask.h; not owned, may be null): the picture shows
  // the masked part at half brightness (so pass the image as it was before the mask blanked it)
  // and no named star predicted behind it.
  const SkyMask* sky_mask = nullptr;
  void Check() const;  // throws InputError naming the field
};

// Writes an asinh preview of `image` with: identified stars circled (green) and labelled,
// calibration outliers (red) with their reason, detections left unidentified (small yellow
// circles), the identifying quadrilateral's diagonals (cyan) and the residual vectors
// (magenta, magnified). With a horizontal solution (site and time): the horizon (orange), the
// altitude circles (thin, labelled in degrees) and N / E / S / W on the horizon, drawn through
// the solved camera (observed elevation, as the camera sees it). With `catalog` (may be null):
// the brightest named stars where the solution puts them (white crosses and names), so an
// all-sky overlay can be judged by eye out to the horizon. Throws InputError when the PNG
// cannot be written.
void WriteSolveOverlay(const std::filesystem::path& path,
                       const Image& image,
                       const SolveResult& result,
                       const Catalog* catalog = nullptr,
                       const SolveOverlayOptions& options = {});

}  // namespace skyreg
