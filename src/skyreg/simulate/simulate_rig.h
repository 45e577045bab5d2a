// skyreg/simulate/simulate_rig.h: renders every camera x exposure of a rig, with ground truth.
//
// Input: a rig (rig/rig.h) whose mount pointings are the TRUE ones and whose cameras are the
// nominal ones, plus its `simulation` object (simulation_config.h) with the true camera
// parameters, the mount error model and the image model. For each exposure and camera:
//   1. the true attitude: cam_from_enu = cam_from_mount(true offset) * mount_from_enu(true
//      mount pointing) (a camera with its own `pointing` uses that instead);
//   2. the predicted star map (predicted_map.h) with the TRUE intrinsics and attitude and
//      the rig's weather (refraction) and dUT1 (polar motion 0): exact pixel positions;
//   3. injected companions, placed on the sky at their separation and position angle from the
//      primary's catalogue place and carried through the same sky model;
//   4. the renderer (render.h) with the camera's image model;
//   5. the REPORTED mount pointing: truth + one draw of the mount error per exposure (a
//      camera with its own pointing gets its own draw).
// Randomness (random.h): the seed is --seed, else simulation.seed, else 1. Streams:
//   mount error of exposure e           DeriveSeed(seed, 1000 + e)
//   own-pointing error of camera c, e   DeriveSeed(seed, 2000000 + 1024 e + c)
//   image noise of camera c, exposure e DeriveSeed(seed, 3000000 + 1024 e + c)
//   hot pixel map of camera c           DeriveSeed(seed, 4000000 + c)  (the same every exposure)
// Output (WriteSimulation): per image <stem>.fits, <stem>.png, <stem>.truth.json with stem
// = camera name (single exposure) or <camera>_<exposure>; rig.json (the user's rig: nominal
// cameras, reported pointings, image paths, no simulation object) and input_rig.json (the
// input, simulation object included). docs/simulate.md lists every FITS keyword and JSON key.
// Failure: bad rig / simulation content throws InputError naming the key path.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/image/image_io.h"
#include "skyreg/rig/rig.h"
#include "skyreg/predict/predicted_map.h"
#include "skyreg/simulate/render.h"
#include "skyreg/simulate/simulation_config.h"

namespace skyreg::simulate {

// One rendered star in the truth file.
struct TruthStar {
  PredictedStar star;      // catalogue identity, observed place, exact pixel position
  RenderedSource render;   // flux, peak, saturation
  bool companion = false;  // injected (not in the catalogue)
  std::string primary_id;  // for a companion: the primary's catalogue id
};

struct SimulatedImage {
  std::string camera;
  std::string exposure;    // empty for a single-exposure rig
  std::string stem;        // file name stem
  RenderResult render;     // the image (ADU) and per-source info
  int adc_bits = 16;       // the camera's ADC depth (<= 8: the PNG is the raw frame)
  std::vector<TruthStar> stars;
  std::vector<FitsCard> fits_cards;
  nlohmann::json truth;    // the truth document
  // The true camera (the same numbers as truth["camera"] and truth["attitude"]).
  Intrinsics true_intrinsics;
  Eigen::Quaterniond true_cam_from_enu = Eigen::Quaterniond::Identity();
};

struct SimulationResult {
  uint64_t seed = 1;
  std::vector<SimulatedImage> images;  // exposure-major: e0 c0, e0 c1, ..., e1 c0, ...
  Rig user_rig;                        // what a user knows (see the header comment)
  nlohmann::json input_rig;            // RigToJson of the input, simulation included
};

struct SimulateOptions {
  std::optional<uint64_t> seed;  // overrides simulation.seed
};

// Renders everything in memory. Throws InputError for bad input.
SimulationResult SimulateRig(const Rig& rig, const Catalog& catalog, const SimulateOptions& options = {});

// Writes the files listed in the header comment into out_dir (created when missing).
// Returns the paths written.
std::vector<std::filesystem::path> WriteSimulation(const SimulationResult& result,
                                                   const std::filesystem::path& out_dir);

// "HH MM SS.sss" and "+DD MM SS.ss" as capture software writes OBJCTRA / OBJCTDEC.
std::string FormatRaHms(double ra_rad);
std::string FormatDecDms(double dec_rad);

}  // namespace skyreg::simulate
