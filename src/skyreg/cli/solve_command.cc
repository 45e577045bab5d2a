// skyreg solve IMAGE: detect, predict, identify (and calibrate) one image.
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include "skyreg/catalog/catalog.h"
#include "skyreg/cli/command.h"
#include "skyreg/image/image_io.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/solve.h"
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
  double focal_mm = 0, pixel_um = 0;
  double pointing_tol_deg = 1.0;
  double focal_tol = 0.10;
  int parity = 0;
  double pressure_hpa = 0, temperature_c = 10, humidity = 0.5, wavelength_um = 0.55;
  double dut1_s = 0;
  double threshold = 5.0;
  int hdu = 0;
  std::string catalog_path;
  std::string json_out;
  std::string wcs_out;
  std::string write_fits;
  std::string overlay_out;
  bool no_calibrate = false;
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
  h.weather = Weather{a.pressure_hpa, a.temperature_c, a.humidity, a.wavelength_um};
  h.weather.Check();
  h.earth_orientation.dut1_s = a.dut1_s;
  h.earth_orientation.Check();
  return h;
}

void RunSolve(const SolveArgs& a, int& exit_code) {
  SolveHints hints = HintsFromArgs(a);
  if (DetectImageFormat(a.image) == ImageFormat::kFits) {
    hints = MergeHints(hints, HintsFromFitsHeader(ReadFitsHeader(a.image, a.hdu), a.image));
  }
  RequireCompleteHints(hints);
  ReadImageOptions read_options;
  read_options.hdu = a.hdu;
  const Image image = ReadImage(a.image, read_options);
  const Catalog catalog = a.catalog_path.empty() ? LoadDefaultCatalog()
                                                 : LoadCatalogCached(a.catalog_path, CatalogFormat::kAuto);
  SolveOptions options;
  options.detection.threshold_sigma = a.threshold;
  options.pointing_tolerance_deg = a.pointing_tol_deg;
  options.focal_tolerance = a.focal_tol;
  options.parity = a.parity;
  options.calibrate = !a.no_calibrate;
  const SolveResult result = SolveImage(image, hints, catalog, options);
  nlohmann::json doc = SolveResultToJson(result, a.image);
  if (result.solved && (!a.wcs_out.empty() || !a.write_fits.empty())) {
    const ObservedFrame frame(*hints.site, *hints.time, hints.weather, hints.earth_orientation);
    const WcsSolution wcs = FitTanSip(result.intrinsics, result.cam_from_enu, frame);
    doc["wcs"] = {{"sip_order", wcs.sip_order},
                  {"sip_inverse_order", wcs.sip_inverse_order},
                  {"max_residual_px", wcs.max_residual_px},
                  {"check_max_residual_px", wcs.check_max_residual_px},
                  {"meets_tolerance", wcs.meets_tolerance},
                  {"message", wcs.message}};
    if (!a.wcs_out.empty()) WriteWcsHeader(a.wcs_out, wcs);
    if (!a.write_fits.empty()) {
      SKYREG_REQUIRE(DetectImageFormat(a.image) == ImageFormat::kFits,
                     "--write-fits needs a FITS input image, got " << a.image);
      AddWcsToFits(a.image, a.write_fits, wcs);
    }
  }
  if (!a.overlay_out.empty()) WriteSolveOverlay(a.overlay_out, image, result);
  if (!a.json_out.empty()) {
    if (a.json_out == "-") {
      std::cout << doc.dump(2) << "\n";
    } else {
      std::ofstream out(a.json_out);
      SKYREG_REQUIRE(out, a.json_out << ": cannot open for writing");
      out << doc.dump(2) << "\n";
      SKYREG_REQUIRE(out, a.json_out << ": write failed");
    }
  }
  if (!a.quiet && a.json_out != "-") {
    std::cout << a.image << ": " << result.summary.BriefReport() << "\n";
    if (result.solved) {
      const nlohmann::json& att = doc["attitude"];
      const nlohmann::json& cam = doc["camera"];
      std::printf("  boresight  RA %.5f  Dec %+.5f deg   az %.5f  el %.5f  roll %.4f deg\n",
                  att["ra_deg"].get<double>(), att["dec_deg"].get<double>(),
                  att["az_deg"].get<double>(), att["el_deg"].get<double>(),
                  att["roll_deg"].get<double>());
      std::printf("  camera     fx %.1f px  fy %.1f px  parity %+d  pixel %.3f arcsec",
                  cam["fx_px"].get<double>(), cam["fy_px"].get<double>(),
                  cam["parity"].get<int>(), cam["pixel_scale_arcsec"].get<double>());
      if (cam.contains("focal_mm")) std::printf("  focal %.2f mm", cam["focal_mm"].get<double>());
      if (result.calibrated) {
        const nlohmann::json& est = doc["calibration"]["estimates"];
        std::printf("\n  calibrated %s\n", result.calibration.summary.BriefReport().c_str());
        if (est["focal_mm"]["sigma"].is_number()) {
          std::printf("  focal      %.3f +- %.3f mm   boresight +- %.2f arcsec  roll +- %.2f arcsec",
                      est["focal_mm"]["value"].get<double>(), est["focal_mm"]["sigma"].get<double>(),
                      result.calibration.uncertainty.boresight_sigma_arcsec,
                      result.calibration.uncertainty.roll_sigma_arcsec);
        }
      }
      std::printf("\n  timings    detect %.1f  predict %.1f  identify %.1f  calibrate %.1f  total %.1f ms\n",
                  result.timings.detect_ms, result.timings.predict_ms, result.timings.identify_ms,
                  result.timings.calibrate_ms, result.timings.total_ms);
    }
  }
  exit_code = result.solved ? kExitOk : kExitNotSolved;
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
  sub->add_option("--site", args->site, "Site LON,LAT,H: degrees east-positive, degrees, metres");
  sub->add_option("--time", args->time, "Exposure time, UTC ISO 8601 (2016-12-07T15:09:29Z)");
  sub->add_option("--pointing-azel", args->pointing_azel,
                  "Reported mount pointing AZ,EL,ROLL in degrees (docs/conventions.md)");
  sub->add_option("--pointing-radec", args->pointing_radec,
                  "Reported equatorial pointing RA,DEC,ROLL in degrees (ICRS)");
  sub->add_option("--focal-mm", args->focal_mm, "Nominal focal length, mm");
  sub->add_option("--pixel-um", args->pixel_um, "Pixel pitch, micrometres");
  sub->add_option("--pointing-tol-deg", args->pointing_tol_deg,
                  "How far the true pointing may be from the hint, degrees (default 1)");
  sub->add_option("--focal-tol", args->focal_tol,
                  "Allowed relative focal-length error (default 0.10)");
  sub->add_option("--parity", args->parity, "0 solve it (default), 1 normal, -1 mirrored");
  sub->add_option("--pressure-hpa", args->pressure_hpa, "Pressure for refraction, hPa (0 = off)");
  sub->add_option("--temperature-c", args->temperature_c, "Temperature, deg C (default 10)");
  sub->add_option("--humidity", args->humidity, "Relative humidity 0..1 (default 0.5)");
  sub->add_option("--wavelength-um", args->wavelength_um, "Effective wavelength, um (0.55)");
  sub->add_option("--dut1-s", args->dut1_s, "UT1-UTC, seconds (default 0)");
  sub->add_option("--threshold", args->threshold, "Detection threshold, sigma (default 5)");
  sub->add_option("--hdu", args->hdu, "FITS HDU, 1-based (0 = first image HDU)");
  sub->add_option("--catalog", args->catalog_path,
                  "Star catalogue file (default: KStars stars.dat, cached)");
  sub->add_option("--json", args->json_out, "Write the result as JSON to this file (- = stdout)");
  sub->add_option("--wcs", args->wcs_out, "Write a FITS TAN-SIP WCS header (.wcs) of the solution");
  sub->add_option("--write-fits", args->write_fits,
                  "Write a copy of the (FITS) image with the WCS in its header");
  sub->add_option("--overlay", args->overlay_out,
                  "Write a PNG: identified stars, outliers, the quad, residuals magnified");
  sub->add_flag("--no-calibrate", args->no_calibrate,
                "Stop after identification (rotation + scale only, no Ceres refinement)");
  sub->add_flag("--quiet", args->quiet, "No summary on stdout");
  sub->callback([args, &exit_code]() { RunSolve(*args, exit_code); });
}

}  // namespace skyreg::cli
