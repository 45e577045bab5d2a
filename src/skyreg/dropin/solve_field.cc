// skyreg/dropin/solve_field.cc: see solve_field.h.
#include "skyreg/dropin/solve_field.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "skyreg/calibrate/wcs.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/dropin/star_table.h"
#include "skyreg/dropin/text_output.h"
#include "skyreg/dropin/wcs_info.h"
#include "skyreg/image/image_io.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/solve.h"
#include "skyreg/solve/catalog_depth.h"
#include "skyreg/solve/solve_file.h"
#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"
#include "skyreg/util/strings.h"
#include "skyreg/version.h"

namespace skyreg {
namespace {

namespace fs = std::filesystem;

// solve-field's options that take a value: short letter -> long name (augment-xylist's and
// solve-field's option table; only the names, to know what to skip).
const std::map<std::string, std::string> kShortValued = {
    {"L", "scale-low"}, {"H", "scale-high"}, {"u", "scale-units"}, {"3", "ra"}, {"4", "dec"},
    {"5", "radius"}, {"W", "wcs"}, {"S", "solved"}, {"C", "cancel"}, {"D", "dir"}, {"o", "out"},
    {"z", "downsample"}, {"l", "cpulimit"}, {"N", "new-fits"}, {"R", "rdls"}, {"M", "match"},
    {"B", "corr"}, {"U", "index-xyls"}, {"s", "sort-column"}, {"w", "width"}, {"e", "height"},
    {"X", "x-column"}, {"Y", "y-column"}, {"d", "depth"}, {"t", "tweak-order"}, {"k", "keep-xylist"},
    {"c", "code-tolerance"}, {"m", "temp-dir"}, {"6", "extension"}, {"F", "fields"}, {"P", "pnm"},
    {"V", "verify"}, {"E", "pixel-error"}, {"b", "backend-config"}, {"A", "axy"}, {"i", "scamp"},
    {"Q", "quad-size-min"}, {"q", "quad-size-max"}, {"I", "index-rdls"}, {"j", "scamp-config"}};
const std::set<std::string> kLongValued = {
    "scale-low", "scale-high", "scale-units", "ra", "dec", "radius", "wcs", "solved", "cancel", "dir",
    "out", "downsample", "cpulimit", "new-fits", "rdls", "match", "corr", "index-xyls", "sort-column",
    "width", "height", "x-column", "y-column", "depth", "tweak-order", "keep-xylist", "code-tolerance",
    "temp-dir", "extension", "fields", "pnm", "verify", "pixel-error", "backend-config", "config", "axy",
    "scamp", "scamp-config", "objs", "odds-to-solve", "odds-to-tune-up", "odds-to-keep", "odds-to-reject",
    "uniformize", "parity", "crpix-x", "crpix-y", "sigma", "nsigma", "plot-scale", "plot-bg", "kmz",
    "quad-size-min", "quad-size-max", "index-rdls", "verify-ext", "source-extractor-config",
    "source-extractor-path", "ra-col", "dec-col", "cancel-file"};
// Short flags (no value): letter -> long name.
const std::map<char, std::string> kShortFlags = {
    {'O', "overwrite"}, {'p', "no-plots"}, {'T', "no-tweak"}, {'r', "resort"}, {'a', "sort-ascending"},
    {'v', "verbose"}, {'h', "help"}, {'G', "guess-scale"}, {'J', "skip-solved"}, {'K', "continue"},
    {'y', "no-verify-uniformize"}, {'2', "no-fits2fits"}, {'8', "invert"}};

std::optional<double> Number(const std::string& name, const std::string& text, SolveFieldArgs* a) {
  try {
    return ParseDouble(text, "--" + name);
  } catch (const InputError&) {
    a->warnings.push_back("--" + name + " " + text + ": not a number, ignored");
    return std::nullopt;
  }
}

std::optional<int> Count(const std::string& name, const std::string& text, SolveFieldArgs* a) {
  const std::optional<double> n = Number(name, text, a);
  if (n && *n >= 1 && *n <= 1e7 && *n == std::floor(*n)) return static_cast<int>(*n);
  if (n) a->warnings.push_back("--" + name + " " + text + ": not a count, ignored");
  return std::nullopt;
}

void SetValued(const std::string& name, const std::string& value, SolveFieldArgs* a) {
  if (name == "scale-low") a->scale_low = Number(name, value, a);
  else if (name == "scale-high") a->scale_high = Number(name, value, a);
  else if (name == "scale-units") a->scale_units = value;
  else if (name == "ra") a->ra_deg = Number(name, value, a);
  else if (name == "dec") a->dec_deg = Number(name, value, a);
  else if (name == "radius") a->radius_deg = Number(name, value, a);
  else if (name == "objs") a->objs = Count(name, value, a);
  else if (name == "width") a->width = Count(name, value, a);
  else if (name == "height") a->height = Count(name, value, a);
  else if (name == "wcs") a->wcs = value;
  else if (name == "solved") a->solved = value;
  else if (name == "new-fits") a->new_fits = value;
  else if (name == "corr") a->corr = value;
  else if (name == "rdls") a->rdls = value;
  else if (name == "cancel" || name == "cancel-file") a->cancel = value;
  else if (name == "dir") a->dir = value;
  else if (name == "out") a->out = value;
  else if (name == "x-column") a->x_column = value;
  else if (name == "y-column") a->y_column = value;
  else if (name == "sort-column") a->sort_column = value;
  else a->ignored.push_back("--" + name + " " + value);
}

void SetFlag(const std::string& name, SolveFieldArgs* a) {
  if (name == "overwrite") a->overwrite = true;
  else if (name == "sort-ascending") a->sort_ascending = true;
  else if (name == "version") a->version = true;
  else if (name == "help") a->help = true;
  else if (name == "crpix-center") a->crpix_center = true;
  else if (name == "no-plots" || name == "no-verify" || name == "temp-axy" ||
           name == "no-remove-lines" || name == "no-background-subtraction" || name == "fits-image" ||
           name == "verbose" || name == "no-tweak" || name == "resort" || name == "no-fits2fits") {
    // Accepted: nothing to do differently (solve_field.h).
  } else {
    a->ignored.push_back("--" + name);
  }
}

// The field width range (deg, across the image's larger side) of a scale hint.
std::optional<std::pair<double, double>> FovRange(const SolveFieldArgs& a, int width, int height) {
  if (!a.scale_low && !a.scale_high) return std::nullopt;
  double lo = a.scale_low.value_or(0), hi = a.scale_high.value_or(0);
  if (hi <= 0) hi = lo;
  if (lo <= 0) lo = hi;
  if (!(lo > 0 && hi >= lo)) return std::nullopt;
  const double larger = std::max(width, height);
  double factor = 0;  // deg across the larger side per unit
  const std::string& u = a.scale_units;
  if (u == "degwidth" || u == "degw" || u == "dw") factor = larger / width;
  else if (u == "arcminwidth" || u == "amw") factor = larger / width / 60;
  else if (u == "arcsecperpix" || u == "app") factor = larger / 3600;
  else if (u == "arcminperpix" || u == "amp") factor = larger / 60;
  else if (u == "focalmm") {
    // A 35 mm-equivalent focal length: a 36 mm wide frame. Larger f is a smaller field.
    const double lo_deg = 2 * std::atan(18 / hi) * 180 / M_PI, hi_deg = 2 * std::atan(18 / lo) * 180 / M_PI;
    return std::make_pair(lo_deg * larger / width, hi_deg * larger / width);
  } else {
    return std::nullopt;
  }
  return std::make_pair(lo * factor, hi * factor);
}

std::string OutputPath(const std::string& option, const fs::path& dir, const std::string& base,
                       const std::string& extension) {
  if (option == "none") return "";
  if (!option.empty()) return option;
  return (dir / (base + extension)).string();
}

}  // namespace

SolveFieldArgs ParseSolveFieldArgs(const std::vector<std::string>& argv) {
  SolveFieldArgs a;
  if (argv.size() <= 1) a.help = true;
  for (size_t i = 1; i < argv.size(); ++i) {
    const std::string& arg = argv[i];
    if (arg.size() >= 2 && arg[0] == '-' && arg[1] == '-') {
      std::string name = arg.substr(2), value;
      const size_t eq = name.find('=');
      const bool inline_value = eq != std::string::npos;
      if (inline_value) {
        value = name.substr(eq + 1);
        name = name.substr(0, eq);
      }
      if (kLongValued.count(name) != 0) {
        if (!inline_value) {
          if (i + 1 >= argv.size()) {
            a.warnings.push_back(arg + ": no value");
            continue;
          }
          value = argv[++i];
        }
        SetValued(name, value, &a);
      } else {
        SetFlag(name, &a);
      }
    } else if (arg.size() >= 2 && arg[0] == '-') {
      // Short options: a cluster of flags ("-vv", "-Op"), or one valued option ("-L 1", "-L1").
      for (size_t k = 1; k < arg.size(); ++k) {
        const std::string letter(1, arg[k]);
        const auto valued = kShortValued.find(letter);
        if (valued != kShortValued.end()) {
          std::string value = arg.substr(k + 1);
          if (value.empty()) {
            if (i + 1 >= argv.size()) {
              a.warnings.push_back(arg + ": no value");
              break;
            }
            value = argv[++i];
          }
          SetValued(valued->second, value, &a);
          break;
        }
        const auto flag = kShortFlags.find(arg[k]);
        if (flag != kShortFlags.end()) SetFlag(flag->second, &a);
        else a.ignored.push_back("-" + letter);
      }
    } else {
      a.inputs.push_back(arg);
    }
  }
  if (a.inputs.empty() && !a.version) a.help = true;
  return a;
}

std::string SolveFieldHelp() {
  return
      "solve-field (skyreg's solver behind astrometry.net's command line; docs/dropin.md)\n"
      "Usage: solve-field [options] IMAGE-or-XYLS ...\n"
      "  -L/--scale-low, -H/--scale-high, -u/--scale-units degwidth|arcminwidth|arcsecperpix|arcminperpix|focalmm\n"
      "  -3/--ra, -4/--dec, -5/--radius (deg)  accepted; the search covers the whole sky\n"
      "  --objs N                 detections used for identification\n"
      "  -W/--wcs F, -S/--solved F, -N/--new-fits F, -B/--corr F, -R/--rdls F  (\"none\" = not written)\n"
      "  -D/--dir DIR, -o/--out BASE, -O/--overwrite, -C/--cancel F\n"
      "  --width W --height H --x-column X --y-column Y --sort-column C [--sort-ascending]  (star lists)\n"
      "  --version\n"
      "Other solve-field options are accepted and have no effect. Exit 0 (solved or not, as solve-field).\n";
}

SolveFieldRun RunSolveField(const SolveFieldArgs& args,
                            const Catalog* given_catalog,
                            const std::optional<std::vector<std::filesystem::path>>& deeper_catalogs) {
  SolveFieldRun run;
  std::vector<std::string>& out = run.lines;
  out = ArgumentReport(args.warnings, args.ignored);
  auto cancelled = [&args]() {
    std::error_code ec;
    return !args.cancel.empty() && args.cancel != "none" && fs::exists(args.cancel, ec);
  };
  std::optional<Catalog> loaded;
  const Catalog* catalog = given_catalog;
  for (const std::string& input : args.inputs) {
    if (cancelled()) {
      out.push_back("Cancel file " + args.cancel + " exists: stopping.");
      break;
    }
    const fs::path in(input);
    const fs::path dir = args.dir.empty() ? in.parent_path() : fs::path(args.dir);
    const std::string base = args.out.empty() ? in.stem().string() : args.out;
    const std::string wcs_path = OutputPath(args.wcs, dir, base, ".wcs");
    const std::string solved_path = OutputPath(args.solved, dir, base, ".solved");
    const std::string new_path = OutputPath(args.new_fits, dir, base, ".new");
    const std::string corr_path = OutputPath(args.corr, dir, base, ".corr");
    const std::string rdls_path = OutputPath(args.rdls, dir, base, ".rdls");
    std::error_code ec;
    if (!args.overwrite && !wcs_path.empty() && fs::exists(wcs_path, ec)) {
      out.push_back("Output file already exists: \"" + wcs_path + "\".  Use the --overwrite flag to overwrite existing files.");
      continue;
    }
    // Read the input: a star list (FITS binary table) or an image.
    std::optional<StarTable> table;
    Image image;
    SolveHints hints;
    ImageFormat format = ImageFormat::kUnknown;
    try {
      if (IsStarTable(input)) {
        StarTableOptions o;
        o.x_column = args.x_column;
        o.y_column = args.y_column;
        o.sort_column = args.sort_column;
        o.sort_ascending = args.sort_ascending;
        if (args.width) o.width = *args.width;
        if (args.height) o.height = *args.height;
        table = ReadStarTable(input, o);
        out.push_back("Reading star list \"" + input + "\": " + std::to_string(table->detection.stars.size()) +
                      " stars, image " + std::to_string(table->width) + " x " + std::to_string(table->height));
      } else {
        format = ProbeImage(input);
        image = ReadImage(input);
        try {
          hints = HintsForImageFile(SolveHints{}, input);
        } catch (const InputError& e) {
          out.push_back(std::string("Warning: header hints not used: ") + e.what());
        }
        out.push_back("Reading image \"" + input + "\": " + std::to_string(image.width) + " x " +
                      std::to_string(image.height));
      }
    } catch (const InputError& e) {
      out.push_back(std::string("ERROR: ") + e.what());
      out.push_back("Did not solve (or no WCS file was written).");
      continue;
    }
    if (catalog == nullptr) catalog = &loaded.emplace(LoadDefaultCatalog());
    const int width = table ? table->width : image.width;
    const int height = table ? table->height : image.height;
    SolveFileOptions options;
    options.solve.mode = SolveMode::kBlind;
    options.always_fit_wcs = true;
    options.use_header_hints = false;
    options.wcs.reference_at_centre = args.crpix_center;
    // The default catalogue's blind search failing on a narrow field tries the installed
    // deeper catalogues (solve/catalog_depth.h: Debian's Tycho-2 index files, the very files
    // astrometry.net itself would use here).
    if (deeper_catalogs) {
      options.deeper_catalogs = *deeper_catalogs;
    } else if (given_catalog == nullptr) {
      options.deeper_catalogs = InstalledDeeperCatalogs();
    }
    if (!table) options.overlay_path = args.overlay;
    options.overlay.max_side_px = args.overlay_max_side_px;
    if (args.objs) options.solve.max_observed_stars = *args.objs;
    const auto fov = FovRange(args, width, height);
    auto solve = [&]() {
      SolveFileResult file;
      if (table) {
        file.image_path = input;
        file.result = SolveDetections(table->detection, width, height, SolveHints{}, *catalog, options.solve);
        if (file.result.solved) {
          file.wcs = FitSolutionWcs(file.result, options.wcs);
          file.has_wcs = true;
        }
        return file;
      }
      return SolveLoadedImage(image, input, hints, *catalog, options);
    };
    if (fov) {
      options.solve.fov_min_deg = std::max(0.0, fov->first * 0.98);
      options.solve.fov_max_deg = std::min(179.0, fov->second * 1.02);
    }
    SolveFileResult file = solve();
    if (!file.result.solved && fov) {
      out.push_back("Not solved within the scale range (" + file.result.summary.reason + "); trying every scale.");
      options.solve.fov_min_deg = options.solve.fov_max_deg = 0;
      file = solve();
    }
    out.push_back(file.result.summary.BriefReport());
    if (!file.result.solved || !file.has_wcs) {
      out.push_back("Did not solve (or no WCS file was written).");
      continue;
    }
    if (cancelled()) {
      out.push_back("Cancel file " + args.cancel + " exists: stopping.");
      break;
    }
    if (!wcs_path.empty()) WriteWcsHeader(wcs_path, file.wcs);
    if (!solved_path.empty()) WriteTextFile(solved_path, std::string(1, '\x01'), "solved file");
    if (!new_path.empty()) {
      if (format == ImageFormat::kFits) {
        AddWcsToFits(input, new_path, file.wcs);
      } else if (!table) {
        // TIFF, PNG, JPEG, raw: the image skyreg solved (float luminance, row 0 = FITS row 1,
        // the WCS's own pixels) as a FITS file with the WCS, written whole or not at all.
        OutputFile output(new_path, "new FITS file");
        WriteFitsF32(output.temporary(), image);
        AddWcsToFits(output.temporary().string(), output.temporary().string(), file.wcs);
        output.Commit();
      }
    }
    // The catalogue the result indexes (a narrow field's blind retry may have used a deeper one).
    const Catalog& used = file.catalog_used != nullptr ? *file.catalog_used : *catalog;
    run.catalog_used = &used;
    if (!corr_path.empty()) WriteCorrTable(corr_path, file.result, file.wcs, used);
    if (!rdls_path.empty()) WriteRdlsTable(rdls_path, file.result, file.wcs, used);
    {
      int matched = 0;
      for (const SolvedStar& star : file.result.stars) matched += star.outlier ? 0 : 1;
      const FieldInfo info = FieldInfoFromCards(file.wcs.HeaderCards(), input);
      char text[200];
      std::snprintf(text, sizeof text, "Matched %d stars: RMS %.3f pixels = %.3f arcsec.", matched,
                    file.result.summary.rms_residual_px, file.result.summary.rms_residual_px * info.pixscale_arcsec);
      out.push_back(text);
    }
    out.push_back("Field 1 solved: writing to file " + (solved_path.empty() ? std::string("(none)") : solved_path) +
                  " to indicate this.");
    out.push_back("Field: " + input);
    for (const std::string& line : SolveFieldReportLines(FieldInfoFromCards(file.wcs.HeaderCards(), input))) {
      out.push_back(line);
    }
    ++run.solved;
  }
  return run;
}

}  // namespace skyreg
