#include "skyreg/solve/solve_file.h"

#include <cmath>

#include "skyreg/image/image_io.h"
#include "skyreg/solve/solve_json.h"
#include "skyreg/solve/stages.h"
#include "skyreg/solve/solve_overlay.h"
#include "skyreg/solve/sky_maps.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/json_fields.h"

namespace skyreg {

void SolveFileOptions::Check() const {
  solve.Check();
  SKYREG_REQUIRE(hdu >= 0, "HDU must be >= 0 (1-based; 0 = the first image HDU), got " << hdu);
  wcs.Check();
  overlay.Check();
}

nlohmann::json WcsSummaryToJson(const WcsSolution& wcs) {
  return {{"projection", wcs.projection},
          {"sip_order", wcs.sip_order},
          {"sip_inverse_order", wcs.sip_inverse_order},
          {"max_residual_px", wcs.max_residual_px},
          {"check_max_residual_px", wcs.check_max_residual_px},
          {"check_rms_residual_px", wcs.check_rms_residual_px},
          {"inverse_max_residual_px", wcs.inverse_max_residual_px},
          {"meets_tolerance", wcs.meets_tolerance},
          {"message", wcs.message}};
}

WcsSolution FitSolutionWcs(const SolveResult& result, const WcsFitOptions& options) {
  SKYREG_CHECK(result.solved, "FitSolutionWcs: the result is not solved");
  if (result.has_horizontal) {
    const SolveHints& h = result.hints;
    SKYREG_CHECK(h.site && h.time, "FitSolutionWcs: horizontal solution without site/time");
    const ObservedFrame frame(*h.site, *h.time, h.weather, h.earth_orientation);
    return FitTanSip(result.intrinsics, result.cam_from_enu, frame, options);
  }
  return FitTanSipIcrs(result.intrinsics, result.cam_from_icrs, result.hints.time, options,
                       result.plane_correction);
}

namespace {

// Everything after the detections are in memory: solve, WCS, document, outputs. `stars`
// holds the image's size in its summary; `image` is the image they came from (for the
// overlay), or null (a star list, or an image already released). `solve_watch` started before
// the detection (the timings' solve_ms covers it).
void SolveAndWrite(const DetectionResult& stars,
                   const Image* image,
                   const std::string& name,
                   const std::filesystem::path* fits_source,
                   const Catalog& catalog,
                   const SolveFileOptions& options,
                   CandidateSource* source,
                   const Stopwatch& solve_watch,
                   SolveFileResult* out) {
  Stopwatch stage = solve_watch;
  out->result = SolveDetections(stars, stars.summary.width, stars.summary.height, out->hints, catalog,
                                options.solve, source);
  // A blind solve that the given catalogue could not identify may be of a field too narrow for
  // it: the detections are tried again against each deeper catalogue's pattern index (the
  // first build of the Tycho-2 index files' takes ~54 s and 3.0 GB; later opens ~0.1 s).
  const Catalog* used = &catalog;
  if (!out->result.solved && out->result.method == "blind-index" && !options.deeper_catalogs.empty() &&
      out->result.summary.detected >= 5 &&
      !(options.solve.fov_min_deg > kBlindDeeperCatalogMaxFovDeg)) {
    const int width = stars.summary.width;
    const int height = stars.summary.height;
    for (const std::filesystem::path& path : options.deeper_catalogs) {
      const Catalog& deep = LoadDeeperCatalog(path);
      Stopwatch index_watch;
      const std::unique_ptr<CandidateSource> deep_source = DefaultCandidateSource(out->hints, options.solve, deep);
      out->timings.index_ms += index_watch.ElapsedMs();
      SolveResult retry =
          SolveDetections(out->result.detection, width, height, out->hints, deep, options.solve, deep_source.get());
      if (retry.solved) {
        out->result = std::move(retry);
        out->catalog.deeper_used = true;
        out->catalog.deeper_path = path.string();
        out->catalog.blind_retry = true;
        used = &deep;
        break;
      }
      out->result.summary.reason += "; with " + path.string() + ": " + retry.summary.reason;
    }
  }
  out->catalog_used = used;
  out->timings.solve_ms = stage.ElapsedMs();
  if (!out->result.solved && !out->catalog.shortfall.empty()) {
    out->result.summary.reason += "; " + out->catalog.shortfall;
  }
  out->document = SolveResultToJson(out->result, name);
  out->document["catalog"] = CatalogChoiceToJson(out->catalog);
  const bool want_wcs = !options.wcs_path.empty() || !options.fits_out_path.empty() ||
                        options.always_fit_wcs;
  if (out->result.solved && want_wcs) {
    stage.Restart();
    out->wcs = FitSolutionWcs(out->result, options.wcs);
    out->has_wcs = true;
    out->timings.wcs_ms = stage.ElapsedMs();
    out->document["wcs"] = WcsSummaryToJson(out->wcs);
  }
  stage.Restart();
  if (out->has_wcs && !options.wcs_path.empty()) WriteWcsHeader(options.wcs_path.string(), out->wcs);
  if (out->has_wcs && !options.fits_out_path.empty()) {
    SKYREG_REQUIRE(fits_source != nullptr, options.fits_out_path.string()
                                               << ": a FITS copy with the WCS needs a FITS input "
                                                  "file, got "
                                               << name);
    AddWcsToFits(fits_source->string(), options.fits_out_path.string(), out->wcs);
  }
  if (!options.overlay_path.empty() && image != nullptr) {
    // `image` is the frame as read, before the sky mask (callers below): the overlay shades the
    // masked part and names no star behind it.
    SolveOverlayOptions overlay = options.overlay;
    if (options.sky_mask) overlay.sky_mask = options.sky_mask.get();
    WriteSolveOverlay(options.overlay_path, *image, out->result, used, overlay);
  }
  if (out->result.solved && !options.maps_path.empty()) {
    Stopwatch maps_watch;
    const SkyMaps maps = ComputeSkyMaps(out->result);
    WriteSkyMaps(options.maps_path, out->result, maps);
    nlohmann::json planes = nlohmann::json::array();
    if (maps.has_horizontal) planes = {"AZ", "EL"};
    planes.push_back("RA");
    planes.push_back("DEC");
    out->document["maps"] = {{"path", options.maps_path.string()},
                             {"planes", planes},
                             {"pixels_defined", maps.n_defined},
                             {"time_ms", maps_watch.ElapsedMs()}};
    if (maps.has_horizontal) out->document["maps"]["pixels_above_horizon"] = maps.n_above_horizon;
  }
  out->timings.write_ms = stage.ElapsedMs();
}

// The catalogue for the frame: a hinted solve of a field the given catalogue is too shallow for
// takes a deeper one (solve/catalog_depth.h); a blind one keeps the given catalogue.
const Catalog& CatalogForFrame(const Catalog& given, const SolveFileOptions& options, int width, int height,
                               SolveFileResult* out) {
  if (!HintedSolveFor(out->hints, options.solve)) {
    out->catalog = CatalogChoice();
    out->catalog.given_path = given.Info().path;
    return given;
  }
  return *ChooseCatalogForField(given, out->hints, width, height, options.deeper_catalogs,
                                options.min_catalog_stars_in_field, &out->catalog);
}

// The document's file-level timings, then the JSON output (last, so it holds them).
void FinishDocument(const SolveFileOptions& options, double total_ms, SolveFileResult* out) {
  out->timings.total_ms = total_ms;
  nlohmann::json& t = out->document["timings_ms"];
  t["read"] = out->timings.read_ms;
  t["index"] = out->timings.index_ms;
  t["wcs"] = out->timings.wcs_ms;
  t["write"] = out->timings.write_ms;
  t["file_total"] = out->timings.total_ms;
  if (options.sky_mask) {
    out->document["sky_mask"] = {{"width_px", options.sky_mask->width},
                                 {"height_px", options.sky_mask->height},
                                 {"masked_px", options.sky_mask->masked_px},
                                 {"masked_fraction", options.sky_mask->MaskedFraction()}};
  }
  if (!options.json_path.empty()) WriteFileAtomically(options.json_path, DumpJson(out->document, 2) + "\n");
}

}  // namespace

SolveFileResult SolveFile(const std::filesystem::path& image_path,
                          const SolveHints& caller_hints,
                          const Catalog& catalog,
                          const SolveFileOptions& options) {
  Stopwatch total;
  options.Check();
  SolveFileResult out;
  out.image_path = image_path.string();
  Stopwatch stage;
  ReadImageOptions read_options;
  read_options.hdu = options.hdu;
  // A file that is not an image is reported as such before any hint is looked at.
  const ImageFormat format = ProbeImage(image_path, read_options);
  const bool fits = format == ImageFormat::kFits;
  SKYREG_REQUIRE(options.fits_out_path.empty() || fits,
                 "--write-fits needs a FITS input image, got " << image_path.string() << " ("
                                                               << ImageFormatName(format) << ")");
  // The caller's hints over the header's (solve/hints.h, the reader batch and Python use too).
  out.hints = fits && options.use_header_hints ? HintsForImageFile(caller_hints, image_path, options.hdu)
                                               : caller_hints;
  out.timings.read_ms = stage.ElapsedMs();
  // Hints that cannot serve the chosen mode are refused before the image is read.
  HintedSolveFor(out.hints, options.solve);
  stage.Restart();
  Image image = ReadImage(image_path, read_options);
  // An overlay of a masked frame shows the scene: the frame as read is kept beside the masked
  // one until the detection is done (twice the image's memory, only then).
  Image as_read;
  if (options.sky_mask && !options.overlay_path.empty()) as_read = image;
  if (options.sky_mask) ApplySkyMask(*options.sky_mask, &image);
  out.timings.read_ms += stage.ElapsedMs();
  // Detection first (SolveImage's order: it is DetectStars, then SolveDetections). Without an
  // overlay the image's pages then go back to the system before the pattern index is opened
  // (a blind solve opens, or the first time builds, it here) and before the solve reads the
  // index and catalogue pages: the peak RSS is the larger of the two phases, not their sum
  // (docs/benchmarks.md, "Memory").
  const Stopwatch solve_watch;
  const DetectionResult stars = DetectStars(image, options.solve.detection);
  if (options.overlay_path.empty()) {
    ReleasePixelPages(image.pixels.data(), image.pixels.size() * sizeof(float));
    image = Image();
  } else if (!as_read.empty()) {
    image = std::move(as_read);
  }
  stage.Restart();
  const std::unique_ptr<CandidateSource> source = DefaultCandidateSource(out.hints, options.solve, catalog);
  const Catalog& used = CatalogForFrame(catalog, options, stars.summary.width, stars.summary.height, &out);
  const double index_ms = stage.ElapsedMs();
  out.timings.index_ms = index_ms;
  SolveAndWrite(stars, image.empty() ? nullptr : &image, out.image_path, fits ? &image_path : nullptr, used,
                options, source.get(), solve_watch, &out);
  out.timings.solve_ms -= index_ms;  // counted in index_ms
  FinishDocument(options, total.ElapsedMs(), &out);
  return out;
}

namespace {

// The stars of a list that fall on the mask's sky (a star off the frame is dropped with them).
DetectionResult StarsOnSky(const DetectionResult& stars, const SkyMask& mask) {
  SKYREG_REQUIRE(mask.width == stars.summary.width && mask.height == stars.summary.height,
                 "sky mask is " << mask.width << " x " << mask.height << " px but the star list's image is "
                                << stars.summary.width << " x " << stars.summary.height
                                << " px: draw the mask at the frame's size");
  DetectionResult out = stars;
  out.stars.clear();
  for (const DetectedStar& s : stars.stars) {
    const long long u = std::llround(s.u_px), v = std::llround(s.v_px);
    if (u >= 0 && v >= 0 && u < mask.width && v < mask.height && mask.sky[static_cast<size_t>(v) * mask.width + u]) {
      out.stars.push_back(s);
    }
  }
  out.summary.stars = static_cast<int>(out.stars.size());
  return out;
}

// The flow of an input already in memory (an image or a star list; exactly one is given): no
// header hints, the source, then SolveAndWrite and the document. The options are checked.
SolveFileResult SolveInMemory(const Image* image, const DetectionResult* stars, const std::string& name,
                              const SolveHints& hints, const Catalog& catalog, const SolveFileOptions& options,
                              const Stopwatch& total) {
  SolveFileResult out;
  out.image_path = name;
  out.hints = hints;
  Stopwatch stage;
  const std::unique_ptr<CandidateSource> source = DefaultCandidateSource(out.hints, options.solve, catalog);
  const Catalog& used = CatalogForFrame(catalog, options, image != nullptr ? image->width : stars->summary.width,
                                        image != nullptr ? image->height : stars->summary.height, &out);
  out.timings.index_ms = stage.ElapsedMs();
  const Stopwatch solve_watch;
  // The sky mask on a copy (the caller's image stays as given, and the overlay draws it), or
  // on the star list.
  Image masked;
  const Image* detected_image = image;
  if (image != nullptr && options.sky_mask) {
    masked = *image;
    ApplySkyMask(*options.sky_mask, &masked);
    detected_image = &masked;
  }
  // The detections solved: the image's, else the star list's on the sky mask, else the star
  // list as given (not copied).
  DetectionResult made;
  const DetectionResult* detected = &made;
  if (detected_image != nullptr) {
    made = DetectStars(*detected_image, options.solve.detection);
  } else if (options.sky_mask) {
    made = StarsOnSky(*stars, *options.sky_mask);
  } else {
    detected = stars;
  }
  SolveAndWrite(*detected, image, name, nullptr, used, options, source.get(), solve_watch, &out);
  FinishDocument(options, total.ElapsedMs(), &out);
  return out;
}

}  // namespace

SolveFileResult SolveLoadedImage(const Image& image,
                                 const std::string& name,
                                 const SolveHints& hints,
                                 const Catalog& catalog,
                                 const SolveFileOptions& options) {
  Stopwatch total;
  options.Check();
  SKYREG_REQUIRE(options.fits_out_path.empty(),
                 "a FITS copy with the WCS needs a FITS file, not an image in memory");
  return SolveInMemory(&image, nullptr, name, hints, catalog, options, total);
}

SolveFileResult SolveStarList(const DetectionResult& stars,
                              const std::string& name,
                              const SolveHints& hints,
                              const Catalog& catalog,
                              const SolveFileOptions& options) {
  Stopwatch total;
  options.Check();
  SKYREG_REQUIRE(options.fits_out_path.empty(), "a FITS copy with the WCS needs a FITS image, not a star list ("
                                                    << name << ")");
  SKYREG_REQUIRE(options.overlay_path.empty(), "an overlay needs an image to draw on, not a star list (" << name << ")");
  SKYREG_REQUIRE(stars.summary.width > 0 && stars.summary.height > 0,
                 name << ": a star list needs the image's size");
  return SolveInMemory(nullptr, &stars, name, hints, catalog, options, total);
}

}  // namespace skyreg
