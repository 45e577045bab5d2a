// `skyreg detect IMAGE`: find and measure stars (detect/detect.h); the star list as JSON
// (detect/detect_json.h, schema: docs/detect-json.md) and an optional annotated PNG overlay
// (detect/detect_overlay.h). This file only parses options and prints.
#include <iostream>
#include <string>

#include "skyreg/cli/command.h"
#include "skyreg/cli/solve_option_flags.h"
#include "skyreg/cli/validators.h"
#include "skyreg/detect/detect.h"
#include "skyreg/detect/detect_json.h"
#include "skyreg/detect/detect_overlay.h"
#include "skyreg/detect/sky_mask.h"
#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/json_fields.h"

namespace skyreg::cli {
namespace {

struct DetectArgs {
  std::string image;
  std::string json_path;
  std::string overlay_path;
  std::string mask;  // sky mask image (detect/sky_mask.h)
  // Defaults from the library's option structs.
  int hdu = ReadImageOptions{}.hdu;
  std::string centroid = CentroidMethodName(DetectionOptions{}.centroid);
  std::string raw_mode = ReadImageOptions{}.raw_mode == RawMode::kGreen ? "green" : "superpixel";
  DetectionOptions options;
};

void RunDetect(const DetectArgs& args, int& exit_code) {
  ReadImageOptions read;
  read.hdu = args.hdu;
  SKYREG_REQUIRE(args.raw_mode == "superpixel" || args.raw_mode == "green",
                 "--raw must be superpixel or green, got '" << args.raw_mode << "'");
  read.raw_mode = args.raw_mode == "green" ? RawMode::kGreen : RawMode::kSuperPixel;
  Image image = ReadImage(args.image, read);
  if (!args.mask.empty()) ApplySkyMask(ReadSkyMask(args.mask), &image);
  DetectionOptions options = args.options;
  options.centroid = ParseCentroidMethod(args.centroid);
  // Detect once keeping the rejected candidates (the overlay shows them), then filter.
  DetectionOptions with_rejected = options;
  with_rejected.keep_rejected = true;
  with_rejected.max_stars = 0;
  const DetectionResult all = DetectStars(image, with_rejected);
  const DetectionResult result = ReportedStars(all, options);
  if (!args.json_path.empty()) {
    const std::string text = DumpJson(DetectionToJson(args.image, options, result), 1) + "\n";
    if (args.json_path == "-") {
      std::cout << text;
    } else {
      WriteFileAtomically(args.json_path, text);
    }
  }
  if (!args.overlay_path.empty()) WriteDetectionOverlay(args.overlay_path, image, all);
  if (args.json_path != "-") std::cout << args.image << ": " << result.summary.BriefReport() << "\n";
  exit_code = result.stars.empty() ? kExitNotSolved : kExitOk;
}

}  // namespace

void AddDetectCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<DetectArgs>();
  CLI::App* sub = app.add_subcommand(
      "detect", "Find stars in an image (FITS, TIFF, PNG, JPEG, camera raw) and measure them");
  sub->add_option("IMAGE", args->image, "Image file")->required()->check(InputPath("image"));
  sub->add_option("--json", args->json_path,
                  "Write the star list as JSON (docs/detect-json.md); '-' for stdout")
      ->check(OutputPath("--json", true));
  sub->add_option("--overlay", args->overlay_path,
                  "Write a PNG preview with every detection circled and rejects crossed")
      ->check(OutputPath("--overlay"));
  AddSkyMaskOption(sub, &args->mask, "nothing is detected on masked pixels");
  sub->add_option("--threshold", args->options.threshold_sigma,
                  "Detection threshold in sigma of the matched-filtered image")
      ->capture_default_str()
      ->check(Positive(1e6));
  sub->add_option("--hdu", args->hdu, "FITS HDU (1 = primary; 0 = first image HDU)")
      ->capture_default_str()
      ->check(IntIn(0, 100000));
  sub->add_option("--fwhm", args->options.psf_fwhm_px, "PSF FWHM in px (0 = estimate)")
      ->capture_default_str()
      ->check(FiniteIn(0, 1000));
  sub->add_option("--min-area", args->options.min_area_px, "Minimum pixels above threshold")
      ->capture_default_str()
      ->check(Count(1000000));
  sub->add_option("--centroid", args->centroid, "windowed, fit (Gaussian) or auto")
      ->capture_default_str();
  sub->add_option("--saturation", args->options.saturation_adu,
                  "Saturation level in ADU (0 = automatic)")
      ->capture_default_str()
      ->check(FiniteIn(0, 1e30));
  sub->add_option("--gain", args->options.gain_e_per_adu, "Gain e-/ADU (0 = unknown)")
      ->capture_default_str()
      ->check(FiniteIn(0, 1e6));
  sub->add_option("--max-stars", args->options.max_stars, "Keep the N brightest (0 = all)")
      ->capture_default_str()
      ->check(Count());
  sub->add_option("--mesh", args->options.background_mesh_px, "Background mesh cell, px")
      ->capture_default_str()
      ->check(Count(1000000));
  sub->add_option("--threads", args->options.num_threads, "Threads (0 = all cores)")
      ->capture_default_str()
      ->check(Count());
  sub->add_option("--raw", args->raw_mode, "Camera raw: superpixel or green")
      ->capture_default_str();
  sub->add_flag("--keep-rejected", args->options.keep_rejected,
                "List too-sharp and extended candidates too (flagged)");
  sub->callback([args, &exit_code]() { RunDetect(*args, exit_code); });
}

}  // namespace skyreg::cli
