// skyreg/detect/detect.h: finding stars in an image and measuring their positions.
//
// Pipeline (each step after Source Extractor / SEP: Bertin & Arnouts 1996, A&AS 117, 393):
//  1. Background and noise maps from a sigma-clipped mesh (background.h).
//  2. Matched filter: the background-subtracted image is correlated with a Gaussian of the PSF
//     width; dividing by the filtered noise rms * sqrt(sum k^2) gives a significance map S in
//     units of its own sigma (the SNR a PSF fit would give a faint point source).
//  3. Detection: 8-connected regions of S > threshold_sigma with at least min_area_px pixels.
//  4. Deblending: each local maximum of S that rises more than deblend_sigma above the saddle
//     separating it from a brighter peak becomes its own star; all stars of a split region are
//     flagged kBlended.
//  5. Measurement on the background-subtracted pixels: the windowed centroid (SExtractor's
//     XWIN_IMAGE: iterated Gaussian-weighted first moments, window sigma = the PSF sigma),
//     optionally refined by a weighted least-squares fit of a pixel-integrated circular
//     Gaussian (Ceres) (for a saturated star, fitted to the unclipped wings only, starting from
//     the centre of its clipped plateau); flux in a circular aperture; FWHM and ellipticity from windowed second
//     moments corrected for the window.
//  6. Rejection: a peak pixel much sharper than the PSF allows (hot pixel, cosmic ray) is
//     flagged kTooSharp; an object much wider than the PSF, or one of more than 8 peaks in a
//     region larger than 50 PSF areas (tree branches, roof edges, nebulosity), kExtended; a
//     blank (NaN) or infinite pixel near the peak, kMasked (blank pixels are never a star and
//     never read as signal); unless keep_rejected, all three are removed. A single saturated
//     pixel gets the sharpness test too (only a saturated plateau of 2+ pixels is exempt).
// Before step 2, a sensor's column pattern (a constant offset per column) is measured against
// the background and, when significant, subtracted from a copy of the image that the rest
// of the pipeline works on (column_pattern.h).
// The significance map is rescaled by its own measured robust sigma when that exceeds 1
// (correlated noise, e.g. JPEG), so the threshold stays a true sigma.
// Steps 1, 2 and 5 run over image tiles / star batches on num_threads std::threads.
// Memory: steps 2-3 stream over row bands (a ring of 2r + 1 filtered rows per thread) and keep
// only the pixels above the threshold; the background and noise are evaluated per row from the
// mesh splines. No full-frame map is allocated, so a 17 Mpx frame needs ~25 MB beyond itself.
//
// Frames and units: u, v in docs/conventions.md pixels (centre of the first pixel at (0, 0),
// v down); fluxes and levels in the image's ADU. The PSF is assumed roughly constant over the
// image (its FWHM is estimated from the brightest clean stars unless given).
//
// Failure: an empty image or invalid options throw InputError. An image with no stars is not
// an error: the result is empty and summary.message says why.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/detect/image_circle.h"
#include "skyreg/image/image.h"

namespace skyreg {

enum DetectionFlag : uint32_t {
  kDetectSaturated = 1u << 0,  // a pixel within the core reaches the saturation level
  kDetectBlended = 1u << 1,    // split from a region holding more than one star
  kDetectEdge = 1u << 2,       // the measurement window is cut by the image border
  kDetectTooSharp = 1u << 3,   // sharper than the PSF: hot pixel or cosmic ray
  kDetectFitFailed = 1u << 4,  // Gaussian fit did not converge; windowed centroid kept
  kDetectExtended = 1u << 5,   // much larger than the PSF (galaxy, foreground, blend), or one of
                               // many peaks in a large region (foreground structure, nebula)
  kDetectMasked = 1u << 6,     // a blank (NaN) or infinite pixel within 1.5 PSF sigma of the
                               // peak: not measurable (rejected, like kDetectTooSharp)
  kDetectOutsideCircle = 1u << 7,  // beyond the image circle found (image_circle.h): not sky
                                   // (rejected)
};

enum class CentroidMethod {
  kWindowed,     // iterated Gaussian-weighted centroid (XWIN_IMAGE / sep.winpos)
  kGaussianFit,  // windowed, then a weighted least-squares pixel-integrated Gaussian fit
  kAuto,         // windowed; the fit only for stars above fit_min_snr (bright, source-noise
                 // dominated stars, where the window is no longer near-optimal)
};

// Resource limit of one frame (docs/limits.md): at most this many candidates are measured
// (the most significant); the summary counts the others in candidates_dropped.
inline constexpr int kMaxStarsPerFrame = 1000000;

struct DetectionOptions {
  // Detection threshold: significance of the matched-filtered image, in its own sigma.
  double threshold_sigma = 5.0;
  // Minimum number of pixels above threshold in a detected region.
  int min_area_px = 5;
  // PSF FWHM in pixels for the matched filter and the centroid window; 0 = estimate it.
  double psf_fwhm_px = 0.0;
  // A secondary peak counts as a star when it rises this many sigma (of S) above the saddle.
  double deblend_sigma = 3.0;
  // ... and when its height above the saddle is at least this fraction of its own peak S.
  double deblend_contrast = 0.1;
  // Centroid method (see CentroidMethod).
  CentroidMethod centroid = CentroidMethod::kAuto;
  // kAuto: fit stars with SNR above this.
  double fit_min_snr = 80.0;
  // Saturation level in ADU (a pixel >= this is saturated). 0 = automatic: the image maximum
  // when at least two pixels share it (a clipped plateau), else no saturation.
  double saturation_adu = 0.0;
  // Camera gain in e-/ADU for the Poisson term of the SNR and the fit weights; 0 = unknown
  // (SNR from the background noise only).
  double gain_e_per_adu = 0.0;
  // A candidate is too sharp when the mean of its two axis neighbours (the lower of the row
  // pair and the column pair) is below this fraction of the value the PSF predicts.
  double sharpness_fraction = 0.35;
  // Keep too-sharp candidates in the list (flagged) instead of removing them.
  bool keep_rejected = false;
  // Flag as extended (and drop unless keep_rejected) objects with FWHM above this multiple of
  // the PSF FWHM (foreground edges, galaxies, unresolved blends).
  double max_fwhm_ratio = 3.0;
  // Measure the sensor's column pattern (a fixed offset per column) and, when it is
  // significant, detect on a copy with it subtracted (column_pattern.h).
  bool remove_column_pattern = true;
  // Background mesh cell size in pixels.
  int background_mesh_px = 64;
  // At most this many stars (brightest first); 0 = all.
  int max_stars = 0;
  // Look for a circular fisheye's image circle (image_circle.h) and report it; detections
  // outside it are flagged kDetectOutsideCircle.
  bool find_image_circle = true;
  // Threads (0 = all hardware threads).
  int num_threads = 0;
  void Check() const;
};

struct DetectedStar {
  double u_px = 0.0;               // centroid, conventions.md pixels
  double v_px = 0.0;
  double position_sigma_px = 0.0;  // predicted 1-sigma error per axis
  double flux_adu = 0.0;           // background-subtracted aperture flux
  double flux_sigma_adu = 0.0;
  double peak_adu = 0.0;           // highest background-subtracted pixel
  double background_adu = 0.0;     // local background level
  double snr = 0.0;                // flux / flux_sigma
  double detection_sigma = 0.0;    // peak of the matched-filter significance map
  double fwhm_px = 0.0;            // from window-corrected second moments
  double ellipticity = 0.0;        // 1 - b/a
  double theta_rad = 0.0;          // major-axis angle from +u toward +v
  int area_px = 0;                 // pixels above threshold in its region
  uint32_t flags = 0;              // DetectionFlag bits
  bool Has(DetectionFlag flag) const { return (flags & flag) != 0; }
  // Too sharp, extended or masked: not a usable star (removed unless keep_rejected).
  bool Rejected() const {
    return Has(kDetectTooSharp) || Has(kDetectExtended) || Has(kDetectMasked) || Has(kDetectOutsideCircle);
  }
};

struct DetectionSummary {
  int width = 0;
  int height = 0;
  double background_adu = 0.0;  // median of the background map
  double noise_adu = 0.0;       // median of the noise map
  double psf_fwhm_px = 0.0;     // FWHM used for the filter and windows
  bool psf_fwhm_estimated = false;
  double saturation_adu = 0.0;  // level used (0 = none)
  double column_pattern_rms_adu = 0.0;  // rms of the column offsets measured (0: not measured)
  bool column_pattern_removed = false;  // significant, and subtracted before detection
  // Measured sigma of the significance map's background (>= 1; > 1 for correlated noise such
  // as JPEG), by which it was divided before thresholding.
  double filter_noise_scale = 1.0;
  int regions = 0;              // regions above threshold (before area cut)
  int candidates = 0;           // peaks after deblending
  long long candidates_dropped = 0;  // fainter peaks beyond kMaxStarsPerFrame, not measured
  int stars = 0;                // in the result
  int rejected_small = 0;       // regions below min_area_px
  int rejected_sharp = 0;       // hot pixels / cosmic rays
  int rejected_masked = 0;      // blank (NaN) pixels at the star (kDetectMasked)
  int rejected_outside_circle = 0;  // beyond the image circle (kDetectOutsideCircle)
  int rejected_extended = 0;
  int blended = 0;
  int saturated = 0;
  int threads = 1;
  double time_background_ms = 0.0;
  double time_filter_ms = 0.0;
  double time_segment_ms = 0.0;
  double time_measure_ms = 0.0;
  double time_image_circle_ms = 0.0;
  double time_total_ms = 0.0;
  std::string message;  // empty when stars were found, else why not
  std::string BriefReport() const;
};

struct DetectionResult {
  std::vector<DetectedStar> stars;  // sorted by flux, brightest first
  DetectionSummary summary;
  // A circular fisheye's image circle, when find_image_circle and the frame has one.
  std::optional<ImageCircle> image_circle;
  std::string image_circle_why_not;  // why none was found (find_image_circle on)
};

DetectionResult DetectStars(const Image& image, const DetectionOptions& options = {});

}  // namespace skyreg
