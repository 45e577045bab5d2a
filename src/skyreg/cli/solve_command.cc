// skyreg solve IMAGE: detect, predict, identify (and calibrate) one image.
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include "skyreg/catalog/catalog.h"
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

namespace skyreg::cli {
namespace {

struct SolveArgs {
  std::string image;
  std::string site, time, pointing_azel, pointing_radec;
  double focal_mm = 0, pixel_um = 0;  // 0 = not given (given values must be > 0)
  Weather weather;                    // library defaults
  EarthOrientation earth_orientation;
  SolveFileOptions options;           // library defaults (solve tolerances, detection, HDU)
  std::string catalog_path;
  std::string json_out;
  std::string wcs_out;
  std::string write_fits;
  std::string overlay_out;
  bool blind = false;
  bool quiet = false;
};

SolveHints HintsFromArgs(const SolveArgs& a) {
  SolveHints h;
  if (!a.site.empty()) {
    std::vector<double> v = ParseDoubleList(a.site, 3, "--site LON,LAT,H");
    Site site{v[0] * kDegToRad, v[1] * kDegToRad, v[2]};
    site.Check();
    h.site = site;
    h.site_source = "--site";
  }
  if (!a.time.empty()) {
    h.time = ParseIsoUtc(a.time);
    h.time_source = "--time";
  }
  SKYREG_REQUIRE(a.pointing_azel.empty() || a.pointing_radec.empty(),
                 "give --pointing-azel or --pointing-radec, not both");
  if (!a.pointing_azel.empty()) {
    std::vector<double> v = ParseDoubleList(a.pointing_azel, 3, "--pointing-azel AZ,EL,ROLL");
    h.mount = MountPointing{v[0] * kDegToRad, v[1] * kDegToRad, v[2] * kDegToRad};
    h.pointing_source = "--pointing-azel";
  }
  if (!a.pointing_radec.empty()) {
    std::vector<double> v = ParseDoubleList(a.pointing_radec, 3, "--pointing-radec RA,DEC,ROLL");
    h.equatorial = EquatorialPointing{v[0] * kDegToRad, v[1] * kDegToRad, v[2] * kDegToRad};
    h.pointing_source = "--pointing-radec";
  }
  if (a.focal_mm > 0) {
    h.focal_mm = a.focal_mm;
    h.focal_source = "--focal-mm";
  }
  if (a.pixel_um > 0) {
    h.pixel_um = a.pixel_um;
    h.pixel_source = "--pixel-um";
  }
  h.weather = a.weather;
  h.weather.Check();
  h.earth_orientation = a.earth_orientation;
  h.earth_orientation.Check();
  return h;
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
  const Catalog catalog = a.catalog_path.empty() ? LoadDefaultCatalog()
                                                 : LoadCatalogCached(a.catalog_path, CatalogFormat::kAuto);
  const SolveFileResult file = SolveFile(a.image, hints, catalog, options);
  for (const std::string& w : file.result.warnings) std::cerr << "skyreg solve: warning: " << w << "\n";
  if (a.json_out == "-") std::cout << file.document.dump(2) << "\n";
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
      "JSON schema: docs/solve.md. Exit 0 solved, 1 not solved, 2 error.");
  sub->add_option("image", args->image, "Image file (FITS, TIFF, PNG, JPEG, raw)")->required();
  sub->add_option("--site", args->site, "Site LON,LAT,H: degrees east-positive, degrees, metres")
      ->check(SiteList());
  sub->add_option("--time", args->time, "Exposure time, UTC ISO 8601 (2016-12-07T15:09:29Z)")
      ->check(NonEmpty());
  sub->add_option("--pointing-azel", args->pointing_azel,
                  "Reported mount pointing AZ,EL,ROLL in degrees (docs/conventions.md)")
      ->check(AzElRollList());
  sub->add_option("--pointing-radec", args->pointing_radec,
                  "Reported equatorial pointing RA,DEC,ROLL in degrees (ICRS)")
      ->check(RaDecRollList());
  sub->add_option("--focal-mm", args->focal_mm, "Nominal focal length, mm (> 0)")
      ->check(Positive(1e6));
  sub->add_option("--pixel-um", args->pixel_um, "Pixel pitch, micrometres (> 0)")
      ->check(Positive(1e4));
  sub->add_option("--pressure-hpa", args->weather.pressure_hpa, "Pressure for refraction, hPa (0 = off)")
      ->check(FiniteIn(0, 1500));
  sub->add_option("--temperature-c", args->weather.temperature_c, "Temperature, deg C (default 10)")
      ->check(FiniteIn(-150, 200));
  sub->add_option("--humidity", args->weather.relative_humidity, "Relative humidity 0..1 (default 0.5)")
      ->check(FiniteIn(0, 1));
  sub->add_option("--wavelength-um", args->weather.wavelength_um, "Effective wavelength, um (0.55)")
      ->check(FiniteIn(0.1, 1e6));
  sub->add_option("--dut1-s", args->earth_orientation.dut1_s, "UT1-UTC, seconds (default 0)")
      ->check(FiniteIn(-1, 1));
  // The solve options (mode, tolerances, limits, threshold, --calibrate/--no-calibrate): one
  // flag per row of solve/solve_options_table.h.
  AddSolveOptionFlags(sub, &args->options.solve);
  sub->add_option("--hdu", args->options.hdu, "FITS HDU, 1-based (0 = first image HDU)")
      ->check(IntIn(0, 100000));
  sub->add_option("--catalog", args->catalog_path,
                  "Star catalogue file (default: KStars stars.dat, cached)")
      ->check(NonEmpty());
  sub->add_option("--json", args->json_out, "Write the result as JSON to this file (- = stdout)")
      ->check(OutputPath("--json", true));
  sub->add_option("--wcs", args->wcs_out, "Write a FITS TAN-SIP WCS header (.wcs) of the solution")
      ->check(OutputPath("--wcs"));
  sub->add_option("--write-fits", args->write_fits,
                  "Write a copy of the (FITS) image with the WCS in its header")
      ->check(OutputPath("--write-fits"));
  sub->add_option("--overlay", args->overlay_out,
                  "Write a PNG: identified stars, outliers, the quad, residuals magnified")
      ->check(OutputPath("--overlay"));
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
