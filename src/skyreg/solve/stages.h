// skyreg/solve/stages.h: the named stages of one solve, each behind a small interface.
//
// SolveDetections (solve.h) runs, in order:
//   1. observed field   SelectObservedField: the detections usable for identification,
//                       brightest first (hot pixels and extended objects excluded).
//   2. world            ChooseWorld: the frame the attitude is solved in (predict/sky_frame.h):
//                       horizontal ENU when the hints give a site and a time, else astrometric
//                       ICRS.
//   3. candidate source CandidateSource::FindFirstSolution: proposes camera hypotheses and
//                       verifies them against chance; returns the first verified camera
//                       (attitude in the world + pinhole intrinsics), or "not identified" with
//                       the reason. HintedQuadSource is the paper's: the reference map predicted
//                       with the nominal camera at the reported pointing, quadrilaterals, SVD,
//                       chance test (identify/). A blind source (pattern index, no hints) plugs
//                       in behind the same interface: nothing else changes.
//   4. refinement       RefineSolution: re-match every detection against the catalogue
//                       predicted through the current camera (gated mutual nearest neighbours),
//                       calibrate (calibrate/: Ceres, robust, covariance), and repeat with the
//                       refined camera until the matches stop changing (two rounds at most).
//   5. attitude         FinishAttitude: boresight, cam_from_icrs, and, in a horizontal world,
//                       cam_from_enu and az/el.
// Each stage takes what the previous ones produced and nothing else, so each can be tested and
// replaced alone. Frames and units: docs/conventions.md; radians inside.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/detect/detect.h"
#include "skyreg/identify/identify.h"
#include "skyreg/predict/predicted_map.h"
#include "skyreg/predict/sky_frame.h"
#include "skyreg/solve/hints.h"

namespace skyreg {

struct SolveOptions;
struct SolveResult;

// Stage 1's product: the detections identification may use.
struct ObservedField {
  const DetectionResult* detection = nullptr;
  int width = 0;   // image size, pixels
  int height = 0;
  std::vector<ObservedStar> observed;      // brightest first (detection order)
  std::vector<int> observed_to_detection;  // observed[i] is detection->stars[this[i]]
  std::vector<char> usable;                // per detection: not excluded by its flags
};

ObservedField SelectObservedField(const DetectionResult& detection,
                                  int width,
                                  int height,
                                  const SolveOptions& options);

// A circular fisheye's disc (detect/image_circle.h, found by the detection) is the camera's
// usable frame: sets intrinsics->image_circle_px to the largest disc about its principal point
// inside the found circle. Every camera the solve builds for the field takes it (the candidate
// sources' nominal and first cameras, so their reference maps stop at the rim, and the refined
// camera, whose principal point the fit has moved). No-op when the detection found none.
void ApplyImageCircle(const ObservedField& field, Intrinsics* intrinsics);

// The automatic reference magnitude limit (SolveOptions::reference_density_factor): the
// magnitude of the ReferenceKeep-th brightest star of `map` inside the image, so the reference
// star density is that multiple of the detected one; infinity when the map holds fewer stars
// than that (the catalogue is the limit) or the factor is 0. Stars of equal magnitude at the
// cut are all kept.
double ReferenceMagLimit(const PredictedMap& map, int n_detected, double factor);
// How many of the brightest catalogue stars in the image ReferenceMagLimit keeps: factor x
// n_detected, and at least kMinReferenceStars (factor > 0). A frame of few detections is not
// its field's brightest few catalogue stars (vignetting, colour, a sensor's own response): a
// simulated star-tracker frame's 7 stars, once its two edge hot pixels were rejected, were not
// among the 14 brightest of the 35 in its image, and no reference quad matched.
inline constexpr size_t kMinReferenceStars = 30;
size_t ReferenceKeep(int n_detected, double factor);

// `map` without the stars fainter than mag_max (summary counts updated).
void LimitPredictedMap(double mag_max, PredictedMap* map);

// ReferenceMagLimit of the map `predict` gives of the whole catalogue (`predict(mag_max)`: the
// map down to mag_max, infinity for the whole), without predicting all of it: the map down to a
// trial limit holds every star of the whole map as bright as that (the same stars, each
// projected the same way), and ReferenceMagLimit takes the keep-th brightest in the image, so
// once that map has more than keep in the image its limit is the whole map's. Trial limits from
// 4 mag by 1 mag up to `faintest_mag` (the catalogue's; the whole map from there). The
// all-sky frame: 62,044 stars predicted in 56 ms for a limit of 6.29 mag; the trial maps to 4,
// 5, 6 and 7 mag instead. `map`, when given, receives the map at the limit: the whole map's
// stars down to it, in its order (summary.candidates counts the trial's cone).
double WholeCatalogueMagLimit(double faintest_mag, const std::function<PredictedMap(double mag_max)>& predict,
                              int n_detected, double factor, PredictedMap* map = nullptr);

// Stage 2: horizontal when the hints have a site and a time, else ICRS at the hinted epoch.
SkyFrame ChooseWorld(const SolveHints& hints);

// An attitude found in ICRS (a pointing hint's, a blind identification's) as the attitude in
// `world`: itself in the ICRS world (radius_rad unused); in a horizontal world carried to ENU by
// the frame's best rigid ENU <- ICRS rotation over the cone of radius_rad about (ra, dec)
// (ObservedFrame::EnuFromIcrsRotationNear: aberration and refraction bend the map, so no one
// rotation holds everywhere). Both candidate sources' first attitude goes through it.
Eigen::Quaterniond CamFromWorldFromIcrs(const SkyFrame& world,
                                        const Eigen::Quaterniond& cam_from_icrs,
                                        double ra_rad,
                                        double dec_rad,
                                        double radius_rad);

// Stage 3's product: the first verified camera.
struct FirstSolution {
  bool identified = false;
  std::string reason;  // "identified", or why not
  // The camera (valid when identified): attitude in the world, pinhole intrinsics with the
  // principal point where the source assumed it (fx < 0 for a mirrored image).
  Eigen::Quaterniond cam_from_world = Eigen::Quaterniond::Identity();
  Intrinsics intrinsics;
  // The source fitted the camera's distortion terms (a whole-frame blind solve's k1), so they
  // and its projection describe the lens; false for a distortion-free pinhole (the hinted
  // identification's, a blind central patch's), whose projection the refinement may choose.
  bool distortion_fitted = false;
  double rms_residual_px = 0;  // of the verified matches
  double log_odds = 0;         // evidence against chance of the accepted hypothesis
  int n_matched = 0;           // observed stars matched by the hypothesis
  // What the source knew beforehand and matched against (for the report; may be empty).
  bool has_nominal = false;
  Intrinsics nominal_intrinsics;
  Eigen::Quaterniond nominal_cam_from_world = Eigen::Quaterniond::Identity();
  PredictedMap reference;          // the reference star map the hypotheses were tested on
  IdentifyResult identification;   // hypothesis search and verification figures
  double predict_ms = 0;           // building the reference
  double identify_ms = 0;          // search and verification
};

// What a candidate source may look at.
struct CandidateInput {
  const ObservedField& field;
  const SolveHints& hints;
  const SkyFrame& world;
  const Catalog& catalog;
  const SolveOptions& options;
};

// Stage 3's interface (LOST-style: one interface per stage, several algorithms behind it).
class CandidateSource {
 public:
  virtual ~CandidateSource() = default;
  // "hinted-quads", "blind-index", ...: the JSON's identification.method.
  virtual std::string_view name() const = 0;
  // Throws InputError when the hints it needs are missing; "not identified" is a value.
  virtual FirstSolution FindFirstSolution(const CandidateInput& input) = 0;
  // What the user should know about the source (e.g. a pattern index that could not be cached
  // on disk); SolveDetections adds it to the result's warnings.
  virtual std::vector<std::string> Warnings() const { return {}; }
};

// The paper's source: needs a pointing (az/el with site and time, or RA/Dec), the nominal focal
// length and the pixel size.
class HintedQuadSource final : public CandidateSource {
 public:
  std::string_view name() const override { return "hinted-quads"; }
  FirstSolution FindFirstSolution(const CandidateInput& input) override;
};

// True when the hints are enough for HintedQuadSource (pointing usable in its world, focal
// length and pixel size).
bool HintsAllowHintedSolve(const SolveHints& hints);

// A lens whose pinhole half diagonal (at its focal length) is wider than this is taken for a
// fisheye when nothing says otherwise: a failed perspective identification is retried as
// equisolid (HintedQuadSource), and a blind first solution from a central patch starts as one
// (BlindIndexSource). An all-sky camera's 1.7 mm lens gives 64 deg, a full-frame 15 mm fisheye
// 55, a 3.5 mm meteor lens, which perspective holds, 42.
inline constexpr double kWideLensHalfDiagonalRad = 45.0 * kDegToRad;

// Stage 4: refines `result` (whose intrinsics / cam_from_world hold the first solution, whose
// distortion the source fitted when first_distortion_fitted: FirstSolution) in place: matches,
// calibration, identified stars, rms; the refined camera takes the image circle about its
// moved principal point (ApplyImageCircle). Needs result->hints. When the weather was assumed
// (result->refraction, solve.h), the refraction scale is fitted last and *world replaced by the
// frame with the weather used (result->hints.weather).
void RefineSolution(const ObservedField& field,
                    bool first_distortion_fitted,
                    SkyFrame* world,
                    const Catalog& catalog,
                    const SolveOptions& options,
                    SolveResult* result);

// Stage 5: the boresight and the attitude in every frame the world allows.
void FinishAttitude(const SkyFrame& world, SolveResult* result);

}  // namespace skyreg
