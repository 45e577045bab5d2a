// skyreg/dropin/star_table.h: astrometry.net's FITS star tables, read and written with cfitsio.
//
// Read: an .xyls/.axy star list (what Siril, StellarSolver and image2xy write): a FITS file with
//   a binary table (the first table HDU) holding X and Y (column names configurable, matched
//   case-insensitively; FITS's 1-based pixels, so skyreg's u = X - 1, v = Y - 1) and optional
//   FLUX; the image size from the table's or the primary header's IMAGEW/IMAGEH unless given.
//   Order: as stored, or by `sort_column` (descending, brightest first; ascending on request,
//   for magnitudes). The stars become a detection through detect/centroid_list.h (a nominal
//   0.1 px centroid sigma, weights only).
// Write: astrometry.net's .corr (one row per identified star: field_x, field_y, field_ra,
//   field_dec, index_x, index_y, index_ra, index_dec, index_id, field_id, match_weight; pixels
//   1-based, degrees) and .rdls (RA, DEC of the catalogue stars inside the solved field, down to
//   the faintest identified magnitude) as FITS binary tables, atomically (util/output_file.h).
// Failure: a file that is not such a table, a missing column, non-finite values, or no image
// size throw InputError naming the file and what is wrong.
#pragma once

#include <string>
#include <vector>

#include "skyreg/calibrate/wcs.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/detect/detect.h"
#include "skyreg/solve/solve.h"

namespace skyreg {

struct StarTableOptions {
  std::string x_column = "X", y_column = "Y";
  std::string sort_column;  // empty: as stored
  bool sort_ascending = false;
  int width = 0, height = 0;  // 0: from IMAGEW/IMAGEH
};

struct StarTable {
  DetectionResult detection;  // u_px, v_px (0-based), flux_adu; summary.width/height
  int width = 0, height = 0;
};

// True when `path` is a FITS file with a binary table and no image in its primary HDU.
bool IsStarTable(const std::string& path);
StarTable ReadStarTable(const std::string& path, const StarTableOptions& options = {});

// Writes an .xyls star list: X, Y columns (FITS's 1-based pixels, as given), in the given
// order (brightest first, as astrometry.net expects), e.g. the centroids skyreg serve receives.
void WriteXyTable(const std::string& path, const std::vector<double>& x_px, const std::vector<double>& y_px);

void WriteCorrTable(const std::string& path, const SolveResult& result, const WcsSolution& wcs, const Catalog& catalog);
void WriteRdlsTable(const std::string& path, const SolveResult& result, const WcsSolution& wcs, const Catalog& catalog);

}  // namespace skyreg
