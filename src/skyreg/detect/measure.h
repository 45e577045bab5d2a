// skyreg/detect/measure.h: per-star measurements behind DetectStars (internal header of detect).
#pragma once

#include <cstdint>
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
  // The reference path: every background-subtracted pixel computed where it is read, none
  // kept (PixelCache disabled), and the Gaussian fit's Jacobian by Ceres' automatic
  // differentiation. The fast path (false) keeps the pixels (the same bits) and writes the
  // Jacobian out (the same residuals, derivatives equal to rounding); detect_paths_test checks
  // that both give the same stars, positions within 1e-3 px. (Turning off Ceres' projected line
  // search at the width's bounds saved another 10 % of the instructions but moved a saturated
  // star's fitted centre by 0.013 px there: not done.)
  bool reference_path = false;
};

// The background-subtracted pixels image - background of a box around one candidate,
// each computed on its first read and kept (the windowed centroid reads its window up to 16
// times, the flux and the moments read it again); outside the box, and on the reference path,
// computed at every read. The same float expression either way, so the same bits.
class PixelCache {
 public:
  PixelCache(const MeasureContext& c, int centre_u, int centre_v, int half_side);
  // image(u, v) - background(u, v) as a float (NaN or inf for a blank or infinite pixel);
  // (u, v) inside the image.
  float Diff(int u, int v) {
    const int i = u - u0_, j = v - v0_;
    if (i < 0 || j < 0 || i >= side_ || j >= side_) return Compute(u, v);
    const size_t k = size_t(j) * side_ + i;
    if (!filled_[k]) {
      values_[k] = Compute(u, v);
      filled_[k] = 1;
    }
    return values_[k];
  }
  const MeasureContext& context() const { return c_; }

 private:
  float Compute(int u, int v) const {
    return c_.image->pixels[size_t(v) * c_.image->width + u] - c_.background->Background(u, v);
  }
  const MeasureContext& c_;
  int u0_ = 0, v0_ = 0, side_ = 0;  // side_ = 0 on the reference path
  std::vector<float> values_;
  std::vector<uint8_t> filled_;
};

// DetectStars (detect.h) on the fast path (reference_path = false, what DetectStars runs) or
// on the reference path (MeasureContext::reference_path), for the test that they agree.
DetectionResult DetectStarsOnPath(const Image& image, const DetectionOptions& options,
                                  bool reference_path);

// The mean-neighbour ratio described above, for a pixel-integrated Gaussian of sigma_px.
double PsfNeighbourRatio(double sigma_px);

// Measures one candidate: windowed centroid (and optional fit), flux, shape, flags.
DetectedStar MeasureCandidate(const Candidate& candidate, const MeasureContext& context);

// Iterated Gaussian-windowed centroid (SExtractor XWIN_IMAGE, Bertin 2010 SExtractor manual
// sec. 10.1.2): x <- x + 2 sum w I (x_i - x) / sum w I, w = exp(-r^2 / (2 sigma_w^2)), within
// r < 4 sigma_w. Returns false when the weighted flux is not positive.
bool WindowedCentroid(PixelCache& pixels, double sigma_w, double& u, double& v);

}  // namespace skyreg::detect_internal
