// skyreg/simulate/simulation_config.h: the `simulation` object of a rig file, validated.
//
// A rig file (rig/rig.h, docs/rig-file.md) describes an observation as a USER knows it:
// nominal cameras, the mount pointing, site and time. For `skyreg simulate` the same file
// carries a `simulation` object with what only the simulator knows: each camera's TRUE
// parameters, the mount's error model and the physical image model. The rig's own mount
// pointings are the TRUE pointings that get rendered; the simulator writes back a user rig
// whose pointings are the REPORTED ones (truth + mount error). Schema (docs/simulate.md):
//
//   "simulation": {
//     "seed": 1,                           optional; --seed overrides
//     "mag_max": 9.5,                      optional; faintest catalogue star rendered
//     "ground": false,                     optional; true: nothing below elevation 0 is lit
//     "mount_error": {                     optional; default no error
//       "sigma_deg": [0.025, 0.025, 0.02], Gaussian sigma of [az, el, roll] (or [ra, dec, roll]
//                                          for an equatorial camera pointing), degrees
//       "bias_deg": [0, 0, 0],             constant error added to every draw, degrees
//       "max_abs_deg": 0.05},              each random part truncated to +-this (0 = no cut)
//     "image": { ImageModel fields },      defaults for every camera (render.h; all optional):
//        psf ("gaussian"|"moffat"), fwhm_px, moffat_beta, zero_point_mag, exposure_s,
//        sky_e_per_px_s, read_noise_e, gain_e_per_adu, bias_adu, full_well_e, noise, quantize,
//        poisson_exact_below_e, hot_pixel_fraction, hot_pixel_e, vignetting_corner_loss,
//        cloud {extinction_mag, direction_deg, offset_px, edge_width_px}
//     "cameras": {                          optional; per camera name, the TRUE values that
//       "<name>": {                         differ from the rig's nominal ones (all optional):
//         "focal_mm", "cx_px", "cy_px", "distortion": {k1, k2, k3, p1, p2}, "parity",
//         "projection": "perspective"|"equidistant"|"equisolid"|"stereographic"|"orthographic",
//         "image_circle_px" (radius of a circular fisheye's image about the principal point),
//         "mount_offset_deg": [pan, tilt, roll], "image": { ImageModel overrides }}},
//     "companions": [                       optional; injected double stars
//       {"primary": "Alnilam" (a catalogue name or id) | "primary_rank": 3 with "camera":
//        "<name>" (the 3rd brightest catalogue star inside that camera's image in the first
//        exposure), "separation_arcsec": 20, "position_angle_deg": 60 (north through east),
//        "delta_mag": 1.5}]
//   }
// Every key is checked: an unknown key, a wrong type or a value out of range throws
// InputError naming the source, the key path and what was expected.
#pragma once

#include <array>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "skyreg/rig/rig.h"
#include "skyreg/simulate/render.h"

namespace skyreg::simulate {

struct MountErrorModel {
  std::array<double, 3> sigma_deg{0, 0, 0};  // [az or ra, el or dec, roll]
  std::array<double, 3> bias_deg{0, 0, 0};
  double max_abs_deg = 0;  // truncation of each random part; 0 = none
};

struct TrueCameraOverride {
  std::optional<double> focal_mm;
  std::optional<double> cx_px, cy_px;
  std::optional<std::array<double, 5>> distortion;  // k1, k2, k3, p1, p2
  std::optional<Projection> projection;             // camera/intrinsics.h; a fisheye's k are theta's
  std::optional<double> image_circle_px;            // circular fisheye: usable disc radius, px
  std::optional<int> parity;
  std::optional<std::array<double, 3>> mount_offset_deg;  // pan, tilt, roll
  nlohmann::json image;  // ImageModel overrides (object or null), applied over the defaults
};

struct CompanionSpec {
  std::string primary;       // catalogue name or id; empty when primary_rank is used
  int primary_rank = 0;      // 1-based rank among the camera's in-image stars (0 = unused)
  std::string camera;        // camera for primary_rank
  double separation_arcsec = 0;
  double position_angle_deg = 0;  // north through east
  double delta_mag = 0;           // companion magnitude minus primary magnitude
};

struct SimulationConfig {
  std::optional<uint64_t> seed;
  std::optional<double> mag_max;
  // The ground ("ground": true): stars below observed elevation 0 are not rendered and the
  // pixels that look below the horizon receive no light. Default false (as before fisheyes).
  bool ground = false;
  // The landscape's horizon ("horizon": [[az_deg, el_deg], ...], azimuth from north through
  // east, at least 2 points): trees and buildings up to el(az), linear in azimuth between the
  // points (wrapping at 360). Stars below it are not rendered and the pixels that look below it
  // receive no light (a dark silhouette); it implies the ground. Empty: the flat horizon.
  std::vector<std::array<double, 2>> horizon;
  // The landscape's elevation at azimuth `az_deg`, degrees (0 without a horizon profile).
  double HorizonElevationDeg(double az_deg) const;
  MountErrorModel mount_error;
  nlohmann::json image_defaults;  // object (possibly empty)
  std::map<std::string, TrueCameraOverride> cameras;
  std::vector<CompanionSpec> companions;

  // The image model of a camera: ImageModel defaults, then `image`, then the camera's own
  // `image` overrides. Throws InputError naming the key path for a bad field.
  ImageModel ImageModelFor(const std::string& camera_name) const;
};

// Validates a `simulation` object (null = everything default). `source` prefixes messages.
SimulationConfig ParseSimulationConfig(const nlohmann::json& simulation, std::string_view source);

// The TRUE camera: the rig's nominal camera with the config's overrides for it (focal length,
// principal point, distortion, projection, image circle, parity, mounting offset) applied.
RigCamera TrueRigCamera(const RigCamera& nominal, const SimulationConfig& config);

// Applies an ImageModel JSON object over `model` (strict; `path` names it in messages).
void ApplyImageModelJson(const nlohmann::json& object, const std::string& path, ImageModel* model);

// The ImageModel as JSON (every field), for the truth file.
nlohmann::json ImageModelToJson(const ImageModel& model);

}  // namespace skyreg::simulate
