// skyreg/serve/job_products.h: the files of a solved job that `skyreg serve` makes on request.
//
// A job reports success as soon as its WCS exists (wcs.fits, corr.fits, rdls.fits written by
// the solve); the products a client may never ask for are made from what is on disk when first
// asked for (nova_server.cc), so a restart loses nothing and no status waits for them:
//   new.fits       the upload with the WCS (a FITS upload copied with the WCS cards put in its
//                  image HDU; a JPEG/PNG/TIFF upload as the float luminance skyreg solved, row 0
//                  = FITS row 1), written by calibrate/wcs.h AddWcsToFits from the WcsSolution
//                  read back from wcs.fits (ReadWcsFile).
//   annotated.png  the annotated display (nova's /annotated_display): an asinh preview at
//                  display size (shrunk by a whole factor so the longer side is at most
//                  max_side_px) with an RA/Dec grid, the constellation lines of KStars'
//                  clines.dat (the catalogue's own, beside stars.dat; none when absent), the
//                  stars the solve matched (corr.fits, green circles), the named catalogue
//                  stars in the field (crosses and names) and the deep-sky objects that reach
//                  into it (catalog/deep_sky.h: KStars' OpenNGC; circles of their major axis,
//                  named), all placed through the job's WCS
//                  (wcslib), catalogue stars carried to the WCS's epoch (MJD-OBS) by their
//                  proper motion. The same marks are returned as nova's /api/jobs/N/annotations
//                  (AnnotationsJson) so a client can place them itself.
// Pixels: annotations are FITS 1-based pixels (nova's plotann convention: pixelx = FITS x);
//   drawing converts them to skyreg's 0-based pixels.
// Failure: unreadable or missing inputs throw InputError naming the file.
#pragma once

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "skyreg/calibrate/wcs.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/catalog/deep_sky.h"

namespace skyreg {

namespace dropin_internal {
class ParsedWcs;
}

// The WcsSolution of a .wcs file written by WriteWcsHeader (CTYPE, CRPIX, CRVAL, CDi_j, PV2_m,
// SIP A/B/AP/BP, IMAGEW/IMAGEH, MJD-OBS, DATE-OBS; the fit statistics are not in the file and
// stay 0). Its HeaderCards() reproduce the file's WCS cards. Throws InputError naming the file
// and the keyword when one is missing or malformed.
WcsSolution ReadWcsFile(const std::filesystem::path& path);

// new.fits of an upload (kind: UploadKindName, "fits" or an image format) with `wcs`.
void WriteNewFits(const std::filesystem::path& upload,
                  const std::string& kind,
                  const WcsSolution& wcs,
                  const std::filesystem::path& out);

// KStars' constellation figures (clines.dat: "M HD" starts a line, "D HD" draws to the next
// star, "C" names the culture; only the first culture, "Western", is read) as pairs of
// catalogue indices, found through the catalogue's "HD n" ids. Empty when the file is absent.
struct ConstellationLines {
  std::filesystem::path source;                         // the file read, empty when none
  std::vector<std::pair<uint32_t, uint32_t>> segments;  // catalogue indices
  size_t unmatched = 0;                                 // segments with a star not in the catalogue
};
ConstellationLines LoadConstellationLines(const Catalog& catalog);

// A job's WCS as the annotations place things with it, parsed once: wcslib's reading of its
// cards (SIP included; dropin's ParsedWcs) and the part of the sky the image covers, from a
// 33 x 33 grid of pixels (edges included) and from its edge. Throws InputError when the WCS
// maps the image centre nowhere.
struct JobField {
  explicit JobField(const WcsSolution& wcs);
  ~JobField();
  JobField(const JobField&) = delete;
  JobField& operator=(const JobField&) = delete;

  // Angular distance (rad) from a sky position (deg) to the nearest point of the image's edge
  // (the FITS pixel rectangle 0.5 .. width + 0.5, 0.5 .. height + 0.5 on the sky): on each
  // side the nearest of its points (at most a pixel apart), refined along the side by golden
  // section to 1e-6 of a pixel; M_PI when no point of the edge has a sky position.
  double DistanceToEdgeRad(double ra_deg, double dec_deg) const;

  std::unique_ptr<dropin_internal::ParsedWcs> sky;
  int width = 0, height = 0;
  double ra0_deg = 0, dec0_deg = 0;  // the image centre's sky position
  double radius_rad = 0;             // the largest distance from it to a grid pixel
  // The grid's RA as offsets from ra0_deg (RA unwrapped about the centre) and its Dec; with a
  // pole in the image, RA -180 .. 180 and that pole's Dec.
  double ra_lo_deg = 0, ra_hi_deg = 0, dec_lo_deg = 0, dec_hi_deg = 0;
  double scale_arcsec = 0;  // the pixel scale at the reference pixel (sqrt |det CD|), arcsec/px

 private:
  struct EdgePoint {
    int side = 0;         // 0: y = 0.5, 1: y = height + 0.5, 2: x = 0.5, 3: x = width + 0.5
    double t = 0;         // the other coordinate (FITS pixels)
    Eigen::Vector3d dir;  // ICRS unit vector
  };
  Eigen::Vector2d EdgePixel(int side, double t) const;
  std::vector<EdgePoint> edge_;  // the points of the edge that have a sky position
  double edge_step_px_[4] = {1, 1, 1, 1};
};

struct AnnotatedDisplayOptions {
  int max_side_px = 1024;      // display size: shrunk by a whole factor to at most this
  double named_mag_max = 6.0;  // named stars brighter than this are marked and named
  int named_count_max = 40;    // at most this many (the brightest)
  int grid_lines_target = 6;   // the grid step gives about this many lines across the field
  int deep_sky_count_max = 100;  // deep-sky objects marked: at most this many (the brightest)
  void Check() const;          // throws InputError naming the field
};

// What the display shows, before drawing: the job's marks in FITS pixels.
struct AnnotationPlan {
  struct NamedStar {
    uint32_t index = 0;
    std::string name, id;
    double mag = 0;
    double ra_deg = 0, dec_deg = 0;  // at the WCS's epoch
    double x = 0, y = 0;             // FITS 1-based pixel
  };
  std::vector<NamedStar> named;
  // Deep-sky objects that reach into the image (DeepSkyInField), brightest first: the catalogue's
  // ("ngc", "ic", "other"), the names a user reads (DeepSkyNames), the J2000 place, the FITS
  // pixel and the radius of the major axis in pixels (0 when unknown).
  struct DeepSky {
    std::string catalog;
    std::vector<std::string> names;
    double mag = 0;
    double ra_deg = 0, dec_deg = 0;
    double x = 0, y = 0;
    double radius_px = 0;
  };
  std::vector<DeepSky> deep_sky;
  // Grid: every line of constant RA or of constant Dec that crosses the image, as polylines
  // in FITS pixels (broken where the WCS maps nothing, far outside the image, or at a wrap).
  struct GridLine {
    bool constant_ra = true;  // else constant Dec
    double value_deg = 0;     // RA in [0, 360) or Dec
    std::vector<std::vector<std::pair<double, double>>> pieces;
  };
  double ra_step_deg = 0, dec_step_deg = 0;
  std::vector<GridLine> grid;
  // Constellation segments with at least one end in the image (FITS pixels of both ends).
  std::vector<std::array<double, 4>> constellation_segments;
  std::string constellation_source;  // ConstellationLines::source ("" when none)
  size_t constellation_known = 0, constellation_unmatched = 0;  // segments over the whole sky
  std::vector<std::pair<double, double>> matched;  // corr.fits field_x, field_y (FITS pixels)
  int width = 0, height = 0;
};

AnnotationPlan PlanAnnotations(const WcsSolution& wcs,
                               const Catalog& catalog,
                               const ConstellationLines& lines,
                               const std::filesystem::path& corr_path,  // empty: no matched stars
                               const AnnotatedDisplayOptions& options = {},
                               const std::vector<DeepSkyObject>& deep_sky = {});

// The deep-sky objects of `deep_sky` (brightest first) that reach into the image of `field`,
// at most count_max (PlanAnnotations' deep_sky; also the job's objects_in_field), as
// nova.astrometry.net lists them: an object whose centre is in the image, or whose circle of
// its major axis (OpenNGC's; an ellipse's extent in every direction) reaches the image's edge
// (JobField::DistanceToEdgeRad <= half the major axis: so also an object larger than the
// image holding it). Only objects whose centre has a pixel and lies within 90 deg of the
// image centre (a projection sends what is behind it to wrong places).
std::vector<AnnotationPlan::DeepSky> DeepSkyInField(const JobField& field,
                                                    const std::vector<DeepSkyObject>& deep_sky,
                                                    int count_max);

// The names of a deep-sky object a user reads: Messier, NGC and IC designations and common
// names (no digits), in the catalogue's order; other catalogues' numbers (PGC, UGC, ...) left out.
std::vector<std::string> DeepSkyNames(const DeepSkyObject& object);

// nova's /api/jobs/N/annotations: {"annotations": [{"type": "bright", "names": [...],
// "pixelx", "pixely", "radius": 0, "vmag"}..., then the deep-sky objects {"type": "ngc" | "ic" |
// "other", "names", "pixelx", "pixely", "radius" (px), "vmag" (null when unknown), "ra", "dec"}]} plus skyreg's "grid" ({"ra_step_deg",
// "dec_step_deg", "ra_deg": [...], "dec_deg": [...]}) and "constellation_lines" ([[x1, y1, x2,
// y2], ...] in FITS pixels) with "constellation_figures" ({"source", "segments", "unmatched"}:
// the sky's segments found in the catalogue and those left out, a star lacking its HD id).
nlohmann::json AnnotationsJson(const AnnotationPlan& plan);

// Draws the display of the upload (an image; kind as WriteNewFits) and writes it as PNG.
void WriteAnnotatedDisplay(const std::filesystem::path& upload,
                           const AnnotationPlan& plan,
                           const std::filesystem::path& out,
                           const AnnotatedDisplayOptions& options = {});

}  // namespace skyreg
