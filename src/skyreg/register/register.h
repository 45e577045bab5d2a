// skyreg/register/register.h: registering every camera of a rig into one frame (paper step 8).
//
// MODULE CONTRACT (register/)
// What: for a rig (rig/rig.h) with one or several exposures, solve every camera of every
//   exposure from the stars (solve/), seed the others from the first solution, then refine all
//   of them together in ONE joint least-squares problem and report, for every pair of cameras,
//   the relative rotation, the pixel mapping (pixel_map.h) and the inter-camera re-projection
//   error on stars both cameras see (the paper's headline number); stack.h fuses the images.
// Seeding (the paper's "the parameters found for one camera seed the others"): in each
//   exposure the reference camera (RegisterOptions::reference_camera, default the first) is
//   solved with the reported mount pointing and the full pointing tolerance. Its solution
//   gives the refined mount attitude mount_from_enu = cam_from_mount(nominal)^-1 *
//   cam_from_enu(solved); every other camera's predicted star map then uses
//   cam_from_mount(nominal) * mount_from_enu and the much smaller seeded pointing tolerance.
//   If the reference camera fails, the next camera that solves seeds the rest; a seeded solve
//   that fails is retried with the full tolerance.
// Joint problem (Ceres, Levenberg-Marquardt), over the inlier stars of every solved view
//   (camera c in exposure e), with the star's observed direction d in ENU from the full sky
//   model of exposure e:
//     uv = ImgFromCam(K_c, cam_from_mount_c * mount_from_enu_e * d)
//   parameters: one mount_from_enu per exposure, one cam_from_mount per camera, one intrinsics
//   block per camera (the parameter set its own calibration solved; principal point with the
//   same Gaussian prior as calibrate/). Quaternions on ceres::EigenQuaternionManifold. Gauge:
//   the reference camera's cam_from_mount is held at its NOMINAL mounting offset (rig file),
//   so "the mount" is the reference camera's nominal frame and the other offsets are measured
//   relative to it. With RegisterOptions::one_mount_attitude every exposure shares ONE
//   mount_from_enu (a mount that never moved). Outliers (residual > outlier_threshold_sigma unit-weight sigmas) are
//   removed and the problem solved again. Covariance: ceres::Covariance scaled by chi2 / dof,
//   of only the blocks reported (each camera, exposure and analysed pair). Least-squares core
//   shared with calibrate/ (calibrate/reprojection_problem.h); sparse solver and covariance
//   beyond ~100 parameters, so the joint fit grows about linearly with the cameras.
// Pairs: RegisterOptions::pairs (all pairs for small rigs, overlapping fields for large ones).
// Incomplete rigs: a camera may skip an exposure (no image there, rig-file.md); that view is
//   reported as not solved ("no image") and the others register as usual.
// Relative rotation of a pair: cam_i_from_cam_j = cam_i_from_mount * cam_j_from_mount^-1 (the
//   same in every exposure), written as the rotation vector (axis * angle) in arcsec with its
//   1-sigma per component from the joint covariance. In a narrow field the principal point and
//   the tilt part of the rotation are nearly degenerate (calibrate.h), so the x and y sigmas
//   are mostly the principal-point prior's; the pixel mapping is nevertheless well determined.
// Inter-camera re-projection error: stars identified in both views of a pair (same catalogue
//   star): camera j's measured centroid mapped into camera i (MapPixel with the joint
//   solution) minus camera i's measured centroid; RMS per axis and largest |residual|.
//   Cameras without common stars (a mosaic) are still registered through the sky; the pair
//   reports its overlap fraction or the gap angle between the fields.
// Mount pointing error: where the exposure has a mount pointing, the solved mount_from_enu
//   against the reported one: differences in azimuth, elevation and roll (arcsec) and the
//   total rotation angle.
// Frames, units: docs/conventions.md; radians inside, JSON in degrees / arcsec. Schema of
//   registration.json: docs/register.md.
// Failure: bad input (unreadable image, an image whose size differs from the rig camera's
//   width x height) throws InputError naming the camera, file and both sizes. Views that do not
//   solve are reported (solved = false with the solve's reason) and left out; the
//   registration fails (summary.success = false, with a message) when no view solved.
// Thread safety: pure functions; views are solved on up to num_threads threads.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "skyreg/camera/pointing.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/image/image.h"
#include "skyreg/register/pixel_map.h"
#include "skyreg/rig/rig.h"
#include "skyreg/solve/solve.h"
#include "skyreg/util/estimate.h"

namespace skyreg {

struct RegisterOptions {
  // Options of every single-camera solve; pointing_tolerance_deg is used for the reference
  // (seed) camera.
  SolveOptions solve;
  // Pointing tolerance of the seeded cameras, degrees: covers the error of the nominal
  // mounting offsets (the paper-orion rig says 0 where the truth is up to 0.3 deg).
  double seeded_pointing_tolerance_deg = 0.5;
  // Seed the other cameras from the reference camera's solution (false: all independent).
  bool seed = true;
  // Gauge camera of the joint problem and seed of each exposure; empty = the first camera.
  std::string reference_camera;
  // Run the joint problem (false: each view keeps its own calibration).
  bool joint = true;
  // One mount attitude for every exposure: a mount (or a fixed camera) that never moved between
  // them, so the exposures' times alone move the stars (night/night.h, attitude "tied"). The
  // joint fit then has one mount_from_enu, reported for every exposure with the same sigma.
  // false: one mount_from_enu per exposure.
  bool one_mount_attitude = false;
  // Principal-point prior sigma as a fraction of the image diagonal (0 = none), as calibrate.
  double principal_point_prior_fraction = 0.01;
  // Joint-fit outlier rule: |residual| > this many unit-weight sigmas and > min_outlier_px.
  double outlier_threshold_sigma = 5.0;
  double min_outlier_residual_px = 0.05;
  int max_rejection_rounds = 3;
  int max_iterations = 100;  // Levenberg-Marquardt iterations per solve
  // The joint fit uses a dense solver and covariance up to this many parameters and sparse ones
  // beyond (calibrate/reprojection_problem.h); a very large value forces dense (benchmarks).
  int joint_dense_max_parameters = 100;
  // Relative star weights in the joint fit: sigma_k = hypot(detection position sigma,
  // centroid_sigma_floor_px), times flagged_sigma_factor for saturated / blended / edge /
  // fit-failed detections (their formal sigmas are too small); then every sigma is scaled by
  // the fit's robust unit-weight scale. false: unit weights.
  bool weight_by_centroid_sigma = true;
  double centroid_sigma_floor_px = 0.01;
  double flagged_sigma_factor = 3.0;
  // Samples per image side for overlap fractions (pixel_map.h ComputeFieldOverlap).
  int overlap_grid = 32;
  // Sample step of the homography-versus-full-mapping check, pixels.
  int homography_check_step_px = 64;
  // Which camera pairs of an exposure are analysed (relative rotation, mapping, inter-camera
  // error, overlap). kAll: every two cameras, n (n-1) / 2 pairs; kOverlapping: cameras whose
  // fields can overlap (boresight separation below the sum of the half-diagonal fields, own
  // solutions), at most each camera with the reference camera and with its
  // overlap_neighbours nearest overlapping cameras, so the pairs (and the joint fit's
  // cross-covariances, residual plots and JSON) grow linearly with the cameras even when all of
  // them see the same stars; kAuto: kAll up to all_pairs_max_cameras cameras, kOverlapping
  // beyond, so a 500-camera array does not do 125 000 pair analyses nobody asked for.
  enum class PairSelection { kAuto, kAll, kOverlapping };
  PairSelection pairs = PairSelection::kAuto;
  int all_pairs_max_cameras = 8;
  int overlap_neighbours = 4;
  // Threads for the seeded solves (0 = hardware threads).
  int num_threads = 2;

  void Check() const;  // throws InputError naming the field
};

// One camera in one exposure.
struct RegisteredView {
  std::string camera;
  std::string exposure;  // empty for a single-exposure rig
  int camera_index = -1;
  int exposure_index = -1;
  std::string image_path;  // as read (empty when given in memory)
  bool seeded = false;     // solved with the seeded pointing
  double pointing_tolerance_deg = 0;
  SolveResult solve;  // the independent single-camera solution
  bool solved = false;
  // The registered camera (joint solution when it ran, else the solve's own).
  CameraModel model;
  Eigen::Quaterniond cam_from_icrs = Eigen::Quaterniond::Identity();
  int joint_stars = 0;      // stars of this view in the joint fit (inliers)
  double joint_rms_px = 0;  // RMS per axis of their joint residuals
};

// One camera across exposures.
struct RegisteredCamera {
  std::string name;
  bool registered = false;    // in the joint fit
  bool gauge = false;         // its cam_from_mount was held at the nominal offset
  Intrinsics intrinsics;      // joint (or the first solved view's)
  std::string solved_params;  // e.g. "f,pp,k1"
  // Estimates (util/estimate.h): sigma from the joint covariance, 0 for a held parameter;
  // solved for the free ones. NaN until registered.
  Estimate focal_mm, fx_px, fy_px, cx_px, cy_px, k1, k2, k3, p1, p2;
  // The joint covariance of the free intrinsics, scaled by chi2 / dof (the sigmas above are
  // its diagonal): intrinsics_slots names its rows (IntrinsicsParamSet::SlotNames: "f_px",
  // "cx_px", "k1", ...; pixels or dimensionless). Empty until registered; NaN when the
  // covariance failed.
  std::vector<std::string> intrinsics_slots;
  Eigen::MatrixXd intrinsics_covariance;
  Eigen::Quaterniond cam_from_mount = Eigen::Quaterniond::Identity();
  // Covariance of the camera-frame rotation vector of cam_from_mount, rad^2 (zero for gauge).
  Eigen::Matrix3d cam_from_mount_covariance = Eigen::Matrix3d::Zero();
  // Mounting offset (camera/pointing.h MountOffset) in degrees with sigmas in degrees.
  Estimate pan_deg, tilt_deg, roll_deg;
  std::array<double, 3> nominal_offset_deg{0, 0, 0};
};

// One exposure.
struct RegisteredExposure {
  std::string name;
  bool registered = false;
  Eigen::Quaterniond mount_from_enu = Eigen::Quaterniond::Identity();
  Eigen::Matrix3d mount_from_enu_covariance = Eigen::Matrix3d::Zero();  // rad^2, mount frame
  MountPointing solved_mount;                                           // angles of mount_from_enu
  bool has_reported = false;  // the exposure gives a horizontal mount pointing
  MountPointing reported_mount;
  // solved - reported, arcsec (azimuth difference as an angle on the sky: d_az * cos el).
  double az_error_arcsec = 0, el_error_arcsec = 0, roll_error_arcsec = 0;
  double az_error_raw_arcsec = 0;  // plain d_az
  double total_error_arcsec = 0;   // angle of the rotation solved * reported^-1
};

// One inter-camera star: seen by both cameras of a pair.
struct PairStar {
  std::string id;
  Eigen::Vector2d uv_i_px = Eigen::Vector2d::Zero();      // measured in camera i
  Eigen::Vector2d uv_j_px = Eigen::Vector2d::Zero();      // measured in camera j
  Eigen::Vector2d mapped_i_px = Eigen::Vector2d::Zero();  // uv_j mapped into camera i
  Eigen::Vector2d residual_px = Eigen::Vector2d::Zero();  // mapped - measured
};

// A pair of cameras (i < j) in one exposure.
struct CameraPair {
  int view_i = -1, view_j = -1;  // into RegistrationResult::views
  std::string camera_i, camera_j, exposure;
  Eigen::Quaterniond cam_i_from_cam_j = Eigen::Quaterniond::Identity();
  Eigen::Vector3d rotation_arcsec = Eigen::Vector3d::Zero();        // rotation vector, arcsec
  Eigen::Vector3d rotation_sigma_arcsec = Eigen::Vector3d::Zero();  // NaN when unknown
  double rotation_angle_deg = 0;
  // The rotation between the two IMAGE frames (pixel_map.h ImageFrameFromEnu), free of the
  // principal-point trade-off; rotation vector, arcsec (no sigma is propagated for it).
  Eigen::Quaterniond image_i_from_image_j = Eigen::Quaterniond::Identity();
  Eigen::Vector3d image_rotation_arcsec = Eigen::Vector3d::Zero();
  Eigen::Matrix3d homography_i_from_j = Eigen::Matrix3d::Identity();  // eq. 16, H(2,2) = 1
  bool has_distortion = false;  // the full mapping differs from the homography
  // Largest |homography - full mapping| over camera j pixels that land in camera i.
  double homography_max_error_px = 0;
  std::vector<PairStar> stars;  // common stars
  double rms_px = 0;            // RMS per axis of the residuals (|r| / sqrt 2)
  double rms_norm_px = 0;       // RMS of |residual|
  double max_px = 0;            // largest |residual|
  FieldOverlap overlap;
};

struct RegistrationTimings {
  double read_ms = 0;
  double solve_ms = 0;  // all single-camera solves (wall)
  double joint_ms = 0;
  double pairs_ms = 0;
  double total_ms = 0;
};

struct RegistrationSummary {
  bool success = false;
  std::string message;
  int views = 0;
  int solved = 0;
  int joint_stars = 0;
  int joint_outliers = 0;
  double joint_rms_px = 0;  // RMS per axis over all joint inliers
  double joint_unit_weight_sigma = 0;
  std::string joint_termination;
  bool covariance_ok = false;
  std::string covariance_message;
  // "registered 3/3 views, joint rms 0.08 px over 410 stars; worst pair rms 0.11 px".
  std::string BriefReport() const;
};

struct RegistrationResult {
  std::vector<RegisteredView> views;  // exposure-major: e0 c0, e0 c1, ..., e1 c0, ...
  std::vector<RegisteredCamera> cameras;
  std::vector<RegisteredExposure> exposures;
  std::vector<CameraPair> pairs;
  int reference_camera = 0;
  RegistrationTimings timings;
  RegistrationSummary summary;

  // The view of camera c in exposure e (nullptr when absent).
  const RegisteredView* View(int camera_index, int exposure_index) const;
};

// Images of every view, exposure-major; images[k] is empty when the camera skips that exposure
// (no path in the rig). Throws InputError for an unreadable image or one whose size is not the
// rig camera's width x height (the message names the camera, the file and both sizes).
std::vector<Image> ReadRigImages(const Rig& rig);
// The image of one camera in one exposure, checked the same way (empty when it skips it).
Image ReadRigImage(const Rig& rig, const RigCamera& camera, const RigExposure& exposure);

// Registration from images in memory (exposure-major, one per camera x exposure).
RegistrationResult RegisterImages(const Rig& rig,
                                  const std::vector<Image>& images,
                                  const Catalog& catalog,
                                  const RegisterOptions& options = {});

// Registration from the rig's image files (ReadRigImages + RegisterImages).
RegistrationResult RegisterRig(const Rig& rig,
                               const Catalog& catalog,
                               const RegisterOptions& options = {});

// The joint problem and pair analysis on views already solved (exposure-major as above, each
// with camera, exposure, camera_index, exposure_index and solve filled; `solved` is taken
// from solve.solved); used by RegisterImages and by callers that solved the cameras
// themselves. A camera with its own `pointing` (not on the mount) takes part in the joint fit
// only in a single-exposure rig; otherwise it keeps its own solution.
RegistrationResult RegisterSolved(const Rig& rig,
                                  std::vector<RegisteredView> views,
                                  const Catalog& catalog,
                                  const RegisterOptions& options = {});

}  // namespace skyreg
