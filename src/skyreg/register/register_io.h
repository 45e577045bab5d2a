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

// Writes the files listed at the top; returns the paths written.
std::vector<std::filesystem::path> WriteRegistration(const RegistrationResult& result,
                                                     const Rig& rig,
                                                     const std::filesystem::path& out_dir,
                                                     const RegistrationOutputOptions& options = {});

}  // namespace skyreg
