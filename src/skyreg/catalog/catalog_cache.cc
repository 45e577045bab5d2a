#include "skyreg/catalog/catalog_cache.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <string_view>
#include <system_error>
#include <vector>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "skyreg/catalog/readers.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"
#include "skyreg/util/verified_file.h"

namespace skyreg::catalog_internal {

enum SectionId : uint32_t {
  kSourcePath,
  kMagBand,
  kRecords,
  kStrings,
  kBandFirstCell,
  kCellsInBand,
  kCellBegin,
  kCellStar,
  kCellXyz,
  kCellMag,
  kSectionCount,
};

struct Section {
  uint64_t offset;
  uint64_t bytes;
};

struct ImageHeader {
  char magic[8];
  uint32_t version;
  uint32_t endian;
  uint32_t format;
  uint32_t header_bytes;
  uint64_t file_bytes;
  uint64_t source_size;
  int64_t source_mtime;
  uint64_t content_hash;
  uint64_t star_count;
  uint64_t band_count;
  uint64_t cell_count;
  double band_height_rad;
  double mag_min, mag_max, epoch_min_jyear, epoch_max_jyear;
  uint64_t with_proper_motion, with_parallax;
  uint32_t first_source_offset;  // Star::source of the brightest star (CatalogInfo::source)
  uint32_t reserved;
  uint64_t fingerprint;  // PositionFingerprint() of the records (Catalog::fingerprint)
  Section sections[kSectionCount];
  uint64_t data_checksum;  // DataChecksum() of the large sections (star records, cell tables)
  uint64_t checksum;  // ChecksumOf(header before this field + the small sections)
};

namespace {

constexpr char kMagic[8] = {'S', 'K', 'Y', 'R', 'G', 'C', 'A', 'T'};
constexpr uint32_t kEndianWord = 0x01020304;
constexpr double kHalfPi = kPi / 2;

// Order-dependent 64-bit mixing over 8-byte words (the cache's own integrity check and the
// source content key; not cryptographic: it guards against accidents, not adversaries).
// MixBytes is the mixing without the final step, so that bytes given in pieces (each but the
// last a multiple of 8 bytes long) mix as the same bytes at once: Mix = MixEnd(MixBytes).
uint64_t MixBytes(uint64_t h, std::string_view bytes) {
  size_t i = 0;
  for (; i + 8 <= bytes.size(); i += 8) {
    uint64_t w;
    std::memcpy(&w, bytes.data() + i, 8);
    h = ((h << 7) | (h >> 57)) ^ w;
    h *= 0x100000001B3ull;
  }
  for (; i < bytes.size(); ++i) h = (h ^ static_cast<unsigned char>(bytes[i])) * 0x100000001B3ull;
  return h;
}
uint64_t MixEnd(uint64_t h) { return h ^ (h >> 29); }
uint64_t Mix(uint64_t h, std::string_view bytes) { return MixEnd(MixBytes(h, bytes)); }
uint64_t MixWord(uint64_t h, uint64_t w) {
  return Mix(h, std::string_view(reinterpret_cast<const char*>(&w), sizeof(w)));
}

uint64_t Fnv1a(std::string_view text) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : text) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

// FNV-1a over the star count (u64) and each record's ra_rad, dec_rad, mag (three doubles, in
// record order): what a pattern index checks it was built from (blind/pattern_index.h), kept
// in the header so that a process asks for it without reading every record.
uint64_t PositionFingerprint(const std::vector<StarRecord>& records) {
  uint64_t h = 0xcbf29ce484222325ull;
  auto add = [&h](const void* data, size_t bytes) {
    const unsigned char* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 0x100000001b3ull;
  };
  const uint64_t n = records.size();
  add(&n, sizeof(n));
  for (const StarRecord& r : records) {
    const double v[3] = {r.ra_rad, r.dec_rad, r.mag};
    add(v, sizeof(v));
  }
  return h;
}

// Checksum of the header up to its checksum field and of the small sections.
uint64_t HeaderChecksum(std::string_view image, const ImageHeader& h) {
  uint64_t sum = Mix(0x9E3779B97F4A7C15ull,
                     image.substr(0, offsetof(ImageHeader, checksum)));
  for (SectionId s : {kSourcePath, kMagBand, kBandFirstCell, kCellsInBand, kCellBegin}) {
    sum = Mix(sum, image.substr(h.sections[s].offset, h.sections[s].bytes));
  }
  return sum;
}

// Checksum of the large sections (the star records, strings and cell tables: ~16 MB for the
// KStars catalogue): XXH3-64 (util/verified_file.h) chained over the sections, so that a
// damaged record is a rebuild, not a solve that is silently off. Map() reads them whole only
// when no stamp says this same file was verified before.
uint64_t DataChecksum(std::string_view image, const ImageHeader& h) {
  uint64_t sum = 0x9E3779B185EBCA87ull;
  for (SectionId s : {kRecords, kStrings, kCellStar, kCellXyz, kCellMag}) {
    sum = BodyChecksum(image.substr(h.sections[s].offset, h.sections[s].bytes), sum);
  }
  return sum;
}

// Reads `bytes` at `offset` of an open file into `out` (appends); false on a short read.
// MixBytes of `bytes` of the file from `offset` into *h through `buffer`, piece by piece (the
// pieces are multiples of 8 bytes but the range's last), so that the ranges of a file, each but
// the last a multiple of 8 bytes long, mix as their bytes at once, without a buffer the size
// of the ranges (whose fresh pages cost more than the hashing: ~3 ms of a process start for
// the KStars catalogue's 1.2 MB).
bool MixFileRange(int fd, uint64_t offset, uint64_t bytes, std::vector<char>& buffer, uint64_t* h) {
  while (bytes > 0) {
    const size_t piece = static_cast<size_t>(std::min<uint64_t>(bytes, buffer.size()));
    size_t done = 0;
    while (done < piece) {
      const ssize_t got = ::pread(fd, buffer.data() + done, piece - done, static_cast<off_t>(offset + done));
      if (got <= 0) return false;
      done += static_cast<size_t>(got);
    }
    *h = MixBytes(*h, std::string_view(buffer.data(), piece));
    offset += piece;
    bytes -= piece;
  }
  return true;
}

// The cone-index geometry (also used to validate a file's tables).
struct Grid {
  double band_height_rad = 0;
  std::vector<uint32_t> band_first_cell, cells_in_band;
};

Grid MakeGrid(size_t star_count) {
  // Cells of roughly equal area holding ~24 stars on average for an all-sky catalogue, between
  // 0.5 and 10 degrees on a side: a 5-degree cone touches a few dozen cells.
  const double n = std::max<double>(1.0, static_cast<double>(star_count));
  const double cell_deg = std::clamp(std::sqrt(41253.0 * 24.0 / n), 0.5, 10.0);
  const size_t bands = static_cast<size_t>(std::ceil(180.0 / cell_deg));
  Grid g;
  g.band_height_rad = kPi / static_cast<double>(bands);
  g.cells_in_band.assign(bands, 1);
  g.band_first_cell.assign(bands + 1, 0);
  for (size_t b = 0; b < bands; ++b) {
    const double lo = -kHalfPi + b * g.band_height_rad;
    const double hi = lo + g.band_height_rad;
    const double max_cos = (lo <= 0 && hi >= 0) ? 1.0 : std::max(std::cos(lo), std::cos(hi));
    g.cells_in_band[b] = static_cast<uint32_t>(
        std::max(1.0, std::floor(kTwoPi * max_cos / g.band_height_rad)));
    g.band_first_cell[b + 1] = g.band_first_cell[b] + g.cells_in_band[b];
  }
  return g;
}

uint32_t CellOf(double ra_rad, double dec_rad, double band_height_rad, size_t bands,
                const uint32_t* band_first_cell, const uint32_t* cells_in_band) {
  const size_t b = static_cast<size_t>(std::clamp((dec_rad + kHalfPi) / band_height_rad, 0.0,
                                                  static_cast<double>(bands - 1)));
  const uint32_t n = cells_in_band[b];
  size_t c = static_cast<size_t>(WrapTwoPi(ra_rad) / kTwoPi * n);
  if (c >= n) c = n - 1;
  return band_first_cell[b] + static_cast<uint32_t>(c);
}

// Appends `value`'s bytes.
template <typename T>
void Append(std::string& out, const T* data, size_t count) {
  out.append(reinterpret_cast<const char*>(data), count * sizeof(T));
}
void Align8(std::string& out) { out.resize((out.size() + 7) & ~size_t{7}, '\0'); }

}  // namespace

std::vector<std::filesystem::path> CatalogSourceFiles(const std::filesystem::path& path,
                                                      CatalogFormat format) {
  std::vector<std::filesystem::path> files;
  switch (format) {
    case CatalogFormat::kKStarsText:
      files = {path, path.parent_path() / "namedstars.dat",
               path.parent_path() / "unnamedstars.dat"};
      break;
    case CatalogFormat::kKStarsBinary:
      files = {path};
      if (path.filename() == "namedstars.dat") files.push_back(path.parent_path() / "starnames.dat");
      break;
    case CatalogFormat::kStellarium:
      files = StellariumFiles(path);
      if (!files.empty()) files.push_back(files.front().parent_path() / "hip_pm.dat");
      break;
    case CatalogFormat::kAstrometryNetIndex:
      files = {AstrometryNetIndexFile(path)};
      break;
    default:
      files = {path};
  }
  return files;
}

uint64_t SourceContentHash(const std::vector<std::filesystem::path>& files) {
  constexpr uint64_t kWhole = 1u << 20, kEnd = 256u << 10, kBlock = 4096, kSamples = 16;
  uint64_t h = 0x243F6A8885A308D3ull;
  std::vector<char> buffer(64u << 10);
  for (const std::filesystem::path& file : files) {
    h = Mix(h, file.string());
    const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    struct stat st;
    if (fd < 0 || ::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
      if (fd >= 0) ::close(fd);
      SKYREG_REQUIRE(file != files.front(), file.string() << ": cannot read catalogue file");
      h = MixWord(h, ~uint64_t{0});  // absent companion
      continue;
    }
    const uint64_t size = static_cast<uint64_t>(st.st_size);
    h = MixWord(h, size);
    h = MixWord(h, static_cast<uint64_t>(st.st_mtim.tv_sec) * 1000000000ull +
                       static_cast<uint64_t>(st.st_mtim.tv_nsec));
    // The file's bytes hashed: all of a small file; of a large one its first and last 256 kB
    // and 16 blocks of 4 kB between (ranges that are multiples of 8 bytes: MixFileRange).
    bool ok = true;
    if (size <= kWhole) {
      ok = MixFileRange(fd, 0, size, buffer, &h);
    } else {
      ok = MixFileRange(fd, 0, kEnd, buffer, &h) && MixFileRange(fd, size - kEnd, kEnd, buffer, &h);
      for (uint64_t i = 0; ok && i < kSamples; ++i) {
        ok = MixFileRange(fd, kEnd + (size - 2 * kEnd - kBlock) * (i + 1) / (kSamples + 1), kBlock, buffer, &h);
      }
    }
    ::close(fd);
    SKYREG_REQUIRE(ok, file.string() << ": read error while hashing the catalogue");
    h = MixEnd(h);  // the file's bytes as one Mix
  }
  return h;
}

CatalogCacheKey MakeCatalogCacheKey(const std::filesystem::path& path, CatalogFormat format) {
  CatalogCacheKey key;
  std::error_code ec;
  std::filesystem::path abs = std::filesystem::weakly_canonical(path, ec);
  if (ec) abs = std::filesystem::absolute(path);
  key.source_path = abs.string();
  key.format = format;
  if (std::filesystem::is_directory(path, ec)) {
    key.source_size = 0;
    key.source_mtime = 0;
  } else {
    key.source_size = std::filesystem::file_size(path, ec);
    SKYREG_REQUIRE(!ec, path.string() << ": cannot stat catalogue file: " << ec.message());
    auto mtime = std::filesystem::last_write_time(path, ec);
    SKYREG_REQUIRE(!ec, path.string() << ": cannot read modification time: " << ec.message());
    key.source_mtime = static_cast<int64_t>(mtime.time_since_epoch().count());
  }
  key.content_hash = SourceContentHash(CatalogSourceFiles(abs, format));
  return key;
}

std::filesystem::path CatalogCachePath(const CatalogCacheKey& key) {
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx",
                static_cast<unsigned long long>(
                    Fnv1a(key.source_path + "|" + std::string(CatalogFormatName(key.format)))));
  return CacheDir() / ("catalog-" + std::string(hex) + ".bin");
}

std::string BuildCatalogImage(std::vector<Star> stars, const CatalogCacheKey& key,
                              const std::string& mag_band) {
  for (const Star& s : stars) {
    SKYREG_REQUIRE(std::isfinite(s.ra_rad) && std::isfinite(s.dec_rad) && std::isfinite(s.mag) &&
                       std::abs(s.dec_rad) <= kHalfPi + 1e-12,
                   key.source_path << ": star " << s.id << " has a non-finite or out-of-range "
                                   << "position or magnitude");
    SKYREG_REQUIRE(s.id.size() < 65536 && s.name.size() < 65536 && s.source.size() < 65536,
                   key.source_path << ": star " << s.id.substr(0, 40) << ": id/name longer than "
                                   << "65535 bytes");
  }
  auto by_mag = [](const Star& a, const Star& b) { return a.mag < b.mag; };
  if (!std::is_sorted(stars.begin(), stars.end(), by_mag)) {
    std::stable_sort(stars.begin(), stars.end(), by_mag);
  }
  const size_t n = stars.size();
  SKYREG_REQUIRE(n < (1u << 31), key.source_path << ": too many stars (" << n << ")");

  ImageHeader h{};
  std::memcpy(h.magic, kMagic, sizeof(kMagic));
  h.version = kCatalogCacheVersion;
  h.endian = kEndianWord;
  h.format = static_cast<uint32_t>(key.format);
  h.header_bytes = sizeof(ImageHeader);
  h.source_size = key.source_size;
  h.source_mtime = key.source_mtime;
  h.content_hash = key.content_hash;
  h.star_count = n;

  // String table: offset 0 is the empty string; sources are shared.
  std::string strings(2, '\0');
  auto add_string = [&](const std::string& s) -> uint32_t {
    if (s.empty()) return 0;
    SKYREG_REQUIRE(strings.size() + 2 + s.size() < (uint64_t{1} << 32),
                   key.source_path << ": string table over 4 GiB");
    const uint32_t offset = static_cast<uint32_t>(strings.size());
    const uint16_t len = static_cast<uint16_t>(s.size());
    Append(strings, &len, 1);
    strings.append(s);
    return offset;
  };
  std::vector<std::pair<std::string, uint32_t>> sources;
  std::vector<StarRecord> records(n);
  for (size_t i = 0; i < n; ++i) {
    const Star& s = stars[i];
    StarRecord& r = records[i];
    std::memset(&r, 0, sizeof(r));
    r.ra_rad = s.ra_rad;
    r.dec_rad = s.dec_rad;
    r.epoch_jyear = s.epoch_jyear;
    r.pmra_masyr = s.pmra_masyr;
    r.pmdec_masyr = s.pmdec_masyr;
    r.parallax_mas = s.parallax_mas;
    r.rv_kms = s.rv_kms;
    r.mag = s.mag;
    r.color_bv = s.color_bv;
    r.id_offset = add_string(s.id);
    r.name_offset = add_string(s.name);
    auto it = std::find_if(sources.begin(), sources.end(),
                           [&](const auto& p) { return p.first == s.source; });
    if (it == sources.end()) {
      sources.emplace_back(s.source, add_string(s.source));
      it = sources.end() - 1;
    }
    r.source_offset = it->second;
    r.flags = static_cast<uint8_t>((s.has_proper_motion ? 1 : 0) | (s.has_parallax ? 2 : 0));
  }
  h.fingerprint = PositionFingerprint(records);
  if (n > 0) {
    h.mag_min = stars.front().mag;
    h.mag_max = stars.back().mag;
    h.epoch_min_jyear = h.epoch_max_jyear = stars.front().epoch_jyear;
    h.first_source_offset = records.front().source_offset;
  }
  for (const Star& s : stars) {
    h.epoch_min_jyear = std::min(h.epoch_min_jyear, s.epoch_jyear);
    h.epoch_max_jyear = std::max(h.epoch_max_jyear, s.epoch_jyear);
    h.with_proper_motion += s.has_proper_motion;
    h.with_parallax += s.has_parallax;
  }

  // Cone index: counting sort by cell; records are in magnitude order, so each cell is too.
  const Grid grid = MakeGrid(n);
  const size_t bands = grid.cells_in_band.size();
  const size_t cells = grid.band_first_cell[bands];
  h.band_count = bands;
  h.cell_count = cells;
  h.band_height_rad = grid.band_height_rad;
  std::vector<uint32_t> cell_of(n), cell_begin(cells + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    cell_of[i] = CellOf(stars[i].ra_rad, stars[i].dec_rad, grid.band_height_rad, bands,
                        grid.band_first_cell.data(), grid.cells_in_band.data());
    ++cell_begin[cell_of[i] + 1];
  }
  for (size_t c = 0; c < cells; ++c) cell_begin[c + 1] += cell_begin[c];
  std::vector<uint32_t> fill(cell_begin.begin(), cell_begin.end() - 1);
  std::vector<uint32_t> cell_star(n);
  std::vector<double> cell_xyz(3 * n);
  std::vector<float> cell_mag(n);
  for (size_t i = 0; i < n; ++i) {
    const uint32_t k = fill[cell_of[i]]++;
    const Star& s = stars[i];
    const double cd = std::cos(s.dec_rad);
    cell_star[k] = static_cast<uint32_t>(i);
    cell_xyz[3 * k + 0] = cd * std::cos(s.ra_rad);
    cell_xyz[3 * k + 1] = cd * std::sin(s.ra_rad);
    cell_xyz[3 * k + 2] = std::sin(s.dec_rad);
    cell_mag[k] = static_cast<float>(s.mag);
  }

  std::string out(sizeof(ImageHeader), '\0');
  auto section = [&](SectionId id, const void* data, size_t bytes) {
    Align8(out);
    h.sections[id] = {out.size(), bytes};
    out.append(static_cast<const char*>(data), bytes);
  };
  section(kSourcePath, key.source_path.data(), key.source_path.size());
  section(kMagBand, mag_band.data(), mag_band.size());
  section(kRecords, records.data(), n * sizeof(StarRecord));
  section(kStrings, strings.data(), strings.size());
  section(kBandFirstCell, grid.band_first_cell.data(), (bands + 1) * sizeof(uint32_t));
  section(kCellsInBand, grid.cells_in_band.data(), bands * sizeof(uint32_t));
  section(kCellBegin, cell_begin.data(), (cells + 1) * sizeof(uint32_t));
  section(kCellStar, cell_star.data(), n * sizeof(uint32_t));
  section(kCellXyz, cell_xyz.data(), 3 * n * sizeof(double));
  section(kCellMag, cell_mag.data(), n * sizeof(float));
  Align8(out);
  h.file_bytes = out.size();
  h.data_checksum = DataChecksum(out, h);
  std::memcpy(out.data(), &h, sizeof(h));
  h.checksum = HeaderChecksum(out, h);
  std::memcpy(out.data(), &h, sizeof(h));
  return out;
}

CatalogData::~CatalogData() {
  if (map_) ::munmap(map_, map_bytes_);
}

std::shared_ptr<const CatalogData> CatalogData::Open(std::string owned,
                                                     const CatalogCacheKey* expected,
                                                     std::string* reason) {
  std::shared_ptr<CatalogData> data(new CatalogData);
  data->owned_ = std::move(owned);
  if (reinterpret_cast<uintptr_t>(data->owned_.data()) % 8 != 0) {
    // Heap blocks are 16-byte aligned in practice; copy into one that is when it is not.
    std::string copy;
    copy.reserve(data->owned_.size() + 8);
    copy = data->owned_;
    data->owned_.swap(copy);
    if (reinterpret_cast<uintptr_t>(data->owned_.data()) % 8 != 0) {
      *reason = "image buffer not 8-byte aligned";
      return nullptr;
    }
  }
  data->bytes_ = data->owned_;
  if (!data->Validate(expected, reason, nullptr, nullptr)) return nullptr;
  return data;
}

std::shared_ptr<const CatalogData> CatalogData::Map(const std::filesystem::path& path,
                                                    const CatalogCacheKey* expected,
                                                    std::string* reason) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    *reason = "no cache file";
    return nullptr;
  }
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode) || st.st_size <= 0) {
    ::close(fd);
    *reason = "empty or not a regular file";
    return nullptr;
  }
  void* p = ::mmap(nullptr, static_cast<size_t>(st.st_size), PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  if (p == MAP_FAILED) {
    *reason = "cannot map the cache file";
    return nullptr;
  }
  std::shared_ptr<CatalogData> data(new CatalogData);
  data->map_ = p;
  data->map_bytes_ = static_cast<size_t>(st.st_size);
  data->bytes_ = std::string_view(static_cast<const char*>(p), data->map_bytes_);
  const FileIdentity identity = IdentityOf(st);
  if (!data->Validate(expected, reason, &path, &identity)) return nullptr;
  return data;
}

bool CatalogData::Validate(const CatalogCacheKey* expected, std::string* reason,
                           const std::filesystem::path* path, const FileIdentity* identity) {
  const std::string_view b = bytes_;
  if (b.size() < sizeof(kMagic) || std::memcmp(b.data(), kMagic, sizeof(kMagic)) != 0) {
    *reason = "not a skyreg catalogue cache (bad magic)";
    return false;
  }
  if (b.size() < sizeof(ImageHeader)) {
    *reason = "damaged (truncated header)";
    return false;
  }
  const auto* h = reinterpret_cast<const ImageHeader*>(b.data());
  if (h->version != kCatalogCacheVersion || h->endian != kEndianWord) {
    *reason = "cache format version " + std::to_string(h->version) + " (want " +
              std::to_string(kCatalogCacheVersion) + ")";
    return false;
  }
  if (h->header_bytes != sizeof(ImageHeader) || h->file_bytes != b.size()) {
    *reason = "damaged (sizes do not match: header says " + std::to_string(h->file_bytes) +
              " bytes, file has " + std::to_string(b.size()) + ")";
    return false;
  }
  const uint64_t n = h->star_count, bands = h->band_count, cells = h->cell_count;
  if (n >= (1u << 31) || n > b.size() / sizeof(StarRecord) || bands < 1 || bands > 4096 ||
      cells < bands || cells > kMaxCells) {
    *reason = "damaged (implausible counts)";
    return false;
  }
  const uint64_t want[kSectionCount] = {
      h->sections[kSourcePath].bytes, h->sections[kMagBand].bytes, n * sizeof(StarRecord),
      h->sections[kStrings].bytes,    (bands + 1) * 4,             bands * 4,
      (cells + 1) * 4,                n * 4,                       n * 24,
      n * 4};
  for (uint32_t s = 0; s < kSectionCount; ++s) {
    const Section& sec = h->sections[s];
    if (sec.offset % 8 != 0 || sec.offset < sizeof(ImageHeader) || sec.offset > b.size() ||
        sec.bytes > b.size() - sec.offset || sec.bytes != want[s]) {
      *reason = "damaged (section " + std::to_string(s) + " out of bounds or of the wrong size)";
      return false;
    }
  }
  if (h->sections[kSourcePath].bytes > 65536 || h->sections[kMagBand].bytes > 256 ||
      h->sections[kStrings].bytes < 2 || h->sections[kStrings].bytes >= (uint64_t{1} << 32)) {
    *reason = "damaged (string sections)";
    return false;
  }
  if (HeaderChecksum(b, *h) != h->checksum) {
    *reason = "damaged (checksum)";
    return false;
  }
  const bool stamped = path && identity && VerifiedBefore(*path, *identity, h->data_checksum);
  if (!stamped) {
    if (DataChecksum(b, *h) != h->data_checksum) {
      *reason = "damaged (star records or cell tables: checksum)";
      return false;
    }
    if (path && identity) RecordVerified(*path, *identity, h->data_checksum);
  }
  auto at = [&](SectionId s) { return b.data() + h->sections[s].offset; };
  band_first_cell_ = reinterpret_cast<const uint32_t*>(at(kBandFirstCell));
  cells_in_band_ = reinterpret_cast<const uint32_t*>(at(kCellsInBand));
  cell_begin_ = reinterpret_cast<const uint32_t*>(at(kCellBegin));
  // Band and cell tables: consistent, so that Cone() can index them without checks.
  if (!(std::isfinite(h->band_height_rad) &&
        std::abs(h->band_height_rad * static_cast<double>(bands) - kPi) < 1e-9) ||
      band_first_cell_[0] != 0 || band_first_cell_[bands] != cells || cell_begin_[0] != 0 ||
      cell_begin_[cells] != n) {
    *reason = "damaged (index tables)";
    return false;
  }
  for (uint64_t k = 0; k < bands; ++k) {
    if (cells_in_band_[k] < 1 ||
        uint64_t{band_first_cell_[k]} + cells_in_band_[k] != band_first_cell_[k + 1]) {
      *reason = "damaged (band table)";
      return false;
    }
  }
  for (uint64_t c = 0; c < cells; ++c) {
    if (cell_begin_[c] > cell_begin_[c + 1]) {
      *reason = "damaged (cell table)";
      return false;
    }
  }
  if (expected) {
    source_path_ = std::string_view(at(kSourcePath), h->sections[kSourcePath].bytes);
    if (source_path_ != expected->source_path ||
        h->format != static_cast<uint32_t>(expected->format)) {
      *reason = "cache is for " + std::string(source_path_);
      return false;
    }
    if (h->source_size != expected->source_size || h->source_mtime != expected->source_mtime) {
      *reason = "source changed (size or modification time)";
      return false;
    }
    if (h->content_hash != expected->content_hash) {
      *reason = "source changed (content)";
      return false;
    }
  }
  header_ = h;
  star_count_ = n;
  bands_ = bands;
  band_height_rad_ = h->band_height_rad;
  records_ = reinterpret_cast<const unsigned char*>(at(kRecords));
  strings_ = reinterpret_cast<const unsigned char*>(at(kStrings));
  strings_bytes_ = h->sections[kStrings].bytes;
  source_path_ = std::string_view(at(kSourcePath), h->sections[kSourcePath].bytes);
  mag_band_ = std::string_view(at(kMagBand), h->sections[kMagBand].bytes);
  cell_star_ = reinterpret_cast<const uint32_t*>(at(kCellStar));
  cell_xyz_ = reinterpret_cast<const double*>(at(kCellXyz));
  cell_mag_ = reinterpret_cast<const float*>(at(kCellMag));
  return true;
}

std::string_view CatalogData::StringAt(uint32_t offset) const {
  if (uint64_t{offset} + 2 > strings_bytes_) return {};
  uint16_t len;
  std::memcpy(&len, strings_ + offset, 2);
  if (uint64_t{offset} + 2 + len > strings_bytes_) return {};
  return {reinterpret_cast<const char*>(strings_ + offset + 2), len};
}

Star CatalogData::StarAt(uint32_t index) const {
  SKYREG_CHECK(index < star_count_, "catalogue index " << index << " out of range (size "
                                                        << star_count_ << ")");
  StarRecord r;
  std::memcpy(&r, records_ + size_t{index} * sizeof(StarRecord), sizeof(r));
  Star s;
  s.source = StringAt(r.source_offset);
  s.id = StringAt(r.id_offset);
  s.name = StringAt(r.name_offset);
  s.ra_rad = r.ra_rad;
  s.dec_rad = r.dec_rad;
  s.epoch_jyear = r.epoch_jyear;
  s.pmra_masyr = r.pmra_masyr;
  s.pmdec_masyr = r.pmdec_masyr;
  s.parallax_mas = r.parallax_mas;
  s.rv_kms = r.rv_kms;
  s.mag = r.mag;
  s.color_bv = r.color_bv;
  s.has_proper_motion = r.flags & 1;
  s.has_parallax = r.flags & 2;
  return s;
}

double CatalogData::FieldAt(uint32_t index, size_t field_offset) const {
  SKYREG_CHECK(index < star_count_ && field_offset + sizeof(double) <= sizeof(StarRecord),
               "catalogue index " << index << " out of range (size " << star_count_ << ")");
  double value;
  std::memcpy(&value, records_ + size_t{index} * sizeof(StarRecord) + field_offset, sizeof(value));
  return value;
}

uint64_t CatalogData::fingerprint() const { return header_->fingerprint; }

void CatalogData::FillInfo(CatalogInfo* info) const {
  info->star_count = star_count_;
  info->mag_min = header_->mag_min;
  info->mag_max = header_->mag_max;
  info->epoch_min_jyear = header_->epoch_min_jyear;
  info->epoch_max_jyear = header_->epoch_max_jyear;
  info->with_proper_motion = header_->with_proper_motion;
  info->with_parallax = header_->with_parallax;
  info->source = std::string(StringAt(header_->first_source_offset));
  info->mag_band = std::string(mag_band_);
}

std::vector<uint32_t> CatalogData::Cone(double ra_rad, double dec_rad, double radius_rad,
                                        double mag_max) const {
  std::vector<uint32_t> out;
  if (star_count_ == 0) return out;
  const double radius = std::min(radius_rad, kPi);
  const double cos_r = std::cos(radius);
  const double cd = std::cos(dec_rad);
  const double cx = cd * std::cos(ra_rad), cy = cd * std::sin(ra_rad), cz = std::sin(dec_rad);
  const double ra0 = WrapTwoPi(ra_rad);
  // Bands touched, and the largest RA offset of any point of the cap from its centre
  // (asin(sin r / cos dec) for a cap that does not contain a pole), with a small margin.
  const double margin = 1e-9;
  const double dec_lo = dec_rad - radius - margin, dec_hi = dec_rad + radius + margin;
  const bool all_ra = dec_hi >= kHalfPi || dec_lo <= -kHalfPi || radius >= kHalfPi;
  const double dra = all_ra ? kPi : std::asin(std::min(1.0, std::sin(radius) / cd)) + margin;
  const size_t b_lo = static_cast<size_t>(
      std::clamp((dec_lo + kHalfPi) / band_height_rad_, 0.0, static_cast<double>(bands_ - 1)));
  const size_t b_hi = static_cast<size_t>(
      std::clamp((dec_hi + kHalfPi) / band_height_rad_, 0.0, static_cast<double>(bands_ - 1)));
  auto scan_cell = [&](uint32_t cell) {
    for (uint32_t k = cell_begin_[cell], end = cell_begin_[cell + 1]; k < end; ++k) {
      if (cell_mag_[k] > mag_max) break;  // cells are in magnitude order
      const double* p = &cell_xyz_[3 * size_t{k}];
      const uint32_t star = cell_star_[k];
      if (p[0] * cx + p[1] * cy + p[2] * cz >= cos_r && star < star_count_) out.push_back(star);
    }
  };
  for (size_t b = b_lo; b <= b_hi; ++b) {
    const uint32_t n = cells_in_band_[b];
    const uint32_t first = band_first_cell_[b];
    const double width = kTwoPi / n;
    const long c_lo = static_cast<long>(std::floor((ra0 - dra) / width));
    const long c_hi = static_cast<long>(std::floor((ra0 + dra) / width));
    if (all_ra || c_hi - c_lo + 1 >= static_cast<long>(n)) {
      for (uint32_t c = 0; c < n; ++c) scan_cell(first + c);
    } else {
      for (long c = c_lo; c <= c_hi; ++c) {
        const long wrapped = ((c % static_cast<long>(n)) + n) % static_cast<long>(n);
        scan_cell(first + static_cast<uint32_t>(wrapped));
      }
    }
  }
  std::sort(out.begin(), out.end());  // index order is magnitude order
  return out;
}

}  // namespace skyreg::catalog_internal
