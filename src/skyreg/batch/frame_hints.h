// skyreg/batch/frame_hints.h: a caller's solve hints as JSON (manifest lines, Python dicts).
//
// Keys (all optional; units in the names, angles in degrees, as the `skyreg solve` options):
//   site [lon_deg, lat_deg, height_m] (east-positive longitude, WGS84), time "ISO 8601 UTC",
//   pointing_azel [az, el, roll] or pointing_radec [ra, dec, roll], focal_mm, pixel_um,
//   pressure_hpa (0 = refraction off), temperature_c, humidity (0..1), wavelength_um, dut1_s.
// Every hint given records `what` as its source. Failure: an unknown key, a wrong type or an
// out-of-range value throws InputError starting with `what` and naming the key.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "skyreg/solve/hints.h"

namespace skyreg {

SolveHints HintsFromJson(const nlohmann::json& hints, const std::string& what);

}  // namespace skyreg
