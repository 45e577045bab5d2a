// skyreg/catalog/catalog_cache.h: the versioned binary cache file of a catalogue (internal to
// the catalog module; LoadCatalogCached() in catalog.h is the public entry).
//
// Layout (little-endian host order, checked by an endianness word):
//   char magic[8] = "SKYRGCAT"; u32 version; u32 endian 0x01020304; u32 format;
//   u64 source_size; i64 source_mtime (file_clock ticks); u32 len + source path (absolute);
//   u32 len + mag band; u64 star_count; u64 payload_bytes; u64 payload checksum;
//   payload: per star 9 f64 (ra, dec, epoch, pmra, pmdec, plx, rv, mag, bv), u8 flags
//   (1 = has_proper_motion, 2 = has_parallax), u8 len + source, u16 len + id, u16 len + name.
// Bump kCatalogCacheVersion whenever the layout or the meaning of any reader's output changes.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "skyreg/catalog/catalog.h"

namespace skyreg::internal {

inline constexpr uint32_t kCatalogCacheVersion = 1;

// What identifies the source a cache was built from.
struct CatalogCacheKey {
  std::string source_path;  // absolute
  uint64_t source_size = 0;
  int64_t source_mtime = 0;
  CatalogFormat format = CatalogFormat::kAuto;
};

// Key of an existing file (throws InputError when it cannot be stat'ed).
CatalogCacheKey MakeCatalogCacheKey(const std::filesystem::path& path, CatalogFormat format);

// CacheDir()/catalog-<hash>.bin for this source path and format.
std::filesystem::path CatalogCachePath(const CatalogCacheKey& key);

std::string EncodeCatalogCache(const CatalogCacheKey& key, const std::string& mag_band,
                               const std::vector<Star>& stars);

// Decodes `bytes`; returns false with `reason` set when the cache is for another source or
// version, or is damaged. Never throws on bad bytes.
bool DecodeCatalogCache(std::string_view bytes, const CatalogCacheKey& expected,
                        std::vector<Star>* stars, std::string* mag_band, std::string* reason);

}  // namespace skyreg::internal
