#include "skyreg/catalog/catalog.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <fstream>
#include <sstream>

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
    {CatalogFormat::kCsv, "csv"},      {CatalogFormat::kStellarium, "stellarium"},
    {CatalogFormat::kAstrometryNetIndex, "anindex"},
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

std::string MagBand(CatalogFormat format, const std::vector<Star>& stars,
                    const std::filesystem::path& path) {
  switch (format) {
    case CatalogFormat::kKStarsText:
    case CatalogFormat::kKStarsBinary:
    case CatalogFormat::kTycho2:
    case CatalogFormat::kStellarium:
      return "V";
    case CatalogFormat::kHipparcosMain:
    case CatalogFormat::kHipparcos2:
      return "Hp";
    case CatalogFormat::kCsv:
      return !stars.empty() && stars.front().source == "gaia" ? "G" : "mag";
    case CatalogFormat::kAstrometryNetIndex:
      return AstrometryNetIndexBand(path);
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
    case CatalogFormat::kStellarium:
      return ReadStellarium(path);
    case CatalogFormat::kAstrometryNetIndex:
      return ReadAstrometryNetIndex(path);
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
  if (std::filesystem::is_directory(path)) {
    if (!StellariumFiles(path).empty()) return CatalogFormat::kStellarium;
    SKYREG_REQUIRE(!AstrometryNetIndexFile(path).empty(),
                   path.string() << ": a directory, and it holds no Stellarium stars_*.cat "
                                    "files and no astrometry.net index files; --catalog takes a "
                                    "catalogue file or such a directory");
    return CatalogFormat::kAstrometryNetIndex;
  }
  const std::string head = ReadPrefix(path, 1 << 16);
  SKYREG_REQUIRE(!head.empty(), path.string() << ": empty file, not a star catalogue");
  if (head.compare(0, 9, "SIMPLE  =") == 0) {
    SKYREG_REQUIRE(IsAstrometryNetIndex(path),
                   path.string() << ": a FITS file without an astrometry.net star kd-tree; the "
                                    "FITS catalogues skyreg reads are astrometry.net index files");
    return CatalogFormat::kAstrometryNetIndex;
  }
  if (head.size() >= 32 && IsStellariumMagic(head)) return CatalogFormat::kStellarium;
  if (head.size() >= 129 && head.compare(0, 6, "KStars") == 0 &&
      ((head[124] == 'S' && head[125] == 'K') || (head[124] == 'K' && head[125] == 'S'))) {
    return CatalogFormat::kKStarsBinary;
  }
  // First line that is neither blank nor a '#' comment (the last one may be cut by the prefix).
  std::vector<std::string_view> lines = catalog_internal::SplitLines(head);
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
                               "hip2.dat, Tycho-2 catalog.dat, Stellarium stars_*.cat, an astrometry.net "
                               "index file, or CSV with ra,dec,mag header");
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

Catalog::Catalog(std::vector<Star> stars, CatalogInfo info) : info_(std::move(info)) {
  catalog_internal::CatalogCacheKey key;
  key.source_path = info_.path;
  key.format = info_.format;
  std::string reason;
  data_ = catalog_internal::CatalogData::Open(
      catalog_internal::BuildCatalogImage(std::move(stars), key, info_.mag_band), nullptr, &reason);
  SKYREG_CHECK(data_ != nullptr, "a freshly built catalogue image is invalid: " << reason);
  data_->FillInfo(&info_);
}

size_t Catalog::size() const { return data_ ? data_->size() : 0; }

Star Catalog::operator[](uint32_t index) const {
  SKYREG_CHECK(data_ != nullptr, "index " << index << " into an empty catalogue");
  return data_->StarAt(index);
}

uint64_t Catalog::fingerprint() const { return data_ ? data_->fingerprint() : 0; }

double Catalog::mag(uint32_t index) const {
  SKYREG_CHECK(data_ != nullptr, "index " << index << " into an empty catalogue");
  return data_->FieldAt(index, offsetof(catalog_internal::StarRecord, mag));
}

double Catalog::ra_rad(uint32_t index) const {
  SKYREG_CHECK(data_ != nullptr, "index " << index << " into an empty catalogue");
  return data_->FieldAt(index, offsetof(catalog_internal::StarRecord, ra_rad));
}

double Catalog::dec_rad(uint32_t index) const {
  SKYREG_CHECK(data_ != nullptr, "index " << index << " into an empty catalogue");
  return data_->FieldAt(index, offsetof(catalog_internal::StarRecord, dec_rad));
}

std::vector<Star> Catalog::ToVector() const {
  std::vector<Star> out;
  out.reserve(size());
  for (uint32_t i = 0; i < size(); ++i) out.push_back(data_->StarAt(i));
  return out;
}

std::optional<uint32_t> Catalog::Find(std::string_view key) const {
  for (uint32_t i = 0; i < size(); ++i) {
    const Star s = data_->StarAt(i);
    if (s.id == key || s.name == key) return i;
  }
  return std::nullopt;
}

std::vector<uint32_t> Catalog::Cone(double ra_rad, double dec_rad, double radius_rad,
                                    double mag_max) const {
  SKYREG_REQUIRE(std::isfinite(ra_rad) && std::isfinite(dec_rad) &&
                     std::abs(dec_rad) <= kHalfPi + 1e-12,
                 "Cone: centre must be finite with |dec| <= 90 deg, got ra " << ra_rad * kRadToDeg
                     << " deg, dec " << dec_rad * kRadToDeg << " deg");
  SKYREG_REQUIRE(radius_rad >= 0 && !std::isnan(radius_rad),
                 "Cone: radius must be >= 0, got " << radius_rad * kRadToDeg << " deg");
  if (!data_) return {};
  return data_->Cone(ra_rad, dec_rad, radius_rad, mag_max);
}

Catalog LoadCatalog(const std::filesystem::path& path, CatalogFormat format) {
  Stopwatch watch;
  SKYREG_REQUIRE(std::filesystem::exists(path), path.string() << ": catalogue file not found");
  if (format == CatalogFormat::kAuto) format = DetectCatalogFormat(path);
  std::vector<Star> stars = ReadStars(path, format);
  CatalogInfo info;
  info.path = path.string();
  info.format = format;
  info.mag_band = MagBand(format, stars, path);
  Catalog catalog(std::move(stars), std::move(info));
  catalog.info_.load_ms = watch.ElapsedMs();
  return catalog;
}

Catalog LoadCatalogCached(const std::filesystem::path& path, CatalogFormat format) {
  Stopwatch watch;
  SKYREG_REQUIRE(std::filesystem::exists(path), path.string() << ": catalogue file not found");
  if (format == CatalogFormat::kAuto) format = DetectCatalogFormat(path);
  const catalog_internal::CatalogCacheKey key = catalog_internal::MakeCatalogCacheKey(path, format);
  std::filesystem::path cache_path;
  try {
    cache_path = catalog_internal::CatalogCachePath(key);  // creates CacheDir(); may fail
  } catch (const InputError& e) {
    Catalog catalog = LoadCatalog(path, format);
    catalog.info_.cache_status = std::string("not written: ") + e.what();
    catalog.info_.load_ms = watch.ElapsedMs();
    return catalog;
  }
  std::string status = "built: " + cache_path.string();
  std::string reason;
  if (auto data = catalog_internal::CatalogData::Map(cache_path, &key, &reason)) {
    Catalog catalog;
    catalog.data_ = std::move(data);
    catalog.info_.path = path.string();
    catalog.info_.format = format;
    catalog.info_.cache_status = "hit";
    catalog.data_->FillInfo(&catalog.info_);
    catalog.info_.load_ms = watch.ElapsedMs();
    return catalog;
  }
  if (std::filesystem::exists(cache_path)) status = "rebuilt: " + reason;
  std::vector<Star> stars = ReadStars(path, format);
  const std::string band = MagBand(format, stars, path);
  std::string image = catalog_internal::BuildCatalogImage(std::move(stars), key, band);
  try {
    WriteFileAtomically(cache_path, image);
  } catch (const InputError& e) {
    status = std::string("not written: ") + e.what();
  }
  Catalog catalog;
  catalog.data_ = catalog_internal::CatalogData::Open(std::move(image), &key, &reason);
  SKYREG_CHECK(catalog.data_ != nullptr, "a freshly built catalogue image is invalid: " << reason);
  catalog.info_.path = path.string();
  catalog.info_.format = format;
  catalog.info_.cache_status = status;
  catalog.data_->FillInfo(&catalog.info_);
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
