// skyreg/register/register_io.h: the registration's JSON document and output files.
//
// registration.json (schema: docs/register.md): keys carry units (_deg, _arcsec, _px, _mm,
// _ms); quaternions are {"w","x","y","z"} named target_from_source.
// WriteRegistration writes into out_dir (created when missing):
//   registration.json          the document below
//   <stem>.solve.json          each view's own single-camera solution (solve/solve_json.h)
//   <stem>.wcs                 each view's TAN-SIP WCS (calibrate/wcs.h) of the REGISTERED
//                              camera (joint solution)
//   footprints.png             every camera's field on a gnomonic plot of the sky
//   residuals_<i>_<j>[_<exposure>].png  inter-camera residual vectors of a pair, magnified
//                              (the paper's Fig. 8 d), drawn in camera i's frame
// stem = camera name, or <camera>_<exposure> for multi-exposure rigs.
// Failure: files that cannot be written throw InputError naming the path.
//
// RegistrationFromJson / ReadRegistrationFile read back what a later run needs of a
// registration.json (each view's registered camera: `skyreg stack --registration`, batch
// workers): the document must be a skyreg-registration version 1 of a rig with the same
// cameras (names and image sizes) and exposures; anything else is an InputError naming the
// file and the key.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "skyreg/register/register.h"

namespace skyreg {

// File stem of a view.
std::string ViewStem(const Rig& rig, const RegisteredView& view);

nlohmann::json RegistrationToJson(const RegistrationResult& result, const Rig& rig);

struct RegistrationOutputOptions {
  bool solutions = true;  // <stem>.solve.json
  bool wcs = true;        // <stem>.wcs
  bool pngs = true;       // footprints.png and residuals_*.png
  // Dense maps: for every pair, map_<i>_from_<j>[_<exposure>]_u.fits and _v.fits (float32):
  // the position in camera i of camera j's pixels sampled every dense_map_step_px (NaN where
  // unmappable). 0 = not written.
  int dense_map_step_px = 0;
};

// One view of a registration read back: the registered camera of one camera x exposure.
struct RegisteredViewRecord {
  std::string camera;
  std::string exposure;  // empty for a single-exposure rig
  int camera_index = -1;    // into rig.cameras
  int exposure_index = -1;  // into rig.exposures
  std::string image_path;   // as the registration read it
  bool solved = false;
  std::string reason;  // why not, when not solved
  CameraModel model;   // when solved: registered intrinsics and cam_from_enu
  Eigen::Quaterniond cam_from_icrs = Eigen::Quaterniond::Identity();
  int joint_stars = 0;
  double joint_rms_px = 0;
};

struct RegistrationRecord {
  std::string rig;  // the rig file the registration was made from, as written
  std::string reference_camera;
  bool success = false;
  std::string message;
  std::vector<RegisteredViewRecord> views;  // as written (exposure-major)
  // The view of a camera in an exposure, or nullptr when the registration has none.
  const RegisteredViewRecord* View(int camera_index, int exposure_index) const;
};

// `what` names the source in messages (e.g. the file path).
RegistrationRecord RegistrationFromJson(const nlohmann::json& doc, const Rig& rig,
                                        const std::string& what = "registration JSON");
RegistrationRecord ReadRegistrationFile(const std::filesystem::path& path, const Rig& rig);

// The names of every file WriteRegistration may write for `rig` with `options`: each view's
// files for every camera x exposure, the pair files for every ordered pair of cameras in each
// exposure. Known before the registration runs, so a caller can refuse an output that would
// replace an input before any work (FileRoles::AddOutputsIn, util/output_file.h).
std::vector<std::string> RegistrationOutputNames(const Rig& rig, const RegistrationOutputOptions& options = {});

// Writes the files listed at the top; returns the paths written.
std::vector<std::filesystem::path> WriteRegistration(const RegistrationResult& result,
                                                     const Rig& rig,
                                                     const std::filesystem::path& out_dir,
                                                     const RegistrationOutputOptions& options = {});

}  // namespace skyreg
