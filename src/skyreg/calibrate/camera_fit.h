// skyreg/calibrate/camera_fit.h: the whole calibration of one camera from its matched stars, the
// call a solve makes (Calibrate in calibrate.h is one Ceres fit; this is the strategy around it).
//
// CONTRACT
// What: FitCamera runs, on one CalibrationProblem,
//   1. a full Calibrate (robust rounds, outlier rejection, covariance);
//   2. when options.choose_distortion and the parameter set is automatic: the model choice, the
//      distortion terms the stars support by the Bayesian information criterion
//      (ChooseSupportedDistortion below): a term the stars determine only weakly, whose
//      polynomial would grow unchecked beyond the outermost star, is left out;
//   3. in a sky-frame world (problem.directions_in_icrs): the plane correction
//      (camera/plane_correction.h), what differential refraction and aberration do to a field
//      that the sky model of an ICRS solve leaves out, fitted in turns with the camera
//      (UpdatePlaneCorrection below) until it moves no star by more than
//      options.plane_change_px;
//   4. when 2 or 3 changed the model: one last full Calibrate with it, which is what the
//      result reports.
//   The turns of 2 and 3 fit the inliers of the first full calibration, held (one plain solve
//   each, no rejection, no covariance), so the candidates are compared on the same stars and
//   the turns cost one Ceres solve each.
// World: the directions of problem.stars are in the world the problem names (ENU with a site
//   and time, ICRS for a sky-frame solve); the correction acts on them in the camera frame.
// Result: CameraFit.calibration is the reported calibration (its param_choice ends with the
//   model choice's explanation when one was made); plane_correction the correction the
//   calibration's directions were corrected by (start unchanged in an ENU world).
// Failure: as Calibrate (a failed fit is summary.success == false, not thrown).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <string>
#include <vector>

#include "skyreg/calibrate/calibrate.h"
#include "skyreg/camera/intrinsics_params.h"
#include "skyreg/camera/plane_correction.h"

namespace skyreg {

// How the plane correction is fitted (UpdatePlaneCorrection).
struct PlaneFitOptions {
  // Model refraction about a fitted zenith (camera/plane_correction.h) in place of the
  // polynomial's linear stretch: a sky-frame solve has no site, so no zenith, yet refraction is
  // most of what its sky model leaves out.
  bool refraction = true;
  // The refraction constants the fitted scale multiplies (eraRefco's A, B, radians); 0: no
  // refraction model whatever `refraction` says.
  double refraction_a0 = 0, refraction_b0 = 0;
  // The scale's prior sigma about 1 (the site's height and weather unknown: 0.25 spans sea
  // level to 2 km and +-20 K).
  double refraction_scale_prior_sigma = 0.25;
  // The calibration's principal-point prior (calibrate.h), which the refraction step frees the
  // principal point with: its centre and sigma, pixels (sigma 0: none). FitCamera sets them.
  double principal_point_prior_cx = 0, principal_point_prior_cy = 0;
  double principal_point_prior_sigma_px = 0;
  // refraction on, with the ICAO standard atmosphere at sea level's constants (sky/observed.h).
  static PlaneFitOptions StandardAtmosphereAtSeaLevel();
};

struct CameraFitOptions {
  CalibrateOptions calibration;
  PlaneFitOptions plane = PlaneFitOptions::StandardAtmosphereAtSeaLevel();
  // The turns when the plane correction models refraction (its zenith is nonlinear).
  int max_refraction_turns = 10;
  // Test narrower distortion sets by BIC after the first full calibration (only when
  // calibration.auto_params; a given parameter set is kept as given).
  bool choose_distortion = true;
  // Plane-correction turns after the first full calibration (sky-frame worlds only).
  int max_plane_turns = 4;
  // The turns stop when a turn moves no star by more than this, pixels.
  double plane_change_px = 2e-3;
  // A later round of a solve whose earlier model choice narrowed the parameter set (given in
  // calibration.params): that round's fullest fit (CameraFit::fullest), whose estimates and
  // covariance widen the sigmas as in the round that chose (see CameraFit::calibration).
  // Not owned; nullptr: none.
  const CalibrationResult* earlier_fullest = nullptr;
  // A refraction scale fitted with sigma refraction_scale_sigma (> 0) that the problem's
  // directions were made with, and their refraction rates (one per star, FitRefractionScale):
  // the scale's uncertainty is added to the reported covariance (AddRefractionScaleUncertainty,
  // for the finally chosen parameters). Not owned; nullptr: none.
  const std::vector<Eigen::Vector3d>* refraction_rates = nullptr;
  double refraction_scale_sigma = 0;
  // Independent fits run at once: the sky-frame turns with the refraction model and with the
  // polynomial (FitCamera), the candidate projections (projection_choice.h). 1 = one after
  // the other, <= 0 = one per hardware thread (util/threads.h). Each fit is the same
  // computation on any number of threads, so the result does not depend on it.
  int threads = 1;
};

struct CameraFit {
  // The last full calibration: what the caller reports. When the model choice narrowed the
  // parameters, the sigma of every parameter and derived number (calibration.uncertainty)
  // includes the bias the dropped terms may have caused (their correlation with the focal
  // length moves the focal length when a term that is not zero is dropped): the narrow fit's
  // covariance plus A (d d^T - S)_+ A^T, from the fullest tested fit's estimates d of the
  // dropped terms, their covariance S and their cross-covariance with the kept parameters
  // (A = -C_kd S^-1; camera_fit.cc). Measured (2026-12-23): calibrate_honesty_test's 400 paper
  // frames with k1 ~ N(0, 0.5), where the choice drops k1 in 13: z-score RMS of f 1.19 with the
  // narrow sigmas, 1.08 with these (1.00 with the fullest model's, which are too large when the
  // term is truly zero: `skyreg experiment identify --preset paper --frames 100`, no
  // distortion, focal honesty 0.96 narrow, 0.49 fullest, 0.85 these). The covariance matrix,
  // and the pixel-error predictions made from it, stay the chosen model's: within the stars
  // the fit compensates a dropped term, and the bias term in parameter space would lose the
  // correlations that cancel at the corners. covariance_message says when sigmas were widened.
  CalibrationResult calibration;
  PlaneCorrection plane_correction;  // applied to the problem's directions in `calibration`
  bool distortion_tested = false;    // the BIC model choice ran
  bool distortion_narrowed = false;  // ... and chose a narrower set than the solved one
  IntrinsicsParamSet chosen_params;  // that set (valid when distortion_narrowed)
  CalibrationResult fullest;         // the fit it was chosen from (valid when distortion_narrowed)
  std::string model_choice;          // the BIC's explanation (empty when it did not run)
  // In a sky-frame world, the first fit's choice between the refraction model and the
  // polynomial (FitCamera; empty when an earlier round's correction was continued).
  std::string plane_model_choice;
};

// See CONTRACT. `start` is the plane correction to begin from (identity, or an earlier round's).
CameraFit FitCamera(const CalibrationProblem& problem,
                    const PlaneCorrection& start,
                    const CameraFitOptions& options = {});

// The pieces of FitCamera, public so that each is tested on its own.

// `problem` with `correction` applied to the directions `raw_dirs` (one per star, their
// uncorrected world directions) in the camera frame of cam_from_world.
void ApplyPlaneCorrection(const PlaneCorrection& correction,
                          const Eigen::Quaterniond& cam_from_world,
                          const std::vector<Eigen::Vector3d>& raw_dirs,
                          CalibrationProblem* problem);

// One turn of the plane correction: the least-squares update that takes the calibrated model's
// star positions (`fit` of `problem`) to the measured ones, as a new *correction; *change is
// the largest move of a star in plane units (radians; plane_correction.h). `raw_dirs` are the
// stars' uncorrected world directions (one per star of `problem`): the step is linearised on
// them through the whole correction. Unknowns: without refraction, the traceless symmetric
// stretch [[e1, e2], [e2, -e1]] (the isotropic scale is the focal length's, the antisymmetric
// part the roll's); with refraction (options.refraction), in its place the zenith's direction
// (two angles) and the refraction's scale (A and B together), with the priors of
// PlaneFitOptions; the first turn with refraction starts from the camera's axis and the two
// zeniths the polynomial stretch points to, and keeps the best. Either way, with >= 60 stars
// and no tangential terms in the camera (whose p1, p2
// with a tilt span every quadratic field), four second-order terms: the six coefficients less
// the two a camera tilt t = (a, b) gives (t + (a x^2 + b x y, a x y + b y^2), which the attitude
// and principal point fit), i.e. q1 (x^2, -x y), q2 (x y, -y^2), q3 (y^2 in x), q4 (x^2 in y).
// The step is the correction's part of one joint Levenberg-Marquardt solve (Ceres' trust
// region: up to 50 iterations, 8 for each first guess of the zenith) in pixels with the
// calibration's own free parameters (the attitude's three angles and the solved intrinsics;
// exact derivatives: the corrected ray by automatic differentiation, its pixel by
// reprojection_problem.h ProjectWithJacobians) except the principal point, which the calibration holds
// with its prior (left free here, it trades with the quadratic terms through the distortion's
// gradient and the turns diverge). Fitted alone, the correction would take up a part of what
// the camera's terms fit, hand it back at the next calibration, and converge at about 0.5 a
// turn on a 10 deg field (orion_belt: 0.25, 0.08, 0.04, 0.02 ... px, 16 calibrations); jointly
// the second turn moves it by 0.001 px. Returns false (nothing changed) when fewer than 10
// stars are in front of the camera or the step is not determined.
bool UpdatePlaneCorrection(const CalibrationProblem& problem,
                           const std::vector<Eigen::Vector3d>& raw_dirs,
                           const CalibrationResult& fit,
                           const PlaneFitOptions& options,
                           PlaneCorrection* correction,
                           double* change);

// The distortion terms the stars support (issue 11 section 5: a model that runs away where
// there are no stars). Candidates are the calibration's solved set and the nested sets that
// drop, in the calibration's own order of weakness, k3, then p1/p2, then k2, then k1; each is
// fitted to the inliers of `calibration` (dropped terms zero, held) and scored by the Bayesian
// information criterion: BIC = RSS / s^2 + m ln(N), RSS the sum of squared residuals of those
// stars under the candidate, s^2 the fullest fit's per-axis variance (its chi^2 / dof), m the
// number of solved intrinsics and N = 2 x stars. The lowest BIC wins: a term stays when it
// lowers the RSS by more than ln(N) unit variances (about a 2.2-sigma coefficient at N = 140).
// Returns false when the solved set is kept; else *chosen is the better set and *chosen_fit its
// held fit. *explanation lists every candidate's BIC and the verdict (empty when the test could
// not run: no distortion solved, fewer than 10 inliers or no degrees of freedom).
bool ChooseSupportedDistortion(const CalibrationProblem& problem,
                               const CalibrateOptions& options,
                               const CalibrationResult& calibration,
                               IntrinsicsParamSet* chosen,
                               std::string* explanation,
                               CalibrationResult* chosen_fit);

// ---- The refraction scale (a weather nobody measured) ----
// When the solve assumed the weather (sky/observed.h StandardAtmosphere), the refraction the
// directions carry is right only to a few per cent, and on a wide field or at a low elevation
// that is a visible fraction of a pixel (paper sensor, 135 mm lens, 25 deg elevation: the
// whole refraction left out is 1 px at the corners). The scale s multiplies the refraction of
// the assumed weather (s = pressure ratio; ERFA's refraction constants are proportional to
// pressure). The directions move linearly with it, d_i(s) = unit(d_i + (s - 1) r_i), r_i the
// refraction rate of star i (FitRefractionScale's `rates`).
struct RefractionScaleFit {
  bool measured = false;  // the held fits ran; false: scale 1, sigma = the prior's
  double scale = 1;       // the estimate: the stars' measurement combined with the prior
  double sigma = 0;       // its 1-sigma
  // What the stars alone say (data_sigma infinite when they do not measure it at all).
  double data_scale = 1;
  double data_sigma = std::numeric_limits<double>::infinity();
  std::string message;  // why it was not measured, when not
};

// The scale from the held inliers of `calibration` (its solved set kept, the principal-point
// prior as in the calibration): three held fits at s = 1 - h, 1, 1 + h (h = 0.1) give the
// profile chi^2(s), which is a parabola to first order (the model is linear in s); its minimum
// and curvature, in units of the fit's unit-weight variance chi^2 / dof, are the stars'
// measurement (data_scale, data_sigma); with the prior N(1, prior_sigma^2) the estimate is the
// precision-weighted mean, clamped to [0, 2]. Needs >= 10 inliers and dof > 0.
RefractionScaleFit FitRefractionScale(const CalibrationProblem& problem,
                                      const std::vector<Eigen::Vector3d>& rates,
                                      const CalibrationResult& calibration,
                                      const CalibrateOptions& options,
                                      double prior_sigma);

// unit(d_i + (scale - 1) r_i) for every star of `problem` (rates one per star).
void ApplyRefractionScale(double scale, const std::vector<Eigen::Vector3d>& rates,
                          CalibrationProblem* problem);

// The scale's uncertainty carried into `calibration` (a fit of `problem`, whose directions are
// at the estimated scale): covariance + g g^T sigma^2, g = d(parameters)/d(scale) in the order
// of its covariance_names (rotation vector in the camera frame, then the solved intrinsics),
// the central difference of two held fits of its inliers at scale -+ 0.1; then every sigma and
// derived number refreshed. The parameters are then marginal over the scale. Returns false
// (nothing changed) without a covariance or when a held fit fails.
bool AddRefractionScaleUncertainty(const CalibrationProblem& problem,
                                   const std::vector<Eigen::Vector3d>& rates,
                                   double sigma,
                                   const CalibrateOptions& options,
                                   CalibrationResult* calibration);

}  // namespace skyreg
