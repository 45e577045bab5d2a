// Reader of astrometry.net index files (Debian astrometry-data-tycho2 and the index files users
// build or download) as a star catalogue: the stars' positions and the tag-along magnitudes.
//
// The file format (astrometry.net's libkd and index writers; facts from the files' own
// comments, checked on Debian's index-tycho2-07..19): a FITS file whose binary tables each hold
// one array, named by TTYPE1:
//   kdtree_header_stars  no rows; its header: KDT_NDIM (3), KDT_NDAT (stars), KDT_DATA, the
//                        type of the stored coordinates ('u32', 'u16' or 'double'), KDT_EXT
//                        ('double'), and ENDIAN;
//   kdtree_range_stars   7 native-endian doubles: the lower bounds of x, y, z, the upper bounds,
//                        and the scale (tree units per data unit);
//   kdtree_data_stars    KDT_NDAT rows of 3 native-endian coordinates: unit vectors
//                        xyz = lower + stored / scale for the integer types, as stored for
//                        'double'; row k is star k (the files are "unpermuted");
//   a tag-along table    AN_FILE = 'TAGALONG', one row per star in the same order, ordinary
//                        FITS columns (big-endian, as FITS wants), e.g. MAG_VT for Tycho-2.
// ENDIAN = '04:03:02:01' marks a little-endian writer, '01:02:03:04' a big-endian one.
// Why the arrays are read by hand: they are raw native-endian bytes in 'A' columns, which
// cfitsio can only give back as text; the FITS structure (HDUs, offsets, the tag-along column)
// is cfitsio's (image/image_io.h ReadFitsHdus, ReadFitsColumn).
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/catalog/readers.h"
#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

// More stars than any index file holds (the whole of Gaia is 1.8e9; index files cut it).
constexpr long long kMaxIndexStars = 400'000'000;

std::string Upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

const FitsHduInfo* FindTable(const std::vector<FitsHduInfo>& hdus, const std::string& ttype) {
  for (const FitsHduInfo& h : hdus) {
    if (h.binary_table && Upper(h.header.GetString("TTYPE1").value_or("")) == Upper(ttype)) {
      return &h;
    }
  }
  return nullptr;
}

void ReadBytes(const std::filesystem::path& path, long long offset, size_t n, char* out) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  SKYREG_REQUIRE(fd >= 0, path.string() << ": cannot open for reading: " << std::strerror(errno));
  size_t got = 0;
  while (got < n) {
    const ssize_t r = ::pread(fd, out + got, n - got, static_cast<off_t>(offset + got));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    got += static_cast<size_t>(r);
  }
  ::close(fd);
  SKYREG_REQUIRE(got == n, path.string() << ": truncated: " << got << " of " << n
                                         << " bytes at offset " << offset);
}

template <typename T>
T Load(const char* p, bool swap) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  if (swap) {
    char bytes[sizeof(T)];
    std::memcpy(bytes, &value, sizeof(T));
    std::reverse(bytes, bytes + sizeof(T));
    std::memcpy(&value, bytes, sizeof(T));
  }
  return value;
}

// The magnitude column of the tag-along table: the one the index was sorted by when the
// primary header's history names it (-S COLUMN), else the first column named MAG*.
std::optional<std::string> MagnitudeColumn(const FitsHduInfo& tagalong) {
  std::vector<std::string> names;
  for (int i = 1; i <= 999; ++i) {
    const auto name = tagalong.header.GetString("TTYPE" + std::to_string(i));
    if (!name) break;
    names.push_back(*name);
  }
  for (const char* preferred : {"MAG_VT", "MAG", "MAG_V", "MAG_G", "PHOT_G_MEAN_MAG"}) {
    for (const std::string& n : names) {
      if (Upper(n) == preferred) return n;
    }
  }
  for (const std::string& n : names) {
    if (Upper(n).rfind("MAG", 0) == 0) return n;
  }
  return std::nullopt;
}

}  // namespace

std::string AstrometryNetIndexBand(const std::filesystem::path& given) {
  const std::filesystem::path path = AstrometryNetIndexFile(given);
  if (path.empty()) return "mag";
  for (const FitsHduInfo& h : ReadFitsHdus(path)) {
    if (!h.binary_table || Upper(h.header.GetString("AN_FILE").value_or("")) != "TAGALONG") continue;
    const std::string column = Upper(MagnitudeColumn(h).value_or("mag"));
    if (column == "MAG_VT") return "VT";
    if (column == "MAG_G" || column == "PHOT_G_MEAN_MAG") return "G";
    if (column == "MAG_V") return "V";
    return column;
  }
  return "mag";
}

bool IsAstrometryNetIndex(const std::filesystem::path& path) {
  try {
    const std::vector<FitsHduInfo> hdus = ReadFitsHdus(path);
    return FindTable(hdus, "kdtree_data_stars") != nullptr &&
           FindTable(hdus, "kdtree_range_stars") != nullptr;
  } catch (const InputError&) {
    return false;
  }
}

std::filesystem::path AstrometryNetIndexFile(const std::filesystem::path& path) {
  if (!std::filesystem::is_directory(path)) return path;
  std::filesystem::path best;
  long long best_stars = -1;
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(path)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_regular_file() && name.size() > 5 &&
        (name.ends_with(".fits") || name.ends_with(".fit"))) {
      files.push_back(entry.path());
    }
  }
  std::sort(files.begin(), files.end());
  for (const std::filesystem::path& file : files) {
    try {
      const std::vector<FitsHduInfo> hdus = ReadFitsHdus(file);
      const FitsHduInfo* header = FindTable(hdus, "kdtree_header_stars");
      if (!header || !FindTable(hdus, "kdtree_data_stars")) continue;
      const long long stars = header->header.GetInt("KDT_NDAT").value_or(-1);
      if (stars > best_stars) {
        best_stars = stars;
        best = file;
      }
    } catch (const InputError&) {
      continue;  // not FITS, or not an index: not this reader's
    }
  }
  return best;
}

std::vector<Star> ReadAstrometryNetIndex(const std::filesystem::path& given) {
  const std::filesystem::path path = AstrometryNetIndexFile(given);
  SKYREG_REQUIRE(!path.empty(), given.string() << ": a directory with no astrometry.net index "
                                                  "file (*.fits with a star kd-tree)");
  const std::vector<FitsHduInfo> hdus = ReadFitsHdus(path);
  const std::string where = path.string() + ": astrometry.net index: ";
  const FitsHduInfo* header = FindTable(hdus, "kdtree_header_stars");
  const FitsHduInfo* range = FindTable(hdus, "kdtree_range_stars");
  const FitsHduInfo* data = FindTable(hdus, "kdtree_data_stars");
  SKYREG_REQUIRE(header && range && data,
                 where << "no star kd-tree (the binary tables kdtree_header_stars, "
                          "kdtree_range_stars and kdtree_data_stars); is this an index file?");
  const FitsHduInfo* tagalong = nullptr;
  for (const FitsHduInfo& h : hdus) {
    if (h.binary_table && Upper(h.header.GetString("AN_FILE").value_or("")) == "TAGALONG") {
      tagalong = &h;
    }
  }
  SKYREG_REQUIRE(tagalong, where << "no tag-along table (AN_FILE = 'TAGALONG'), so no "
                                    "magnitudes; skyreg needs a magnitude per star");
  const std::optional<std::string> mag_column = MagnitudeColumn(*tagalong);
  SKYREG_REQUIRE(mag_column, where << "the tag-along table (HDU " << tagalong->hdu
                                   << ") has no magnitude column (MAG*)");

  const long long ndim = header->header.GetInt("KDT_NDIM").value_or(-1);
  const long long n = header->header.GetInt("KDT_NDAT").value_or(-1);
  const std::string type = Upper(header->header.GetString("KDT_DATA").value_or(""));
  SKYREG_REQUIRE(ndim == 3, where << "KDT_NDIM " << ndim << ", expected 3 (unit vectors)");
  SKYREG_REQUIRE(n >= 1 && n <= kMaxIndexStars,
                 where << "KDT_NDAT " << n << " stars, expected 1.." << kMaxIndexStars);
  size_t size = 0;
  if (type == "U32") {
    size = 4;
  } else if (type == "U16") {
    size = 2;
  } else if (type == "DOUBLE") {
    size = 8;
  }
  SKYREG_REQUIRE(size > 0, where << "KDT_DATA '" << type << "', expected u32, u16 or double");
  // ENDIAN of the kd-tree header, else of the primary header.
  std::string endian = header->header.GetString("ENDIAN").value_or("");
  if (endian.empty() && !hdus.empty()) endian = hdus.front().header.GetString("ENDIAN").value_or("");
  bool big = false;
  if (endian == "01:02:03:04") {
    big = true;
  } else {
    SKYREG_REQUIRE(endian == "04:03:02:01",
                   where << "ENDIAN '" << endian << "', expected '04:03:02:01' or '01:02:03:04'");
  }
  const bool swap = big != (std::endian::native == std::endian::big);
  const long long row_bytes = data->header.GetInt("NAXIS1").value_or(-1);
  const long long rows = data->header.GetInt("NAXIS2").value_or(-1);
  SKYREG_REQUIRE(row_bytes == static_cast<long long>(3 * size) && rows == n,
                 where << "kdtree_data_stars is " << rows << " rows of " << row_bytes
                       << " bytes, expected " << n << " rows of " << 3 * size);
  SKYREG_REQUIRE(range->data_bytes >= 7 * 8,
                 where << "kdtree_range_stars holds " << range->data_bytes
                       << " bytes, expected 7 doubles");
  char range_bytes[56];
  ReadBytes(path, range->data_offset, sizeof(range_bytes), range_bytes);
  double lower[3], scale = 0;
  for (int d = 0; d < 3; ++d) lower[d] = Load<double>(range_bytes + 8 * d, swap);
  scale = Load<double>(range_bytes + 48, swap);
  SKYREG_REQUIRE(size == 8 || (std::isfinite(scale) && scale > 0 && std::isfinite(lower[0]) &&
                               std::isfinite(lower[1]) && std::isfinite(lower[2])),
                 where << "bad kd-tree range (scale " << scale << ")");

  const std::vector<double> mags = ReadFitsColumn(path, tagalong->hdu, *mag_column, kMaxIndexStars);
  SKYREG_REQUIRE(static_cast<long long>(mags.size()) == n,
                 where << "the tag-along table has " << mags.size() << " rows for " << n
                       << " stars");
  std::vector<char> bytes(static_cast<size_t>(n) * 3 * size);
  ReadBytes(path, data->data_offset, bytes.size(), bytes.data());

  const long long index_id = hdus.front().header.GetInt("INDEXID").value_or(0);
  const std::string id_prefix = "AN " + std::to_string(index_id) + " #";
  std::vector<Star> stars;
  stars.reserve(static_cast<size_t>(n));
  for (long long k = 0; k < n; ++k) {
    const char* p = bytes.data() + static_cast<size_t>(k) * 3 * size;
    double xyz[3];
    for (int d = 0; d < 3; ++d) {
      const char* q = p + d * size;
      if (size == 4) {
        xyz[d] = lower[d] + Load<uint32_t>(q, swap) / scale;
      } else if (size == 2) {
        xyz[d] = lower[d] + Load<uint16_t>(q, swap) / scale;
      } else {
        xyz[d] = Load<double>(q, swap);
      }
    }
    const double norm = std::sqrt(xyz[0] * xyz[0] + xyz[1] * xyz[1] + xyz[2] * xyz[2]);
    SKYREG_REQUIRE(std::isfinite(norm) && std::abs(norm - 1.0) < 1e-3,
                   where << "star " << k << " is not a unit vector (|xyz| = " << norm << ")");
    SKYREG_REQUIRE(std::isfinite(mags[static_cast<size_t>(k)]),
                   where << "star " << k << " has no " << *mag_column);
    Star s;
    s.source = "anindex";
    s.id = id_prefix + std::to_string(k);
    s.ra_rad = WrapTwoPi(std::atan2(xyz[1], xyz[0]));
    s.dec_rad = std::asin(std::clamp(xyz[2] / norm, -1.0, 1.0));
    s.epoch_jyear = 2000.0;
    s.mag = mags[static_cast<size_t>(k)];
    stars.push_back(std::move(s));
  }
  return stars;
}

}  // namespace skyreg
