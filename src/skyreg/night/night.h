// skyreg/night/night.h: one camera model from a night of frames of a camera that never moved.
//
// MODULE CONTRACT (night/)
// What: a fixed camera (an all-sky station, a meteor camera) sees the stars cross its whole
//   field during a night. CalibrateNight takes N frames of ONE camera (an image and its hints
//   each: site and time required, pointing optional once a frame has solved), solves every
//   frame (solve/ SolveImage), then fits ONE camera model to the stars of all of them with
//   register/'s joint fit (RegisterSolved on a one-camera rig of N exposures: the same
//   least-squares core, principal-point prior, outlier rule and covariance as calibrate/ and
//   register/; one home per idea), and reports the model, the attitude(s), each frame's
//   residuals and the residuals zone by zone out to the horizon.
// Attitude: kTied: one cam_from_enu for the whole night (the fixed station: only the frames'
//   times move the stars; RegisterOptions::one_mount_attitude); kFree: one cam_from_enu per
//   frame (the camera may have been bumped). The intrinsics are one block for all frames in
//   both: the projection and the parameter set (distortion terms) the best solved frame's own
//   calibration chose (calibrate/ FitCamera and projection_choice.h, by the data of that
//   frame; the frame with the most identified stars).
// Solving: frames in the order given; the first that solves from its own hints seeds the
//   rest: its cam_from_enu becomes their pointing (a fixed camera points where it pointed) and
//   its projection fills a missing projection hint, with seeded_pointing_tolerance_deg. A
//   seeded solve that fails is solved again from the frame's own hints when it has a pointing.
//   A frame that does not solve is reported ("not solved, because ...") and left out of the
//   joint fit, and so is a frame whose own solve's residual RMS is more than 10 x the best
//   frame's and more than 0.3 px (a model short of the lens; its identifications at the edges
//   are not to be trusted); the night fails (summary.success false, with the reasons) when none solved.
// Zones: every identified star of every frame (its solve's inliers) through the JOINT
//   model of its frame: the residual |predicted - measured| by radial zone (distance from the
//   principal point as a fraction of the usable radius: the image circle, or the farthest
//   corner) and by elevation band (5-15, 15-30, 30-60, 60-90 deg; stars below 5 deg are
//   counted in a band of their own).
// Outputs (night_io.h): night.json (docs/night.md) and registration.json, a solve JSON and the
//   joint model's TAN-SIP WCS per frame (register_io.h WriteRegistration, calibrate/wcs.h).
// Failure: bad input throws InputError naming the frame: no frames (N = 0), an empty image,
//   frames of different sizes, a frame without a time or a site, frames with different
//   sites, a frame name that is not a rig name (rig.h CheckRigName) or repeated.
// Units and frames: docs/conventions.md (cam_from_enu, pixels, degrees in JSON).
// Thread safety: pure; frames are solved on up to options.num_threads threads.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/image/image.h"
#include "skyreg/register/register.h"
#include "skyreg/rig/rig.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/solve.h"

namespace skyreg {

enum class NightAttitude { kTied, kFree };
const char* NightAttitudeName(NightAttitude attitude);  // "tied" / "free"
// "tied" or "free"; throws InputError naming `what` otherwise.
NightAttitude ParseNightAttitude(const std::string& text, const std::string& what);

struct NightOptions {
  NightAttitude attitude = NightAttitude::kTied;
  // Every frame's solve; pointing_tolerance_deg is the unseeded frames'.
  SolveOptions solve;
  // Solve the later frames from the first solution's attitude (false: each from its own hints).
  bool seed = true;
  // Pointing tolerance of the seeded frames, degrees: a fixed camera moves only if bumped.
  double seeded_pointing_tolerance_deg = 1.0;
  // The joint fit's settings (register.h): outlier rule, rejection rounds, weights.
  double principal_point_prior_fraction = 0.01;
  double outlier_threshold_sigma = 5.0;
  double min_outlier_residual_px = 0.05;
  int max_rejection_rounds = 3;
  // Threads for the frames' solves (0 = hardware threads).
  int num_threads = 2;

  void Check() const;  // throws InputError naming the field
};

struct NightFrame {
  std::string name;        // rig name (rig.h CheckRigName); empty = "frame<i>"
  std::string image_path;  // for the report (may be empty)
  Image image;
  SolveHints hints;  // site and time required; pointing optional (seeded)
};

// One zone of the residual table.
struct NightZone {
  std::string name;   // "r 0.00-0.25", "el 5-15"
  double low = 0;     // radial fraction or elevation, degrees
  double high = 0;
  int stars = 0;
  double rms_px = 0;     // RMS of |residual| (per star, not per axis)
  double median_px = 0;  // median |residual|
  double max_px = 0;
};

struct NightFrameReport {
  std::string name;
  std::string image_path;
  bool solved = false;
  std::string reason;  // "solved", or "not solved, because ..."
  bool seeded = false;
  int identified = 0;      // its own solve's identified stars
  double solve_rms_px = 0; // its own solve's residual RMS
  int joint_stars = 0;     // its stars in the joint fit (inliers)
  double joint_rms_px = 0; // their RMS per axis through the joint model
};

struct NightResult {
  NightAttitude attitude = NightAttitude::kTied;
  bool success = false;
  std::string message;  // "calibrated from 8 of 8 frames, ..." or why not
  int frames = 0;
  int solved = 0;
  // The one-camera rig the joint fit ran on (one exposure per frame, named as the frames) and
  // its registration: registration.cameras[0] is THE model (intrinsics, estimates with sigmas,
  // solved_params), registration.exposures[k].mount_from_enu each frame's attitude (all equal
  // when tied, with the one attitude's covariance), registration.views[k] frame k (its solve,
  // its joint model, joint_stars and joint_rms_px).
  Rig rig;
  RegistrationResult registration;
  std::vector<NightFrameReport> frame_reports;  // in the order given
  std::vector<NightZone> radial_zones;          // centre to edge
  std::vector<NightZone> elevation_zones;       // "el < 5" first, then 5-15 ... 60-90
  // The model of frame k (joint intrinsics and that frame's cam_from_enu); nullptr when the
  // frame did not solve.
  const CameraModel* FrameModel(size_t k) const;
  std::string BriefReport() const;
};

// The camera's name in the night's one-camera rig (result.rig), and so in its files
// (camera_<frame>.wcs).
inline constexpr const char* kNightCameraName = "camera";
// The name of frame k in the night's rig and files: its own, or "frame<k>" when it has none.
std::string NightFrameName(const NightFrame& frame, size_t k);

NightResult CalibrateNight(const std::vector<NightFrame>& frames,
                           const Catalog& catalog,
                           const NightOptions& options = {});

// The frames of a rig file of one camera over several exposures (rig-file.md): each
// exposure's image (ReadRigImage: checked against the rig's size) and hints (HintsFromRig:
// site, time, weather, the nominal pointing when the rig gives one). Throws InputError when the
// rig has more than one camera; an exposure the camera skips is not a frame.
std::vector<NightFrame> NightFramesFromRig(const Rig& rig);

}  // namespace skyreg
