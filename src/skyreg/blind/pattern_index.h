// skyreg/blind/pattern_index.h: the pattern index for blind ("lost-in-space") identification.
//
// CONTRACT
// What: 4-star patterns of catalogue stars, keyed by scale-, rotation- and mirror-free numbers,
//   in a file that is memory-mapped at open (no decoding), for fields from fov_min_deg to
//   fov_max_deg (the field is the angle across the LONGER image side).
// Bands: the FOV range is split into bands whose FOV ratio is at most band_ratio_max (default
//   2: 1-2, 2-4, ... 64-90 deg). For a band with smallest field F:
//   - stars: the sky is cut into equal-area cells of side F/2 (dec zones, each split in RA into
//     round(2 pi cos(dec) / side) cells) and the brightest stars_per_cell stars of each cell
//     are kept, so every field of the band holds about the same number of index stars
//     wherever it points (astrometry.net and cedar-solve do the same; BLIND.md);
//   - patterns: each kept star with every 3 of its neighbours_per_star brightest kept
//     neighbours within pattern_radius_fraction * F (so a pattern spans at most
//     2 * pattern_radius_fraction * F), duplicates removed.
// Key: the 6 chords between the pattern's unit vectors; the 5 smaller ones divided by the
//   largest, sorted ascending (tetra3's edge ratios). Invariant to rotation, scale and mirror, so
//   one lookup serves both parities; the vertex correspondence is recovered after lookup by the
//   permutation that fits the 6 ratios best (pattern_source.cc). Stored as uint16 (ratio * 65535).
// Table: per band, patterns are sorted by a hash of their key quantised in bins of key_quantum;
//   a CSR offset table of 2^table_bits + 1 uint32 entries gives each slot's patterns. A lookup
//   visits every bin of the tolerance box (ForEachNear) and checks each key.
// File (little-endian, version 3; layout in pattern_index.cc):
//   header (magic "SKYRPIDX", version, sizes, catalogue identity: FNV-1a hash of every star's
//   ra/dec/mag, star count, path, 8 sample stars; the build options; XXH3-64 checksum of the
//   body; checksum of header and band table), band table, a float[3] unit vector per catalogue star (hypotheses use these,
//   not the catalogue), then per band the pattern records (32 bytes each: 4 catalogue
//   indices, 5 key ratios, largest chord) and the slot table.
// Failure behaviour: Open() validates magic, version, sizes, the header checksum and every
//   offset/count against the file size, and the body checksum (star table, patterns, slot
//   tables) unless a stamp in CacheDir() says this same file (device, inode, size, mtime,
//   ctime) was verified before (util/verified_file.h: the body is read whole once per file, not
//   on every open); a truncated, corrupt or foreign file throws InputError naming the path and
//   the field (OpenOrBuildDefaultIndex rebuilds its cache then).
//   Accessors re-check each slot range and catalogue index they hand out (cheap), so even a
//   body the checksum did not see gives wrong patterns (which verification rejects) or an
//   InputError, never an out-of-bounds read. CheckCatalog() throws when the catalogue is not
//   the one the index was built from.
// Size and time (default catalogue, 126k stars to V 9, default options): see docs/blind.md.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace skyreg {

class Catalog;
struct FileIdentity;

struct PatternIndexBuildOptions {
  double fov_min_deg = 1.0;   // smallest field served (longer image side), degrees
  double fov_max_deg = 90.0;  // largest field served, degrees
  double band_ratio_max = 2.0;  // fov_hi / fov_lo of one band at most (> 1)
  int stars_per_cell = 5;       // brightest stars kept per equal-area cell of side fov_lo / 2
  int neighbours_per_star = 6;  // brightest kept neighbours a star forms patterns with (>= 3)
  // Neighbours lie within this fraction of the band's smallest field (patterns span at most
  // twice that, so they fit in the image of the smallest field).
  double pattern_radius_fraction = 0.4;
  // Throws InputError naming the field when an option is out of range.
  void Check() const;
};

// One scale band of an index.
struct PatternBandInfo {
  double fov_lo_deg = 0;          // fields (longer side) this band serves: [fov_lo, fov_hi]
  double fov_hi_deg = 0;
  double cell_side_rad = 0;       // equal-area cell side of the star selection
  double pattern_radius_rad = 0;  // neighbours of a pattern's centre star lie within this
  double edge_min_rad = 0;        // smallest and largest "largest chord" of the band's patterns
  double edge_max_rad = 0;
  double key_quantum = 0;         // hash bin width of the key ratios
  double mag_max = 0;             // faintest selected star
  uint32_t star_count = 0;        // stars selected
  uint64_t pattern_count = 0;
  uint32_t table_bits = 0;        // slot table has 2^table_bits slots
};

struct PatternIndexInfo {
  std::string path;
  uint32_t version = 0;
  uint64_t file_bytes = 0;
  std::string catalog_path;      // catalogue the index was built from (as its Info() said)
  std::string catalog_source;    // Star::source of it
  uint64_t catalog_hash = 0;     // Catalog::fingerprint() of it
  uint64_t catalog_star_count = 0;
  PatternIndexBuildOptions options;
  double build_seconds = 0;      // wall time of the build that wrote the file
  // "" for a file; "not written (in memory ...): <why>" when OpenOrBuildDefaultIndex could not
  // write the cache and built the index in memory (a warning for the user).
  std::string cache_status;
  std::vector<PatternBandInfo> bands;
  uint64_t pattern_count = 0;    // all bands
  // Several lines: header, then one line per band.
  std::string Report() const;
};

// One pattern as stored (32 bytes). `star` are indices into the catalogue's stars().
struct PatternRecord {
  uint32_t star[4];
  uint16_t key[5];             // sorted chord ratios * 65535
  uint16_t reserved;
  float max_chord;             // largest chord between the 4 unit vectors (~ angle, rad)
};
static_assert(sizeof(PatternRecord) == 32);

// The chord key of 4 unit vectors (see CONTRACT); returns the largest chord.
double PatternKey(const std::array<const double*, 4>& xyz, std::array<double, 5>& key);

// Builds the index from `catalog` and writes it atomically to `path` (temporary + rename).
// Throws InputError on bad options or when the file cannot be written.
void BuildPatternIndex(const Catalog& catalog, const PatternIndexBuildOptions& options,
                       const std::filesystem::path& path);

class PatternIndex {
 public:
  // Maps the file read-only and validates it (see CONTRACT). Throws InputError.
  static PatternIndex Open(const std::filesystem::path& path);
  // The same checks on an index image held in memory (copied; `name` for messages).
  static PatternIndex FromBytes(std::string_view bytes, const std::filesystem::path& name);

  PatternIndex() = default;
  PatternIndex(PatternIndex&& other) noexcept;
  PatternIndex& operator=(PatternIndex&& other) noexcept;
  PatternIndex(const PatternIndex&) = delete;
  PatternIndex& operator=(const PatternIndex&) = delete;
  ~PatternIndex();

  const PatternIndexInfo& Info() const { return info_; }
  size_t band_count() const { return info_.bands.size(); }
  const PatternBandInfo& band(size_t b) const { return info_.bands[b]; }

  // Unit vector (ICRS, float) of catalogue star i, from the index's own table. Throws
  // InputError when i is beyond the catalogue the index was built from.
  const float* StarXyz(uint32_t i) const {
    if (i >= info_.catalog_star_count) ThrowStarRange(i);
    return star_xyz_ + 3 * size_t{i};
  }

  // Throws InputError unless `catalog` has the index's star count and sample stars.
  void CheckCatalog(const Catalog& catalog) const;

  // Calls fn(const PatternRecord&) once for every pattern of band b whose key lies within
  // `tolerance` of `key` in every component. Visits at most max_bins bins (returns false, having
  // visited none, when the tolerance box needs more). Throws InputError on a corrupt slot.
  template <typename Fn>
  bool ForEachNear(size_t b, const std::array<double, 5>& key, double tolerance, Fn&& fn,
                   size_t max_bins = 4096) const;

 private:
  // Slot numbers of the bins within `tolerance` of `key` (sorted, unique); false when too many.
  bool SlotsNear(size_t b, const std::array<double, 5>& key, double tolerance, size_t max_bins,
                 std::vector<uint32_t>& slots) const;
  std::span<const PatternRecord> Slot(size_t b, uint32_t slot) const;

  [[noreturn]] void ThrowStarRange(uint32_t i) const;
  // identity: of the mapped file (its stamp may spare the body checksum); null: always check.
  static PatternIndex FromMapping(void* map, size_t size, const std::filesystem::path& path,
                                  const FileIdentity* identity);
  friend PatternIndex OpenOrBuildDefaultIndex(const Catalog& catalog);

  PatternIndexInfo info_;
  const float* star_xyz_ = nullptr;
  const unsigned char* data_ = nullptr;  // the mapping (nullptr when default-constructed)
  size_t size_ = 0;
  struct BandView {
    const PatternRecord* patterns = nullptr;
    const uint32_t* table = nullptr;
    uint64_t pattern_count = 0;
    uint32_t mask = 0;
  };
  std::vector<BandView> views_;
  // Sample stars (catalogue index, ra, dec) for CheckCatalog.
  std::vector<std::array<double, 3>> samples_;
  mutable std::vector<uint32_t> scratch_slots_;  // not thread-safe: one index per thread
};

// Hash slot of quantised bins (shared by the builder and the lookup).
uint32_t PatternSlot(const std::array<int32_t, 5>& bins, uint32_t mask);

template <typename Fn>
bool PatternIndex::ForEachNear(size_t b, const std::array<double, 5>& key, double tolerance,
                               Fn&& fn, size_t max_bins) const {
  if (!SlotsNear(b, key, tolerance, max_bins, scratch_slots_)) return false;
  const double tol_q = tolerance * 65535.0;
  for (uint32_t slot : scratch_slots_) {
    for (const PatternRecord& p : Slot(b, slot)) {
      bool near = true;
      for (int i = 0; i < 5 && near; ++i) near = std::abs(p.key[i] - key[i] * 65535.0) <= tol_q;
      if (near) fn(p);
    }
  }
  return true;
}

// CacheDir()/pattern-index-v<version>-<fingerprint hex>.bin: the default index of `catalog`.
std::filesystem::path PatternIndexPathFor(const Catalog& catalog);

// The smallest field of `catalog`'s default index: 1 deg, halved while a field of half the
// size (4:3, the longer side) still holds kMinFieldStarsForIndex of its stars at the
// catalogue's sky-average density. The default KStars catalogue (~3 stars per square degree)
// stays at 1 deg; astrometry-data-tycho2's 1.87 million stars (~45) go down to 0.5 deg.
inline constexpr double kMinFieldStarsForIndex = 8.0;
double DefaultFovMinDeg(const Catalog& catalog);

// Opens PatternIndexPathFor(catalog); builds it with default options (fov_min_deg
// DefaultFovMinDeg(catalog)) first when it is absent, unreadable, of other options, of another
// version or of another catalogue. When the cache cannot be written
// (no cache directory, read-only, full), the index is built in memory instead and
// Info().cache_status says so (the caller shows it as a warning). Throws InputError only when
// it cannot be built.
PatternIndex OpenOrBuildDefaultIndex(const Catalog& catalog);

}  // namespace skyreg
