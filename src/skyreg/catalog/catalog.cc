#include "skyreg/catalog/catalog.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "skyreg/catalog/catalog_cache.h"
#include "skyreg/catalog/readers.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

constexpr double kHalfPi = kPi / 2;

struct FormatName {
  CatalogFormat format;
  const char* name;
};
constexpr FormatName kFormatNames[] = {
    {CatalogFormat::kAuto, "auto"},           {CatalogFormat::kKStarsText, "kstars"},
    {CatalogFormat::kKStarsBinary, "kstars-binary"}, {CatalogFormat::kHipparcosMain, "hip1"},
    {CatalogFormat::kHipparcos2, "hip2"},     {CatalogFormat::kTycho2, "tycho2"},
    {CatalogFormat::kCsv, "csv"},
};

bool AllDigits(std::string_view text) {
  if (text.empty()) return false;
  for (char c : text) {
    if (c < '0' || c > '9') return false;
  }
  return true;
}

bool IsNumber(std::string_view text) {
  try {
    ParseDouble(text, "");
    return true;
  } catch (const InputError&) {
    return false;
  }
}

std::string LowerCase(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// Reads up to `max_bytes` from the start of the file.
std::string ReadPrefix(const std::filesystem::path& path, size_t max_bytes) {
  std::ifstream in(path, std::ios::binary);
  SKYREG_REQUIRE(in, path.string() << ": cannot open for reading");
  std::string buf(max_bytes, '\0');
  in.read(buf.data(), static_cast<std::streamsize>(max_bytes));
  buf.resize(static_cast<size_t>(in.gcount()));
  return buf;
}

// A read-only memory map of a whole file (the cache load path: no copy, no zero-fill).
class MappedFile {
 public:
  explicit MappedFile(const std::filesystem::path& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return;
    struct stat st;
    if (::fstat(fd, &st) == 0 && st.st_size > 0) {
      void* p = ::mmap(nullptr, static_cast<size_t>(st.st_size), PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
      if (p != MAP_FAILED) {
        data_ = p;
        size_ = static_cast<size_t>(st.st_size);
        ::madvise(data_, size_, MADV_SEQUENTIAL | MADV_WILLNEED);
      }
    }
    ::close(fd);
  }
  ~MappedFile() {
    if (data_) ::munmap(data_, size_);
  }
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  bool ok() const { return data_ != nullptr; }
  std::string_view bytes() const { return {static_cast<const char*>(data_), size_}; }

 private:
  void* data_ = nullptr;
  size_t size_ = 0;
};

std::string MagBand(CatalogFormat format, const std::vector<Star>& stars) {
  switch (format) {
    case CatalogFormat::kKStarsText:
    case CatalogFormat::kKStarsBinary:
    case CatalogFormat::kTycho2:
      return "V";
    case CatalogFormat::kHipparcosMain:
    case CatalogFormat::kHipparcos2:
      return "Hp";
    case CatalogFormat::kCsv:
      return !stars.empty() && stars.front().source == "gaia" ? "G" : "mag";
    case CatalogFormat::kAuto:
      break;
  }
  return "";
}

std::vector<Star> ReadStars(const std::filesystem::path& path, CatalogFormat format) {
  switch (format) {
    case CatalogFormat::kKStarsText:
      return ReadKStarsText(path);
    case CatalogFormat::kKStarsBinary:
      return ReadKStarsBinary(path);
    case CatalogFormat::kHipparcosMain:
      return ReadHipparcosMain(path);
    case CatalogFormat::kHipparcos2:
      return ReadHipparcos2(path);
    case CatalogFormat::kTycho2:
      return ReadTycho2(path);
    case CatalogFormat::kCsv:
      return ReadStarCsv(path);
    case CatalogFormat::kAuto:
      break;
  }
  SKYREG_CHECK(false, "ReadStars called with kAuto");
}

}  // namespace

std::string_view CatalogFormatName(CatalogFormat format) {
  for (const FormatName& f : kFormatNames) {
    if (f.format == format) return f.name;
  }
  return "unknown";
}

CatalogFormat ParseCatalogFormat(std::string_view name) {
  std::string lower = LowerCase(Trim(name));
  std::string names;
  for (const FormatName& f : kFormatNames) {
    if (lower == f.name) return f.format;
    names += names.empty() ? "" : ", ";
    names += f.name;
  }
  SKYREG_REQUIRE(false, "unknown catalogue format '" << name << "'; expected one of " << names);
}

CatalogFormat DetectCatalogFormat(const std::filesystem::path& path) {
  const std::string head = ReadPrefix(path, 1 << 16);
  SKYREG_REQUIRE(!head.empty(), path.string() << ": empty file, not a star catalogue");
  if (head.size() >= 129 && head.compare(0, 6, "KStars") == 0 &&
      ((head[124] == 'S' && head[125] == 'K') || (head[124] == 'K' && head[125] == 'S'))) {
    return CatalogFormat::kKStarsBinary;
  }
  // First line that is neither blank nor a '#' comment (the last one may be cut by the prefix).
  std::vector<std::string_view> lines = internal::SplitLines(head);
  if (lines.size() > 1 && head.size() == (1u << 16)) lines.pop_back();
  std::string_view first;
  for (std::string_view line : lines) {
    if (!IsBlank(line) && line[0] != '#') {
      first = line;
      break;
    }
  }
  SKYREG_REQUIRE(!first.empty(), path.string() << ": no data line in the first 64 KiB");
  if (first.size() > 2 && first[0] == 'H' && first[1] == '|' &&
      std::count(first.begin(), first.end(), '|') >= 70) {
    return CatalogFormat::kHipparcosMain;
  }
  if (first.size() >= 13 && AllDigits(first.substr(0, 4)) && first[4] == ' ' &&
      AllDigits(first.substr(5, 5)) && first[10] == ' ' && first[12] == '|') {
    return CatalogFormat::kTycho2;
  }
  if (first.size() >= 60 && first[9] == ' ' && (first[10] == '+' || first[10] == '-') &&
      first[6] == '.' && AllDigits(first.substr(0, 6)) && first.find('|') == first.npos) {
    return CatalogFormat::kKStarsText;
  }
  if (first.size() >= 171 && first.find('|') == first.npos && AllDigits(Trim(first.substr(0, 6))) &&
      IsNumber(first.substr(15, 13)) && IsNumber(first.substr(29, 13))) {
    return CatalogFormat::kHipparcos2;
  }
  if (first.find(',') != first.npos) {
    std::string header = LowerCase(first);
    bool has_ra = false, has_dec = false;
    for (const std::string& col : Split(header, ',')) {
      std::string c(Trim(col));
      if (c.size() >= 2 && c.front() == '"' && c.back() == '"') c = c.substr(1, c.size() - 2);
      has_ra |= c == "ra";
      has_dec |= c == "dec";
    }
    if (has_ra && has_dec) return CatalogFormat::kCsv;
  }
  SKYREG_REQUIRE(false, path.string()
                            << ": cannot tell the catalogue format from its content (first data "
                               "line: '"
                            << first.substr(0, 60)
                            << "'); expected KStars stars.dat/namedstars.dat, CDS hip_main.dat, "
                               "hip2.dat, Tycho-2 catalog.dat, or CSV with ra,dec,mag header");
}

std::string CatalogInfo::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  os << star_count << " stars from " << source << " (" << CatalogFormatName(format) << ", " << path
     << "), " << mag_band << " " << mag_min << ".." << mag_max << ", epoch J";
  os.precision(2);
  os << epoch_min_jyear;
  if (epoch_max_jyear != epoch_min_jyear) os << "..J" << epoch_max_jyear;
  if (!cache_status.empty()) os << ", cache " << cache_status;
  os.precision(1);
  os << ", " << load_ms << " ms";
  return os.str();
}

Catalog::Catalog(std::vector<Star> stars, CatalogInfo info)
    : stars_(std::move(stars)), info_(std::move(info)) {
  for (size_t i = 0; i < stars_.size(); ++i) {
    const Star& s = stars_[i];
    SKYREG_REQUIRE(std::isfinite(s.ra_rad) && std::isfinite(s.dec_rad) && std::isfinite(s.mag) &&
                       std::abs(s.dec_rad) <= kHalfPi + 1e-12,
                   info_.path << ": star " << s.id << " has a non-finite or out-of-range "
                              << "position or magnitude");
  }
  auto by_mag = [](const Star& a, const Star& b) { return a.mag < b.mag; };
  if (!std::is_sorted(stars_.begin(), stars_.end(), by_mag)) {
    std::stable_sort(stars_.begin(), stars_.end(), by_mag);
  }
  info_.star_count = stars_.size();
  info_.with_proper_motion = info_.with_parallax = 0;
  if (!stars_.empty()) {
    info_.mag_min = stars_.front().mag;
    info_.mag_max = stars_.back().mag;
    info_.epoch_min_jyear = info_.epoch_max_jyear = stars_.front().epoch_jyear;
    info_.source = stars_.front().source;
  }
  for (const Star& s : stars_) {
    info_.epoch_min_jyear = std::min(info_.epoch_min_jyear, s.epoch_jyear);
    info_.epoch_max_jyear = std::max(info_.epoch_max_jyear, s.epoch_jyear);
    info_.with_proper_motion += s.has_proper_motion;
    info_.with_parallax += s.has_parallax;
  }
  BuildIndex();
}

uint32_t Catalog::CellOf(double ra_rad, double dec_rad) const {
  const size_t bands = cells_in_band_.size();
  size_t b = static_cast<size_t>(std::clamp((dec_rad + kHalfPi) / band_height_rad_, 0.0,
                                            static_cast<double>(bands - 1)));
  const uint32_t n = cells_in_band_[b];
  size_t c = static_cast<size_t>(WrapTwoPi(ra_rad) / kTwoPi * n);
  if (c >= n) c = n - 1;
  return band_first_cell_[b] + static_cast<uint32_t>(c);
}

void Catalog::BuildIndex() {
  // Cells of roughly equal area holding ~24 stars on average for an all-sky catalogue, between
  // 0.5 and 10 degrees on a side: a 5-degree cone touches a few dozen cells.
  const double n = std::max<double>(1.0, static_cast<double>(stars_.size()));
  const double cell_deg = std::clamp(std::sqrt(41253.0 * 24.0 / n), 0.5, 10.0);
  const size_t bands = static_cast<size_t>(std::ceil(180.0 / cell_deg));
  band_height_rad_ = kPi / static_cast<double>(bands);
  cells_in_band_.assign(bands, 1);
  band_first_cell_.assign(bands + 1, 0);
  for (size_t b = 0; b < bands; ++b) {
    const double lo = -kHalfPi + b * band_height_rad_;
    const double hi = lo + band_height_rad_;
    const double max_cos = (lo <= 0 && hi >= 0) ? 1.0 : std::max(std::cos(lo), std::cos(hi));
    cells_in_band_[b] = static_cast<uint32_t>(
        std::max(1.0, std::floor(kTwoPi * max_cos / band_height_rad_)));
    band_first_cell_[b + 1] = band_first_cell_[b] + cells_in_band_[b];
  }
  const size_t cells = band_first_cell_[bands];
  // Counting sort by cell; stars_ is in magnitude order, so each cell stays in magnitude order.
  std::vector<uint32_t> cell_of(stars_.size());
  cell_begin_.assign(cells + 1, 0);
  for (size_t i = 0; i < stars_.size(); ++i) {
    cell_of[i] = CellOf(stars_[i].ra_rad, stars_[i].dec_rad);
    ++cell_begin_[cell_of[i] + 1];
  }
  for (size_t c = 0; c < cells; ++c) cell_begin_[c + 1] += cell_begin_[c];
  std::vector<uint32_t> fill(cell_begin_.begin(), cell_begin_.end() - 1);
  cell_star_.assign(stars_.size(), 0);
  cell_xyz_.assign(3 * stars_.size(), 0.0);
  cell_mag_.assign(stars_.size(), 0.0);
  for (size_t i = 0; i < stars_.size(); ++i) {
    const uint32_t k = fill[cell_of[i]]++;
    const Star& s = stars_[i];
    const double cd = std::cos(s.dec_rad);
    cell_star_[k] = static_cast<uint32_t>(i);
    cell_xyz_[3 * k + 0] = cd * std::cos(s.ra_rad);
    cell_xyz_[3 * k + 1] = cd * std::sin(s.ra_rad);
    cell_xyz_[3 * k + 2] = std::sin(s.dec_rad);
    cell_mag_[k] = s.mag;
  }
}

std::vector<uint32_t> Catalog::Cone(double ra_rad, double dec_rad, double radius_rad,
                                    double mag_max) const {
  SKYREG_REQUIRE(std::isfinite(ra_rad) && std::isfinite(dec_rad) &&
                     std::abs(dec_rad) <= kHalfPi + 1e-12,
                 "Cone: centre must be finite with |dec| <= 90 deg, got ra " << ra_rad * kRadToDeg
                     << " deg, dec " << dec_rad * kRadToDeg << " deg");
  SKYREG_REQUIRE(radius_rad >= 0 && !std::isnan(radius_rad),
                 "Cone: radius must be >= 0, got " << radius_rad * kRadToDeg << " deg");
  std::vector<uint32_t> out;
  if (stars_.empty()) return out;
  const double radius = std::min(radius_rad, kPi);
  const double cos_r = std::cos(radius);
  const double cd = std::cos(dec_rad);
  const double cx = cd * std::cos(ra_rad), cy = cd * std::sin(ra_rad), cz = std::sin(dec_rad);
  const double ra0 = WrapTwoPi(ra_rad);
  const size_t bands = cells_in_band_.size();
  // Bands touched, and the largest RA offset of any point of the cap from its centre
  // (asin(sin r / cos dec) for a cap that does not contain a pole), with a small margin.
  const double margin = 1e-9;
  const double dec_lo = dec_rad - radius - margin, dec_hi = dec_rad + radius + margin;
  const bool all_ra = dec_hi >= kHalfPi || dec_lo <= -kHalfPi || radius >= kHalfPi;
  const double dra = all_ra ? kPi : std::asin(std::min(1.0, std::sin(radius) / cd)) + margin;
  const size_t b_lo = static_cast<size_t>(
      std::clamp((dec_lo + kHalfPi) / band_height_rad_, 0.0, static_cast<double>(bands - 1)));
  const size_t b_hi = static_cast<size_t>(
      std::clamp((dec_hi + kHalfPi) / band_height_rad_, 0.0, static_cast<double>(bands - 1)));
  auto scan_cell = [&](uint32_t cell) {
    for (uint32_t k = cell_begin_[cell], end = cell_begin_[cell + 1]; k < end; ++k) {
      if (cell_mag_[k] > mag_max) break;  // cells are in magnitude order
      const double* p = &cell_xyz_[3 * k];
      if (p[0] * cx + p[1] * cy + p[2] * cz >= cos_r) out.push_back(cell_star_[k]);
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

Catalog LoadCatalog(const std::filesystem::path& path, CatalogFormat format) {
  Stopwatch watch;
  SKYREG_REQUIRE(std::filesystem::exists(path), path.string() << ": catalogue file not found");
  if (format == CatalogFormat::kAuto) format = DetectCatalogFormat(path);
  std::vector<Star> stars = ReadStars(path, format);
  CatalogInfo info;
  info.path = path.string();
  info.format = format;
  info.mag_band = MagBand(format, stars);
  Catalog catalog(std::move(stars), std::move(info));
  catalog.info_.load_ms = watch.ElapsedMs();
  return catalog;
}

Catalog LoadCatalogCached(const std::filesystem::path& path, CatalogFormat format) {
  Stopwatch watch;
  SKYREG_REQUIRE(std::filesystem::exists(path), path.string() << ": catalogue file not found");
  if (format == CatalogFormat::kAuto) format = DetectCatalogFormat(path);
  const internal::CatalogCacheKey key = internal::MakeCatalogCacheKey(path, format);
  std::filesystem::path cache_path;
  try {
    cache_path = internal::CatalogCachePath(key);  // creates CacheDir(); may fail
  } catch (const InputError& e) {
    Catalog catalog = LoadCatalog(path, format);
    catalog.info_.cache_status = std::string("not written: ") + e.what();
    catalog.info_.load_ms = watch.ElapsedMs();
    return catalog;
  }
  std::string status = "built: " + cache_path.string();
  if (const MappedFile cache(cache_path); cache.ok()) {
    std::vector<Star> stars;
    CatalogInfo info;
    std::string reason;
    if (internal::DecodeCatalogCache(cache.bytes(), key, &stars, &info.mag_band, &reason)) {
      info.path = path.string();
      info.format = format;
      info.cache_status = "hit";
      Catalog catalog(std::move(stars), std::move(info));
      catalog.info_.load_ms = watch.ElapsedMs();
      return catalog;
    }
    status = "rebuilt: " + reason;
  }
  Catalog catalog = LoadCatalog(path, format);
  try {
    WriteFileAtomically(cache_path,
                        internal::EncodeCatalogCache(key, catalog.info_.mag_band, catalog.stars_));
  } catch (const InputError& e) {
    status = std::string("not written: ") + e.what();
  }
  catalog.info_.cache_status = status;
  catalog.info_.load_ms = watch.ElapsedMs();
  return catalog;
}

std::filesystem::path DefaultCatalogPath() { return "/usr/share/kstars/stars.dat"; }

Catalog LoadDefaultCatalog() {
  const std::filesystem::path path = DefaultCatalogPath();
  SKYREG_REQUIRE(std::filesystem::exists(path),
                 path.string() << ": the default star catalogue is missing; install the Debian "
                                  "package kstars-data (tools/install_deps.sh does)");
  return LoadCatalogCached(path, CatalogFormat::kKStarsText);
}

}  // namespace skyreg
