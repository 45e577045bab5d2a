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
#include <string>
#include <vector>

#include "skyreg/night/night.h"
#include "skyreg/night/sky_obstruction.h"
#include "skyreg/util/output_file.h"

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

// The names of every file WriteNight may write for these frames (night.json, sky_mask.png when
// `learn_mask`, and RegistrationOutputNames of the night's rig), known before the night runs.
std::vector<std::string> NightOutputNames(const std::vector<NightFrame>& frames, bool learn_mask);

// Adds the night's files to `roles` (util/output_file.h), to be called before any work: each
// frame's image file as an input, out_dir (made when missing) and NightOutputNames in it as
// outputs (named "<out_what>/<name>"). Throws InputError when an output would replace an
// input. The CLI passes its command's roles, Python's calibrate_night a FileRoles of its own.
void AddNightFileRoles(const std::vector<NightFrame>& frames, const std::filesystem::path& out_dir,
                       bool learn_mask, const std::string& out_what, FileRoles& roles);

}  // namespace skyreg
