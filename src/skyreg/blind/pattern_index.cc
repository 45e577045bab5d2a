#include "skyreg/blind/pattern_index.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <sstream>
#include <utility>

#include "skyreg/catalog/catalog.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"
#include "skyreg/util/verified_file.h"

static_assert(std::endian::native == std::endian::little,
              "the pattern index file is little-endian and read in place");

namespace skyreg {
namespace {

constexpr char kMagic[8] = {'S', 'K', 'Y', 'R', 'P', 'I', 'D', 'X'};
constexpr uint32_t kVersion = 3;  // 2: star unit-vector table; 3: body checksum
constexpr int kSamples = 8;
constexpr int kMaxBands = 64;

struct SampleStar {
  uint32_t index;
  float mag;
  double ra_rad;
  double dec_rad;
};
static_assert(sizeof(SampleStar) == 24);

struct FileHeader {
  char magic[8];
  uint32_t version;
  uint32_t header_bytes;       // sizeof(FileHeader)
  uint64_t file_bytes;
  uint64_t catalog_hash;
  uint64_t catalog_star_count;
  double fov_min_deg, fov_max_deg, band_ratio_max, pattern_radius_fraction;
  int32_t stars_per_cell, neighbours_per_star;
  uint32_t band_count, band_record_bytes;
  double build_seconds;
  SampleStar samples[kSamples];
  char catalog_path[256];
  char catalog_source[32];
  uint64_t star_xyz_offset;  // float[3] unit vector per catalogue star (catalog_star_count)
  // BodyChecksum (XXH3-64, util/verified_file.h) of everything after the band table: the star
  // unit vectors, the pattern records and the slot tables (padding included).
  uint64_t body_checksum;
  uint64_t checksum;  // FNV-1a 64 of the header (this field zero) and the band table
};
static_assert(sizeof(FileHeader) == 8 + 8 + 24 + 32 + 8 + 8 + 8 + 192 + 256 + 32 + 8 + 8 + 8);

struct BandRecord {
  double fov_lo_deg, fov_hi_deg, cell_side_rad, pattern_radius_rad, edge_min_rad, edge_max_rad,
      key_quantum, mag_max;
  uint32_t star_count, table_bits;
  uint64_t pattern_count, pattern_offset, table_offset;
};
static_assert(sizeof(BandRecord) == 96);

uint64_t Fnv1a(const void* data, size_t n, uint64_t h = 14695981039346656037ull) {
  const unsigned char* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

uint64_t HeaderChecksum(const FileHeader& header, const void* bands, size_t band_bytes) {
  FileHeader copy = header;
  copy.checksum = 0;
  return Fnv1a(bands, band_bytes, Fnv1a(&copy, sizeof(copy)));
}

void UnitVector(double ra, double dec, double* out) {
  const double cd = std::cos(dec);
  out[0] = cd * std::cos(ra);
  out[1] = cd * std::sin(ra);
  out[2] = std::sin(dec);
}

// The equal-area-ish cell grid of the star selection: dec zones of height ~side, each split in
// RA into round(2 pi cos(dec_mid) / side) cells.
class CellGrid {
 public:
  explicit CellGrid(double side_rad) {
    zones_ = std::max(1, static_cast<int>(std::lround(kPi / side_rad)));
    zone_height_ = kPi / zones_;
    first_.resize(zones_ + 1, 0);
    for (int z = 0; z < zones_; ++z) {
      const double dec_mid = -kHalfPi() + (z + 0.5) * zone_height_;
      const int n = std::max(1, static_cast<int>(std::lround(kTwoPi * std::cos(dec_mid) / side_rad)));
      count_.push_back(n);
      first_[z + 1] = first_[z] + n;
    }
  }
  static constexpr double kHalfPi() { return kPi / 2; }
  size_t size() const { return first_.back(); }
  size_t CellOf(double ra, double dec) const {
    int z = static_cast<int>((dec + kHalfPi()) / zone_height_);
    z = std::clamp(z, 0, zones_ - 1);
    const int n = count_[z];
    int c = static_cast<int>(WrapTwoPi(ra) / kTwoPi * n);
    c = std::clamp(c, 0, n - 1);
    return first_[z] + c;
  }

 private:
  int zones_ = 1;
  double zone_height_ = kPi;
  std::vector<int> count_;
  std::vector<size_t> first_;
};

template <typename T>
void Append(std::string& out, const T& value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof(T));
}

void AlignTo8(std::string& out) {
  while (out.size() % 8) out.push_back('\0');
}

// Quantised bins of a key (ratios in [0, 1]).
std::array<int32_t, 5> BinsOf(const std::array<double, 5>& key, double quantum) {
  std::array<int32_t, 5> bins;
  for (int i = 0; i < 5; ++i) bins[i] = static_cast<int32_t>(std::floor(key[i] / quantum));
  return bins;
}

// Bin width of the key ratios in a band: a little more than twice the lookup tolerance
// expected there (blind.cc: centroid noise + lens distortion, which grows as tan^2 of the
// half-field), so a lookup usually visits 2^5 bins.
double KeyQuantumFor(double fov_hi_rad) {
  const double t = std::tan(0.5 * fov_hi_rad);
  return std::clamp(0.02 + 0.1 * t * t, 0.02, 0.12);
}

struct BuiltBand {
  BandRecord record{};
  std::vector<PatternRecord> patterns;  // sorted by slot
  std::vector<uint32_t> table;          // 2^bits + 1 offsets
};

BuiltBand BuildBand(const Catalog& catalog, const PatternIndexBuildOptions& opt, double fov_lo_deg,
                    double fov_hi_deg) {
  BuiltBand out;
  BandRecord& rec = out.record;
  rec.fov_lo_deg = fov_lo_deg;
  rec.fov_hi_deg = fov_hi_deg;
  rec.cell_side_rad = 0.5 * fov_lo_deg * kDegToRad;
  rec.pattern_radius_rad = opt.pattern_radius_fraction * fov_lo_deg * kDegToRad;
  rec.key_quantum = KeyQuantumFor(fov_hi_deg * kDegToRad);

  // 1. Star selection: the brightest stars_per_cell of each cell (catalogue is magnitude-sorted).
  const CellGrid grid(rec.cell_side_rad);
  std::vector<uint16_t> in_cell(grid.size(), 0);
  std::vector<uint8_t> selected(catalog.size(), 0);
  std::vector<uint32_t> stars;
  for (uint32_t i = 0; i < catalog.size(); ++i) {
    uint16_t& n = in_cell[grid.CellOf(catalog.ra_rad(i), catalog.dec_rad(i))];
    if (n >= opt.stars_per_cell) continue;
    ++n;
    selected[i] = 1;
    stars.push_back(i);
  }
  rec.star_count = static_cast<uint32_t>(stars.size());
  rec.mag_max = stars.empty() ? 0 : catalog.mag(stars.back());

  // 2. Patterns: each star with every 3 of its brightest selected neighbours in the radius.
  std::vector<std::array<uint32_t, 4>> quads;
  std::vector<uint32_t> neighbours;
  const int m = opt.neighbours_per_star;
  for (uint32_t s : stars) {
    neighbours.clear();
    for (uint32_t j : catalog.Cone(catalog.ra_rad(s), catalog.dec_rad(s), rec.pattern_radius_rad, rec.mag_max)) {
      if (j == s || !selected[j]) continue;
      neighbours.push_back(j);
      if (static_cast<int>(neighbours.size()) >= m) break;
    }
    const int n = static_cast<int>(neighbours.size());
    for (int a = 0; a < n; ++a)
      for (int b = a + 1; b < n; ++b)
        for (int c = b + 1; c < n; ++c) {
          std::array<uint32_t, 4> q = {s, neighbours[a], neighbours[b], neighbours[c]};
          std::sort(q.begin(), q.end());
          quads.push_back(q);
        }
  }
  std::sort(quads.begin(), quads.end());
  quads.erase(std::unique(quads.begin(), quads.end()), quads.end());

  // 3. Keys.
  std::vector<PatternRecord> patterns;
  patterns.reserve(quads.size());
  rec.edge_min_rad = 1e9;
  rec.edge_max_rad = 0;
  for (const auto& q : quads) {
    double xyz[4][3];
    for (int k = 0; k < 4; ++k) UnitVector(catalog.ra_rad(q[k]), catalog.dec_rad(q[k]), xyz[k]);
    std::array<double, 5> key;
    const double max_chord = PatternKey({xyz[0], xyz[1], xyz[2], xyz[3]}, key);
    if (!(max_chord > 0) || key[0] < 1e-4) continue;  // coincident stars: no usable shape
    PatternRecord p{};
    for (int k = 0; k < 4; ++k) p.star[k] = q[k];
    for (int k = 0; k < 5; ++k)
      p.key[k] = static_cast<uint16_t>(std::lround(std::clamp(key[k], 0.0, 1.0) * 65535.0));
    p.max_chord = static_cast<float>(max_chord);
    rec.edge_min_rad = std::min(rec.edge_min_rad, max_chord);
    rec.edge_max_rad = std::max(rec.edge_max_rad, max_chord);
    patterns.push_back(p);
  }
  if (patterns.empty()) rec.edge_min_rad = 0;
  rec.pattern_count = patterns.size();

  // 4. Slot table (counting sort by slot).
  uint32_t bits = 4;
  while ((uint64_t{1} << bits) < patterns.size() && bits < 31) ++bits;
  rec.table_bits = bits;
  const uint32_t mask = (uint32_t{1} << bits) - 1;
  std::vector<uint32_t> slot_of(patterns.size());
  out.table.assign((size_t{1} << bits) + 1, 0);
  for (size_t i = 0; i < patterns.size(); ++i) {
    std::array<double, 5> key;
    for (int k = 0; k < 5; ++k) key[k] = patterns[i].key[k] / 65535.0;
    slot_of[i] = PatternSlot(BinsOf(key, rec.key_quantum), mask);
    ++out.table[slot_of[i] + 1];
  }
  for (size_t s = 1; s < out.table.size(); ++s) out.table[s] += out.table[s - 1];
  out.patterns.resize(patterns.size());
  std::vector<uint32_t> fill(out.table.begin(), out.table.end() - 1);
  for (size_t i = 0; i < patterns.size(); ++i) out.patterns[fill[slot_of[i]]++] = patterns[i];
  return out;
}

[[noreturn]] void Corrupt(const std::filesystem::path& path, const std::string& what) {
  throw InputError(path.string() + ": not a valid skyreg pattern index (" + what +
                   "); rebuild it with `skyreg index build`");
}

std::string FixedString(const char* s, size_t n) { return std::string(s, strnlen(s, n)); }

}  // namespace

void PatternIndexBuildOptions::Check() const {
  SKYREG_REQUIRE(std::isfinite(fov_min_deg) && fov_min_deg > 0.05 && fov_min_deg <= 120,
                 "fov_min_deg must be in (0.05, 120], got " << fov_min_deg);
  SKYREG_REQUIRE(std::isfinite(fov_max_deg) && fov_max_deg >= fov_min_deg && fov_max_deg <= 120,
                 "fov_max_deg must be in [fov_min_deg, 120], got " << fov_max_deg);
  SKYREG_REQUIRE(std::isfinite(band_ratio_max) && band_ratio_max > 1.05 && band_ratio_max <= 8,
                 "band_ratio_max must be in (1.05, 8], got " << band_ratio_max);
  SKYREG_REQUIRE(std::log(fov_max_deg / fov_min_deg) / std::log(band_ratio_max) < kMaxBands - 1,
                 "too many bands: fov_max_deg / fov_min_deg over band_ratio_max");
  SKYREG_REQUIRE(stars_per_cell >= 1 && stars_per_cell <= 1000,
                 "stars_per_cell must be in [1, 1000], got " << stars_per_cell);
  SKYREG_REQUIRE(neighbours_per_star >= 3 && neighbours_per_star <= 16,
                 "neighbours_per_star must be in [3, 16], got " << neighbours_per_star);
  SKYREG_REQUIRE(std::isfinite(pattern_radius_fraction) && pattern_radius_fraction > 0.05 &&
                     pattern_radius_fraction <= 1.0,
                 "pattern_radius_fraction must be in (0.05, 1], got " << pattern_radius_fraction);
}

double PatternKey(const std::array<const double*, 4>& xyz, std::array<double, 5>& key) {
  double chord[6];
  int k = 0;
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j) {
      const double dx = xyz[i][0] - xyz[j][0], dy = xyz[i][1] - xyz[j][1],
                   dz = xyz[i][2] - xyz[j][2];
      chord[k++] = std::sqrt(dx * dx + dy * dy + dz * dz);
    }
  std::sort(chord, chord + 6);
  const double max_chord = chord[5];
  for (int i = 0; i < 5; ++i) key[i] = max_chord > 0 ? chord[i] / max_chord : 0.0;
  return max_chord;
}

uint32_t PatternSlot(const std::array<int32_t, 5>& bins, uint32_t mask) {
  uint64_t h = 0x9e3779b97f4a7c15ull;
  for (int32_t b : bins) {
    h ^= static_cast<uint64_t>(static_cast<uint32_t>(b)) + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
  }
  // splitmix64 finaliser
  h ^= h >> 30;
  h *= 0xbf58476d1ce4e5b9ull;
  h ^= h >> 27;
  h *= 0x94d049bb133111ebull;
  h ^= h >> 31;
  return static_cast<uint32_t>(h) & mask;
}

namespace {

// The index file's bytes (BuildPatternIndex writes them; OpenOrBuildDefaultIndex keeps them in
// memory when the cache cannot be written).
std::string PatternIndexBytes(const Catalog& catalog, const PatternIndexBuildOptions& options) {
  options.Check();
  SKYREG_REQUIRE(!catalog.empty(), "BuildPatternIndex: the catalogue is empty");
  Stopwatch watch;
  // Bands: geometric split of [fov_min, fov_max] into the fewest bands of ratio <= band_ratio_max.
  const double ratio = options.fov_max_deg / options.fov_min_deg;
  const int band_count =
      std::max(1, static_cast<int>(std::ceil(std::log(ratio) / std::log(options.band_ratio_max) - 1e-9)));
  std::vector<BuiltBand> bands;
  for (int b = 0; b < band_count; ++b) {
    const double lo = options.fov_min_deg * std::pow(ratio, static_cast<double>(b) / band_count);
    const double hi = options.fov_min_deg * std::pow(ratio, static_cast<double>(b + 1) / band_count);
    bands.push_back(BuildBand(catalog, options, lo, hi));
  }

  FileHeader header{};
  std::memcpy(header.magic, kMagic, sizeof(kMagic));
  header.version = kVersion;
  header.header_bytes = sizeof(FileHeader);
  header.catalog_hash = catalog.fingerprint();
  header.catalog_star_count = catalog.size();
  header.fov_min_deg = options.fov_min_deg;
  header.fov_max_deg = options.fov_max_deg;
  header.band_ratio_max = options.band_ratio_max;
  header.pattern_radius_fraction = options.pattern_radius_fraction;
  header.stars_per_cell = options.stars_per_cell;
  header.neighbours_per_star = options.neighbours_per_star;
  header.band_count = static_cast<uint32_t>(bands.size());
  header.band_record_bytes = sizeof(BandRecord);
  for (int k = 0; k < kSamples; ++k) {
    const uint32_t i = static_cast<uint32_t>((catalog.size() - 1) * k / (kSamples - 1));
    header.samples[k] = {i, static_cast<float>(catalog.mag(i)), catalog.ra_rad(i), catalog.dec_rad(i)};
  }
  const CatalogInfo info = catalog.Info();
  std::strncpy(header.catalog_path, info.path.c_str(), sizeof(header.catalog_path) - 1);
  std::strncpy(header.catalog_source, info.source.c_str(), sizeof(header.catalog_source) - 1);

  // Layout: header, band table, star unit vectors, then each band's patterns and table
  // (8-byte aligned).
  uint64_t offset = sizeof(FileHeader) + bands.size() * sizeof(BandRecord);
  header.star_xyz_offset = offset;
  offset += catalog.size() * 3 * sizeof(float);
  for (BuiltBand& band : bands) {
    offset = (offset + 7) / 8 * 8;
    band.record.pattern_offset = offset;
    offset += band.patterns.size() * sizeof(PatternRecord);
    offset = (offset + 7) / 8 * 8;
    band.record.table_offset = offset;
    offset += band.table.size() * sizeof(uint32_t);
  }
  header.file_bytes = offset;
  header.build_seconds = watch.ElapsedMs() / 1000.0;
  std::vector<BandRecord> records;
  for (const BuiltBand& band : bands) records.push_back(band.record);

  std::string out;
  out.reserve(offset);
  Append(out, header);  // rewritten below, once the body checksum is known
  for (const BandRecord& r : records) Append(out, r);
  for (uint32_t i = 0; i < catalog.size(); ++i) {
    double xyz[3];
    UnitVector(catalog.ra_rad(i), catalog.dec_rad(i), xyz);
    for (double v : xyz) Append(out, static_cast<float>(v));
  }
  for (const BuiltBand& band : bands) {
    AlignTo8(out);
    SKYREG_CHECK(out.size() == band.record.pattern_offset, "layout");
    out.append(reinterpret_cast<const char*>(band.patterns.data()),
               band.patterns.size() * sizeof(PatternRecord));
    AlignTo8(out);
    SKYREG_CHECK(out.size() == band.record.table_offset, "layout");
    out.append(reinterpret_cast<const char*>(band.table.data()), band.table.size() * sizeof(uint32_t));
  }
  SKYREG_CHECK(out.size() == header.file_bytes, "layout");
  const size_t body_begin = sizeof(FileHeader) + records.size() * sizeof(BandRecord);
  header.body_checksum = BodyChecksum(std::string_view(out).substr(body_begin));
  header.checksum = HeaderChecksum(header, records.data(), records.size() * sizeof(BandRecord));
  std::memcpy(out.data(), &header, sizeof(header));
  return out;
}

}  // namespace

void BuildPatternIndex(const Catalog& catalog, const PatternIndexBuildOptions& options,
                       const std::filesystem::path& path) {
  WriteFileAtomically(path, PatternIndexBytes(catalog, options));
}

PatternIndex::PatternIndex(PatternIndex&& other) noexcept { *this = std::move(other); }

PatternIndex& PatternIndex::operator=(PatternIndex&& other) noexcept {
  if (this != &other) {
    if (data_) munmap(const_cast<unsigned char*>(data_), size_);
    info_ = std::move(other.info_);
    data_ = std::exchange(other.data_, nullptr);
    size_ = std::exchange(other.size_, 0);
    views_ = std::move(other.views_);
    star_xyz_ = std::exchange(other.star_xyz_, nullptr);
    samples_ = std::move(other.samples_);
  }
  return *this;
}

PatternIndex::~PatternIndex() {
  if (data_) munmap(const_cast<unsigned char*>(data_), size_);
}

PatternIndex PatternIndex::Open(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  SKYREG_REQUIRE(fd >= 0, path.string() << ": cannot open pattern index: " << std::strerror(errno));
  struct stat st{};
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw InputError(path.string() + ": pattern index is not a regular file");
  }
  const size_t size = static_cast<size_t>(st.st_size);
  if (size < sizeof(FileHeader)) {
    ::close(fd);
    Corrupt(path, "file of " + std::to_string(size) + " bytes is shorter than the header");
  }
  void* map = mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  SKYREG_REQUIRE(map != MAP_FAILED, path.string() << ": cannot map pattern index: " << std::strerror(errno));
  const FileIdentity identity = IdentityOf(st);
  return FromMapping(map, size, path, &identity);
}

PatternIndex PatternIndex::FromBytes(std::string_view bytes, const std::filesystem::path& name) {
  SKYREG_REQUIRE(bytes.size() >= sizeof(FileHeader), name.string() << ": pattern index of "
                                                                   << bytes.size() << " bytes");
  // An anonymous mapping, so that the destructor's munmap serves both kinds.
  void* map = mmap(nullptr, bytes.size(), PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  SKYREG_REQUIRE(map != MAP_FAILED,
                 name.string() << ": no memory for the pattern index: " << std::strerror(errno));
  std::memcpy(map, bytes.data(), bytes.size());
  ::mprotect(map, bytes.size(), PROT_READ);
  return FromMapping(map, bytes.size(), name, nullptr);
}

PatternIndex PatternIndex::FromMapping(void* map, size_t size, const std::filesystem::path& path,
                                       const FileIdentity* identity) {
  PatternIndex index;
  index.data_ = static_cast<const unsigned char*>(map);
  index.size_ = size;  // unmapped by the destructor if validation throws

  FileHeader h;
  std::memcpy(&h, index.data_, sizeof(h));
  if (std::memcmp(h.magic, kMagic, sizeof(kMagic)) != 0) Corrupt(path, "bad magic");
  if (h.version != kVersion)
    Corrupt(path, "version " + std::to_string(h.version) + ", this skyreg reads version " +
                      std::to_string(kVersion));
  if (h.header_bytes != sizeof(FileHeader)) Corrupt(path, "header size");
  if (h.band_record_bytes != sizeof(BandRecord)) Corrupt(path, "band record size");
  if (h.file_bytes != size)
    Corrupt(path, "file is " + std::to_string(size) + " bytes, header says " +
                      std::to_string(h.file_bytes) + " (truncated?)");
  if (h.band_count < 1 || h.band_count > kMaxBands) Corrupt(path, "band count");
  const size_t band_bytes = size_t{h.band_count} * sizeof(BandRecord);
  if (sizeof(FileHeader) + band_bytes > size) Corrupt(path, "band table beyond the end");
  std::vector<BandRecord> records(h.band_count);
  std::memcpy(records.data(), index.data_ + sizeof(FileHeader), band_bytes);
  if (HeaderChecksum(h, records.data(), band_bytes) != h.checksum) Corrupt(path, "header checksum");
  // The body (92 MB for the default index) is read whole only when no stamp says this very
  // file (identity: device, inode, size, mtime, ctime) was checked before (util/verified_file.h),
  // so a damaged star table or pattern record is refused instead of giving wrong hypotheses.
  if (!identity || !VerifiedBefore(path, *identity, h.body_checksum)) {
    const std::string_view body(reinterpret_cast<const char*>(index.data_) + sizeof(FileHeader) + band_bytes,
                                size - sizeof(FileHeader) - band_bytes);
    if (BodyChecksum(body) != h.body_checksum)
      Corrupt(path, "body checksum: the star table, pattern records or slot tables are damaged");
    if (identity) RecordVerified(path, *identity, h.body_checksum);
  }

  PatternIndexInfo& info = index.info_;
  info.path = path.string();
  info.version = h.version;
  info.file_bytes = h.file_bytes;
  info.catalog_path = FixedString(h.catalog_path, sizeof(h.catalog_path));
  info.catalog_source = FixedString(h.catalog_source, sizeof(h.catalog_source));
  info.catalog_hash = h.catalog_hash;
  info.catalog_star_count = h.catalog_star_count;
  info.options.fov_min_deg = h.fov_min_deg;
  info.options.fov_max_deg = h.fov_max_deg;
  info.options.band_ratio_max = h.band_ratio_max;
  info.options.pattern_radius_fraction = h.pattern_radius_fraction;
  info.options.stars_per_cell = h.stars_per_cell;
  info.options.neighbours_per_star = h.neighbours_per_star;
  info.build_seconds = h.build_seconds;
  if (h.catalog_star_count == 0 || h.catalog_star_count > UINT32_MAX) Corrupt(path, "catalogue star count");
  if (h.star_xyz_offset % 4 || h.star_xyz_offset > size ||
      h.catalog_star_count * 3 * sizeof(float) > size - h.star_xyz_offset)
    Corrupt(path, "star table beyond the end of the file");
  index.star_xyz_ = reinterpret_cast<const float*>(index.data_ + h.star_xyz_offset);
  for (const SampleStar& s : h.samples) {
    if (s.index >= h.catalog_star_count) Corrupt(path, "sample star index");
    index.samples_.push_back({static_cast<double>(s.index), s.ra_rad, s.dec_rad});
  }
  for (uint32_t b = 0; b < h.band_count; ++b) {
    const BandRecord& r = records[b];
    const std::string band = "band " + std::to_string(b) + ": ";
    const bool finite = std::isfinite(r.fov_lo_deg) && std::isfinite(r.fov_hi_deg) &&
                        std::isfinite(r.edge_min_rad) && std::isfinite(r.edge_max_rad) &&
                        std::isfinite(r.pattern_radius_rad) && std::isfinite(r.mag_max);
    if (!finite || !(r.fov_lo_deg > 0) || !(r.fov_hi_deg >= r.fov_lo_deg) || r.fov_hi_deg > 180)
      Corrupt(path, band + "field range");
    if (!(r.key_quantum >= 1e-3 && r.key_quantum <= 1.0)) Corrupt(path, band + "key quantum");
    if (r.table_bits < 1 || r.table_bits > 31) Corrupt(path, band + "table size");
    const uint64_t table_entries = (uint64_t{1} << r.table_bits) + 1;
    if (r.pattern_count > UINT32_MAX) Corrupt(path, band + "pattern count");
    // Offsets: aligned, inside the file, without overflow (counts are < 2^32, so the products
    // below fit in 64 bits).
    if (r.pattern_offset % 8 || r.table_offset % 8) Corrupt(path, band + "misaligned section");
    if (r.pattern_offset > size || r.pattern_count * sizeof(PatternRecord) > size - r.pattern_offset)
      Corrupt(path, band + "patterns beyond the end of the file");
    if (r.table_offset > size || table_entries * sizeof(uint32_t) > size - r.table_offset)
      Corrupt(path, band + "slot table beyond the end of the file");
    BandView view;
    view.patterns = reinterpret_cast<const PatternRecord*>(index.data_ + r.pattern_offset);
    view.table = reinterpret_cast<const uint32_t*>(index.data_ + r.table_offset);
    view.pattern_count = r.pattern_count;
    view.mask = static_cast<uint32_t>((uint64_t{1} << r.table_bits) - 1);
    if (view.table[0] != 0 || view.table[table_entries - 1] != r.pattern_count)
      Corrupt(path, band + "slot table does not cover the patterns");
    index.views_.push_back(view);
    PatternBandInfo bi;
    bi.fov_lo_deg = r.fov_lo_deg;
    bi.fov_hi_deg = r.fov_hi_deg;
    bi.cell_side_rad = r.cell_side_rad;
    bi.pattern_radius_rad = r.pattern_radius_rad;
    bi.edge_min_rad = r.edge_min_rad;
    bi.edge_max_rad = r.edge_max_rad;
    bi.key_quantum = r.key_quantum;
    bi.mag_max = r.mag_max;
    bi.star_count = r.star_count;
    bi.pattern_count = r.pattern_count;
    bi.table_bits = r.table_bits;
    info.bands.push_back(bi);
    info.pattern_count += r.pattern_count;
  }
  return index;
}

void PatternIndex::ThrowStarRange(uint32_t i) const {
  throw InputError(info_.path + ": corrupt pattern index (star " + std::to_string(i) +
                   " beyond the catalogue's " + std::to_string(info_.catalog_star_count) + ")");
}

void PatternIndex::CheckCatalog(const Catalog& catalog) const {
  SKYREG_REQUIRE(data_ != nullptr, "pattern index: not opened");
  SKYREG_REQUIRE(catalog.size() == info_.catalog_star_count,
                 info_.path << ": pattern index was built from a catalogue of "
                            << info_.catalog_star_count << " stars (" << info_.catalog_path
                            << "), this one has " << catalog.size());
  for (const auto& s : samples_) {
    const uint32_t i = static_cast<uint32_t>(s[0]);
    SKYREG_REQUIRE(catalog.ra_rad(i) == s[1] && catalog.dec_rad(i) == s[2],
                   info_.path << ": pattern index was built from another catalogue ("
                              << info_.catalog_path << "): star " << s[0] << " differs");
  }
}

bool PatternIndex::SlotsNear(size_t b, const std::array<double, 5>& key, double tolerance,
                             size_t max_bins, std::vector<uint32_t>& slots) const {
  SKYREG_CHECK(b < views_.size(), "band " << b);
  const double q = info_.bands[b].key_quantum;
  std::array<int32_t, 5> lo, hi;
  size_t bins = 1;
  for (int i = 0; i < 5; ++i) {
    lo[i] = static_cast<int32_t>(std::floor(std::max(0.0, key[i] - tolerance) / q));
    hi[i] = static_cast<int32_t>(std::floor(std::min(1.0, key[i] + tolerance) / q));
    if (hi[i] < lo[i]) hi[i] = lo[i];
    bins *= static_cast<size_t>(hi[i] - lo[i] + 1);
    if (bins > max_bins) return false;
  }
  slots.clear();
  std::array<int32_t, 5> cur = lo;
  const uint32_t mask = views_[b].mask;
  while (true) {
    slots.push_back(PatternSlot(cur, mask));
    int i = 0;
    while (i < 5 && ++cur[i] > hi[i]) {
      cur[i] = lo[i];
      ++i;
    }
    if (i == 5) break;
  }
  std::sort(slots.begin(), slots.end());
  slots.erase(std::unique(slots.begin(), slots.end()), slots.end());
  return true;
}

std::span<const PatternRecord> PatternIndex::Slot(size_t b, uint32_t slot) const {
  const BandView& v = views_[b];
  const uint32_t begin = v.table[slot], end = v.table[slot + 1];
  SKYREG_REQUIRE(begin <= end && end <= v.pattern_count,
                 info_.path << ": corrupt pattern index (band " << b << " slot " << slot
                            << " range " << begin << ".." << end << ")");
  return {v.patterns + begin, v.patterns + end};
}

std::string PatternIndexInfo::Report() const {
  std::ostringstream os;
  os << "path:        " << path << "\n"
     << "version:     " << version << "\n"
     << "size:        " << file_bytes << " bytes (" << file_bytes / 1048576.0 << " MiB)\n"
     << "catalogue:   " << catalog_path << " (" << catalog_source << ", " << catalog_star_count
     << " stars, fingerprint " << std::hex << catalog_hash << std::dec << ")\n"
     << "fields:      " << options.fov_min_deg << " .. " << options.fov_max_deg
     << " deg (longer image side)\n"
     << "options:     stars_per_cell " << options.stars_per_cell << ", neighbours_per_star "
     << options.neighbours_per_star << ", pattern_radius_fraction "
     << options.pattern_radius_fraction << ", band_ratio_max " << options.band_ratio_max << "\n"
     << "build time:  " << build_seconds << " s\n"
     << "patterns:    " << pattern_count << " in " << bands.size() << " bands\n";
  char line[256];
  std::snprintf(line, sizeof(line), "%-5s %14s %8s %10s %16s %8s %8s\n", "band", "fov_deg",
                "stars", "patterns", "max_chord_deg", "mag_max", "quantum");
  os << line;
  for (size_t b = 0; b < bands.size(); ++b) {
    const PatternBandInfo& bi = bands[b];
    std::snprintf(line, sizeof(line), "%-5zu %6.2f..%6.2f %8u %10llu %7.3f..%7.3f %8.2f %8.3f\n", b,
                  bi.fov_lo_deg, bi.fov_hi_deg, bi.star_count,
                  static_cast<unsigned long long>(bi.pattern_count), bi.edge_min_rad * kRadToDeg,
                  bi.edge_max_rad * kRadToDeg, bi.mag_max, bi.key_quantum);
    os << line;
  }
  return os.str();
}

std::filesystem::path PatternIndexPathFor(const Catalog& catalog) {
  char name[96];
  std::snprintf(name, sizeof(name), "pattern-index-v%u-%016llx.bin", kVersion,
                static_cast<unsigned long long>(catalog.fingerprint()));
  return CacheDir() / name;
}

double DefaultFovMinDeg(const Catalog& catalog) {
  constexpr double kSkySquareDegrees = 4.0 * kPi * kRadToDeg * kRadToDeg;  // 41,253
  const double density = static_cast<double>(catalog.size()) / kSkySquareDegrees;
  double fov = PatternIndexBuildOptions{}.fov_min_deg;
  while (fov > 0.1 && 0.75 * (0.5 * fov) * (0.5 * fov) * density >= kMinFieldStarsForIndex) fov *= 0.5;
  return fov;
}

PatternIndex OpenOrBuildDefaultIndex(const Catalog& catalog) {
  PatternIndexBuildOptions defaults;
  defaults.fov_min_deg = DefaultFovMinDeg(catalog);
  std::filesystem::path path;
  std::string not_written;
  try {
    path = PatternIndexPathFor(catalog);  // creates CacheDir(); may fail (read-only home)
  } catch (const InputError& e) {
    not_written = e.what();
  }
  std::error_code ec;
  if (not_written.empty() && std::filesystem::exists(path, ec)) {
    try {
      PatternIndex index = PatternIndex::Open(path);
      index.CheckCatalog(catalog);
      const PatternIndexBuildOptions& o = index.Info().options;
      if (index.Info().catalog_hash == catalog.fingerprint() &&
          o.fov_min_deg == defaults.fov_min_deg && o.fov_max_deg == defaults.fov_max_deg &&
          o.stars_per_cell == defaults.stars_per_cell &&
          o.neighbours_per_star == defaults.neighbours_per_star &&
          o.pattern_radius_fraction == defaults.pattern_radius_fraction &&
          o.band_ratio_max == defaults.band_ratio_max)
        return index;
    } catch (const InputError&) {
      // damaged or foreign: rebuilt below
    }
  }
  const std::string bytes = PatternIndexBytes(catalog, defaults);
  if (not_written.empty()) {
    try {
      WriteFileAtomically(path, bytes);
      PatternIndex index = PatternIndex::Open(path);
      index.CheckCatalog(catalog);
      return index;
    } catch (const InputError& e) {
      not_written = e.what();
    }
  }
  // The cache cannot be written (read-only home on a cluster node, full disk): the index
  // lives in memory for this process, as the catalogue cache does (catalog.h).
  PatternIndex index = PatternIndex::FromBytes(
      bytes, path.empty() ? std::filesystem::path("pattern index (in memory)") : path);
  index.CheckCatalog(catalog);
  index.info_.cache_status = "not written (in memory, rebuilt by every process): " + not_written;
  return index;
}

}  // namespace skyreg
