// skyreg/catalog/catalog.h: star catalogues, their binary cache, and cone searches.
//
// CONTRACT
// What: read a star catalogue into std::vector<Star> (skyreg/catalog/star.h), keep it in a
//   Catalog that answers cone searches with a magnitude limit, and cache the default catalogue
//   in a binary file so that it is ready in a few milliseconds.
// Formats (readers in readers.h; LoadCatalog detects the format by content with kAuto):
//   kKStarsText    KStars stars.dat (Debian kstars-data, /usr/share/kstars/stars.dat): fixed
//                  columns "hhmmss.ss sddmmss.s pmRA pmDec plx mag B-V SpT mult [dV per], bayer,
//                  name"; ~126k stars to V ~ 9.0. THE DEFAULT. Positions are ICRS at epoch
//                  J2000.0 (Hipparcos positions carried to 2000.0 by KStars; checked on Vega and
//                  Sirius), pm in mas/yr with pmRA = mu_alpha*cos(dec), parallax mas, mag V.
//                  The file has no catalogue numbers: id is "HD <n>" when namedstars.dat /
//                  unnamedstars.dat beside it hold the star (cross-match by position within 1"
//                  and magnitude within 0.5, at the binary star's own place or that carried
//                  from J1991.25 (the binary files mix the two epochs),
//                  each HD number given once: 37,838 of 125,982 stars), else "KS J<hhmmss.ss><sddmmss.s>" from the record's own J2000
//                  position text (+ " #2", " #3" for the 106 repeated positions). Name: the
//                  proper name, else the Bayer/Flamsteed name. Rule: docs/catalog.md.
//   kKStarsBinary  KStars binary star data (namedstars.dat, unnamedstars.dat: 124-byte text
//                  preamble, 'KS' endianness tag, version byte, field descriptor table, HTM
//                  trixel index, fixed 32-byte records RA/Dec/pm/plx/HD/mag/B-V/SpT scaled as the
//                  field table says). ~43k stars to V 8.0, epoch J1991.25 (the Hipparcos
//                  positions, NOT moved to 2000 as in stars.dat; checked on Sirius); id "HD <n>" (or
//                  "KSB <n>" when HD is 0); names from starnames.dat beside namedstars.dat.
//   kHipparcosMain CDS I/239 hip_main.dat ('|'-separated, byte columns of the ReadMe): ICRS at
//                  epoch J1991.25; mag = Hp (Vmag if Hp blank); id "HIP <n>".
//   kHipparcos2    CDS I/311 hip2.dat (fixed columns, positions in radians): ICRS at J1991.25;
//                  mag = Hp; id "HIP <n>".
//   kTycho2        CDS I/259 catalog.dat: mean positions ICRS at J2000.0 with pm; stars flagged
//                  'X' (no mean position) use the observed Tycho-2 position at its own epoch
//                  (~1991.5) with no pm. mag = Johnson V = VT - 0.090 (BT - VT) (ReadMe note 7),
//                  VT or BT alone when only one is given; B-V = 0.850 (BT - VT); id "TYC a-b-c".
//   kStellarium    Stellarium stars_*.cat (Debian stellarium-data 0.22, the version-0 format;
//                  tools/install_deps.sh --deep): one file, or a directory of them (all its
//                  stars_*.cat: ~603k stars to V ~10.5). Positions ICRS J2000.0, V, B-V,
//                  parallax for Hipparcos stars; id "HIP <n>" or "STL J<hhmmss.ss><sddmmss.s>";
//                  proper motions from hip_pm.dat beside the files for HIP stars (the files'
//                  own values are defective, see stellarium_reader.cc), decoded otherwise.
//   kAstrometryNetIndex  astrometry.net index files (readers.h ReadAstrometryNetIndex): one
//                  file, or a directory (the file with the most stars). Debian's
//                  astrometry-data-tycho2 index-tycho2-07 holds 1,871,011 Tycho-2 stars, VT
//                  0.1..15.2, at most 10 per 22.5' healpix cell (about 45 per square degree
//                  wherever Tycho-2 has them); positions J2000.0 with no proper motion (the
//                  index has none), mag = the tag-along VT; id "AN <INDEXID> #<row>".
//   kCsv           CSV with a header row, names case-insensitive: ra, dec (deg), mag required;
//                  pmra, pmdec (mas/yr, pmra includes cos dec), parallax (mas), id, name, bv,
//                  epoch optional. Gaia archive names are accepted: phot_g_mean_mag for mag,
//                  source_id for id, ref_epoch for epoch. Epoch default: J2016.0 when the file
//                  uses Gaia names (source_id or phot_g_mean_mag), else J2000.0.
// Frames and units: Star positions are ICRS at Star::epoch_jyear (see star.h); radians inside.
//   Cone() takes ICRS ra/dec in radians and compares catalogue positions AS STORED (no proper
//   motion applied): callers who need the observation epoch should widen the radius by the
//   largest motion they care about (Barnard's star: 10.4 arcsec/yr).
// Order: a Catalog keeps its stars sorted by magnitude, brightest first (stable, so equal
//   magnitudes keep file order). Cone() returns indices (operator[]) sorted by magnitude.
// Failure behaviour: a file that cannot be read, has an unknown format, or contains one malformed
//   line throws InputError naming the file and the 1-based line (or byte offset for binary
//   files) and the field; a bad file never yields a silently short catalogue. Blank optional
//   fields (pm, parallax, colour) are not errors. An empty catalogue is an error.
// Cache: LoadCatalogCached()/LoadDefaultCatalog() keep the catalogue image (catalog_cache.h:
//   88-byte star records, a string table, the cone index) in
//   CacheDir()/catalog-<hash of path+format>.bin (CacheDir(): $SKYREG_CACHE_DIR, else
//   $XDG_CACHE_HOME/skyreg, else ~/.cache/skyreg). A hit maps the file and decodes nothing (a
//   few page faults whatever the size). The header holds a magic, a format version, and the
//   source's absolute path, size, mtime and a content hash of the source and its companion
//   files (the whole file up to 1 MiB, else head, tail and 16 sampled blocks); any mismatch, or
//   a damaged cache, rebuilds it from the source, written atomically (WriteFileAtomically). A
//   cache that cannot be written is not an error: the catalogue is returned and
//   Info().cache_status says why.
#pragma once

#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "skyreg/catalog/star.h"

namespace skyreg {

enum class CatalogFormat {
  kAuto,           // detect by content (DetectCatalogFormat)
  kKStarsText,     // KStars stars.dat (text)
  kKStarsBinary,   // KStars binary star data (namedstars.dat / unnamedstars.dat)
  kHipparcosMain,  // CDS I/239 hip_main.dat
  kHipparcos2,     // CDS I/311 hip2.dat
  kTycho2,         // CDS I/259 catalog.dat
  kCsv,            // CSV with a header row
  kStellarium,     // Stellarium stars_*.cat (one file, or a directory of them)
  kAstrometryNetIndex,  // astrometry.net index file(s) (FITS star kd-tree + tag-along mags)
};

// "auto", "kstars", "kstars-binary", "hip1", "hip2", "tycho2", "csv", "stellarium", "anindex".
std::string_view CatalogFormatName(CatalogFormat format);
// Inverse of CatalogFormatName; throws InputError listing the accepted names.
CatalogFormat ParseCatalogFormat(std::string_view name);
// Looks at the first bytes / lines of the file; throws InputError when nothing fits.
CatalogFormat DetectCatalogFormat(const std::filesystem::path& path);

// Summary of a loaded catalogue (Catalog::Info()).
struct CatalogInfo {
  std::string path;            // source file as given
  CatalogFormat format = CatalogFormat::kAuto;  // format it was read as
  std::string source;          // Star::source of the stars ("kstars", "hip1", ...)
  std::string mag_band;        // what Star::mag is: "V", "Hp", "G", ...
  size_t star_count = 0;
  double mag_min = 0;          // brightest magnitude
  double mag_max = 0;          // faintest magnitude
  double epoch_min_jyear = 0;  // range of Star::epoch_jyear (equal for most catalogues)
  double epoch_max_jyear = 0;
  size_t with_proper_motion = 0;  // stars with has_proper_motion
  size_t with_parallax = 0;       // stars with has_parallax
  std::string cache_status;    // "", "hit", "built: ...", "rebuilt: <reason>", "not written: ..."
  double load_ms = 0;          // wall time to load (read or cache), for reports only

  // One line: "126000 stars from kstars (/usr/...), V -1.44..9.00, epoch J2000.0, cache hit".
  std::string BriefReport() const;
};

class Catalog;

// Reads `path` (format detected when kAuto) with no cache. Throws InputError (see contract).
Catalog LoadCatalog(const std::filesystem::path& path,
                    CatalogFormat format = CatalogFormat::kAuto);

// LoadCatalog through the binary cache in CacheDir() (built or rebuilt as the contract says).
Catalog LoadCatalogCached(const std::filesystem::path& path,
                          CatalogFormat format = CatalogFormat::kAuto);

namespace catalog_internal {
class CatalogData;  // catalog_cache.h: the validated image (owned bytes or a read-only mapping)
}  // namespace catalog_internal

// The stars in magnitude order and a cone-search index over them, kept as one compact image
// (catalog_cache.h): owned bytes for a catalogue read from its source, a read-only file mapping
// for a cache hit (nothing decoded at start). Copies are cheap and share the image.
class Catalog {
 public:
  Catalog() = default;
  // Sorts `stars` by magnitude (stable) and builds the image and index. `info` supplies path,
  // format, band and cache status; counts and ranges are recomputed from the stars. Throws
  // InputError when a star has a non-finite position or magnitude.
  Catalog(std::vector<Star> stars, CatalogInfo info);

  size_t size() const;
  bool empty() const { return size() == 0; }
  // The star at `index` (0 = brightest), BY VALUE: it is assembled from the image (a few
  // string copies). `index` >= size() throws InternalError.
  Star operator[](uint32_t index) const;
  // Magnitude and catalogue position (ICRS at its epoch) of the star at `index`, without
  // assembling the Star (no string copies: for loops over many stars).
  double mag(uint32_t index) const;
  double ra_rad(uint32_t index) const;
  double dec_rad(uint32_t index) const;
  // Every star in magnitude order (a copy, O(n): for tests and tools, not for start-up paths).
  std::vector<Star> ToVector() const;
  // Index of the brightest star whose id or name equals `key` exactly; nullopt when none. O(n).
  std::optional<uint32_t> Find(std::string_view key) const;

  // Indices of the stars within radius_rad (great-circle distance, inclusive) of (ra_rad,
  // dec_rad) whose mag <= mag_max, sorted by magnitude, brightest first. Any radius is
  // accepted (>= pi returns every star brighter than mag_max); negative radius throws.
  std::vector<uint32_t> Cone(double ra_rad, double dec_rad, double radius_rad,
                             double mag_max = std::numeric_limits<double>::infinity()) const;

  CatalogInfo Info() const { return info_; }
  // FNV-1a 64 over the star count (u64) and every star's ra_rad, dec_rad, mag (doubles, in
  // magnitude order): changes whenever a position or magnitude does. O(1): computed when the
  // image is built and kept in it (a cache hit reads it from the header). 0 when empty.
  uint64_t fingerprint() const;

 private:
  friend Catalog LoadCatalog(const std::filesystem::path& path, CatalogFormat format);
  friend Catalog LoadCatalogCached(const std::filesystem::path& path, CatalogFormat format);

  std::shared_ptr<const catalog_internal::CatalogData> data_;
  CatalogInfo info_;
};

// The embedded default: /usr/share/kstars/stars.dat (Debian kstars-data).
std::filesystem::path DefaultCatalogPath();

// LoadCatalogCached(DefaultCatalogPath(), kKStarsText). Throws InputError naming the path and
// the Debian package when the file is absent.
Catalog LoadDefaultCatalog();

}  // namespace skyreg
