// skyreg/detect/measure.h: per-star measurements behind DetectStars (internal header of detect).
#pragma once

#include <vector>

#include "skyreg/detect/background.h"
#include "skyreg/detect/detect.h"
#include "skyreg/image/image.h"

namespace skyreg::detect_internal {

// A peak of the significance map after deblending.
struct Candidate {
  int peak_u = 0;
  int peak_v = 0;
  float peak_sigma = 0.0f;
  int area_px = 0;
  bool blended = false;
  bool touches_edge = false;
  bool structure = false;  // one of many peaks in a large region (foreground, nebula)
};

// What the measurement needs to know about the image.
struct MeasureContext {
  const Image* image = nullptr;       // raw pixels
  const BackgroundMap* background = nullptr;  // background and noise
  double psf_sigma_px = 1.0;          // Gaussian sigma of the PSF (FWHM / 2.3548)
  double saturation_adu = 0.0;        // 0 = none
  double gain_e_per_adu = 0.0;
  double sharpness_fraction = 0.35;
  CentroidMethod centroid = CentroidMethod::kAuto;
  double fit_min_snr = 80.0;
  // For two neighbouring pixels on one axis, the lowest ratio (mean of the pair) / peak that a
  // pixel-integrated Gaussian of psf_sigma_px can show at any sub-pixel phase.
  double neighbour_ratio = 0.5;
};

// The mean-neighbour ratio described above, for a pixel-integrated Gaussian of sigma_px.
double PsfNeighbourRatio(double sigma_px);

// Measures one candidate: windowed centroid (and optional fit), flux, shape, flags.
DetectedStar MeasureCandidate(const Candidate& candidate, const MeasureContext& context);

// Iterated Gaussian-windowed centroid (SExtractor XWIN_IMAGE, Bertin 2010 SExtractor manual
// sec. 10.1.2): x <- x + 2 sum w I (x_i - x) / sum w I, w = exp(-r^2 / (2 sigma_w^2)), within
// r < 4 sigma_w. Returns false when the weighted flux is not positive.
bool WindowedCentroid(const Image& image, const BackgroundMap& background, double sigma_w,
                      double& u, double& v);

}  // namespace skyreg::detect_internal
