// skyreg/solve/solve.h: one image, from pixels to identified stars and a camera solution.
//
// The paper's pipeline for one camera (PAPER.md steps 1-7), as named stages (stages.h):
//   1. detect star centroids in the image (detect/) and select the usable ones;
//   2. choose the world frame of the attitude (predict/sky_frame.h): the observer's ENU frame
//      when the hints give a site and a time (the paper's), else astrometric ICRS;
//   3. a candidate source finds a first camera and verifies it against chance. Hinted (the
//      paper's): the star map predicted with the NOMINAL camera (focal_mm / pixel_um,
//      principal point at the centre) at the REPORTED pointing (mount az/el/roll with site and
//      time, or ra/dec/roll), the field widened by the pointing tolerance plus the focal
//      tolerance; quadrilaterals, SVD rotation, verification (identify/); the first camera is
//      cam_from_world = R^T * nominal_cam_from_world (R = ref_cam_from_obs_cam),
//      fx = parity * scale * fx_nominal, fy = scale * fy_nominal. Blind: a pattern index, no
//      hints at all (SolveMode::kBlind).
//   4. re-match every detection against the catalogue predicted through that camera (gated,
//      mutual nearest neighbours), calibrate (calibrate/: Ceres, robust, covariance), and
//      re-match and re-calibrate once more with the refined camera, so faint stars near the
//      edge that the first camera missed are picked up;
//   5. the attitude in every frame the world allows (cam_from_icrs always; cam_from_enu and
//      az/el when the site and time are known).
// Frames and units: docs/conventions.md. Angles inside are radians.
//
// Failure: a hint the chosen source needs and does not have (an az/el pointing without site
// and time, no focal length or pixel size for a hinted solve) is an InputError naming the hint
// and where it was looked for. "Not solved" (no stars, no verified hypothesis) is a value:
// solved = false and summary.reason says why.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "skyreg/calibrate/calibrate.h"
#include "skyreg/calibrate/wcs.h"
#include "skyreg/camera/intrinsics.h"
#include "skyreg/camera/plane_correction.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/detect/detect.h"
#include "skyreg/identify/identify.h"
#include "skyreg/image/image.h"
#include "skyreg/predict/predicted_map.h"
#include "skyreg/sky/observed.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/stages.h"

namespace skyreg {

// How the first camera is found (stage 3).
enum class SolveMode {
  kAuto,    // hinted when the hints give a pointing, a focal length and a pixel size, else blind
  kHinted,  // the paper's: reported pointing and nominal camera (missing hints are an error)
  kBlind,   // no hints used for identification: a pattern index over the whole sky
};

struct SolveOptions {
  // Stage 3's source (kAuto chooses from the hints).
  SolveMode mode = SolveMode::kAuto;
  // Blind: the field of view searched, degrees across the image's larger side (0 = the
  // pattern index's whole range).
  double fov_min_deg = 0;
  double fov_max_deg = 0;
  // Detection (threshold, PSF, ...). Its num_threads is the frame's thread budget: the
  // detection's threads and the fit's independent candidates (calibrate/camera_fit.h
  // CameraFitOptions::threads; the result does not depend on it).
  DetectionOptions detection;
  // How far the true boresight may be from the reported one, degrees.
  double pointing_tolerance_deg = 1.0;
  // |f_true / f_nominal - 1| allowed.
  double focal_tolerance = 0.10;
  // Image parity: 0 = solve it, +1 / -1 = only that parity.
  int parity = 0;
  // Faintest catalogue magnitude in the predicted map (infinity: the whole catalogue, or the
  // automatic limit below).
  double reference_mag_max = std::numeric_limits<double>::infinity();
  // Automatic limit (issue 11 section 4; used while reference_mag_max is infinite): the
  // reference keeps the brightest catalogue stars inside the image up to this many times the
  // usable detections (0 = off), so a catalogue much deeper than the image does not dilute
  // the verification with stars the image cannot show. The factor leaves room for detections
  // that are not catalogue stars and catalogue stars lost to blends, clouds or the edge.
  double reference_density_factor = 2.0;
  // Brightest detections passed to identification (0 = all).
  int max_observed_stars = 400;
  // Detections with these flags are not used for identification (hot pixels and extended
  // objects are already removed by detection unless it keeps them).
  uint32_t exclude_flags = kDetectTooSharp | kDetectExtended;
  // Identification options; pointing_tolerance_rad, focal_tolerance and parity are set from
  // the fields above.
  IdentifyOptions identify;
  // Refine the camera after identification (step 5). false: the identification's camera.
  bool calibrate = true;
  CalibrateOptions calibration;
  // Gate of the re-match after identification: max(this, 5 x identification rms), pixels.
  double rematch_gate_px = 3.0;
  // Gate of the re-match after calibration: max(this, 5 x calibration rms per axis), pixels.
  double refined_gate_px = 1.5;

  void Check() const;
};

// One identified star: a detection matched to a catalogue star.
struct SolvedStar {
  int detection_index = -1;      // into SolveResult::detection.stars
  uint32_t catalog_index = 0;    // into Catalog::stars()
  std::string id;                // catalogue id
  std::string name;              // proper/Bayer name, may be empty
  double mag = 0;
  Eigen::Vector2d measured_uv_px = Eigen::Vector2d::Zero();   // detected centroid
  Eigen::Vector2d predicted_uv_px = Eigen::Vector2d::Zero();  // through the solved camera
  double residual_px = 0;        // |measured - predicted|
  uint32_t detection_flags = 0;
  bool outlier = false;          // matched, but rejected by the calibration
  std::string outlier_reason;
};

struct SolveTimings {
  double detect_ms = 0;
  double predict_ms = 0;
  double identify_ms = 0;
  double calibrate_ms = 0;
  double total_ms = 0;
};

struct SolveSummary {
  bool solved = false;
  std::string reason;  // "solved", or why not
  int detected = 0;    // stars detected
  int used = 0;        // detections passed to identification
  int reference = 0;   // catalogue stars in the (widened) predicted map
  int reference_in_image = 0;
  int identified = 0;  // detections matched to a catalogue star
  double rms_residual_px = 0;
  // "solved: 143 of 160 stars identified, rms 0.21 px, 12.3 ms".
  std::string BriefReport() const;
};

// The refraction a horizontal solve used. Given weather is used as given. With a site and time
// but no weather, the solve assumes the standard atmosphere at the site's height
// (sky/observed.h StandardAtmosphere) and, once calibrated, fits the refraction scale s
// (calibrate/camera_fit.h FitRefractionScale) with the prior N(1, kStandardAtmosphereSigma^2):
// where the field measures refraction (wide fields, low elevations) the stars decide, elsewhere
// the standard atmosphere stands with its few per cent, and the camera's covariance carries
// the scale's uncertainty either way. hints.weather is then the weather used: the assumed one
// with its pressure times s.
struct RefractionEstimate {
  std::string weather_source;  // the hint's source ("FITS PRESSURE", "--pressure-hpa", ...)
  bool assumed = false;        // nobody gave a weather: the standard atmosphere was assumed
  Weather assumed_weather;     // that atmosphere (valid when assumed)
  bool scale_fitted = false;   // the stars' refraction scale was measured
  double scale = 1;            // the refraction used / the assumed weather's
  double scale_sigma = 0;      // its 1-sigma (the prior's when the stars say nothing)
  // What the stars alone say (stars_sigma infinite when they do not measure it).
  double stars_scale = 1;
  double stars_sigma = std::numeric_limits<double>::infinity();
  std::string message;         // why the scale was not fitted, when it was not
};

// `hints` with the weather to use: as given when a weather hint was given (weather_source not
// empty), else, with a site and a time, StandardAtmosphere(site height) (*estimate says so).
SolveHints WithAssumedWeather(const SolveHints& hints, RefractionEstimate* estimate);

// The epoch of a sky-frame solve without a time (issue 21 section 1): the catalogue's places
// are at its own epoch (J2000.0), the sky at the frame's, and proper motions of 10-50 mas/yr
// over 17 years are 0.03 px on a 10"/px frame. The solve fits the epoch offset from the
// identified stars' proper motions (refine.cc FitCatalogueEpoch: one linear parameter, three
// held fits, prior N(catalogue epoch, kEpochPriorSigmaYears^2)) and uses it when the stars
// measure it to kEpochMeasuredYears: the WCS maps to the astrometric places at the epoch found.
struct EpochEstimate {
  bool fitted = false;             // the stars' proper motions measured the epoch
  double catalogue_jyear = 2000;   // the catalogue's epoch
  double jyear = 2000;             // the epoch used (Julian years)
  double sigma_years = 0;          // its 1-sigma (the prior's when the stars say little)
  double stars_sigma_years = std::numeric_limits<double>::infinity();  // the stars' alone
  std::string message;             // why it was not fitted, when it was not
};
inline constexpr double kEpochPriorSigmaYears = 30.0;
// The stars' own sigma of the epoch below which the fitted epoch is used.
inline constexpr double kEpochMeasuredYears = 10.0;

struct SolveResult {
  bool solved = false;
  SolveHints hints;                       // as used (after merging)
  std::string method;                     // the candidate source: "hinted-quads", "blind-index"
  std::string world_frame;                // "enu" (site and time known) or "icrs"
  bool has_nominal = false;               // the hints gave a nominal camera and pointing
  Intrinsics nominal_intrinsics;          // from the hints (when has_nominal)
  Eigen::Quaterniond nominal_cam_from_world = Eigen::Quaterniond::Identity();
  DetectionResult detection;
  PredictedMap reference;                 // the source's reference map
  IdentifyResult identification;
  // The solution (valid when solved): the camera's intrinsics and attitude.
  Intrinsics intrinsics;
  Eigen::Quaterniond cam_from_world = Eigen::Quaterniond::Identity();  // in world_frame
  Eigen::Quaterniond cam_from_icrs = Eigen::Quaterniond::Identity();
  // ICRS world only: the differential refraction and aberration the model left out, as a map
  // of the camera's tangent plane (camera/plane_correction.h; identity in a horizontal world).
  // FitSolutionWcs uses it.
  PlaneCorrection plane_correction;
  RefractionEstimate refraction;  // horizontal world: the refraction used and its scale
  EpochEstimate epoch;            // ICRS world without a time: the epoch the stars gave
  // cam_from_enu, boresight az/el are valid only in a horizontal world (has_horizontal).
  bool has_horizontal = false;
  Eigen::Quaterniond cam_from_enu = Eigen::Quaterniond::Identity();
  double boresight_ra_rad = 0, boresight_dec_rad = 0;  // astrometric ICRS
  double boresight_az_rad = 0, boresight_el_rad = 0;   // observed
  std::vector<SolvedStar> stars;          // identified stars
  // The calibration (valid when calibrated): sigmas, covariance, outliers.
  bool calibrated = false;
  CalibrationResult calibration;
  // The solution's own 1-sigma pixel error at the image centre and the four corners, from the
  // calibration covariance (calibrate/wcs.h PredictedPixelSigmas; empty without a covariance).
  std::vector<PixelSigma> predicted_error;
  SolveTimings timings;
  SolveSummary summary;
  // What the user should know about the inputs (ERFA's "dubious year" for dates before 1960 or
  // beyond the leap-second table, with the approximation used).
  std::vector<std::string> warnings;
};

// Checks that the hints are complete enough for a hinted solve (a pointing usable without or
// with a site and time, a focal length, a pixel size); throws InputError naming the first
// missing hint (and the FITS keywords it was looked for in).
void RequireCompleteHints(const SolveHints& hints);

// The nominal camera attitude in the world from the hints: a mount pointing (horizontal world
// only), or an equatorial pointing (through the frame's rotation near the pointing in a
// horizontal world).
Eigen::Quaterniond NominalCamFromWorld(const SolveHints& hints, const SkyFrame& world);
// The same in the horizontal frame (kept for callers that have an ObservedFrame).
Eigen::Quaterniond NominalCamFromEnu(const SolveHints& hints, const ObservedFrame& frame);

// Whether `options.mode` and the hints make a hinted solve (true) or a blind one (false),
// throwing what DefaultCandidateSource throws (missing hints in kHinted, an az/el pointing
// without site or time in kAuto) without building a source: for a caller that refuses bad
// hints before reading the image but opens the pattern index later (SolveFile).
bool HintedSolveFor(const SolveHints& hints, const SolveOptions& options);

// The candidate source `options.mode` and the hints call for: HintedQuadSource when the hints
// allow it (kAuto) or are demanded (kHinted: missing hints are an InputError), else the blind
// source on the catalogue's default pattern index (built and cached on first use). An az/el
// pointing without site or time is an InputError in kAuto, not a silent blind solve.
std::unique_ptr<CandidateSource> DefaultCandidateSource(const SolveHints& hints,
                                                        const SolveOptions& options,
                                                        const Catalog& catalog);

// Solves one image (detection included).
// `source`: stage 3's algorithm (nullptr = DefaultCandidateSource).
SolveResult SolveImage(const Image& image,
                       const SolveHints& hints,
                       const Catalog& catalog,
                       const SolveOptions& options = {},
                       CandidateSource* source = nullptr);

// Solves from an already detected star list (the image size is needed for the field).
// `source`: stage 3's algorithm (nullptr = DefaultCandidateSource).
SolveResult SolveDetections(const DetectionResult& detection,
                            int width,
                            int height,
                            const SolveHints& hints,
                            const Catalog& catalog,
                            const SolveOptions& options = {},
                            CandidateSource* source = nullptr);

}  // namespace skyreg
