// skyreg/detect/background.h: sky background and noise maps, as Source Extractor and SEP make
// them (Bertin & Arnouts 1996, A&AS 117, 393, sec. 3.1; Barbary 2016, JOSS 1, 58).
//
// The image is cut into a mesh of square cells. In each cell the pixel values are sigma-clipped
// (+-3 sigma about the median, iterated to convergence) and the background is estimated as the
// mode 2.5 median - 1.5 mean (or the median when the clipped distribution is very skewed,
// |mean - median| > 0.3 sigma, i.e. crowded), the noise as the clipped standard deviation.
// The coarse maps are median-filtered over 3x3 cells (to remove cells biased by a bright star)
// and interpolated to every pixel with a bicubic (natural cubic spline) surface.
#pragma once

#include "skyreg/image/image.h"

namespace skyreg {

struct BackgroundOptions {
  // Side of a mesh cell in pixels; must exceed a few PSF widths and be smaller than background
  // structure (SExtractor recommends 32-256).
  int mesh_px = 64;
  // Median filter over this many cells (odd; 1 = none).
  int filter_cells = 3;
  // Clipping threshold in sigma.
  double clip_sigma = 3.0;
  // Threads (0 = all hardware threads).
  int num_threads = 0;
  void Check() const;
};

struct BackgroundMap {
  Image background;  // ADU, same size as the input
  Image rms;         // 1-sigma noise per pixel, ADU
  double global_background = 0.0;  // median of the mesh background values
  double global_rms = 0.0;         // median of the mesh rms values
  int mesh_nx = 0;
  int mesh_ny = 0;
};

// Precondition: a non-empty image. NaN/inf pixels are ignored in the statistics. A cell with
// fewer than half its pixels valid takes its value from the surrounding cells.
BackgroundMap EstimateBackground(const Image& image, const BackgroundOptions& options = {});

}  // namespace skyreg
