// skyreg/solve/solve_file.h: one image file end to end, as a library call.
//
// The whole file flow behind `skyreg solve`, `skyreg batch`, the benchmarks and the Python
// bindings: read the image (any reader of image/), take the hints from the FITS header and the
// caller (the caller's win, field by field: MergeHints), solve (solve.h), fit the TAN-SIP WCS
// of the solution, and write the requested outputs (JSON document, .wcs header, a FITS copy
// with the WCS, an overlay PNG). The CLI only parses arguments and prints; everything it
// reports is in SolveFileResult.
//
// Outputs are written only when asked (non-empty path), each atomically (a temporary file in
// the same directory renamed over the target), and only after the solve: a failed solve
// writes the JSON (it says why) and the overlay, never a WCS.
// Failure: unreadable files and bad hints throw InputError naming the file; "not solved" is a
// value (result.solved false, result.summary.reason).
#pragma once

#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "skyreg/calibrate/wcs.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/detect/sky_mask.h"
#include "skyreg/image/image.h"
#include "skyreg/solve/catalog_depth.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/solve.h"
#include "skyreg/solve/solve_overlay.h"

namespace skyreg {

struct SolveFileOptions {
  SolveOptions solve;
  // FITS HDU, 1-based (0 = the first HDU holding an image).
  int hdu = 0;
  // Read hints from the FITS header (DATE-OBS, SITELAT, OBJCTRA, FOCALLEN, ...; hints.h).
  bool use_header_hints = true;
  // Outputs (empty = not written).
  std::filesystem::path json_path;      // the JSON document (docs/solve.md)
  std::filesystem::path wcs_path;       // FITS TAN-SIP header file (.wcs), when solved
  std::filesystem::path fits_out_path;  // copy of a FITS input with the WCS, when solved
  std::filesystem::path overlay_path;   // PNG picture of the solve
  SolveOverlayOptions overlay;          // its options (size, labels)
  std::filesystem::path maps_path;      // per-pixel AZ/EL/RA/DEC planes (sky_maps.h), when solved
  // Fit the WCS even when no WCS output is asked (its figures go into the JSON).
  bool always_fit_wcs = false;
  WcsFitOptions wcs;
  // Narrow fields (solve/catalog_depth.h): in a hinted solve whose frame holds fewer than
  // min_catalog_stars_in_field stars of the given catalogue, the first of these that holds more
  // is used instead (the CLI passes InstalledDeeperCatalogs() when no --catalog is given).
  // Empty: the given catalogue always; a shortfall is then said in a "not solved" reason.
  std::vector<std::filesystem::path> deeper_catalogs;
  double min_catalog_stars_in_field = kMinCatalogStarsInField;
  // The part of the frame that is sky (detect/sky_mask.h; null = all of it): the masked pixels
  // are blanked before the detection (a star list: its stars on masked pixels are dropped), and
  // the JSON's "sky_mask" says how much was masked. Its size must be the frame's.
  std::shared_ptr<const SkyMask> sky_mask;

  void Check() const;  // throws InputError naming the field
};

struct SolveFileTimings {
  double read_ms = 0;    // image (and header) reading
  double index_ms = 0;   // choosing the source: opening (or first building) a pattern index
  double solve_ms = 0;   // SolveImage: detection to calibrated camera
  double wcs_ms = 0;     // TAN-SIP fit
  double write_ms = 0;   // outputs
  double total_ms = 0;   // the whole call
};

struct SolveFileResult {
  std::string image_path;
  SolveHints hints;      // as used (caller's merged over the header's)
  SolveResult result;
  CatalogChoice catalog;  // the catalogue used and its stars in the field (the JSON's "catalog")
  // The catalogue the result's catalogue indices refer to: the caller's, or a deeper one
  // (process lifetime, solve/catalog_depth.h). Index anything by the result through this one.
  const Catalog* catalog_used = nullptr;
  bool has_wcs = false;  // wcs is valid (solved, and a WCS was fitted)
  WcsSolution wcs;
  nlohmann::json document;  // the JSON document, what json_path receives
  SolveFileTimings timings;
};

// Solves the image file `image_path`. Without an overlay to draw, the image's pages go back to
// the system once its stars are detected (ReleasePixelPages, image/pixel_buffer.h), before a
// blind solve opens the pattern index and before the solve reads it and the catalogue: the
// peak RSS is then the larger of the two phases, not their sum (docs/benchmarks.md, "Memory").
// Bad hints are still refused before the image is read (HintedSolveFor, solve.h).
SolveFileResult SolveFile(const std::filesystem::path& image_path,
                          const SolveHints& caller_hints,
                          const Catalog& catalog,
                          const SolveFileOptions& options = {});

// The same flow for an image already in memory (Python arrays): `name` labels the JSON;
// no header hints; fits_out_path is refused (there is no FITS file to copy).
SolveFileResult SolveLoadedImage(const Image& image,
                                 const std::string& name,
                                 const SolveHints& hints,
                                 const Catalog& catalog,
                                 const SolveFileOptions& options = {});

// The same flow for a star list instead of an image (centroids: detect/centroid_list.h, an
// .xyls table: dropin/star_table.h; tetra3's and cedar-solve's input): `stars` brightest first,
// with the image's size in its summary; `name` labels the JSON. No header hints; an overlay and
// a FITS copy are refused (there are no pixels); the JSON, the WCS and the maps are written.
SolveFileResult SolveStarList(const DetectionResult& stars,
                              const std::string& name,
                              const SolveHints& hints,
                              const Catalog& catalog,
                              const SolveFileOptions& options = {});

// The TAN-SIP WCS of a solved result, in whichever world it was solved (horizontal: through
// the full sky model of the hints' site and time; ICRS: straight from cam_from_icrs).
WcsSolution FitSolutionWcs(const SolveResult& result, const WcsFitOptions& options = {});

// The WCS figures the JSON document carries ("wcs" object).
nlohmann::json WcsSummaryToJson(const WcsSolution& wcs);

}  // namespace skyreg
