// `skyreg detect IMAGE`: find and measure stars (detect/detect.h); the star list as JSON
// (schema: docs/detect-json.md) and an optional annotated PNG overlay.
#include <algorithm>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "skyreg/cli/command.h"
#include "skyreg/detect/detect.h"
#include "skyreg/image/image_io.h"
#include "skyreg/image/preview.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

namespace skyreg::cli {
namespace {

struct DetectArgs {
  std::string image;
  std::string json_path;
  std::string overlay_path;
  int hdu = 0;
  std::string centroid = "auto";
  std::string raw_mode = "superpixel";
  DetectionOptions options;
};

nlohmann::json FlagNames(uint32_t flags) {
  nlohmann::json names = nlohmann::json::array();
  const std::pair<DetectionFlag, const char*> kNames[] = {
      {kDetectSaturated, "saturated"}, {kDetectBlended, "blended"},
      {kDetectEdge, "edge"},           {kDetectTooSharp, "too_sharp"},
      {kDetectFitFailed, "fit_failed"}, {kDetectExtended, "extended"}};
  for (const auto& [bit, name] : kNames) {
    if (flags & bit) names.push_back(name);
  }
  return names;
}

nlohmann::json ToJson(const std::string& image_path, const DetectionOptions& options,
                      const std::string& centroid, const DetectionResult& result) {
  const DetectionSummary& s = result.summary;
  nlohmann::json j;
  j["schema"] = "skyreg.detect/1";
  j["image"] = image_path;
  j["width_px"] = s.width;
  j["height_px"] = s.height;
  j["options"] = {{"threshold_sigma", options.threshold_sigma},
                  {"min_area_px", options.min_area_px},
                  {"psf_fwhm_px", options.psf_fwhm_px},
                  {"centroid", centroid},
                  {"saturation_adu", options.saturation_adu},
                  {"gain_e_per_adu", options.gain_e_per_adu},
                  {"keep_rejected", options.keep_rejected}};
  j["summary"] = {{"stars", s.stars},
                  {"background_adu", s.background_adu},
                  {"noise_adu", s.noise_adu},
                  {"filter_noise_scale", s.filter_noise_scale},
                  {"psf_fwhm_px", s.psf_fwhm_px},
                  {"psf_fwhm_estimated", s.psf_fwhm_estimated},
                  {"saturation_adu", s.saturation_adu},
                  {"regions", s.regions},
                  {"candidates", s.candidates},
                  {"rejected_small", s.rejected_small},
                  {"rejected_sharp", s.rejected_sharp},
                  {"rejected_extended", s.rejected_extended},
                  {"blended", s.blended},
                  {"saturated", s.saturated},
                  {"threads", s.threads},
                  {"time_ms", s.time_total_ms},
                  {"message", s.message}};
  nlohmann::json stars = nlohmann::json::array();
  for (const DetectedStar& star : result.stars) {
    stars.push_back({{"u_px", star.u_px},
                     {"v_px", star.v_px},
                     {"position_sigma_px", star.position_sigma_px},
                     {"flux_adu", star.flux_adu},
                     {"flux_sigma_adu", star.flux_sigma_adu},
                     {"peak_adu", star.peak_adu},
                     {"background_adu", star.background_adu},
                     {"snr", star.snr},
                     {"detection_sigma", star.detection_sigma},
                     {"fwhm_px", star.fwhm_px},
                     {"ellipticity", star.ellipticity},
                     {"theta_deg", star.theta_rad * kRadToDeg},
                     {"area_px", star.area_px},
                     {"flags", FlagNames(star.flags)}});
  }
  j["stars"] = std::move(stars);
  return j;
}

// Every detection circled (green; yellow saturated, cyan blended, magenta edge); rejected
// candidates (too sharp / extended) as red crosses; the 20 brightest numbered by rank.
void WriteOverlay(const std::string& path, const Image& image, const DetectionResult& all) {
  Overlay overlay(AsinhPreview(image));
  const double scale = std::max(1.0, std::max(image.width, image.height) / 1000.0);
  int rank = 0;
  for (const DetectedStar& star : all.stars) {
    const bool rejected = star.Has(kDetectTooSharp) || star.Has(kDetectExtended);
    if (rejected) {
      overlay.Cross(star.u_px, star.v_px, 4.0 * scale, kOverlayRed, scale);
      continue;
    }
    OverlayColor color = kOverlayGreen;
    if (star.Has(kDetectEdge)) color = kOverlayMagenta;
    if (star.Has(kDetectBlended)) color = kOverlayCyan;
    if (star.Has(kDetectSaturated)) color = kOverlayYellow;
    const double radius = std::max(5.0 * scale, 1.5 * star.fwhm_px + 2.0);
    overlay.Circle(star.u_px, star.v_px, radius, color, 1.2 * scale);
    if (++rank <= 20) {
      overlay.Label(star.u_px + radius + 1, star.v_px - radius, std::to_string(rank), color,
                    10.0 * scale);
    }
  }
  overlay.WritePng(path);
}

CentroidMethod ParseCentroid(const std::string& name) {
  if (name == "windowed") return CentroidMethod::kWindowed;
  if (name == "fit") return CentroidMethod::kGaussianFit;
  if (name == "auto") return CentroidMethod::kAuto;
  throw InputError("--centroid must be windowed, fit or auto, got '" + name + "'");
}

void RunDetect(const DetectArgs& args, int& exit_code) {
  ReadImageOptions read;
  read.hdu = args.hdu;
  SKYREG_REQUIRE(args.raw_mode == "superpixel" || args.raw_mode == "green",
                 "--raw must be superpixel or green, got '" << args.raw_mode << "'");
  read.raw_mode = args.raw_mode == "green" ? RawMode::kGreen : RawMode::kSuperPixel;
  const Image image = ReadImage(args.image, read);
  DetectionOptions options = args.options;
  options.centroid = ParseCentroid(args.centroid);
  // Detect once keeping the rejected candidates (the overlay shows them), then filter.
  DetectionOptions with_rejected = options;
  with_rejected.keep_rejected = true;
  with_rejected.max_stars = 0;
  DetectionResult all = DetectStars(image, with_rejected);
  DetectionResult result;
  result.summary = all.summary;
  for (const DetectedStar& star : all.stars) {
    const bool rejected = star.Has(kDetectTooSharp) || star.Has(kDetectExtended);
    if (rejected && !options.keep_rejected) continue;
    if (options.max_stars > 0 && static_cast<int>(result.stars.size()) >= options.max_stars) break;
    result.stars.push_back(star);
  }
  result.summary.stars = static_cast<int>(result.stars.size());
  if (result.stars.empty() && result.summary.message.empty()) {
    result.summary.message = "every candidate was rejected (too sharp or extended)";
  }
  if (!args.json_path.empty()) {
    const std::string text = ToJson(args.image, options, args.centroid, result).dump(1) + "\n";
    if (args.json_path == "-") {
      std::cout << text;
    } else {
      WriteFileAtomically(args.json_path, text);
    }
  }
  if (!args.overlay_path.empty()) WriteOverlay(args.overlay_path, image, all);
  if (args.json_path != "-") std::cout << args.image << ": " << result.summary.BriefReport() << "\n";
  exit_code = result.stars.empty() ? kExitNotSolved : kExitOk;
}

}  // namespace

void AddDetectCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<DetectArgs>();
  CLI::App* sub = app.add_subcommand(
      "detect", "Find stars in an image (FITS, TIFF, PNG, JPEG, camera raw) and measure them");
  sub->add_option("IMAGE", args->image, "Image file")->required();
  sub->add_option("--json", args->json_path,
                  "Write the star list as JSON (docs/detect-json.md); '-' for stdout");
  sub->add_option("--overlay", args->overlay_path,
                  "Write a PNG preview with every detection circled and rejects crossed");
  sub->add_option("--threshold", args->options.threshold_sigma,
                  "Detection threshold in sigma of the matched-filtered image")
      ->capture_default_str();
  sub->add_option("--hdu", args->hdu, "FITS HDU (1 = primary; 0 = first image HDU)")
      ->capture_default_str();
  sub->add_option("--fwhm", args->options.psf_fwhm_px, "PSF FWHM in px (0 = estimate)")
      ->capture_default_str();
  sub->add_option("--min-area", args->options.min_area_px, "Minimum pixels above threshold")
      ->capture_default_str();
  sub->add_option("--centroid", args->centroid, "windowed, fit (Gaussian) or auto")
      ->capture_default_str();
  sub->add_option("--saturation", args->options.saturation_adu,
                  "Saturation level in ADU (0 = automatic)")
      ->capture_default_str();
  sub->add_option("--gain", args->options.gain_e_per_adu, "Gain e-/ADU (0 = unknown)")
      ->capture_default_str();
  sub->add_option("--max-stars", args->options.max_stars, "Keep the N brightest (0 = all)")
      ->capture_default_str();
  sub->add_option("--mesh", args->options.background_mesh_px, "Background mesh cell, px")
      ->capture_default_str();
  sub->add_option("--threads", args->options.num_threads, "Threads (0 = all cores)")
      ->capture_default_str();
  sub->add_option("--raw", args->raw_mode, "Camera raw: superpixel or green")
      ->capture_default_str();
  sub->add_flag("--keep-rejected", args->options.keep_rejected,
                "List too-sharp and extended candidates too (flagged)");
  sub->callback([args, &exit_code]() { RunDetect(*args, exit_code); });
}

}  // namespace skyreg::cli
