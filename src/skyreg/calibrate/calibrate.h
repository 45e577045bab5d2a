// skyreg/calibrate/calibrate.h: camera calibration from identified stars (paper step 7).
//
// MODULE CONTRACT (calibrate/)
// What: given stars whose pixel centroids are matched to catalogue stars, refine the camera
//   attitude cam_from_enu and the intrinsics (focal length, principal point, Brown-Conrady
//   distortion) by robust Levenberg-Marquardt (Ceres), reject outliers (blended doubles, the
//   paper's Fig. 5; misidentifications), and report every solved number with an honest 1-sigma
//   uncertainty from the covariance of the fit. wcs.h turns the result into a FITS TAN-SIP WCS.
// Model (paper eq. 8-11 and 14, with distortion): for star i with observed unit direction d_i
//   in ENU (from the FULL sky model, ObservedFrame::ObservedDirInEnu: aberration, refraction...
//   are therefore modelled, not soaked up by distortion),
//     uv_i = ImgFromCam(K, cam_from_enu * d_i)          (camera/intrinsics.h)
//   and the cost is sum_i rho(|(uv_i - uv_obs_i) / sigma_i|^2) (+ an optional principal-point
//   prior). Frames, units and signs: docs/CONVENTIONS.md. Pixels are 0-based.
// World frame: the directions may be in any frame the caller gives. ENU (the default) with an
//   ObservedFrame gives cam_from_icrs and equatorial angles through the frame; a sky-frame
//   solve sets directions_in_icrs with frame == nullptr: the fit is identical, cam_from_enu
//   holds cam_from_icrs, the result's cam_from_icrs equals it, RA/Dec/roll are derived from it
//   and no az/el are reported. ENU directions without a frame give no cam_from_icrs.
// Implementation: calibrate/reprojection_problem.h, the least-squares core shared with the rig
//   fit of register/ (build -> reject -> final solve -> covariance).
// Parameters:
//   - attitude: a unit quaternion (Eigen storage x, y, z, w) on ceres::EigenQuaternionManifold.
//     Its uncertainty is given as a small rotation vector rot = (rot_x, rot_y, rot_z) in the
//     CAMERA frame, q_true = exp(rot) * q_estimate: rot_x, rot_y tilt the boresight (rot_y moves
//     the stars along u, rot_x along v), rot_z is the roll about the boresight.
//   - intrinsics: one 9-value Ceres block in IntrinsicsLayout order, each value divided by a
//     fixed scale (focal length and principal point in units of the initial |fx|, k_n times
//     r_max^2n, p_n times r_max, r_max the normalised half-diagonal) so the Jacobian columns
//     are of similar size for the solver and ceres::Covariance. Parameters not solved are
//     held by a ceres::SubsetManifold. A single focal length ("f") ties fy = fx * fy0 / fx0
//     inside the cost functor, so the aspect ratio and the parity (sign of fx) stay as given.
//   - Parity is NOT searched here: the sign of the initial fx is kept (identification decides
//     it).
// Parameter choice: CalibrateOptions::params, or "auto" (AutoParamSet, rule documented there).
//   Then a redundancy rule: while 2 n_used < min_redundancy * n_parameters the weakest free
//   parameter is fixed (order k3, p1/p2, k2, fx/fy -> single f, k1, principal point, f), and
//   when ceres::Covariance finds the problem rank-deficient the weakest is fixed too and the
//   solve repeated; each fixed parameter is listed in the summary with the reason.
// Principal point: in a narrow field it is nearly degenerate with the attitude (shifting cx by
//   du is almost a rotation by du / f; they differ only by terms of order (field radius)^2). So
//   whenever it is solved, a Gaussian prior centred at the initial (cx, cy) with sigma
//   principal_point_prior_fraction * image diagonal is added (0 switches it off); the summary
//   says so. The reported sigma of cx, cy is then mostly the prior's, which is the honest answer.
// Robustness: round 0 is plain least squares from the initial guess; then up to
//   max_rejection_rounds rounds with the robust loss (scale loss_scale_sigma * s, s the robust
//   unit-weight scale of the residuals, median(|r_i| / sigma_i) / sqrt(2 ln 2) for 2-D Gaussian
//   residuals), after each of which every star (rejected ones too, so they can come back) is
//   tested against outlier_threshold_sigma * s; stops when the set does not change. The final
//   solve is plain least squares over the inliers, so the covariance is the ordinary one.
//   With more than max_rejection_stars stars the rounds run on that many spread evenly over
//   the image (a grid, stars taken from every cell in turn); the other stars are then tested
//   against the same rule with the model and scale of those rounds, and the final solve and
//   the covariance use every inlier (a wide field's thousands of stars cost the rounds
//   nothing more, and the result is the full-data fit started at the sample's solution).
// Covariance: ceres::Covariance (DENSE_SVD) of the attitude and free intrinsics, scaled by the
//   a-posteriori unit-weight variance chi2 / dof when the stars carry no sigma_px (or always /
//   never, CovarianceScaling). Derived numbers (focal_mm, pixel scale, mount and equatorial
//   angles) get their sigma by first-order propagation (analytic or central differences).
// Failure: bad input (non-unit directions, mixed given/unknown sigmas, bad options) throws
//   InputError. Too few stars, a failed solve or a rank-deficient covariance are reported in
//   CalibrationSummary (success = false / covariance_ok = false, with a message), not thrown.
// Thread safety: Calibrate is a pure function of its arguments.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <string>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/camera/intrinsics_params.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/sky/observed.h"
#include "skyreg/util/estimate.h"

namespace skyreg {

// One identified star.
struct CalibrationStar {
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();  // measured centroid, 0-based pixels
  // 1-sigma centroid error per axis, pixels; 0 = unknown. Either every star has one or none.
  double sigma_px = 0;
  // Unit observed direction of the catalogue star in ENU, from the full sky model
  // (ObservedFrame::ObservedDirInEnu).
  Eigen::Vector3d dir_in_enu = Eigen::Vector3d::UnitZ();
  int observed_index = -1;  // caller's index of the detection (passed through)
  int catalog_index = -1;   // caller's index of the catalogue star (passed through)
  std::string label;        // name or catalogue id, for reports (may be empty)
};

struct CalibrationProblem {
  std::vector<CalibrationStar> stars;
  Eigen::Quaterniond cam_from_enu = Eigen::Quaterniond::Identity();  // initial attitude
  Intrinsics intrinsics;  // initial intrinsics (nominal, or from identification)
  // Optional: the frame the directions came from; gives cam_from_icrs and equatorial angles.
  const ObservedFrame* frame = nullptr;
  // The directions are astrometric ICRS, not ENU (a sky-frame solve, predict/sky_frame.h):
  // `cam_from_enu` then holds cam_from_icrs throughout (the field names stay for the common
  // case), the result's cam_from_icrs is that attitude, and no az/el estimates are made.
  // `frame` must be nullptr then.
  bool directions_in_icrs = false;
  // Optional: pixel pitch, micrometres; gives focal_mm (0 = unknown).
  double pixel_um = 0;
};

enum class RobustLoss { kTrivial, kHuber, kCauchy };

enum class CovarianceScaling {
  kAuto,    // scale by chi2 / dof only when the stars carry no sigma_px
  kNever,   // trust the given sigmas
  kAlways,  // always scale by chi2 / dof
};

struct CalibrateOptions {
  // Choose the solved parameters with AutoParamSet (true), or solve `params` (false).
  bool auto_params = true;
  // The parameter set when auto_params is false (e.g. IntrinsicsParamSet::Parse("f,pp,k1")).
  IntrinsicsParamSet params;
  // Sigma of the principal-point prior as a fraction of the image diagonal (lens centring
  // tolerances keep it within ~1 %); 0 = no prior. Applies whenever cx, cy are solved.
  double principal_point_prior_fraction = 0.01;
  // Robust loss of the rejection rounds, and its scale in units of the residual sigma.
  RobustLoss loss = RobustLoss::kHuber;
  double loss_scale_sigma = 3.0;
  // A star is an outlier when |residual| / sigma exceeds this many unit-weight sigmas...
  double outlier_threshold_sigma = 5.0;
  // ...and |residual| exceeds this many pixels (keeps noise-free data from being thinned).
  double min_outlier_residual_px = 0.05;
  // Rejection rounds after the initial least-squares solve (0 = no outlier rejection).
  int max_rejection_rounds = 6;
  // Stars the rejection rounds use at most (spread over the image; the rest are classified
  // afterwards and the final solve uses all inliers). 0 = always all stars.
  int max_rejection_stars = 600;
  // Levenberg-Marquardt iterations per Ceres solve.
  int max_iterations = 100;
  // Fix parameters while 2 * n_used < min_redundancy * n_parameters (attitude counts 3).
  double min_redundancy = 2.0;
  // Assumed centroid sigma when the stars carry none (only sets the loss/cost units; the
  // covariance is then scaled by chi2 / dof).
  double default_sigma_px = 1.0;
  CovarianceScaling covariance_scaling = CovarianceScaling::kAuto;
  bool compute_covariance = true;
  int num_threads = 1;  // Ceres threads

  // Throws InputError naming the field when a value is out of range.
  void Check() const;
};

// The parameter set "auto" picks, and why. Rule (theta = initial half-diagonal field,
// n = number of stars):
//   narrow  theta <  5 deg: f, pp, k1
//   medium  theta < 20 deg: f, pp, k1, k2, and p1, p2 when n >= 60
//   wide    theta >= 20 deg: f, pp, k1, k2, p1, p2 and k3 when n >= 100
// then by star count: pp needs n >= 15, k1 n >= 10, k2 n >= 30, p1/p2 n >= 60 (dropped
// otherwise). fx/fy are never freed separately by auto (square pixels are the rule). A fisheye
// projection never gets p1, p2 (its model has none; its k1..k3 are theta's terms).
IntrinsicsParamSet AutoParamSet(const Intrinsics& intrinsics,
                                int n_stars,
                                std::string* explanation = nullptr);

// Every reported number with its sigma.
struct CalibrationUncertainty {
  Estimate fx_px, fy_px, cx_px, cy_px;  // intrinsics, pixels
  Estimate k1, k2, k3, p1, p2;          // distortion (dimensionless)
  Estimate focal_mm;                    // |fx| * pixel_um / 1000 (NaN value if pixel_um = 0)
  Estimate focal_y_mm;                  // fy * pixel_um / 1000
  Estimate pixel_scale_u_arcsec;        // atan(1 / |fx|): angular pixel size along u
  Estimate pixel_scale_v_arcsec;        // atan(1 / fy): along v
  // Attitude: sigma of the camera-frame rotation vector (see the header comment), arcsec.
  double rot_x_sigma_arcsec = std::numeric_limits<double>::quiet_NaN();
  double rot_y_sigma_arcsec = std::numeric_limits<double>::quiet_NaN();
  double roll_sigma_arcsec = std::numeric_limits<double>::quiet_NaN();  // = rot_z
  // Boresight direction: sqrt(sigma_rot_x^2 + sigma_rot_y^2), arcsec.
  double boresight_sigma_arcsec = std::numeric_limits<double>::quiet_NaN();
  // Mount angles of cam_from_enu (camera/pointing.h), radians (value and sigma).
  Estimate az_rad, el_rad, mount_roll_rad;
  // Equatorial angles of cam_from_icrs, radians (when the problem had a frame).
  Estimate ra_rad, dec_rad, equatorial_roll_rad;
};

struct CalibrationStarResidual {
  int star_index = -1;  // index into CalibrationProblem::stars
  Eigen::Vector2d predicted_uv_px = Eigen::Vector2d::Zero();  // through the final model
  Eigen::Vector2d residual_px = Eigen::Vector2d::Zero();      // observed - predicted
  double normalized = 0;  // |residual| / sigma in unit-weight sigmas (s of the final fit)
  bool used = false;      // in the final fit (false: outlier)
};

struct CalibrationOutlier {
  int star_index = -1;
  double residual_px = 0;  // |observed - predicted| through the final model
  std::string
      reason;  // e.g. "residual 6.02 px = 60.2 sigma > 5 sigma (blend or misidentification)"
};

struct FixedParameter {
  std::string name;    // "k3", "p1,p2", "cx,cy", ...
  std::string reason;  // why it was not solved
};

struct CalibrationSummary {
  bool success = false;          // a solution with used stars was found
  std::string message;           // why not, or notes
  std::string termination;       // Ceres termination type of the final solve ("CONVERGENCE")
  int iterations = 0;            // LM iterations, all solves
  int solves = 0;                // Ceres solves run
  double initial_cost = 0;       // Ceres cost (0.5 sum r^2, sigma units) at the initial guess
  double final_cost = 0;         // at the solution (inliers)
  double rms_residual_px = 0;    // RMS over used stars of |residual| / sqrt(2) (per axis)
  double max_residual_px = 0;    // largest |residual| of a used star
  double unit_weight_sigma = 0;  // sqrt(chi2 / dof) of the final fit
  int n_stars = 0;
  int n_used = 0;
  int n_outliers = 0;
  int rejection_rounds = 0;
  int rejection_sample = 0;      // stars the rejection rounds ran on (= n_stars unless sampled)
  int dof = 0;                   // 2 n_used (+ 2 prior) - n_parameters
  std::string param_choice;      // how the parameter set was chosen
  IntrinsicsParamSet requested;  // the set asked for (or auto's)
  IntrinsicsParamSet solved;     // the set actually solved
  std::vector<FixedParameter> fixed;
  bool principal_point_prior = false;
  double principal_point_prior_sigma_px = 0;
  bool covariance_ok = false;
  bool covariance_scaled = false;  // multiplied by chi2 / dof
  std::string covariance_message;

  // One paragraph: "CONVERGENCE after 7 iterations: 148/150 stars, 2 outliers, RMS 0.098 px,
  // solved f,pp,k1 (pp with prior sigma 59 px); fixed: ...".
  std::string BriefReport() const;
};

struct CalibrationResult {
  CalibrationSummary summary;
  Intrinsics intrinsics;                                             // refined
  Eigen::Quaterniond cam_from_enu = Eigen::Quaterniond::Identity();  // refined
  // cam_from_enu * enu_from_icrs, the latter from ObservedFrame::EnuFromIcrsRotationNear at the
  // boresight over the half-diagonal field (only when the problem had a frame).
  bool has_cam_from_icrs = false;
  Eigen::Quaterniond cam_from_icrs = Eigen::Quaterniond::Identity();
  CalibrationUncertainty uncertainty;
  // Covariance of the solved parameters, named by covariance_names: "rot_x_rad", "rot_y_rad",
  // "rot_z_rad" (camera-frame rotation vector), then the free intrinsics "fx_px" (also for a
  // single f), "fy_px", "cx_px", "cy_px", "k1", "k2", "k3", "p1", "p2" in that order.
  std::vector<std::string> covariance_names;
  Eigen::MatrixXd covariance;
  std::vector<CalibrationStarResidual> residuals;  // one per input star, in input order
  std::vector<CalibrationOutlier> outliers;
};

// Solves the problem. See the header comment for the model, rules and failure behaviour.
CalibrationResult Calibrate(const CalibrationProblem& problem,
                            const CalibrateOptions& options = {});

// Why a fitted distortion cannot be a lens's (empty when it can): over the whole image (a
// 17 x 17 grid of pixels, edges and corners included) the model must be invertible (every
// pixel has a ray), monotonic (the radial profile r (1 + k1 r^2 + k2 r^4 + k3 r^6) increasing
// from the centre out to the farthest corner, and a positive Jacobian determinant at every grid
// point) and move no pixel by more than kMaxDistortionShiftFraction of the image's half
// diagonal from where the pinhole puts it. A fit on too few or badly placed stars (k2 = -77
// from a frame with 30 % blank pixels) fails this, and the solve says "not solved" with this
// reason instead of reporting it. Half the half diagonal: a 3.5 mm meteor lens on a 1920 x 1080
// sensor (k1 -0.2, k2 0.02) moves its corners by 34 % (374 px), and a lens that moves them by
// more than half is a fisheye, which the fisheye projections hold with small terms.
// A fisheye: every grid pixel of the usable frame (inside the image circle) has a ray in the
// valid region (r(theta) increasing out to it) and the theta terms move no pixel by more than
// kMaxFisheyeTermShiftFraction of the half diagonal relative to the bare projection.
inline constexpr double kMaxDistortionShiftFraction = 0.5;
inline constexpr double kMaxFisheyeTermShiftFraction = 0.25;
// With within_radius_px, only the pixels within that distance of the principal point are
// judged: a fit whose stars reach only so far (the growth from the centre, solve/refine.cc)
// is a lens there, whatever its polynomial does beyond.
std::string ImplausibleDistortion(const Intrinsics& intrinsics,
                                  double within_radius_px = std::numeric_limits<double>::infinity());

}  // namespace skyreg
