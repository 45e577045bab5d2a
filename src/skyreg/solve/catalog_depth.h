// skyreg/solve/catalog_depth.h: is the catalogue deep enough for this field, and if not, a
// deeper one (issue 21 section 3: narrow fields).
//
// The default catalogue (KStars stars.dat, V <= 9) holds about 3 stars per square degree: a
// 4 x 3 degree field sees ~40 of them, a 1 x 0.7 degree field ~2, too few to identify or fit.
// Where the hints give the field (focal length and pixel pitch: a hinted solve), the stars of
// the catalogue inside it are counted (a cone at the hinted pointing, scaled from the cone to
// the frame's rectangle); below `min_stars` the first deeper catalogue installed that holds
// more is used instead (Debian's astrometry-data-tycho2 index files: 1.87 million Tycho-2
// stars to about V 12, ~45 per square degree; Stellarium's stars to V 10.5; or one the caller
// names). Where none is installed, a frame that is then not solved says so, with the count.
// A blind solve (no field size) tries the deeper catalogues only when the given one identified
// nothing (SolveFile; not when the caller's smallest field, --fov-min-deg, is wider than
// kBlindDeeperCatalogMaxFovDeg: such a field has stars enough in any catalogue).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/solve/hints.h"

namespace skyreg {

// Below this many catalogue stars in the frame a deeper catalogue is used (when one is given).
// The identification needs a dozen or so stars for its quads and their verification, the fit
// of focal length, principal point and distortion two or three times that.
inline constexpr double kMinCatalogStarsInField = 25.0;
inline constexpr double kBlindDeeperCatalogMaxFovDeg = 5.0;

// The catalogue stars expected in the frame of a hinted camera.
struct CatalogStarsInField {
  bool known = false;     // the hints give the field (focal length, pixel pitch and a pointing)
  double width_deg = 0;   // the frame's angular size (nominal perspective camera)
  double height_deg = 0;
  double stars = 0;       // catalogue stars expected inside the frame (any magnitude)
  bool at_pointing = false;  // counted at the hinted pointing (else the sky's mean density)
};

// The count for `catalog` and a width x height frame under `hints`. Not known without a focal
// length and pixel pitch, or for a field wider than 60 degrees on its diagonal (never short of
// stars). With an RA/Dec pointing, or an az/el one with the site and time, the stars within the
// half-diagonal of the pointing are counted and scaled by the rectangle's share of that cone;
// otherwise the catalogue's mean density is used.
CatalogStarsInField CountCatalogStarsInField(const Catalog& catalog, const SolveHints& hints, int width,
                                             int height);

// The deeper catalogues installed on this machine, deepest first: /usr/share/astrometry when it
// holds astrometry.net index files (Debian astrometry-data-tycho2), then
// /usr/share/stellarium/stars/default (Debian stellarium-data). Empty when neither is there.
std::vector<std::filesystem::path> InstalledDeeperCatalogs();

// What ChooseCatalogForField decided, for the report and the JSON ("catalog" object).
struct CatalogChoice {
  CatalogStarsInField given;           // the given catalogue's count
  std::string given_path;
  bool deeper_used = false;
  bool blind_retry = false;            // the deeper one came in after a blind solve found nothing
  std::string deeper_path;             // the catalogue used instead, when deeper_used
  CatalogStarsInField deeper;          // its count
  // Set when the given catalogue is short of stars for the field and nothing deeper was used:
  // the sentence a "not solved" reason gets, naming the count and what to install or pass.
  std::string shortfall;
};

// Counts the given catalogue's stars in the field and, below min_stars, returns the first of
// `deeper` (LoadDeeperCatalog) that holds more stars there; otherwise &given. A deeper
// catalogue that cannot be read throws InputError naming it (a path the caller gave or an
// installed package that is broken).
const Catalog* ChooseCatalogForField(const Catalog& given, const SolveHints& hints, int width, int height,
                                     const std::vector<std::filesystem::path>& deeper, double min_stars,
                                     CatalogChoice* choice);

// The catalogue at `path` (LoadCatalogCached, format detected), loaded once per process and
// kept for its life (thread-safe; the reference stays valid).
const Catalog& LoadDeeperCatalog(const std::filesystem::path& path);

nlohmann::json CatalogChoiceToJson(const CatalogChoice& choice);

}  // namespace skyreg
