// skyreg/dropin/solve_field.h: astrometry.net's solve-field command line on skyreg's solver.
//
// The programs that run a local astrometry.net (StellarSolver's external mode, as KStars/Ekos
// uses it; Siril; scripts) pass an image or a star list (.xyls/.axy: a FITS binary table of X,
// Y [, FLUX] in FITS's 1-based pixels, IMAGEW/IMAGEH in its header) and options, then read the
// .wcs file (and run wcsinfo on it) or parse stdout. RunSolveField does that with SolveFile's
// pieces (SolveLoadedImage for images, SolveDetections for star lists):
//   - Options as solve-field spells them, long or short ("--scale-low 1" = "-L 1",
//     "--opt=value"); unknown ones are ignored with a message. Every positional argument that
//     is a file is solved in turn.
//   - Hints: -L/-H/-u (scale-low/-high in degwidth (default), arcminwidth, arcsecperpix,
//     arcminperpix, focalmm) narrow the blind index search to that field width range; when
//     that does not solve, every field size is searched again. -3/-4/-5 (ra, dec, radius) are
//     accepted and not needed (the pattern index covers the whole sky). --objs N: detections
//     used. Star lists: --width/--height (else IMAGEW/IMAGEH), --x-column/--y-column (default
//     X, Y), --sort-column (default: the table's order; FLUX sorted brightest first, or
//     ascending with --sort-ascending).
//   - Outputs (astrometry.net's names): BASE.wcs (-W/--wcs) and BASE.solved (-S/--solved, one
//     byte 1), BASE.new (-N/--new-fits: a FITS input with the WCS; a TIFF/PNG/JPEG/raw input as
//     the float luminance image skyreg solved, with the WCS), BASE.corr (-B/--corr) and
//     BASE.rdls (-R/--rdls) as astrometry.net's FITS tables (star_table.h), "none" = not written;
//     BASE = --out, else the input's name without its extension, in --dir, else the input's
//     directory. Existing outputs are replaced only with -O/--overwrite (else the input is
//     skipped, as solve-field does). --cancel F: when F exists (before the solve or before
//     the outputs are written) nothing is written.
//   - stdout: "Matched N stars: RMS x pixels = y arcsec.", then the lines Siril and scripts
//     parse: "Field center: (RA,Dec) = (...) deg.", the H:M:S line, "Field size:", "Field
//     rotation angle:", "Field parity:" (wcs_info.h), or
//     "Did not solve (or no WCS file was written)."; exit 0 either way (as solve-field).
// --crpix-center puts the WCS's CRPIX at the image centre (else the lens axis).
// Not supported: plots, --tweak-order (SIP is chosen by the
// fit), --backend-config/--config (accepted: no index files are used), --depth, odds options.
// Failure: an input that cannot be read is a message and the next input; an output that
// cannot be written throws InputError.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"

namespace skyreg {

struct SolveFieldArgs {
  std::vector<std::string> inputs;
  std::optional<double> scale_low, scale_high;
  std::string scale_units = "degwidth";
  std::optional<double> ra_deg, dec_deg, radius_deg;
  std::optional<int> objs, width, height;
  std::string wcs = "", solved = "", new_fits = "", corr = "", rdls = "";
  std::string cancel, dir, out;
  // Not a solve-field option: a library caller may ask for skyreg's picture of
  // the solve (solve/solve_overlay.h) of an image input, written whether solved or not.
  std::string overlay;
  int overlay_max_side_px = 0;  // 0: full size; else shrunk to at most this (SolveOverlayOptions)
  std::string x_column = "X", y_column = "Y", sort_column;
  bool sort_ascending = false, overwrite = false, version = false, help = false;
  bool crpix_center = false;  // --crpix-center: the WCS's CRPIX at the image centre
  std::vector<std::string> ignored;
  std::vector<std::string> warnings;
};

SolveFieldArgs ParseSolveFieldArgs(const std::vector<std::string>& argv);
std::string SolveFieldHelp();

struct SolveFieldRun {
  int exit_code = 0;
  std::vector<std::string> lines;  // stdout
  int solved = 0;                  // inputs solved
  // The catalogue the last solved input's .corr and .rdls index: the given (or default) one,
  // or a deeper one a narrow field took (solve/catalog_depth.h, process lifetime).
  const Catalog* catalog_used = nullptr;
};

// `catalog`: the star catalogue to solve with (nullptr: the default catalogue, loaded on the
// first input). A long-lived caller (skyreg serve) passes its own, loaded once.
// `deeper_catalogs`: what a blind solve that finds nothing tries next (SolveFileOptions);
// nullopt = the installed ones (InstalledDeeperCatalogs) when `catalog` is nullptr, else none.
// skyreg serve passes the installed ones with its default catalogue.
SolveFieldRun RunSolveField(const SolveFieldArgs& args,
                            const Catalog* catalog = nullptr,
                            const std::optional<std::vector<std::filesystem::path>>& deeper_catalogs = std::nullopt);

}  // namespace skyreg
