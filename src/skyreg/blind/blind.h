// skyreg/blind/blind.h: blind ("lost-in-space") identification from a list of star centroids.
//
// CONTRACT
// What: given star centroids (pixels, brightest first) of an image of width x height, find
//   which catalogue stars they are with NOTHING else known: sky position, roll, focal length
//   (within the field range), parity and lens distortion are unknown; pixel size is not needed.
// Camera model of the result (docs/conventions.md): camera +z the boresight, +x toward +u,
//   +y toward +v; dir_in_cam = cam_from_icrs * dir_in_icrs; with xn = x/z, yn = y/z,
//   r2 = xn^2 + yn^2:  u = cx + parity * focal_px * xn (1 + k1 r2),
//                      v = cy + focal_px * yn (1 + k1 r2),
//   cx = (width - 1) / 2, cy = (height - 1) / 2 (the image centre, 0-based pixel centres).
//   parity -1 is a mirrored image (fx = -focal_px < 0).
// Method (steps 1-3 are the candidate source, blind/pattern_source.h, a HypothesisSource of
// identify/hypothesis.h; step 4 the verification, blind.cc):
//  1. Observed patterns: every 4 of the brightest max_pattern_stars stars, brightest
//     combinations first (all of the first 4, then those that add the 5th star, ...).
//  2. For each index band whose field range meets the allowed one, a few trial focal lengths
//     (one for narrow fields, where the key does not depend on the focal length; more for wide
//     fields, where the gnomonic unprojection does): unit vectors, the chord key
//     (pattern_index.h), and a lookup with a tolerance that adds centroid noise
//     (8.5 sigma / pattern size), the trial focal's error and the key change |k1| can cause
//     (2 |k1| r^2 at normalised radius r).
//  3. Each candidate pattern: the vertex correspondence (the permutation of the 6 chord
//     ratios that fits best), the parity (orientation of the largest triangle), the rotation
//     (Wahba SVD, identify/wahba.h) and the focal length (least squares over the 4 stars,
//     twice); it must fit the 4 stars and lie in the field range.
//  4. Verification: a local check near the pattern (a small cone; at least 2 more stars must
//     match there), then identify's one verification (identify/verify.h VerifyHypothesis) on
//     an identify StarField of the catalogue stars around the boresight (as many inside the
//     image as twice the observed stars, magnitude limit from the catalogue's sky-average
//     counts), with the pattern index's
//     VerifyPlan: reference stars in magnitude order each taking their nearest observed star
//     (the catalogue is deeper than the detections), a first gate that allows for distortion
//     away from the pattern, a Cauchy refit of rotation, focal length and, on fields wider
//     than ~20 deg, k1 (identify/refit.h), rematching with shrinking gates of 4 x the robust
//     rms residual (median / sqrt(ln 2)), a final gate. The evidence and acceptance are
//     identify/chance.h's one false-positive argument: the binomial tail of the observed stars
//     matched beyond the pattern's 4, discounted by the refit's freed parameters, with the
//     chance of a match from the catalogue stars' density in the image and the gate; accepted
//     when log_odds >= accept_log_odds (ln 1e9, astrometry.net's default) plus ln(hypotheses
//     tried so far) (the look-elsewhere correction of a search over many hypotheses), at least
//     min_matches stars match and the rms residual is at most max_rms_px. A hypothesis of few
//     pairs short of the threshold is tested again on its leave-one-out residuals at tighter
//     gates (chance.h item 4). The first accepted hypothesis is the answer.
// Failure: "not identified" is a value (identified false, reason says why: the search effort,
//   and the check that refused the best hypothesis that reached the final test, with its
//   numbers: best_rejection). Bad input
//   (non-finite centroids, bad image size, invalid options, an index of another catalogue)
//   throws InputError.
// Not thread-safe for one PatternIndex (its lookup scratch): one index per thread.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace skyreg {

class Catalog;
class PatternIndex;

// The PSF FWHM (pixels) up to which BlindOptions' pixel quantities are used as they are, and
// beyond which they grow with it (the small-test frame's detections measure 2.42 px).
inline constexpr double kBlindReferenceFwhmPx = 2.5;

// Without a fov_min_deg the search goes down to the index's smallest field divided by this.
inline constexpr double kBlindBelowSmallestBand = 1.25;

struct BlindOptions {
  // Field (angle across the longer image side) allowed; 0 = the index's range, its lower end
  // extended to 1/1.25 of the smallest band's (that band's short patterns fit such a field).
  double fov_min_deg = 0;
  double fov_max_deg = 0;
  // 0 = try both; +1 = only unmirrored (fx > 0); -1 = only mirrored (fx < 0).
  int parity = 0;
  // Brightest observed stars used at all (patterns and verification); the rest are ignored.
  int max_observed_stars = 60;
  // Brightest observed stars combined into patterns (C(n, 4) patterns at most).
  int max_pattern_stars = 16;
  // 1-sigma centroid error of the detections, pixels (sets key tolerance and gates), for a PSF
  // of at most kBlindReferenceFwhmPx; see psf_fwhm_px.
  double centroid_sigma_px = 0.5;
  // FWHM of the frame's PSF, pixels (0 = unknown; SolveImage passes the detections'). The
  // verification's pixel quantities (centroid_sigma_px there, the match gates' floors, the
  // automatic rms limit's 2 px floor) hold for a PSF up to kBlindReferenceFwhmPx and grow in
  // proportion to a wider one (centroid error, seeing and defocus blur scale with it), so
  // that the same sky rendered at twice the resolution is judged the same. A sharper or unknown
  // PSF keeps them: a centroid is not better than a fraction of a pixel, and the part of the
  // distortion the model does not hold is in the half-diagonal term of max_rms_px. The pattern
  // search keeps centroid_sigma_px as given (its key tolerance is relative to the pattern).
  double psf_fwhm_px = 0;
  // Largest |k1| (Brown radial term on normalised coordinates) the search allows for.
  double max_abs_k1 = 0.05;
  // Fit k1 in the verification refit when the half-diagonal exceeds this normalised radius.
  double fit_k1_min_radius = 0.18;
  // Accept when -ln P(>= k chance matches) reaches this. ln(1e9), astrometry.net's default
  // (Lang et al. 2010, AJ 139, 1782).
  double accept_log_odds = 20.7232658369464;
  // An accepted hypothesis matches at least this many stars (its pattern included). The
  // evidence decides above it: with 6 stars it takes the leave-one-out test's tight gates
  // (identify/chance.h item 4) at a density of a star tracker's (docs/detect.md).
  int min_matches = 6;
  // ... with a robust rms residual of at most this (0 = automatic: max(2 px x the PSF scale,
  // 4 centroid sigmas, 1e-3 x the half-diagonal in px), the PSF scale max(1, psf_fwhm_px /
  // kBlindReferenceFwhmPx) and the centroid sigma centroid_sigma_px x that scale): a true fit
  // leaves the centroid noise (and on large wide-field frames some distortion beyond k1, which
  // grows with the half-diagonal), a chance one about half its gate.
  double max_rms_px = 0;
  // Budgets: hypotheses verified, observed patterns tried (0 = all), wall time (0 = none).
  long max_hypotheses = 50000;
  long max_patterns = 0;
  double time_budget_ms = 0;
  // Throws InputError naming the field when an option is out of range.
  void Check() const;
};

// One identified star.
struct BlindMatch {
  int observed_index = -1;       // into the caller's observed list
  uint32_t catalog_index = 0;    // into catalog.stars()
  double residual_px = 0;        // |observed - predicted|
  Eigen::Vector2d predicted_uv_px = Eigen::Vector2d::Zero();
};

struct BlindResult {
  bool identified = false;
  std::string reason;  // "identified" or why not
  // The camera (see CONTRACT).
  Eigen::Quaterniond cam_from_icrs = Eigen::Quaterniond::Identity();
  double focal_px = 0;  // |fx| = fy, pixels
  int parity = 0;       // +1, or -1 for a mirrored image (fx < 0)
  double k1 = 0;        // radial distortion of the refit (0 when not fitted)
  bool k1_fitted = false;  // the refit fitted k1 (the field is wider than fit_k1_min_radius)
  double cx_px = 0;     // principal point used (the image centre)
  double cy_px = 0;
  double fov_deg = 0;   // 2 atan(longer side / 2 / focal_px)
  double ra_deg = 0;    // boresight, ICRS
  double dec_deg = 0;
  // Verification of the accepted hypothesis.
  double log_odds = 0;
  int n_tested = 0;             // observed stars tested (the pattern's 4 excluded)
  double gate_px = 0;           // final match gate
  // The chance test that decided: the standard one at gate_px, or (tight_gate) the
  // leave-one-out residuals' test at the tighter evidence_gate_px (identify/chance.h item 4).
  bool tight_gate = false;
  double evidence_gate_px = 0;
  double expected_by_chance = 0;  // at evidence_gate_px
  std::vector<BlindMatch> matches;
  double rms_px = 0;            // rms of the matches' residuals
  // Search effort.
  long patterns_tried = 0;      // observed 4-star patterns
  long lookups = 0;             // index lookups (pattern x band x trial focal)
  long candidates = 0;          // index patterns returned
  long hypotheses = 0;          // candidates that gave a rotation and were verified
  long verifications = 0;       // hypotheses past the quick check near the pattern
  long tight_gate_tests = 0;    // hypotheses that took the leave-one-out test (chance.h item 4)
  double best_rejected_log_odds = 0;
  // The hypothesis that reached the final test with the most evidence and was still refused,
  // and the check that refused it with its numbers ("log-odds 15.2 < 24.1 (ln 1e9 + ln of 2,300
  // hypotheses)", "rms 3.10 px > limit 2.12 px (...)", "5 matches < min_matches 6"); empty when none got
  // that far. `reason` quotes it.
  std::string best_rejection;
  double elapsed_ms = 0;
  // One line: "identified 41 stars, fov 23.4 deg, log-odds 212.0, 3 hypotheses, 1.2 ms".
  std::string BriefReport() const;
};

// See CONTRACT. `observed_uv_px` brightest first; `index` built from `catalog`.
BlindResult IdentifyBlind(std::span<const Eigen::Vector2d> observed_uv_px, int width, int height,
                          const PatternIndex& index, const Catalog& catalog,
                          const BlindOptions& options = {});

}  // namespace skyreg
