// skyreg/catalog/catalog_cache.h (internal header of catalog): the catalogue image, which is both the in-memory form of every
// Catalog and, byte for byte, its cache file (internal to the catalog module; LoadCatalogCached()
// in catalog.h is the public entry).
//
// A cache hit maps the file read-only (mmap, no MAP_POPULATE) and decodes nothing: the header
// is validated, the star records, string table and cone-search index are used in place, and
// only the pages a cone search or a star look-up touches are ever read. So a cold start costs
// the same few page faults whatever the catalogue's size.
//
// Layout (host byte order, little-endian in practice, checked by an endianness word; every
// section starts on an 8-byte boundary):
//   ImageHeader (below): magic "SKYRGCAT", version, endianness, format, sizes, the source key
//     (size, mtime, content hash), counts, summary statistics, the position fingerprint
//     (Catalog::fingerprint, computed at build), a table of sections
//     {offset, bytes} and a checksum.
//   kSourcePath   char[]          absolute source path
//   kMagBand      char[]          what Star::mag is ("V", "Hp", "G", ...)
//   kRecords      StarRecord[n]   88 bytes a star, in magnitude order (brightest first)
//   kStrings      string table    entries u16 length + bytes; ids, names, sources point here
//   kBandFirstCell u32[bands+1]   cone index: first cell of each declination band
//   kCellsInBand  u32[bands]      cells in each band
//   kCellBegin    u32[cells+1]    start of each cell in the cell-ordered arrays
//   kCellStar     u32[n]          star index, cell-ordered (magnitude order inside a cell)
//   kCellXyz      f64[3n]         unit vectors, cell-ordered
//   kCellMag      f32[n]          magnitudes, cell-ordered
// Validation on open: magic, version, endianness, header size, the file's size, every
// section's offset/alignment/size against the counts, the band and cell tables (bounded: at
// most kMaxCells cells), a checksum over the header, the path, the band and the band/cell
// tables, and a second checksum (data_checksum, XXH3-64 from libxxhash) over the bulk arrays
// (records, strings, cell_star/xyz/mag), so that a damaged star record is caught (the cache is
// rebuilt from the source, status "rebuilt: damaged ...") instead of giving a solve that is
// silently off. That reads the whole file, so a mapped file is checked once: a stamp in
// CacheDir() records its device, inode, size, mtime and ctime (util/verified_file.h), and a
// later open of that same file skips the bulk checksum (any write moves the ctime; measured in
// docs/limits.md). Every
// access to the bulk arrays is bounds-checked as well (a string offset past the table reads as
// empty, a cell entry naming a star past the end is skipped): never a crash or an over-read.
// The file is only ever written whole and renamed into place (WriteFileAtomically), so a torn
// write cannot happen; truncation changes the size and is caught.
// Bump kCatalogCacheVersion whenever the layout or the meaning of any reader's output changes.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "skyreg/catalog/catalog.h"

namespace skyreg {
struct FileIdentity;
}

namespace skyreg::catalog_internal {

// 4: checksum of the star records; 5: that checksum is XXH3-64, verified once per file
inline constexpr uint32_t kCatalogCacheVersion = 6;
// Largest cone-index cell count accepted on open (the builder makes at most ~165k cells).
inline constexpr uint64_t kMaxCells = 1u << 22;

// What identifies the source a cache was built from.
struct CatalogCacheKey {
  std::string source_path;  // absolute
  uint64_t source_size = 0;
  int64_t source_mtime = 0;   // file_clock ticks
  uint64_t content_hash = 0;  // SourceContentHash(): the content of the source and its companions
  CatalogFormat format = CatalogFormat::kAuto;
};

// Hash of what a catalogue is read from: for each file of CatalogSourceFiles() its size, mtime
// and content (the whole file up to 1 MiB; above that the first and last 256 KiB and 16 blocks
// of 4 KiB spread evenly between them, so at most ~576 KiB is read whatever the size). An edit
// that keeps size and mtime is always seen in a file up to 1 MiB and in the head/tail/sampled
// blocks of a larger one; an edit elsewhere in a large file with size and mtime restored by hand
// is not (documented in docs/catalog.md).
uint64_t SourceContentHash(const std::vector<std::filesystem::path>& files);

// The files a catalogue in `format` at `path` is read from: the file itself plus its companions
// (kstars: namedstars.dat and unnamedstars.dat beside stars.dat, whose HD numbers it takes;
// kstars-binary: starnames.dat beside namedstars.dat; stellarium: every stars_*.cat of a
// directory). Companions that do not exist are listed too: their appearing changes the key.
std::vector<std::filesystem::path> CatalogSourceFiles(const std::filesystem::path& path,
                                                      CatalogFormat format);

// Key of an existing source (throws InputError when it cannot be stat'ed or read).
CatalogCacheKey MakeCatalogCacheKey(const std::filesystem::path& path, CatalogFormat format);

// CacheDir()/catalog-<hash>.bin for this source path and format.
std::filesystem::path CatalogCachePath(const CatalogCacheKey& key);

// One star as stored (88 bytes).
struct StarRecord {
  double ra_rad, dec_rad, epoch_jyear, pmra_masyr, pmdec_masyr, parallax_mas, rv_kms, mag,
      color_bv;
  uint32_t id_offset, name_offset, source_offset;  // into the string table
  uint8_t flags;                                    // 1 has_proper_motion, 2 has_parallax
  uint8_t pad[3];
};
static_assert(sizeof(StarRecord) == 88);

// Builds the image of `stars` (sorted by magnitude, stable) with `key` and `mag_band` in its
// header. Throws InputError when a star has a non-finite or out-of-range position or magnitude
// (naming `key.source_path` and the star's id), or a string longer than 65535 bytes.
std::string BuildCatalogImage(std::vector<Star> stars, const CatalogCacheKey& key,
                              const std::string& mag_band);

struct ImageHeader;  // catalog_cache.cc

// A validated image, read in place. Immutable; shared by every copy of a Catalog.
class CatalogData {
 public:
  // Validates `bytes` (owned, or a mapping kept alive by `keep`). Returns null with `reason`
  // when damaged, of another version, or (expected != null) built from another source.
  // Never throws on bad bytes.
  static std::shared_ptr<const CatalogData> Open(std::string owned, const CatalogCacheKey* expected,
                                                 std::string* reason);
  // Maps `path` read-only and opens it; null with `reason` when absent, unreadable or invalid.
  static std::shared_ptr<const CatalogData> Map(const std::filesystem::path& path,
                                                const CatalogCacheKey* expected,
                                                std::string* reason);
  ~CatalogData();
  CatalogData(const CatalogData&) = delete;
  CatalogData& operator=(const CatalogData&) = delete;

  size_t size() const { return star_count_; }
  Star StarAt(uint32_t index) const;  // index < size() (checked)
  // The double at byte `field_offset` of record `index` (offsetof(StarRecord, ...)).
  double FieldAt(uint32_t index, size_t field_offset) const;
  // Bounds-checked string-table entry ("" when the offset is out of the table).
  std::string_view StringAt(uint32_t offset) const;
  std::string_view mag_band() const { return mag_band_; }
  // The header's position fingerprint (Catalog::fingerprint), computed when the image was built.
  uint64_t fingerprint() const;
  std::string_view source_path() const { return source_path_; }
  // Header statistics (as CatalogInfo holds them).
  void FillInfo(CatalogInfo* info) const;

  std::vector<uint32_t> Cone(double ra_rad, double dec_rad, double radius_rad,
                             double mag_max) const;
  // The whole image (what a cache file holds).
  std::string_view bytes() const { return bytes_; }

 private:
  CatalogData() = default;
  // path, identity: of the mapped file (a stamp may spare the bulk checksum); null: check.
  bool Validate(const CatalogCacheKey* expected, std::string* reason,
                const std::filesystem::path* path, const FileIdentity* identity);

  std::string owned_;
  void* map_ = nullptr;
  size_t map_bytes_ = 0;
  std::string_view bytes_;

  const ImageHeader* header_ = nullptr;
  size_t star_count_ = 0;
  const unsigned char* records_ = nullptr;
  const unsigned char* strings_ = nullptr;
  size_t strings_bytes_ = 0;
  std::string_view source_path_, mag_band_;
  size_t bands_ = 0;
  double band_height_rad_ = 0;
  const uint32_t* band_first_cell_ = nullptr;
  const uint32_t* cells_in_band_ = nullptr;
  const uint32_t* cell_begin_ = nullptr;
  const uint32_t* cell_star_ = nullptr;
  const double* cell_xyz_ = nullptr;
  const float* cell_mag_ = nullptr;
};

}  // namespace skyreg::catalog_internal
