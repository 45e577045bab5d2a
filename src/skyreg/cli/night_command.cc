// skyreg night (RIG.json | IMAGE...) --out DIR [--attitude tied|free]: one camera model from a
// night of frames of a fixed camera (night/night.h, docs/night.md): night.json,
// registration.json, each frame's solve JSON and the joint model's WCS per frame.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/cli/command.h"
#include "skyreg/cli/validators.h"
#include "skyreg/image/image_io.h"
#include "skyreg/night/night.h"
#include "skyreg/night/night_io.h"
#include "skyreg/night/sky_obstruction.h"
#include "skyreg/rig/rig.h"
#include "skyreg/solve/hints.h"
#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/output_file.h"

namespace skyreg::cli {
namespace {

struct NightArgs {
  std::vector<std::string> inputs;
  std::string out;
  std::string attitude = "tied";
  std::string catalog;
  std::string hints_json;  // --hints: solve/hints.h HintsFromJson keys
  double pointing_tol_deg = 1.0;
  double seeded_tol_deg = 1.0;
  bool no_seed = false;
  bool learn_mask = false;  // --learn-mask: sky_obstruction.h
  bool quiet = false;
};

// A frame name from an image file's stem when it is a rig name, else frame<k>.
std::string FrameName(const std::filesystem::path& path, size_t k) {
  const std::string stem = path.stem().string();
  try {
    CheckRigName(stem, "");
    return stem;
  } catch (const InputError&) {
    return "frame" + std::to_string(k);
  }
}

std::vector<NightFrame> FramesFromArgs(const NightArgs& a) {
  if (a.inputs.size() == 1 && std::filesystem::path(a.inputs[0]).extension() == ".json") {
    SKYREG_REQUIRE(a.hints_json.empty(), a.inputs[0] << ": --hints is for image files; a rig file gives "
                                                        "its own site, times and pointing");
    const Rig rig = ReadRigFile(a.inputs[0]);
    AddRigImageInputs(rig, CommandFileRoles());  // no output may replace one (util/output_file.h)
    return NightFramesFromRig(rig);
  }
  const SolveHints caller =
      a.hints_json.empty() ? SolveHints() : HintsFromJson(ParseJson(a.hints_json, "--hints"), "--hints");
  SKYREG_REQUIRE(!caller.time, "--hints: \"time\" is each frame's own (its FITS DATE-OBS), not one for the night");
  std::vector<NightFrame> frames;
  for (size_t k = 0; k < a.inputs.size(); ++k) {
    const std::filesystem::path path = a.inputs[k];
    NightFrame f;
    f.name = FrameName(path, k);
    f.image_path = path.string();
    f.image = ReadImage(path);
    f.hints = HintsForImageFile(caller, path);
    frames.push_back(std::move(f));
  }
  // Stems may repeat across folders: then every frame is frame<k>.
  std::map<std::string, int> count;
  for (const NightFrame& f : frames) ++count[f.name];
  for (size_t k = 0; k < frames.size(); ++k) {
    if (count[frames[k].name] > 1) frames[k].name = "frame" + std::to_string(k);
  }
  return frames;
}

void RunNight(const NightArgs& a, int& exit_code) {
  NightOptions options;
  options.attitude = ParseNightAttitude(a.attitude, "--attitude");
  options.solve.pointing_tolerance_deg = a.pointing_tol_deg;
  options.seeded_pointing_tolerance_deg = a.seeded_tol_deg;
  options.seed = !a.no_seed;
  const std::vector<NightFrame> frames = FramesFromArgs(a);
  // Every file --out will hold, refused before any work when it would replace an input.
  AddNightFileRoles(frames, a.out, a.learn_mask, "--out", CommandFileRoles());
  const Catalog catalog = a.catalog.empty() ? LoadDefaultCatalog() : LoadCatalogCached(a.catalog);
  const NightResult result = CalibrateNight(frames, catalog, options);
  std::optional<SkyObstruction> obstruction;
  if (a.learn_mask) obstruction = LearnSkyObstruction(result, catalog);
  WriteNight(result, a.out, obstruction ? &*obstruction : nullptr);
  if (!a.quiet) {
    std::cout << result.BriefReport() << "\n";
    for (const NightFrameReport& f : result.frame_reports) {
      std::printf("  %-16s %s: %d stars identified, joint %d stars, rms %.4f px/axis%s\n", f.name.c_str(),
                  f.solved ? "solved" : f.reason.c_str(), f.identified, f.joint_stars, f.joint_rms_px,
                  f.seeded ? " (seeded)" : "");
    }
    if (result.success) {
      const RegisteredCamera& c = result.registration.cameras[0];
      std::printf("  camera %s %s: fx %.3f +- %.3f px, cx %.2f +- %.2f, cy %.2f +- %.2f px, k1 %.5f +- %.5f\n",
                  c.solved_params.c_str(), std::string(ProjectionName(c.intrinsics.projection)).c_str(),
                  c.fx_px.value, c.fx_px.sigma, c.cx_px.value, c.cx_px.sigma, c.cy_px.value, c.cy_px.sigma,
                  c.k1.value, c.k1.sigma);
      std::printf("  residuals by radius (fraction of the usable radius) and elevation:\n");
      for (const auto* zones : {&result.radial_zones, &result.elevation_zones}) {
        for (const NightZone& z : *zones) {
          std::printf("    %-12s %5d stars  median %.4f  rms %.4f  max %.4f px\n", z.name.c_str(), z.stars,
                      z.median_px, z.rms_px, z.max_px);
        }
      }
    }
    if (obstruction) {
      std::cout << "  sky mask: " << obstruction->message << "\n";
      if (obstruction->learned) std::cout << "  wrote " << a.out << "/sky_mask.png\n";
    }
    std::cout << "  wrote " << a.out << "/night.json\n";
  }
  exit_code = result.success ? kExitOk : kExitNotSolved;
}

}  // namespace

void AddNightCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<NightArgs>();
  CLI::App* sub = app.add_subcommand(
      "night",
      "One camera model from a night of frames of a fixed camera (all-sky, meteor): solve every\n"
      "frame (the first solved one seeds the rest), fit ONE camera model to the stars of all of\n"
      "them (register's joint fit), with one attitude for the night (--attitude tied) or one per\n"
      "frame (free), and write night.json (model, attitudes, per-frame and zone-by-zone residuals),\n"
      "registration.json, each frame's solve JSON and the joint model's WCS per frame into --out\n"
      "(docs/night.md). Input: a rig file of one camera over several exposures (docs/rig-file.md),\n"
      "or image files whose FITS headers give each frame's time (DATE-OBS) and, with --hints or\n"
      "the header, the site. Exit 0 calibrated, 1 no frame solved, 2 error.");
  sub->add_option("inputs", args->inputs, "A rig file (.json) of one camera, or the frames' image files")
      ->required()
      ->check(InputPath("input"));
  sub->add_option("--out", args->out, "Output folder")->required()->check(NonEmpty());
  sub->add_option("--attitude", args->attitude,
                  "tied: one cam_from_enu for the night (a camera that never moved; default); free: one per frame")
      ->check(CLI::IsMember({"tied", "free"}));
  sub->add_option("--catalog", args->catalog, "Star catalogue file (default: KStars stars.dat)")
      ->check(NonEmpty())
      ->check(InputPath("--catalog"));
  sub->add_option("--hints", args->hints_json,
                  "Image files: hints for every frame as JSON, the keys of a batch manifest line's \"hints\"\n"
                  "(docs/batch.md): '{\"site\": [10, 47, 800], \"pointing_azel\": [60, 45, 0], \"focal_mm\": 3.5,\n"
                  "\"pixel_um\": 2.9, \"projection\": \"equisolid\"}'; they win over the FITS headers' (no \"time\":\n"
                  "each frame's is its own DATE-OBS)")
      ->check(NonEmpty());
  sub->add_option("--pointing-tol-deg", args->pointing_tol_deg,
                  "Pointing tolerance of the frames solved from their own hints, degrees (0, 30], default 1")
      ->check(FiniteIn(0, 30, true));
  sub->add_option("--seeded-tol-deg", args->seeded_tol_deg,
                  "Pointing tolerance of the frames seeded by the first solved one, degrees (0, 30], default 1")
      ->check(FiniteIn(0, 30, true));
  sub->add_flag("--no-seed", args->no_seed, "Solve every frame from its own hints");
  sub->add_flag("--learn-mask", args->learn_mask,
                "Learn the camera's sky mask from the night: cells where stars bright enough to be found "
                "elsewhere at that elevation were predicted and not found (trees, buildings), and those "
                "below the horizon; written to --out/sky_mask.png (white = sky) for `skyreg solve --mask`");
  sub->add_flag("--quiet", args->quiet, "No summary on stdout");
  sub->callback([args, &exit_code]() { RunNight(*args, exit_code); });
}

}  // namespace skyreg::cli
