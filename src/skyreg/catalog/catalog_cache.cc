#include "skyreg/catalog/catalog_cache.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <system_error>

#include <sys/mman.h>

#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"

namespace skyreg::internal {
namespace {

constexpr char kMagic[8] = {'S', 'K', 'Y', 'R', 'G', 'C', 'A', 'T'};
constexpr uint32_t kEndianWord = 0x01020304;

template <typename T>
void Put(std::string& out, T value) {
  char buf[sizeof(T)];
  std::memcpy(buf, &value, sizeof(T));
  out.append(buf, sizeof(T));
}

template <typename Len>
void PutString(std::string& out, const std::string& s) {
  Put<Len>(out, static_cast<Len>(s.size()));
  out.append(s);
}

// Order-dependent checksum over 8-byte words (fast enough to run on every cache load: ~1 ms for
// 12 MB) that catches truncation, splices and most bit damage.
uint64_t Checksum(std::string_view bytes) {
  uint64_t h = 0x9E3779B97F4A7C15ull;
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

// Bounds-checked cursor; any over-read sets ok = false and returns zeros.
struct Cursor {
  std::string_view bytes;
  size_t pos = 0;
  bool ok = true;
  template <typename T>
  T Get() {
    T value{};
    if (!ok || pos + sizeof(T) > bytes.size()) {
      ok = false;
      return value;
    }
    std::memcpy(&value, bytes.data() + pos, sizeof(T));
    pos += sizeof(T);
    return value;
  }
  template <typename Len>
  std::string GetString() {
    Len len = Get<Len>();
    if (!ok || pos + len > bytes.size()) {
      ok = false;
      return {};
    }
    std::string s(bytes.data() + pos, len);
    pos += len;
    return s;
  }
};

// Asks the kernel to back [p, p + bytes) with transparent huge pages before it is first
// touched: the ~23 MB star vector of the default catalogue otherwise costs ~6k page faults,
// which dominate a cold load in a VM. Advisory only; errors are ignored.
void AdviseHugePages(void* p, size_t bytes) {
  constexpr uintptr_t kHuge = 2u << 20;
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(p) + bytes) & ~(kHuge - 1);
  if (end > begin) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
}

uint64_t Fnv1a(std::string_view text) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : text) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

}  // namespace

CatalogCacheKey MakeCatalogCacheKey(const std::filesystem::path& path, CatalogFormat format) {
  CatalogCacheKey key;
  std::error_code ec;
  std::filesystem::path abs = std::filesystem::weakly_canonical(path, ec);
  if (ec) abs = std::filesystem::absolute(path);
  key.source_path = abs.string();
  key.source_size = std::filesystem::file_size(path, ec);
  SKYREG_REQUIRE(!ec, path.string() << ": cannot stat catalogue file: " << ec.message());
  auto mtime = std::filesystem::last_write_time(path, ec);
  SKYREG_REQUIRE(!ec, path.string() << ": cannot read modification time: " << ec.message());
  key.source_mtime = static_cast<int64_t>(mtime.time_since_epoch().count());
  key.format = format;
  return key;
}

std::filesystem::path CatalogCachePath(const CatalogCacheKey& key) {
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx",
                static_cast<unsigned long long>(
                    Fnv1a(key.source_path + "|" + std::string(CatalogFormatName(key.format)))));
  return CacheDir() / ("catalog-" + std::string(hex) + ".bin");
}

std::string EncodeCatalogCache(const CatalogCacheKey& key, const std::string& mag_band,
                               const std::vector<Star>& stars) {
  std::string payload;
  payload.reserve(stars.size() * 96);
  for (const Star& s : stars) {
    for (double v : {s.ra_rad, s.dec_rad, s.epoch_jyear, s.pmra_masyr, s.pmdec_masyr,
                     s.parallax_mas, s.rv_kms, s.mag, s.color_bv}) {
      Put<double>(payload, v);
    }
    Put<uint8_t>(payload, static_cast<uint8_t>((s.has_proper_motion ? 1 : 0) |
                                               (s.has_parallax ? 2 : 0)));
    SKYREG_CHECK(s.source.size() < 256 && s.id.size() < 65536 && s.name.size() < 65536,
                 "star strings too long for the cache: " << s.id);
    PutString<uint8_t>(payload, s.source);
    PutString<uint16_t>(payload, s.id);
    PutString<uint16_t>(payload, s.name);
  }
  std::string out;
  out.reserve(payload.size() + 256);
  out.append(kMagic, sizeof(kMagic));
  Put<uint32_t>(out, kCatalogCacheVersion);
  Put<uint32_t>(out, kEndianWord);
  Put<uint32_t>(out, static_cast<uint32_t>(key.format));
  Put<uint64_t>(out, key.source_size);
  Put<int64_t>(out, key.source_mtime);
  PutString<uint32_t>(out, key.source_path);
  PutString<uint32_t>(out, mag_band);
  Put<uint64_t>(out, stars.size());
  Put<uint64_t>(out, payload.size());
  Put<uint64_t>(out, Checksum(payload));
  out.append(payload);
  return out;
}

bool DecodeCatalogCache(std::string_view bytes, const CatalogCacheKey& expected,
                        std::vector<Star>* stars, std::string* mag_band, std::string* reason) {
  Cursor c{bytes};
  if (bytes.size() < sizeof(kMagic) || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    *reason = "not a skyreg catalogue cache (bad magic)";
    return false;
  }
  c.pos = sizeof(kMagic);
  const uint32_t version = c.Get<uint32_t>();
  const uint32_t endian = c.Get<uint32_t>();
  if (!c.ok || version != kCatalogCacheVersion || endian != kEndianWord) {
    *reason = "cache format version " + std::to_string(version) + " (want " +
              std::to_string(kCatalogCacheVersion) + ")";
    return false;
  }
  const uint32_t format = c.Get<uint32_t>();
  const uint64_t size = c.Get<uint64_t>();
  const int64_t mtime = c.Get<int64_t>();
  const std::string path = c.GetString<uint32_t>();
  if (!c.ok) {
    *reason = "truncated header";
    return false;
  }
  if (path != expected.source_path || format != static_cast<uint32_t>(expected.format)) {
    *reason = "cache is for " + path;
    return false;
  }
  if (size != expected.source_size || mtime != expected.source_mtime) {
    *reason = "source changed (size or modification time)";
    return false;
  }
  *mag_band = c.GetString<uint32_t>();
  const uint64_t count = c.Get<uint64_t>();
  const uint64_t payload_bytes = c.Get<uint64_t>();
  const uint64_t checksum = c.Get<uint64_t>();
  if (!c.ok || c.pos + payload_bytes != bytes.size() || count > payload_bytes / 77) {
    *reason = "damaged (sizes do not match)";
    return false;
  }
  if (Checksum(bytes.substr(c.pos)) != checksum) {
    *reason = "damaged (checksum)";
    return false;
  }
  stars->clear();
  stars->reserve(count);
  AdviseHugePages(stars->data(), count * sizeof(Star));
  stars->resize(count);
  for (Star& s : *stars) {
    s.ra_rad = c.Get<double>();
    s.dec_rad = c.Get<double>();
    s.epoch_jyear = c.Get<double>();
    s.pmra_masyr = c.Get<double>();
    s.pmdec_masyr = c.Get<double>();
    s.parallax_mas = c.Get<double>();
    s.rv_kms = c.Get<double>();
    s.mag = c.Get<double>();
    s.color_bv = c.Get<double>();
    const uint8_t flags = c.Get<uint8_t>();
    s.has_proper_motion = flags & 1;
    s.has_parallax = flags & 2;
    s.source = c.GetString<uint8_t>();
    s.id = c.GetString<uint16_t>();
    s.name = c.GetString<uint16_t>();
    if (!c.ok) break;
  }
  if (!c.ok || c.pos != bytes.size()) {
    stars->clear();
    *reason = "damaged (records)";
    return false;
  }
  return true;
}

}  // namespace skyreg::internal
