// skyreg solve IMAGE: detect, predict, identify (and calibrate) one image.
#include <fstream>
#include <map>
#include <utility>
#include <vector>
#include <iostream>
#include <memory>
#include <string>

#include "skyreg/catalog/catalog.h"
#include "skyreg/detect/sky_mask.h"
#include "skyreg/dropin/star_table.h"
#include "skyreg/cli/command.h"
#include "skyreg/cli/solve_option_flags.h"
#include "skyreg/cli/validators.h"
#include "skyreg/image/image_io.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/solve.h"
#include "skyreg/solve/solve_file.h"
#include "skyreg/solve/solve_json.h"
#include "skyreg/solve/solve_overlay.h"
#include "skyreg/calibrate/wcs.h"
#include "skyreg/util/error.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/units.h"
#include "skyreg/util/json_fields.h"

namespace skyreg::cli {
namespace {

struct SolveArgs {
  std::string image;
  // The hint flags given: flag -> text (HintsFromText parses and checks them).
  std::map<std::string, std::string> hint_text;
  SolveFileOptions options;           // library defaults (solve tolerances, detection, HDU)
  std::string catalog_path;
  std::string deep_catalog;  // empty = the installed ones when --catalog is not given; "none"
  std::string json_out;
  std::string wcs_out;
  std::string write_fits;
  std::string overlay_out;
  std::string maps_out;
  std::string image_size;  // W,H of a star list without IMAGEW/IMAGEH
  std::string mask;        // sky mask image (detect/sky_mask.h)
  bool blind = false;
  bool quiet = false;
};

// The hints given as flags, read by the one hints reader (solve/hints.h HintsFromText): each
// flag's text under its own name, so the result records "--site" and so on as the source.
SolveHints HintsFromArgs(const SolveArgs& a) {
  std::vector<std::pair<std::string, std::string>> given;
  for (const auto& [flag, text] : a.hint_text) given.emplace_back(flag, text);
  return HintsFromText(given);
}

// The human summary of a solve (the JSON document is the full record).
void PrintSummary(const SolveFileResult& file) {
  const SolveResult& result = file.result;
  const nlohmann::json& doc = file.document;
  std::cout << file.image_path << ": " << result.summary.BriefReport() << "\n";
  if (!result.solved) return;
  const nlohmann::json& att = doc["attitude"];
  const nlohmann::json& cam = doc["camera"];
  std::printf("  boresight  RA %.5f  Dec %+.5f deg", att["ra_deg"].get<double>(),
              att["dec_deg"].get<double>());
  if (att.contains("az_deg")) {
    std::printf("   az %.5f  el %.5f  roll %.4f deg", att["az_deg"].get<double>(),
                att["el_deg"].get<double>(), att["roll_deg"].get<double>());
  } else {
    std::printf("   roll %.4f deg (ICRS; no site/time: no az/el)",
                att["equatorial_roll_deg"].get<double>());
  }
  std::printf("\n  camera     fx %.1f px  fy %.1f px  parity %+d  pixel %.3f arcsec",
              cam["fx_px"].get<double>(), cam["fy_px"].get<double>(), cam["parity"].get<int>(),
              cam["pixel_scale_arcsec"].get<double>());
  if (cam.contains("focal_mm")) std::printf("  focal %.2f mm", cam["focal_mm"].get<double>());
  std::printf("\n  method     %s in %s\n", result.method.c_str(), result.world_frame.c_str());
  if (result.calibrated) {
    const nlohmann::json& est = doc["calibration"]["estimates"];
    std::printf("  calibrated %s\n", result.calibration.summary.BriefReport().c_str());
    if (est["focal_mm"]["sigma"].is_number()) {
      std::printf("  focal      %.3f +- %.3f mm   boresight +- %.2f arcsec  roll +- %.2f arcsec\n",
                  est["focal_mm"]["value"].get<double>(), est["focal_mm"]["sigma"].get<double>(),
                  result.calibration.uncertainty.boresight_sigma_arcsec,
                  result.calibration.uncertainty.roll_sigma_arcsec);
    }
  }
  if (!result.predicted_error.empty()) {
    double corner_max = 0;
    for (const PixelSigma& p : result.predicted_error) {
      if (p.where != "centre") corner_max = std::max(corner_max, p.sigma_px);
    }
    std::printf("  wcs error  1-sigma %.3f px at the centre, %.3f px at the worst corner (from the "
                "covariance)\n",
                result.predicted_error.front().sigma_px, corner_max);
  }
  if (file.timings.index_ms > 1) std::printf("  index      %.1f ms (pattern index opened or built)\n", file.timings.index_ms);
  std::printf("  timings    read %.1f  detect %.1f  predict %.1f  identify %.1f  calibrate %.1f  "
              "wcs %.1f  total %.1f ms\n",
              file.timings.read_ms, result.timings.detect_ms, result.timings.predict_ms,
              result.timings.identify_ms, result.timings.calibrate_ms, file.timings.wcs_ms,
              file.timings.total_ms);
}

int RunSolve(const SolveArgs& a) {
  const SolveHints hints = HintsFromArgs(a);
  SolveFileOptions options = a.options;
  if (a.blind) options.solve.mode = SolveMode::kBlind;
  if (a.json_out != "-") options.json_path = a.json_out;
  options.wcs_path = a.wcs_out;
  options.fits_out_path = a.write_fits;
  options.overlay_path = a.overlay_out;
  options.maps_path = a.maps_out;
  if (!a.mask.empty()) options.sky_mask = std::make_shared<const SkyMask>(ReadSkyMask(a.mask));
  const Catalog catalog = a.catalog_path.empty() ? LoadDefaultCatalog()
                                                 : LoadCatalogCached(a.catalog_path, CatalogFormat::kAuto);
  // Narrow fields: a deeper catalogue when the given one is too shallow (solve/catalog_depth.h).
  options.deeper_catalogs = DeeperCatalogsFor(a.deep_catalog, a.catalog_path);
  SolveFileResult file;
  if (IsStarTable(a.image)) {
    // An .xyls / .axy star list (astrometry.net's, SEP's or image2xy's centroids): no pixels,
    // no header hints; the size from the table or --image-size.
    StarTableOptions table_options;
    if (!a.image_size.empty()) {
      const std::vector<std::string> parts = Split(a.image_size, ',');
      SKYREG_REQUIRE(parts.size() == 2, "--image-size: expected W,H in pixels, got \"" << a.image_size << "\"");
      const long long w = ParseInt(Trim(parts[0]), "--image-size width");
      const long long h = ParseInt(Trim(parts[1]), "--image-size height");
      SKYREG_REQUIRE(w >= 1 && h >= 1 && w <= 1000000 && h <= 1000000,
                     "--image-size: expected 1..1000000 pixels each way, got \"" << a.image_size << "\"");
      table_options.width = static_cast<int>(w);
      table_options.height = static_cast<int>(h);
    }
    const StarTable table = ReadStarTable(a.image, table_options);
    file = SolveStarList(table.detection, a.image, hints, catalog, options);
  } else {
    SKYREG_REQUIRE(a.image_size.empty(), "--image-size is for a star list (.xyls / .axy table); "
                                             << a.image << " is an image, whose size is its own");
    file = SolveFile(a.image, hints, catalog, options);
  }
  for (const std::string& w : file.result.warnings) std::cerr << "skyreg solve: warning: " << w << "\n";
  if (a.json_out == "-") std::cout << DumpJson(file.document, 2) << "\n";
  if (!a.quiet && a.json_out != "-") PrintSummary(file);
  return file.result.solved ? kExitOk : kExitNotSolved;
}

}  // namespace

void AddSolveCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<SolveArgs>();
  CLI::App* sub = app.add_subcommand(
      "solve",
      "Identify the stars of one image and solve its camera (attitude, focal length, parity).\n"
      "Hints not given here are read from the FITS header (DATE-OBS, SITELAT/SITELONG/SITEELEV,\n"
      "OBJCTAZ/OBJCTALT/OBJCTROL, OBJCTRA/OBJCTDEC, FOCALLEN, XPIXSZ, PRESSURE/AMBTEMP/HUMIDITY).\n"
      "A star list (.xyls/.axy) is solved from its centroids (no overlay or FITS copy).\n"
      "JSON schema: docs/solve.md. Exit 0 solved, 1 not solved, 2 error.");
  sub->add_option("image", args->image,
                  "Image file (FITS, TIFF, PNG, JPEG, raw), or a star list: an astrometry.net .xyls/.axy FITS "
                  "table of X, Y (1-based) and optional FLUX, brightest first")
      ->required()
      ->check(InputPath("image"));
  // The hints (solve/hints.h; the keys of a manifest line's "hints" and of Python's hints=).
  struct HintFlag {
    const char* flag;
    const char* help;
    CLI::Validator check;
    bool number;
  };
  const HintFlag hint_flags[] = {
      {"--site", "Site LON,LAT,H: degrees east-positive, degrees, metres", SiteList(), false},
      {"--time", "Exposure time, UTC ISO 8601 (2016-12-07T15:09:29Z)", NonEmpty(), false},
      {"--pointing-azel", "Reported mount pointing AZ,EL,ROLL in degrees (docs/conventions.md)", AzElRollList(), false},
      {"--pointing-radec", "Reported equatorial pointing RA,DEC,ROLL in degrees (ICRS)", RaDecRollList(), false},
      {"--focal-mm", "Nominal focal length, mm (> 0)", Positive(1e6), true},
      {"--pixel-um", "Pixel pitch, micrometres (> 0)", Positive(1e4), true},
      {"--projection", "Lens projection: perspective (default), equidistant, equisolid, stereographic or orthographic (a fisheye's nominal camera)", CLI::IsMember({"perspective", "equidistant", "equisolid", "stereographic", "orthographic"}), false},
      {"--pressure-hpa", "Pressure for refraction, hPa (0 = off; not given, and no PRESSURE card: the standard atmosphere at the site's height, refraction scale fitted)", FiniteIn(0, 1500), true},
      {"--temperature-c", "Temperature, deg C (default 10)", FiniteIn(-150, 200), true},
      {"--humidity", "Relative humidity 0..1 (default 0.5)", FiniteIn(0, 1), true},
      {"--wavelength-um", "Effective wavelength, um (0.55)", FiniteIn(0.1, 1e6), true},
      {"--dut1-s", "UT1-UTC, seconds (default 0)", FiniteIn(-1, 1), true},
  };
  for (const HintFlag& h : hint_flags) {
    const std::string flag = h.flag;
    CLI::Option* option = sub->add_option_function<std::string>(
        flag, [args, flag](const std::string& text) { args->hint_text[flag] = text; }, h.help);
    option->check(h.check);
    if (h.number) option->type_name("FLOAT");
  }
  // The solve options (mode, tolerances, limits, threshold, --calibrate/--no-calibrate): one
  // flag per row of solve/solve_options_table.h.
  AddSolveOptionFlags(sub, &args->options.solve);
  sub->add_option("--hdu", args->options.hdu, "FITS HDU, 1-based (0 = first image HDU)")
      ->check(IntIn(0, 100000));
  sub->add_option("--catalog", args->catalog_path,
                  "Star catalogue file (default: KStars stars.dat, cached)")
      ->check(NonEmpty())
      ->check(InputPath("--catalog"));
  AddDeepCatalogOption(sub, &args->deep_catalog);
  sub->add_option("--json", args->json_out, "Write the result as JSON to this file (- = stdout)")
      ->check(OutputPath("--json", true));
  sub->add_option("--wcs", args->wcs_out,
                  "Write a FITS WCS header (.wcs) of the solution: TAN-SIP, or "
                  "ZPN/ZEA/ARC/STG/SIN-SIP for a fisheye or a lens TAN-SIP cannot hold")
      ->check(OutputPath("--wcs"));
  sub->add_option("--write-fits", args->write_fits,
                  "Write a copy of the (FITS) image with the WCS in its header")
      ->check(OutputPath("--write-fits"));
  sub->add_option("--overlay", args->overlay_out,
                  "Write a PNG: identified stars, outliers, the quad, residuals magnified; the horizon, altitude circles and the brightest named stars; a --mask's part at half brightness")
      ->check(OutputPath("--overlay"));
  sub->add_option("--maps", args->maps_out,
                  "Write per-pixel sky maps (FITS image extensions AZ, EL: observed, refraction "
                  "included; RA, DEC: ICRS; degrees, NaN outside the usable frame), when solved")
      ->check(OutputPath("--maps"));
  AddSkyMaskOption(sub, &args->mask, "masked pixels are never detected nor fitted");
  sub->add_option("--image-size", args->image_size,
                  "W,H: the image size of a star list whose table has no IMAGEW/IMAGEH (pixels)")
      ->type_name("W,H");
  sub->add_flag("--blind", args->blind,
                "Identify without hints (pattern index over the whole sky; = --mode blind): "
                "parity, roll and focal length unknown; taken automatically when the image has "
                "no pointing or focal-length hint");
  sub->add_flag("--ignore-header", [args](int64_t) { args->options.use_header_hints = false; },
                "Do not take hints from the FITS header (only those given here)");
  sub->add_flag("--quiet", args->quiet, "No summary on stdout");
  sub->callback([args, &exit_code]() { exit_code = RunSolve(*args); });
}

}  // namespace skyreg::cli
