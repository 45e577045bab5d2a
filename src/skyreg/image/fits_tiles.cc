// The checks of a tile-compressed FITS image before cfitsio decodes it (fits_tiles.h).
//
// A tile-compressed image is a binary table with one row per tile; each row points (length,
// offset) into the table's heap, where the tile's compressed bytes are. cfitsio 4.2 (Debian 12)
// trusts almost everything there: the descriptors, the codec's bit stream, the header fields
// inside a tile. Each hole below was found by fuzzing or by the issue-25 campaign
// (docs/fuzzing.md), and each codec is either checked here before cfitsio decodes a tile or
// refused:
//  - Rice: cfitsio's zero-run loop has no bound (a corrupted tile reads past its buffer), so
//    every tile is walked by a bounded copy of the decoder's bit consumption (RiceTileIsSafe).
//  - GZIP_1 / GZIP_2: cfitsio inflates into a buffer it grows by realloc for as long as inflate
//    asks for room, also when the stream is cut (a corrupted tile grew a buffer forever), and a
//    tile that inflates to fewer bytes than the tile holds leaves the rest unread (out-of-bounds
//    reads under valgrind). So every tile is inflated here first, with zlib, into a buffer of
//    exactly the decoded size: accepted only when the stream ends (Z_STREAM_END) at exactly
//    that size. cfitsio then inflates the same bytes with the same zlib: the same stream, the
//    same end, no growth. Costs a second inflate of each tile (a GZIP image is read twice).
//  - HCOMPRESS_1: refused. cfitsio's decoder takes nx, ny and scale from the tile's own header
//    and writes nx x ny values into a buffer sized by ZTILE (one changed byte: a heap overflow),
//    and its quadtree bit reader has no end-of-input check, so a short or corrupt tile reads past
//    its buffer. The header could be checked against ZTILE, but the reads cannot be bounded
//    without a second, bounded implementation of the whole quadtree decoder (~1,000 lines of
//    cfitsio's fits_hdecompress.c), which is not worth it for a lossy format cameras do not
//    write. `funpack` (Debian libcfitsio-bin) or astropy decompresses such a file.
//  - PLIO_1: refused. cfitsio's pl_l2pi trusts the line list's own length and run fields (reads
//    out of bounds under valgrind), and PLIO holds integer masks, not sky images.
//  - BZIP2_1 and any other name: refused (cfitsio 4.2 has no tile decoder for them).
//  - NOCOMPRESS: the tile's pixels are stored as they are in UNCOMPRESSED_DATA; cfitsio reads as
//    many as the descriptor says into a tile-sized buffer, so that count must be the tile's.
#include "skyreg/image/fits_tiles.h"

#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/util/error.h"

namespace skyreg::image_internal {
namespace {

std::string UpperCase(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return s;
}

// Reads of the compressed table's header and columns; every error names the file.
class TileTable {
 public:
  TileTable(fitsfile* fptr, const std::filesystem::path& path)
      : fptr_(fptr), path_(path), where_(Where(fptr, path)) {}

  // "<path> (HDU n)": messages name the file and the HDU (HDUposition is cfitsio's 0-based
  // current HDU, a public field of fitsfile).
  static std::string Where(fitsfile* fptr, const std::filesystem::path& path) {
    return path.string() + " (HDU " + std::to_string(fptr->HDUposition + 1) + ")";
  }
  const std::string& where() const { return where_; }

  const std::filesystem::path& path() const { return path_; }

  // The keyword's value, nullopt when absent; InputError when present but not an integer.
  std::optional<long long> Int(const std::string& key) const {
    long long value = 0;
    int status = 0;
    Cfitsio().fits_read_key(fptr_, TLONGLONG, key.c_str(), &value, nullptr, &status);
    if (status == KEY_NO_EXIST) {
      Cfitsio().fits_clear_errmsg();
      return std::nullopt;
    }
    SKYREG_REQUIRE(status == 0, where_ << ": tile-compressed image: " << key
                                               << " is not an integer");
    return value;
  }
  std::optional<std::string> String(const std::string& key) const {
    char value[FLEN_VALUE] = {0};
    int status = 0;
    Cfitsio().fits_read_key(fptr_, TSTRING, key.c_str(), value, nullptr, &status);
    if (status != 0) {
      Cfitsio().fits_clear_errmsg();
      return std::nullopt;
    }
    return std::string(value);
  }
  bool HasKey(const std::string& key) const {
    char card[FLEN_CARD] = {0};
    int status = 0;
    Cfitsio().fits_read_card(fptr_, key.c_str(), card, &status);
    Cfitsio().fits_clear_errmsg();
    return status == 0;
  }
  // The column's number, 0 when the table has no such column.
  int Column(const char* name) const {
    int col = 0;
    int status = 0;
    if (Cfitsio().fits_get_colnum(fptr_, CASEINSEN, const_cast<char*>(name), &col, &status)) {
      Cfitsio().fits_clear_errmsg();
      return 0;
    }
    return col;
  }
  long long Rows() const {
    LONGLONG rows = 0;
    int status = 0;
    if (Cfitsio().fits_get_num_rowsll(fptr_, &rows, &status)) Fail("cannot count the tiles");
    return rows;
  }
  // Heap descriptor (element count, byte offset) of column `col`, row `row` (1-based).
  std::pair<long long, long long> Descriptor(int col, long long row) const {
    LONGLONG length = 0, offset = 0;
    int status = 0;
    if (Cfitsio().fits_read_descriptll(fptr_, col, row, &length, &offset, &status)) {
      Fail("cannot read the descriptor of tile " + std::to_string(row));
    }
    return {length, offset};
  }
  // The `length` bytes of a byte column's row (the compressed tile).
  void Bytes(int col, long long row, long long length, std::vector<unsigned char>& out) const {
    out.resize(static_cast<size_t>(length));
    int status = 0, any_null = 0;
    if (length > 0 && Cfitsio().fits_read_col(fptr_, TBYTE, col, row, 1, length, nullptr,
                                               out.data(), &any_null, &status)) {
      Fail("cannot read compressed tile " + std::to_string(row));
    }
  }
  fitsfile* get() const { return fptr_; }
  [[noreturn]] void Fail(const std::string& what) const {
    Cfitsio().fits_clear_errmsg();
    throw InputError(where_ + ": corrupt tile-compressed image: " + what);
  }

 private:
  fitsfile* fptr_;
  const std::filesystem::path& path_;
  std::string where_;
};

// Every descriptor of every variable-length column inside the heap (PCOUNT bytes): cfitsio
// reads the bytes a descriptor names without checking them against the heap.
void CheckDescriptors(const TileTable& table) {
  int status = 0;
  int columns = 0;
  LONGLONG heap_bytes = 0;
  if (Cfitsio().fits_get_num_cols(table.get(), &columns, &status) ||
      Cfitsio().fits_read_key(table.get(), TLONGLONG, "PCOUNT", &heap_bytes, nullptr, &status)) {
    table.Fail("cannot read the table of tiles");
  }
  const long long rows = table.Rows();
  for (int col = 1; col <= columns; ++col) {
    int type = 0;
    LONGLONG repeat = 0, width = 0;
    if (Cfitsio().fits_get_coltypell(table.get(), col, &type, &repeat, &width, &status)) {
      table.Fail("cannot read the table of tiles");
    }
    if (type >= 0) continue;  // fixed-length column: inside the table, checked by cfitsio
    const long long element_bytes = std::max<long long>(1, width);
    for (long long row = 1; row <= rows; ++row) {
      const auto [length, offset] = table.Descriptor(col, row);
      if (!(length >= 0 && offset >= 0 && length <= heap_bytes / element_bytes &&
            offset <= heap_bytes - length * element_bytes)) {
        table.Fail("tile " + std::to_string(row) + " claims " + std::to_string(length) +
                   " elements at heap offset " + std::to_string(offset) + " but the heap holds " +
                   std::to_string(heap_bytes) + " bytes (PCOUNT)");
      }
    }
  }
}

// True when `bytes` is one complete gzip stream that inflates to exactly `decoded` bytes (see
// the file comment: GZIP). Why zlib by hand: no cfitsio call checks a tile without decoding it
// into its own growing buffer. 15 + 16: gzip framing only, as cfitsio's uncompress2mem_from_mem.
bool GzipTileIsSafe(std::vector<unsigned char>& bytes, size_t decoded,
                    std::vector<unsigned char>& out) {
  out.resize(decoded + 1);  // one byte more: a stream that would go on is caught
  z_stream stream{};
  if (inflateInit2(&stream, 15 + 16) != Z_OK) return false;
  stream.next_in = bytes.data();
  stream.avail_in = static_cast<uInt>(bytes.size());
  stream.next_out = out.data();
  stream.avail_out = static_cast<uInt>(out.size());
  int result = Z_OK;
  while (result == Z_OK) result = inflate(&stream, Z_NO_FLUSH);
  const bool ok = result == Z_STREAM_END && stream.total_out == decoded;
  inflateEnd(&stream);
  return ok;
}

}  // namespace

// Why by hand: cfitsio's zero-run loop ("while (b == 0) b = *c++") has no bound, so a corrupted
// tile makes it read past its buffer (found by fuzzing) before its own end-of-stream check; no
// cfitsio call validates a tile without decoding it.
bool RiceTileIsSafe(const unsigned char* c, size_t size, long long nx, long long nblock,
                    int bytepix) {
  int fsbits = 0, fsmax = 0, bbits = 0;
  switch (bytepix) {
    case 1: fsbits = 3; fsmax = 6; bbits = 8; break;
    case 2: fsbits = 4; fsmax = 14; bbits = 16; break;
    case 4: fsbits = 5; fsmax = 25; bbits = 32; break;
    default: return false;
  }
  if (nblock <= 0 || nx < 0) return false;
  size_t pos = static_cast<size_t>(bytepix);  // the first pixel, stored whole
  auto next = [&](unsigned long long& byte) {
    if (pos >= size) return false;
    byte = c[pos++];
    return true;
  };
  unsigned long long b = 0;
  if (!next(b)) return nx == 0;
  long long nbits = 8;
  for (long long i = 0; i < nx;) {
    nbits -= fsbits;
    while (nbits < 0) {
      unsigned long long byte = 0;
      if (!next(byte)) return false;
      b = (b << 8) | byte;
      nbits += 8;
    }
    const long long fs = static_cast<long long>(b >> nbits) - 1;
    b &= (1ull << nbits) - 1;
    const long long imax = std::min(i + nblock, nx);
    if (fs < 0) {
      i = imax;  // a block of equal pixels: no more bits
    } else if (fs == fsmax) {
      for (; i < imax; ++i) {  // raw differences of bbits bits
        long long k = bbits - nbits;
        unsigned long long byte = 0;
        for (k -= 8; k >= 0; k -= 8) {
          if (!next(byte)) return false;
        }
        if (nbits > 0) {
          if (!next(byte)) return false;
          b = byte & ((1ull << nbits) - 1);
        } else {
          b = 0;
        }
      }
    } else if (fs > fsmax) {
      return false;  // cfitsio indexes nothing with it but decodes garbage: refuse
    } else {
      for (; i < imax; ++i) {
        while (b == 0) {  // the unary high part
          nbits += 8;
          if (!next(b)) return false;
        }
        const long long nzero = nbits - std::bit_width(b);
        nbits -= nzero + 1;
        if (nbits < 0 || nbits >= 64) return false;
        b ^= 1ull << nbits;
        nbits -= fs;
        while (nbits < 0) {
          unsigned long long byte = 0;
          if (!next(byte)) return false;
          b = (b << 8) | byte;
          nbits += 8;
        }
        if (nbits >= 64) return false;
        b &= (1ull << nbits) - 1;
      }
    }
  }
  return true;
}


void CheckCompressedImage(fitsfile* fptr, const std::filesystem::path& path) {
  const TileTable table(fptr, path);
  const std::string name = table.where() + ": tile-compressed image";
  const std::string type = UpperCase(table.String("ZCMPTYPE").value_or(""));
  enum class Codec { kRice, kGzip, kNone } codec = Codec::kNone;
  if (type == "RICE_1" || type == "RICE_ONE") {
    codec = Codec::kRice;
  } else if (type == "GZIP_1" || type == "GZIP_2") {
    codec = Codec::kGzip;
  } else if (type == "NOCOMPRESS") {
    codec = Codec::kNone;
  } else if (type == "HCOMPRESS_1" || type == "PLIO_1") {
    throw InputError(name + ": ZCMPTYPE = '" + type + "' is not read by skyreg (cfitsio's " +
                     type + " decoder trusts the tile's contents and cannot be checked before " +
                     "it decodes; docs/limits.md): decompress the file first, e.g. `funpack " +
                     path.string() + "`");
  } else {
    throw InputError(name + ": ZCMPTYPE = '" + type.substr(0, 20) +
                     "' is not a compression skyreg reads (RICE_1, GZIP_1, GZIP_2, NOCOMPRESS)");
  }
  const long long zbitpix = table.Int("ZBITPIX").value_or(0);
  SKYREG_REQUIRE(zbitpix == 8 || zbitpix == 16 || zbitpix == 32 || zbitpix == 64 ||
                     zbitpix == -32 || zbitpix == -64,
                 name << ": ZBITPIX = " << zbitpix << ", expected 8, 16, 32, 64, -32 or -64");
  const long long naxis = table.Int("ZNAXIS").value_or(0);
  SKYREG_REQUIRE(naxis >= 1 && naxis <= 6,
                 name << ": ZNAXIS = " << naxis << ", expected 1 to 6 (cfitsio's limit)");
  std::vector<long long> size(naxis), tile(naxis), count(naxis);
  long long tiles = 1;
  for (long long d = 0; d < naxis; ++d) {
    const std::string n = std::to_string(d + 1);
    size[d] = table.Int("ZNAXIS" + n).value_or(0);
    tile[d] = table.Int("ZTILE" + n).value_or(d == 0 ? size[0] : 1);
    SKYREG_REQUIRE(size[d] >= 1 && tile[d] >= 1 && tile[d] <= size[d],
                   name << ": ZNAXIS" << n << " = " << size[d] << ", ZTILE" << n << " = "
                        << tile[d] << ", expected 1 <= ZTILE" << n << " <= ZNAXIS" << n);
    count[d] = (size[d] + tile[d] - 1) / tile[d];
    tiles *= count[d];  // <= the image's pixels, checked by the caller
  }
  const long long rows = table.Rows();
  SKYREG_REQUIRE(rows == tiles, name << ": the table has " << rows << " rows for " << tiles
                                     << " tiles (ZNAXISn / ZTILEn)");
  // Quantised floats are stored as 32-bit integers (ZSCALE/ZZERO per tile or image-wide).
  const std::string quantize = UpperCase(table.String("ZQUANTIZ").value_or("NO_DITHER"));
  SKYREG_REQUIRE(quantize == "NO_DITHER" || quantize == "SUBTRACTIVE_DITHER_1" ||
                     quantize == "SUBTRACTIVE_DITHER_2" || quantize == "NONE",
                 name << ": ZQUANTIZ = '" << quantize.substr(0, 24) << "', expected NO_DITHER, "
                      << "SUBTRACTIVE_DITHER_1, SUBTRACTIVE_DITHER_2 or NONE");
  if (const auto dither = table.Int("ZDITHER0")) {
    // cfitsio indexes its 10,000-entry random table with it.
    SKYREG_REQUIRE(*dither >= 1 && *dither <= 10000,
                   name << ": ZDITHER0 = " << *dither << ", expected 1 to 10000");
  }
  const bool quantized = zbitpix < 0 && quantize != "NONE" &&
                         (table.Column("ZSCALE") > 0 || table.HasKey("ZSCALE"));
  const long long pixel_bytes = quantized ? 4 : (zbitpix < 0 ? -zbitpix : zbitpix) / 8;
  long long rice_block = 32, rice_bytepix = 4;
  for (int n = 1; n <= 99; ++n) {
    const auto key = table.String("ZNAME" + std::to_string(n));
    if (!key) break;
    const std::string zval = "ZVAL" + std::to_string(n);
    if (UpperCase(*key) == "BLOCKSIZE") rice_block = table.Int(zval).value_or(32);
    if (UpperCase(*key) == "BYTEPIX") rice_bytepix = table.Int(zval).value_or(4);
  }
  if (codec == Codec::kRice) {
    SKYREG_REQUIRE(rice_block == 16 || rice_block == 32,
                   name << ": Rice BLOCKSIZE = " << rice_block << ", expected 16 or 32");
    // cfitsio decodes BYTEPIX-wide values into a buffer sized for the tile's data type.
    SKYREG_REQUIRE(rice_bytepix == pixel_bytes && pixel_bytes <= 4,
                   name << ": Rice BYTEPIX = " << rice_bytepix << " for " << pixel_bytes
                        << "-byte tile data (ZBITPIX = " << zbitpix << ")");
  }
  CheckDescriptors(table);

  const int compressed_col = table.Column("COMPRESSED_DATA");
  SKYREG_REQUIRE(compressed_col > 0, name << ": no COMPRESSED_DATA column");
  const int gzip_col = table.Column("GZIP_COMPRESSED_DATA");
  const int raw_col = table.Column("UNCOMPRESSED_DATA");
  std::vector<unsigned char> bytes, decoded;
  for (long long row = 1; row <= rows; ++row) {
    long long nx = 1;  // the tile's pixels (the last tile of an axis may be smaller)
    long long index = row - 1;
    for (long long d = 0; d < naxis; ++d) {
      const long long t = index % count[d];
      index /= count[d];
      nx *= std::min(tile[d], size[d] - t * tile[d]);
    }
    const std::string where = "tile " + std::to_string(row) + " (" + std::to_string(nx) +
                              " pixels)";
    const long long length = table.Descriptor(compressed_col, row).first;
    if (length > 0 && codec == Codec::kRice) {
      table.Bytes(compressed_col, row, length, bytes);
      if (!RiceTileIsSafe(bytes.data(), bytes.size(), nx, rice_block,
                          static_cast<int>(rice_bytepix))) {
        table.Fail(type + " " + where + ": " + std::to_string(length) +
                   " bytes that do not decode");
      }
    } else if (length > 0 && codec == Codec::kGzip) {
      table.Bytes(compressed_col, row, length, bytes);
      if (!GzipTileIsSafe(bytes, static_cast<size_t>(nx * pixel_bytes), decoded)) {
        table.Fail(type + " " + where + ": " + std::to_string(length) +
                   " bytes that are not one gzip stream of " + std::to_string(nx * pixel_bytes) +
                   " bytes");
      }
    } else if (length > 0) {
      table.Fail(type + " " + where + ": compressed bytes in an uncompressed image");
    } else if (gzip_col > 0 && table.Descriptor(gzip_col, row).first > 0) {
      // A float tile that could not be quantised, stored losslessly with gzip.
      table.Bytes(gzip_col, row, table.Descriptor(gzip_col, row).first, bytes);
      const long long raw_bytes = nx * ((zbitpix < 0 ? -zbitpix : zbitpix) / 8);
      if (!GzipTileIsSafe(bytes, static_cast<size_t>(raw_bytes), decoded)) {
        table.Fail(where + ": GZIP_COMPRESSED_DATA is not one gzip stream of " +
                   std::to_string(raw_bytes) + " bytes");
      }
    } else if (raw_col > 0 && table.Descriptor(raw_col, row).first > 0) {
      const long long values = table.Descriptor(raw_col, row).first;
      if (values != nx) {
        table.Fail(where + ": UNCOMPRESSED_DATA holds " + std::to_string(values) + " values");
      }
    } else {
      table.Fail(where + ": no data in any column");
    }
  }
}

}  // namespace skyreg::image_internal
