// skyreg/night/night_io.h: night.json and the output files of a night (night.h).
//
// night.json (format "skyreg-night", version 1; schema: docs/night.md): the attitude mode, the
// summary, the one camera model (registration.json's cameras[0]: intrinsics, estimates with
// sigmas, solved_params), camera_covariance (the free intrinsics' joint covariance), each frame (name, image, solved, reason, seeded, identified,
// solve_rms_px, joint_stars, joint_rms_px, cam_from_enu, boresight az/el), the attitudes
// (registration.json's exposures[]) and the zone tables (radial_zones, elevation_zones: name,
// low, high, stars, rms_px, median_px, max_px).
// WriteNight writes into out_dir (created when missing) night.json and what WriteRegistration
// writes for the night's one-camera rig (register_io.h): registration.json,
// camera_<frame>.solve.json and camera_<frame>.wcs (the joint model's TAN-SIP WCS of each frame,
// calibrate/wcs.h FitTanSip), footprints.png; with a learned sky obstruction, sky_mask.png.
// Failure: files that cannot be written throw InputError naming the path.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "skyreg/night/night.h"
#include "skyreg/night/sky_obstruction.h"

namespace skyreg {

nlohmann::json NightToJson(const NightResult& result);

// night.json's "sky_obstruction" (docs/night.md): learned, message and, when learned, the
// counts, limit_mag and masked_fraction (the mask itself is sky_mask.png).
nlohmann::json SkyObstructionToJson(const SkyObstruction& obstruction);

// `obstruction` (optional, sky_obstruction.h): its summary goes into night.json as
// "sky_obstruction" and, when learned, its mask into sky_mask.png (8-bit: 255 sky, 0 masked;
// `skyreg solve --mask` reads it).
std::vector<std::filesystem::path> WriteNight(const NightResult& result,
                                              const std::filesystem::path& out_dir,
                                              const SkyObstruction* obstruction = nullptr);

}  // namespace skyreg
