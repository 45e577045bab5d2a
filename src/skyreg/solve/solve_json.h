// skyreg/solve/solve_json.h: the JSON document of a solve result (schema: docs/solve.md), and
// its reader.
//
// SolveResultToJson writes the whole document. SolveRecordFromJson reads back what a later run
// needs without solving again (batch resume, distributed workers, seeding the next frame of a
// camera, Python): the verdict, the camera, the attitude, the identified stars and the timings.
// The round trip is exact to the printed precision (JSON numbers are IEEE doubles).
// SolveOptionsToJson / SolveOptionsFromJson carry the options a worker must solve with; keys
// absent from the input keep the library defaults, unknown keys are an InputError (a typo must
// not be ignored).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/solve/solve.h"

namespace skyreg {

// Keys carry units (_deg, _arcsec, _px, _mm, _ms); quaternions are [w, x, y, z].
nlohmann::json SolveResultToJson(const SolveResult& result, const std::string& image_path);

// {"w":..,"x":..,"y":..,"z":..} for a rotation named target_from_source.
nlohmann::json QuaternionToJson(const Eigen::Quaterniond& q);
// Inverse of QuaternionToJson; throws InputError naming `what` when malformed.
Eigen::Quaterniond QuaternionFromJson(const nlohmann::json& j, const std::string& what);
// The nine intrinsic parameters of a camera object (fx_px, fy_px, cx_px, cy_px, k1, k2, k3, p1,
// p2: the keys both the solve JSON and registration.json write) into *k; the image size is the
// caller's (its keys differ between the two). Throws InputError naming `what` and the key.
void IntrinsicParamsFromJson(const nlohmann::json& j, const std::string& what, Intrinsics* k);

// One identified star as the document lists it.
struct SolveRecordStar {
  int detection_index = -1;
  std::string catalog_id;
  std::string name;
  double mag = 0;
  Eigen::Vector2d measured_uv_px = Eigen::Vector2d::Zero();
  Eigen::Vector2d predicted_uv_px = Eigen::Vector2d::Zero();
  double residual_px = 0;
  bool outlier = false;
};

// What a solve document says, read back.
struct SolveRecord {
  std::string image;
  bool solved = false;
  std::string reason;
  std::string method;       // candidate source
  std::string world_frame;  // "enu" or "icrs"
  // Valid when solved:
  Intrinsics intrinsics;
  std::optional<double> focal_mm;  // when the pixel size was known
  std::optional<double> pixel_um;  // the pixel-size hint the solve used ("hints".pixel_um)
  PlaneCorrection plane_correction;  // SolveResult::plane_correction (ICRS solves)
  Eigen::Quaterniond cam_from_icrs = Eigen::Quaterniond::Identity();
  std::optional<Eigen::Quaterniond> cam_from_enu;  // horizontal solves only
  double ra_deg = 0, dec_deg = 0;                  // boresight, astrometric ICRS
  std::optional<double> az_deg, el_deg, roll_deg;  // horizontal solves only
  double rms_residual_px = 0;
  int detected = 0;
  int identified = 0;
  bool calibrated = false;
  std::vector<SolveRecordStar> stars;
  double total_ms = 0;       // solve (detection to camera)
  double file_total_ms = 0;  // the whole file flow (0 when not recorded)
};

// Reads a document written by SolveResultToJson (or SolveFile); throws InputError naming the
// key when a required key is missing or has the wrong type. `what` names the source (a file).
// "stars" may be absent (batch lines without --stars): no stars, identified = 0.
SolveRecord SolveRecordFromJson(const nlohmann::json& j, const std::string& what = "solve JSON");

// The options that change a solve's answer (mode, tolerances, detection threshold, limits).
nlohmann::json SolveOptionsToJson(const SolveOptions& options);
SolveOptions SolveOptionsFromJson(const nlohmann::json& j, const std::string& what = "solve options");

}  // namespace skyreg
