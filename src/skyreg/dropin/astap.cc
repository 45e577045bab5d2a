// skyreg/dropin/astap.cc: see astap.h.
#include "skyreg/dropin/astap.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "skyreg/calibrate/wcs.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/dropin/astap_solution.h"
#include "skyreg/dropin/text_output.h"
#include "skyreg/image/image_io.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/catalog_depth.h"
#include "skyreg/solve/solve_file.h"
#include "skyreg/util/error.h"
#include "skyreg/util/strings.h"

namespace skyreg {
namespace {

namespace fs = std::filesystem;

// ASTAP's options that take a value (its usage text); every other "-name" is a flag.
const std::set<std::string> kValued = {"f", "r", "fov", "ra", "spd", "z", "s", "t", "m", "speed",
                                       "o", "d", "D", "analyse", "extract"};
const std::set<std::string> kFlags = {"wcs", "sip", "log", "update", "progress", "check", "h", "help"};

std::optional<double> Number(const std::string& name, const std::string& text, AstapArgs* a) {
  try {
    return ParseDouble(text, "-" + name);
  } catch (const InputError&) {
    a->warnings.push_back("-" + name + " " + text + ": not a number, ignored");
    return std::nullopt;
  }
}

}  // namespace

AstapArgs ParseAstapArgs(const std::vector<std::string>& argv) {
  AstapArgs a;
  for (size_t i = 0; i < argv.size(); ++i) a.command_line += (i ? " " : "") + argv[i];
  if (argv.size() <= 1) a.help = true;
  for (size_t i = 1; i < argv.size(); ++i) {
    const std::string& arg = argv[i];
    if (arg.size() < 2 || arg[0] != '-') {
      a.ignored.push_back(arg);
      continue;
    }
    const std::string name = arg.substr(arg[1] == '-' ? 2 : 1);
    if (kFlags.count(name) != 0) {
      if (name == "wcs") a.wcs_fits = true;
      if (name == "sip") a.sip = true;
      if (name == "log") a.log = true;
      if (name == "update") a.update = true;
      if (name == "h" || name == "help") a.help = true;
      continue;
    }
    if (kValued.count(name) == 0) {
      a.ignored.push_back(arg);
      continue;
    }
    // A valued option with nothing after it (or another option after it, as "-speed -f"):
    // no value. Numbers may be negative ("-ra -1" is still a value).
    const bool has_value = i + 1 < argv.size() &&
                           (argv[i + 1].empty() || argv[i + 1][0] != '-' ||
                            (argv[i + 1].size() > 1 && (std::isdigit(static_cast<unsigned char>(argv[i + 1][1])) || argv[i + 1][1] == '.')));
    if (!has_value) {
      if (name == "speed") a.speed = "auto";
      continue;
    }
    const std::string value = argv[++i];
    if (name == "f") a.image = value;
    else if (name == "o") a.output_base = value;
    else if (name == "d") a.database = value;
    else if (name == "speed") a.speed = value;
    else if (name == "r") a.radius_deg = Number(name, value, &a);
    else if (name == "fov") a.fov_height_deg = Number(name, value, &a);
    else if (name == "ra") a.ra_hours = Number(name, value, &a);
    else if (name == "spd") a.spd_deg = Number(name, value, &a);
    else if (name == "z" || name == "s") {
      const std::optional<double> n = Number(name, value, &a);
      if (n && *n >= 0 && *n < 1e6 && *n == std::floor(*n)) {
        (name == "z" ? a.downsample : a.max_stars) = static_cast<int>(*n);
      } else if (n) {
        a.warnings.push_back("-" + name + " " + value + ": not a count, ignored");
      }
    } else {
      a.ignored.push_back(arg + " " + value);  // -t, -m, -D, -analyse, -extract
    }
  }
  if (a.image.empty() && !a.help) a.help = true;
  return a;
}

std::string AstapHelp() {
  return
      "astap_cli (skyreg's solver behind ASTAP's command line)\n"
      "Usage:\n"
      "-f  filename  {fits, tiff, png, jpg files}\n"
      "-r  radius_area_to_search[degrees]  {accepted: skyreg searches the whole sky}\n"
      "-fov height_field[degrees]  {0 is auto; narrows the search, a wrong value is retried without}\n"
      "-ra  center_right_ascension[hours]  {accepted, not needed}\n"
      "-spd center_south_pole_distance[degrees]  {accepted, not needed}\n"
      "-s  max_number_of_stars  {detections used for identification}\n"
      "-z  downsample_factor  {accepted, no effect}\n"
      "-d  path {a star catalogue file, or a directory holding stars.dat; default: KStars' stars.dat}\n"
      "-o  file {Name the output files with this base path & file name}\n"
      "-sip     {accepted: SIP terms are written when the lens needs them}\n"
      "-speed mode[auto/slow] {accepted, no effect}\n"
      "-wcs  {Write a .wcs file in similar format as Astrometry.net. Else text style.}\n"
      "-log   {Write the solver log to file}\n"
      "-update  {update the FITS header with the found solution (FITS input only)}\n"
      "Exit codes: 0 solved, 1 no solution, 2 not enough stars, 16 error reading image file,\n"
      "32 no star database found, 33 error reading star database. The .ini is always written.\n";
}

AstapRunResult RunAstap(const AstapArgs& args) {
  AstapRunResult run;
  std::vector<std::string>& log = run.messages;
  log = ArgumentReport(args.warnings, args.ignored);
  // BASE: -o, else the image; the extension replaced (ASTAP's ChangeFileExt).
  const fs::path base = args.output_base.empty() ? fs::path(args.image) : fs::path(args.output_base);
  run.ini_path = fs::path(base).replace_extension(".ini").string();
  const std::string wcs_path = fs::path(base).replace_extension(".wcs").string();
  if (args.log) run.log_path = fs::path(base).replace_extension(".log").string();
  AstapIniExtras extras;
  extras.command_line = args.command_line;
  std::vector<std::string> warnings;

  auto finish = [&](int exit_code, const AstapSolution* solution) {
    run.exit_code = exit_code;
    extras.exit_code = exit_code;
    std::string warning;
    for (const std::string& w : warnings) warning += (warning.empty() ? "" : " ") + w;
    extras.warning = warning;
    WriteTextFile(run.ini_path, FormatAstapIni(solution, extras), "ASTAP .ini");
    if (!AstapErrorText(exit_code).empty()) log.push_back("Error: " + AstapErrorText(exit_code));
    if (!run.log_path.empty()) {
      std::string text;
      for (const std::string& m : log) text += m + "\n";
      WriteTextFile(run.log_path, text, "ASTAP .log");
    }
    return run;
  };

  // The image first (ASTAP loads it before it looks for its database).
  Image image;
  SolveHints hints;
  ImageFormat format = ImageFormat::kUnknown;
  try {
    format = ProbeImage(args.image);
    image = ReadImage(args.image);
  } catch (const InputError& e) {
    log.push_back(e.what());
    return finish(16, nullptr);
  }
  try {
    hints = HintsForImageFile(SolveHints{}, args.image);
  } catch (const InputError& e) {
    log.push_back(std::string("Warning: header hints not used: ") + e.what());
  }
  log.push_back(args.image + ": " + std::to_string(image.width) + " x " +
                std::to_string(image.height) + " px");

  // The star database.
  fs::path catalog_path = args.database.empty() ? DefaultCatalogPath() : fs::path(args.database);
  std::error_code ec;
  if (fs::is_directory(catalog_path, ec)) catalog_path /= "stars.dat";
  if (!fs::exists(catalog_path, ec)) {
    log.push_back(catalog_path.string() + ": no star catalogue there");
    return finish(32, nullptr);
  }
  Catalog catalog;
  try {
    catalog = LoadCatalogCached(catalog_path, CatalogFormat::kAuto);
  } catch (const InputError& e) {
    log.push_back(e.what());
    return finish(33, nullptr);
  }

  SolveFileOptions options;
  options.solve.mode = SolveMode::kBlind;
  options.always_fit_wcs = true;
  options.use_header_hints = false;  // read above (HintsForImageFile), passed as the caller's
  // Without -d, a narrow field the default catalogue cannot solve tries the installed deeper
  // catalogues (solve/catalog_depth.h; N.I.N.A.'s telescope fields are often under 1 deg).
  if (args.database.empty()) options.deeper_catalogs = InstalledDeeperCatalogs();
  if (args.max_stars && *args.max_stars > 0) options.solve.max_observed_stars = *args.max_stars;
  const double aspect = static_cast<double>(std::max(image.width, image.height)) /
                        std::max(1, image.height);
  const bool fov_hint = args.fov_height_deg && *args.fov_height_deg > 0 && *args.fov_height_deg < 180;
  if (fov_hint) {
    // -fov is the image height; the index searches by the larger side.
    const double width_deg = *args.fov_height_deg * aspect;
    options.solve.fov_min_deg = 0.8 * width_deg;
    options.solve.fov_max_deg = std::min(1.25 * width_deg, 179.0);
  }
  SolveFileResult file = SolveLoadedImage(image, args.image, hints, catalog, options);
  if (!file.result.solved && fov_hint) {
    log.push_back("Not solved with the field height hint (" + file.result.summary.reason +
                  "); searching every field size");
    options.solve.fov_min_deg = options.solve.fov_max_deg = 0;
    file = SolveLoadedImage(image, args.image, hints, catalog, options);
  }
  for (const std::string& w : file.result.warnings) log.push_back("Warning: " + w);
  log.push_back(file.result.summary.BriefReport());
  if (!file.result.solved || !file.has_wcs) {
    const int usable = file.result.summary.used;
    return finish(usable < kAstapMinStars ? 2 : 1, nullptr);
  }
  run.solved = true;
  const AstapSolution solution = AstapSolutionFromWcs(file.wcs);
  const double height_deg = image.height * solution.cdelt2_deg;
  if (fov_hint && (*args.fov_height_deg > 1.05 * height_deg || *args.fov_height_deg < 0.95 * height_deg)) {
    char text[160];
    std::snprintf(text, sizeof text, "Warning scale was inaccurate! Set FOV=%.2fd, scale=%.1f\"",
                  height_deg, solution.cdelt2_deg * 3600);
    warnings.push_back(text);
  }
  char centre[200];
  std::snprintf(centre, sizeof centre, "Solution found: RA %.6f deg, Dec %+.6f deg, %.3f\"/px, rotation %.3f deg%s",
                solution.crval1_deg, solution.crval2_deg, solution.cdelt2_deg * 3600,
                solution.crota2_deg, solution.parity > 0 ? ", mirrored" : "");
  log.push_back(centre);

  if (args.wcs_fits) {
    WriteWcsHeader(wcs_path, file.wcs);
  } else {
    std::string text;
    for (const std::string& card : file.wcs.HeaderCards()) text += card + "\n";
    text += "END\n";
    WriteTextFile(wcs_path, text, "ASTAP .wcs");
  }
  run.wcs_path = wcs_path;
  if (args.update) {
    if (format == ImageFormat::kFits) {
      AddWcsToFits(args.image, args.image, file.wcs);
      log.push_back(args.image + ": header updated with the solution");
    } else {
      log.push_back(args.image + ": -update ignored, the image is not FITS (left as it is)");
    }
  }
  return finish(0, &solution);
}

}  // namespace skyreg
