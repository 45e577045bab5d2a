// The cfitsio facade: FITS image and header reading, FITS writing. fitsio.h (through
// util/cfitsio_api.h, which loads cfitsio on first use) stays in this file.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "skyreg/image/fits_tiles.h"
#include "skyreg/image/image_io.h"
#include "skyreg/image/readers.h"
#include "skyreg/util/luminance.h"
#include "skyreg/util/cfitsio_api.h"
#include "skyreg/util/output_file.h"

namespace skyreg {
namespace {

// cfitsio's text for `status` plus its error-message stack.
std::string FitsMessage(int status) {
  char text[FLEN_STATUS] = {0};
  Cfitsio().fits_get_errstatus(status, text);
  std::string message = text;
  char stack[FLEN_ERRMSG] = {0};
  std::string details;
  while (Cfitsio().fits_read_errmsg(stack)) {
    if (!details.empty()) details += "; ";
    details += stack;
  }
  if (!details.empty()) message += " (" + details + ")";
  // cfitsio quotes the bytes of a damaged card: never pass them on raw (not UTF-8, control
  // characters), and keep the message short (it repeats itself for every HDU it tried).
  for (char& c : message) {
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
  }
  if (message.size() > 400) message = message.substr(0, 400) + " ...";
  return message;
}

[[noreturn]] void ThrowFits(const std::filesystem::path& path, const std::string& what,
                            int status) {
  throw InputError(path.string() + ": " + what + ": cfitsio: " + FitsMessage(status));
}

// cfitsio 4.2 aborts the process (a fortified strncat overflow in ffc2j's error message) when a
// structural keyword it parses as a number while opening holds a long non-number such as
// "(  16" (found by fuzzing). So the headers are scanned first, and every such keyword must be
// a plain number. Why by hand: the crash is inside fits_open_diskfile itself.
bool StructuralKey(const std::string& key) {
  static const char* const kExact[] = {"BITPIX", "NAXIS", "PCOUNT", "GCOUNT", "TFIELDS",
                                       "THEAP", "ZBITPIX", "ZNAXIS", "ZPCOUNT", "ZGCOUNT",
                                       "ZBLANK", "ZTHEAP", "ZDITHER0"};
  for (const char* k : kExact) {
    if (key == k) return true;
  }
  for (const char* prefix : {"NAXIS", "ZNAXIS", "ZTILE", "ZVAL", "TBCOL"}) {
    const size_t n = std::strlen(prefix);
    if (key.size() > n && key.compare(0, n, prefix) == 0 &&
        std::all_of(key.begin() + n, key.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      return true;
    }
  }
  return false;
}

bool PlainNumber(std::string text) {
  const size_t slash = text.find('/');
  if (slash != std::string::npos) text.resize(slash);
  while (!text.empty() && text.back() == ' ') text.pop_back();
  size_t i = text.find_first_not_of(' ');
  if (i == std::string::npos) return false;
  text = text.substr(i);
  if (text.size() > 30) return false;
  std::replace(text.begin(), text.end(), 'D', 'E');
  char* end = nullptr;
  std::strtod(text.c_str(), &end);
  return end != nullptr && end != text.c_str() && *end == '\0';
}

void CheckStructuralKeywords(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;  // cfitsio reports it
  struct stat file_stat {};
  const long long file_bytes = ::fstat(fd, &file_stat) == 0 ? file_stat.st_size : -1;
  // Reads up to `n` bytes at `offset`; the count read (short at the end of the file).
  auto read_at = [&](char* buffer, size_t n, long long offset) {
    size_t got = 0;
    while (got < n) {
      const ssize_t r = ::pread(fd, buffer + got, n - got, static_cast<off_t>(offset + got));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) break;
      got += static_cast<size_t>(r);
    }
    return got;
  };
  constexpr long long kBlock = 2880;
  // Header cards up to the first END of each header in the first 20000 blocks. The data after
  // a header is skipped by its size from that header (BITPIX, NAXISn, PCOUNT, GCOUNT) when the
  // block there starts with XTENSION or the file ends there; otherwise (a size that does not
  // fit the file) by looking for the next block starting with XTENSION, one block at a time.
  // Why not stdio: one ftell per 80-byte card cost ~70 ms of CPU for a 34 MB frame (a seek
  // system call per card through the whole data).
  char block_bytes[kBlock];
  bool in_header = true;
  long long block = 0;
  long long bitpix = 0, naxis = -1, pcount = 0, gcount = 1;
  long long axes[1000] = {0};
  bool sized = true;
  std::string bad;
  // The tile-compression keywords of the current header: cfitsio does not take a header whose
  // ZNAXIS, ZTILEn or ZCMPTYPE it cannot use as an image, and then says only that the file has
  // no image (or fewer HDUs); so they are checked here, naming the HDU.
  int hdu = 0;
  bool zimage = false;
  long long znaxis = -1;
  long long zaxes[10] = {0}, ztiles[10] = {0};
  std::string zcmptype, zquantiz;
  auto check_compressed = [&]() -> std::string {
    if (!zimage) return "";
    const std::string where = " (HDU " + std::to_string(hdu) + ", a tile-compressed image)";
    if (znaxis < 1 || znaxis > 6) {
      return "ZNAXIS = " + std::to_string(znaxis) + ", expected 1 to 6" + where;
    }
    // One table row per tile: cfitsio refuses the HDU otherwise (a tile larger than the image
    // is allowed: it is cut to the image, as HCOMPRESS files have).
    long long tiles = 1;
    std::string sizes;
    for (long long i = 1; i <= znaxis; ++i) {
      const long long tile = ztiles[i] > 0 ? ztiles[i] : (i == 1 ? zaxes[1] : 1);
      if (zaxes[i] < 1 || tile < 1) return "";  // reported by the >= 1 check, or by cfitsio
      tiles *= (zaxes[i] + tile - 1) / tile;
      sizes += (sizes.empty() ? "" : ", ") + std::string("ZNAXIS") + std::to_string(i) + " = " +
               std::to_string(zaxes[i]) + " and ZTILE" + std::to_string(i) + " = " +
               std::to_string(tile);
    }
    if (axes[2] != tiles) {
      return "the tile table has " + std::to_string(axes[2]) + " rows, but " + sizes + " give " +
             std::to_string(tiles) + " tiles (one row per tile expected)" + where;
    }
    static const char* const kKnown[] = {"RICE_1", "RICE_ONE", "GZIP_1", "GZIP_2", "PLIO_1",
                                         "HCOMPRESS_1", "BZIP2_1", "NOCOMPRESS"};
    if (std::none_of(std::begin(kKnown), std::end(kKnown),
                     [&](const char* k) { return zcmptype == k; })) {
      return "ZCMPTYPE = '" + zcmptype.substr(0, 20) +
             "' is not a tile compression (RICE_1, GZIP_1, GZIP_2, PLIO_1, HCOMPRESS_1, "
             "BZIP2_1 or NOCOMPRESS)" + where;
    }
    if (!zquantiz.empty() && zquantiz != "NO_DITHER" && zquantiz != "SUBTRACTIVE_DITHER_1" &&
        zquantiz != "SUBTRACTIVE_DITHER_2" && zquantiz != "NONE") {
      return "ZQUANTIZ = '" + zquantiz.substr(0, 24) +
             "', expected NO_DITHER, SUBTRACTIVE_DITHER_1, SUBTRACTIVE_DITHER_2 or NONE" + where;
    }
    return "";
  };
  auto data_blocks = [&]() -> long long {
    if (!sized || naxis < 0 || naxis > 999 || bitpix == 0) return -1;
    long long values = naxis > 0 ? 1 : 0;
    for (long long i = 1; i <= naxis; ++i) {
      if (axes[i] < 0 || (axes[i] > 0 && values > (1LL << 50) / axes[i])) return -1;
      values *= axes[i];
    }
    if (naxis > 0 && axes[1] == 0) return -1;  // random groups: let the scan find the end
    if (pcount < 0 || gcount < 0 || gcount > (1 << 20) || pcount > (1LL << 50)) return -1;
    const long long bytes = std::llabs(bitpix) / 8 * gcount * (pcount + values);
    return (bytes + kBlock - 1) / kBlock;
  };
  while (bad.empty() && block <= 20000) {
    if (!in_header) {
      char head[8];
      const long long skip = data_blocks();
      if (skip >= 0) {
        const long long next = block + skip;
        // The data ends the file (its last block may be unpadded).
        if (file_bytes >= 0 && next * kBlock >= file_bytes && (next - 1) * kBlock < file_bytes) {
          break;
        }
        if (next > 20000) break;
        if (read_at(head, 8, next * kBlock) == 8 && std::strncmp(head, "XTENSION", 8) == 0) {
          block = next;
          in_header = true;
          continue;
        }
      }
      sized = false;  // the header's size does not fit: scan as before
      if (read_at(head, 8, block * kBlock) < 8) break;
      if (std::strncmp(head, "XTENSION", 8) == 0) {
        in_header = true;
      } else {
        ++block;
      }
      continue;
    }
    const size_t got = read_at(block_bytes, kBlock, block * kBlock);
    for (size_t at = 0; at + 80 <= got && bad.empty(); at += 80) {
      const char* card = block_bytes + at;
      std::string key(card, 8);
      while (!key.empty() && key.back() == ' ') key.pop_back();
      if (key == "END") {
        in_header = false;
        bad = check_compressed();
        break;
      }
      const std::string in_hdu = " (HDU " + std::to_string(std::max(hdu, 1)) + ")";
      if (card[8] == '=' && StructuralKey(key) && !PlainNumber(std::string(card + 10, 70))) {
        bad = key + " = '" + std::string(card + 10, 20) + "' is not a number" + in_hdu;
      } else if (card[8] == '=' && (key.rfind("ZTILE", 0) == 0 || key.rfind("ZNAXIS", 0) == 0) &&
                 key != "ZNAXIS" && std::strtod(card + 10, nullptr) < 1) {
        // cfitsio divides by tile sizes while opening (an FPE for ZTILEn = 0).
        bad = key + " = '" + std::string(card + 10, 20) + "' must be >= 1" + in_hdu;
      } else if (card[8] == '=') {
        // The size of the data that follows (these are plain numbers when they get here).
        const std::string value(card + 10, 70);
        const double number = std::strtod(value.c_str(), nullptr);
        const bool whole = std::isfinite(number) && number == std::floor(number) &&
                           std::abs(number) < 1e18;
        const long long n = whole ? static_cast<long long>(number) : 0;
        if (key == "XTENSION" || key == "SIMPLE") {
          bitpix = 0, naxis = -1, pcount = 0, gcount = 1, sized = true;
          ++hdu;
          zimage = false, znaxis = -1, zcmptype.clear(), zquantiz.clear();
          std::fill(std::begin(zaxes), std::end(zaxes), 0);
          std::fill(std::begin(ztiles), std::end(ztiles), 0);
        } else if (key == "ZIMAGE") {
          zimage = value.find_first_not_of(' ') != std::string::npos &&
                   value[value.find_first_not_of(' ')] == 'T';
        } else if (key == "ZNAXIS") {
          znaxis = whole ? n : -1;
        } else if (key == "ZCMPTYPE" || key == "ZQUANTIZ") {
          std::string& text = key == "ZCMPTYPE" ? zcmptype : zquantiz;
          const size_t open = value.find('\''), close = value.find('\'', open + 1);
          text = open != std::string::npos && close != std::string::npos
                     ? value.substr(open + 1, close - open - 1)
                     : "?";
          while (!text.empty() && text.back() == ' ') text.pop_back();
          for (char& c : text) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
        } else if ((key.rfind("ZNAXIS", 0) == 0 || key.rfind("ZTILE", 0) == 0) &&
                   key.size() == (key[1] == 'N' ? 7u : 6u) && key.back() >= '1' &&
                   key.back() <= '9') {
          (key[1] == 'N' ? zaxes : ztiles)[key.back() - '0'] = whole ? n : 0;
        } else if (key == "BITPIX") {
          bitpix = n, sized = sized && whole;
        } else if (key == "NAXIS") {
          naxis = n, sized = sized && whole;
        } else if (key == "PCOUNT") {
          pcount = n, sized = sized && whole;
        } else if (key == "GCOUNT") {
          gcount = n, sized = sized && whole;
        } else if (key.size() > 5 && key.compare(0, 5, "NAXIS") == 0 &&
                   std::all_of(key.begin() + 5, key.end(),
                               [](char c) { return c >= '0' && c <= '9'; })) {
          const long long i = std::atoll(key.c_str() + 5);
          if (i >= 1 && i <= 999) axes[i] = n;
          sized = sized && whole;
        }
      }
    }
    if (got < static_cast<size_t>(kBlock)) break;  // the file ends inside this block
    ++block;
  }
  ::close(fd);
  SKYREG_REQUIRE(bad.empty(), path.string() << ": corrupt FITS header: " << bad);
}

// RAII owner of an open fitsfile.
class FitsFile {
 public:
  static FitsFile OpenRead(const std::filesystem::path& path) {
    CheckStructuralKeywords(path);
    FitsFile file(path);
    int status = 0;
    // The disk-file variant does not parse cfitsio's extended file-name syntax ("a.fits[1]").
    if (Cfitsio().fits_open_diskfile(&file.fptr_, path.c_str(), READONLY, &status)) {
      file.fptr_ = nullptr;
      ThrowFits(path, "cannot open as FITS", status);
    }
    return file;
  }
  // Creates `file_name` (a temporary name); messages name `path`, the user's name.
  static FitsFile Create(const std::filesystem::path& file_name,
                         const std::filesystem::path& path) {
    FitsFile file(path);
    int status = 0;
    if (Cfitsio().fits_create_diskfile(&file.fptr_, file_name.c_str(), &status)) {
      file.fptr_ = nullptr;
      ThrowFits(path, "cannot create FITS file", status);
    }
    return file;
  }
  FitsFile(FitsFile&& other) noexcept : path_(other.path_), fptr_(other.fptr_) {
    other.fptr_ = nullptr;
  }
  FitsFile& operator=(FitsFile&&) = delete;
  ~FitsFile() {
    if (fptr_ != nullptr) {
      int status = 0;
      Cfitsio().fits_close_file(fptr_, &status);
    }
  }
  // Closes and reports any error of flushing the file.
  void Close() {
    int status = 0;
    fitsfile* f = fptr_;
    fptr_ = nullptr;
    if (Cfitsio().fits_close_file(f, &status)) ThrowFits(path_, "cannot close FITS file", status);
  }
  fitsfile* get() const { return fptr_; }
  const std::filesystem::path& path() const { return path_; }

 private:
  explicit FitsFile(std::filesystem::path path) : path_(std::move(path)) {}
  std::filesystem::path path_;
  fitsfile* fptr_ = nullptr;
};

struct ImageGeometry {
  int bitpix = 0;
  int naxis = 0;
  long naxes[3] = {0, 0, 0};  // NAXIS1..3 (axes beyond the third are not read)
};

ImageGeometry GetGeometry(const FitsFile& file) {
  ImageGeometry g;
  int status = 0;
  // maxdim 3: cfitsio fills at most three axis lengths, whatever NAXIS says.
  if (Cfitsio().fits_get_img_param(file.get(), 3, &g.bitpix, &g.naxis, g.naxes, &status)) {
    ThrowFits(file.path(), "cannot read the image size", status);
  }
  return g;
}

// Moves to HDU `hdu` (1-based) or, for 0, to the first HDU holding a 2-D (or larger) image.
void MoveToImageHdu(const FitsFile& file, int hdu) {
  int status = 0;
  int type = 0;
  SKYREG_REQUIRE(hdu >= 0, file.path().string() << ": HDU must be >= 1 (or 0 for the first "
                                                 << "image), got " << hdu);
  if (hdu > 0) {
    if (Cfitsio().fits_movabs_hdu(file.get(), hdu, &type, &status)) {
      ThrowFits(file.path(), "cannot move to HDU " + std::to_string(hdu), status);
    }
    SKYREG_REQUIRE(type == IMAGE_HDU,
                   file.path().string() << ": HDU " << hdu << " is a table, not an image");
    return;
  }
  int count = 0;
  if (Cfitsio().fits_get_num_hdus(file.get(), &count, &status)) {
    ThrowFits(file.path(), "cannot count HDUs", status);
  }
  for (int i = 1; i <= count; ++i) {
    if (Cfitsio().fits_movabs_hdu(file.get(), i, &type, &status)) {
      ThrowFits(file.path(), "cannot move to HDU " + std::to_string(i), status);
    }
    if (type != IMAGE_HDU) continue;
    ImageGeometry g = GetGeometry(file);
    if (g.naxis >= 2 && g.naxes[0] > 0 && g.naxes[1] > 0) return;
  }
  // An HDU after the last one cfitsio counted that it cannot read: say why.
  std::string unreadable;
  if (Cfitsio().fits_movabs_hdu(file.get(), count + 1, &type, &status) &&
      status != END_OF_FILE) {
    unreadable = "; HDU " + std::to_string(count + 1) + " cannot be read: cfitsio: " +
                 FitsMessage(status);
  }
  throw InputError(file.path().string() + ": no HDU holds a 2-D image (" +
                   std::to_string(count) + " HDUs)" + unreadable);
}

std::string Unquote(const std::string& text) {
  std::string t = text;
  if (t.size() < 2 || t.front() != '\'') return t;
  size_t end = t.rfind('\'');
  std::string inner = t.substr(1, end == 0 ? std::string::npos : end - 1);
  std::string out;
  for (size_t i = 0; i < inner.size(); ++i) {
    out += inner[i];
    if (inner[i] == '\'' && i + 1 < inner.size() && inner[i + 1] == '\'') ++i;
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

std::string Upper(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) {
    return static_cast<char>(std::toupper(c));
  });
  return s;
}

}  // namespace

namespace image_internal {

// BSCALE / BZERO of the current HDU (1 and 0 when absent), as cfitsio applies them.
void GetScaling(const FitsFile& file, double& scale, double& zero) {
  scale = 1.0;
  zero = 0.0;
  int status = 0;
  if (Cfitsio().fits_read_key(file.get(), TDOUBLE, "BSCALE", &scale, nullptr, &status)) scale = 1.0;
  status = 0;
  if (Cfitsio().fits_read_key(file.get(), TDOUBLE, "BZERO", &zero, nullptr, &status)) zero = 0.0;
}

// Big-endian stored values [0, count) of BITPIX `bitpix` to float, value * scale + zero, with
// the arithmetic cfitsio's converters use (fffi2r4 etc.: in double, then rounded to float; the
// scale-free copy for BITPIX -32). When every stored integer and its sum with an integer BZERO
// are exact in float (BITPIX 8 and 16, |BZERO| < 2^23), float arithmetic gives the same result.
template <typename Stored>
void ConvertBigEndian(const unsigned char* bytes, size_t count, double scale, double zero,
                      float* out) {
  auto value = [&](size_t i) {
    Stored x;
    if constexpr (sizeof(Stored) == 1) {
      std::memcpy(&x, bytes + i, 1);
    } else if constexpr (sizeof(Stored) == 2) {
      uint16_t raw;
      std::memcpy(&raw, bytes + 2 * i, 2);
      raw = __builtin_bswap16(raw);
      std::memcpy(&x, &raw, 2);
    } else if constexpr (sizeof(Stored) == 4) {
      uint32_t raw;
      std::memcpy(&raw, bytes + 4 * i, 4);
      raw = __builtin_bswap32(raw);
      std::memcpy(&x, &raw, 4);
    } else {
      uint64_t raw;
      std::memcpy(&raw, bytes + 8 * i, 8);
      raw = __builtin_bswap64(raw);
      std::memcpy(&x, &raw, 8);
    }
    return x;
  };
  const bool exact_in_float = sizeof(Stored) <= 2 && std::is_integral_v<Stored> && scale == 1.0 &&
                              zero == std::nearbyint(zero) && std::abs(zero) < 8388608.0;
  if (scale == 1.0 && zero == 0.0) {
    for (size_t i = 0; i < count; ++i) out[i] = static_cast<float>(value(i));
  } else if (exact_in_float) {
    const float z = static_cast<float>(zero);
    for (size_t i = 0; i < count; ++i) out[i] = static_cast<float>(value(i)) + z;
  } else {
    for (size_t i = 0; i < count; ++i) out[i] = static_cast<float>(value(i) * scale + zero);
  }
}

// The uncompressed pixels read straight from the file: one pread per 1 MiB chunk, converted
// while the chunk is in cache. Why by hand: cfitsio's fits_read_pix reads a 17 Mpx 16-bit frame
// in ~2,400 small reads through its record buffers and converts from there: 31 ms of CPU per
// frame against 22 ms here (most of what remains is the kernel's copy and the page faults of the
// output), measured on the paper's 4608 x 3702 frames. False (nothing read) for a BITPIX this
// path does not handle (64-bit integers), so cfitsio reads those.
bool ReadUncompressedPixels(const std::filesystem::path& path, long long data_start, int bitpix,
                            double scale, double zero, size_t count, float* out) {
  const size_t bytes_per_value = static_cast<size_t>(std::abs(bitpix) / 8);
  if (bitpix != BYTE_IMG && bitpix != SHORT_IMG && bitpix != LONG_IMG && bitpix != FLOAT_IMG &&
      bitpix != DOUBLE_IMG) {
    return false;
  }
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;  // cfitsio opened it: let it report whatever this is
  constexpr size_t kChunkBytes = size_t(1) << 20;
  std::vector<unsigned char> chunk(kChunkBytes);
  const size_t values_per_chunk = kChunkBytes / bytes_per_value;
  bool ok = true;
  for (size_t first = 0; first < count && ok; first += values_per_chunk) {
    const size_t n = std::min(values_per_chunk, count - first);
    const size_t want = n * bytes_per_value;
    size_t got = 0;
    while (got < want) {
      const ssize_t r = ::pread(fd, chunk.data() + got, want - got,
                                static_cast<off_t>(data_start + first * bytes_per_value + got));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) {
        ok = false;
        break;
      }
      got += static_cast<size_t>(r);
    }
    if (!ok) break;
    switch (bitpix) {
      case BYTE_IMG: ConvertBigEndian<uint8_t>(chunk.data(), n, scale, zero, out + first); break;
      case SHORT_IMG: ConvertBigEndian<int16_t>(chunk.data(), n, scale, zero, out + first); break;
      case LONG_IMG: ConvertBigEndian<int32_t>(chunk.data(), n, scale, zero, out + first); break;
      case FLOAT_IMG: ConvertBigEndian<float>(chunk.data(), n, scale, zero, out + first); break;
      default: ConvertBigEndian<double>(chunk.data(), n, scale, zero, out + first); break;
    }
  }
  ::close(fd);
  SKYREG_REQUIRE(ok, path.string() << ": cannot read the pixels (truncated or corrupt file?)");
  return true;
}

Image ReadFitsImage(const std::filesystem::path& path, int hdu) {
  FitsFile file = FitsFile::OpenRead(path);
  MoveToImageHdu(file, hdu);
  ImageGeometry g = GetGeometry(file);
  SKYREG_REQUIRE(g.naxis >= 2 && g.naxes[0] > 0 && g.naxes[1] > 0,
                 path.string() << ": the HDU holds no 2-D image (NAXIS = " << g.naxis << ")");
  const bool rgb = g.naxis >= 3 && g.naxes[2] == 3;
  const int planes = rgb ? 3 : 1;
  // The declared size against the file before any pixel buffer exists: uncompressed data must
  // lie inside the file; a tile-compressed image may not claim more than kCompressedExpansion
  // decoded bytes per byte of file (docs/limits.md).
  int status = 0;
  int compressed = Cfitsio().fits_is_compressed_image(file.get(), &status);
  const double stored_bytes = static_cast<double>(g.naxes[0]) * g.naxes[1] * planes *
                              (std::abs(g.bitpix) / 8);
  if (compressed) {
    constexpr double kCompressedExpansion = 4096;
    CheckDeclaredSize(path, "FITS", g.naxes[0], g.naxes[1], stored_bytes, kCompressedExpansion,
                      "tile-compressed; skyreg accepts at most 4096:1");
    CheckCompressedImage(file.get(), path);  // every tile, before cfitsio decodes one
  } else {
    LONGLONG header_start = 0, data_start = 0, data_end = 0;
    if (Cfitsio().fits_get_hduaddrll(file.get(), &header_start, &data_start, &data_end, &status)) {
      ThrowFits(path, "cannot locate the data", status);
    }
    CheckDeclaredSize(path, "FITS", g.naxes[0], g.naxes[1],
                      static_cast<double>(data_start) + stored_bytes, 1.0,
                      "uncompressed: header plus NAXIS1 x NAXIS2 x |BITPIX|/8 bytes");
  }
  const int width = static_cast<int>(g.naxes[0]);
  const int height = static_cast<int>(g.naxes[1]);
  const size_t plane_size = static_cast<size_t>(width) * height;
  PixelVector data;
  data.resize(plane_size * planes);  // default-initialised: every value is read below
  bool read = false;
  if (!compressed) {
    LONGLONG header_start = 0, data_start = 0, data_end = 0;
    if (Cfitsio().fits_get_hduaddrll(file.get(), &header_start, &data_start, &data_end, &status)) {
      ThrowFits(path, "cannot locate the data", status);
    }
    double scale = 1.0, zero = 0.0;
    GetScaling(file, scale, zero);
    read = ReadUncompressedPixels(path, data_start, g.bitpix, scale, zero, data.size(),
                                  data.data());
  }
  if (!read) {
    // fits_read_pix wants one starting coordinate per axis (NAXIS of them, not 3): the first
    // pixel of the first plane; higher axes (NAXIS3 != 3, NAXIS4 ...) stay at 1.
    std::vector<long> first(static_cast<size_t>(g.naxis), 1);
    int any_null = 0;
    // fits_read_pix applies BZERO/BSCALE and converts every BITPIX to float (no null checks
    // with a null nulval, as in ReadUncompressedPixels).
    if (Cfitsio().fits_read_pix(file.get(),
                                TFLOAT,
                                first.data(),
                                static_cast<LONGLONG>(data.size()),
                                nullptr,
                                data.data(),
                                &any_null,
                                &status)) {
      ThrowFits(path, "cannot read the pixels (truncated or corrupt file?)", status);
    }
  }
  Image image;
  image.width = width;
  image.height = height;
  if (!rgb) {
    image.pixels = std::move(data);
  } else {
    image.pixels.resize(plane_size);
    for (size_t i = 0; i < plane_size; ++i) {
      image.pixels[i] = Luminance(data[i], data[plane_size + i], data[2 * plane_size + i]);
    }
  }
  return image;
}

}  // namespace image_internal

const FitsKeyword* FitsHeader::Find(const std::string& key) const {
  const std::string wanted = Upper(key);
  for (const FitsKeyword& k : keywords_) {
    if (Upper(k.key) == wanted) return &k;
  }
  return nullptr;
}

std::optional<std::string> FitsHeader::GetString(const std::string& key) const {
  const FitsKeyword* k = Find(key);
  if (k == nullptr) return std::nullopt;
  return k->value;
}

std::optional<double> FitsHeader::GetDouble(const std::string& key) const {
  const FitsKeyword* k = Find(key);
  if (k == nullptr) return std::nullopt;
  std::string text = k->value;
  // FITS allows a Fortran 'D' exponent.
  std::replace(text.begin(), text.end(), 'D', 'E');
  std::replace(text.begin(), text.end(), 'd', 'e');
  const char* begin = text.c_str();
  while (*begin == ' ') ++begin;
  if (*begin == '\0') return std::nullopt;
  char* end = nullptr;
  errno = 0;
  double v = std::strtod(begin, &end);
  while (end != nullptr && *end == ' ') ++end;
  if (errno != 0 || end == begin || *end != '\0' || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<long long> FitsHeader::GetInt(const std::string& key) const {
  const FitsKeyword* k = Find(key);
  if (k == nullptr) return std::nullopt;
  const char* begin = k->value.c_str();
  while (*begin == ' ') ++begin;
  if (*begin == '\0') return std::nullopt;
  char* end = nullptr;
  errno = 0;
  long long v = std::strtoll(begin, &end, 10);
  while (end != nullptr && *end == ' ') ++end;
  if (errno != 0 || end == begin || *end != '\0') return std::nullopt;
  return v;
}

std::optional<bool> FitsHeader::GetBool(const std::string& key) const {
  const FitsKeyword* k = Find(key);
  if (k == nullptr || k->is_string) return std::nullopt;
  if (k->value == "T") return true;
  if (k->value == "F") return false;
  return std::nullopt;
}

namespace {
// The keywords of the current HDU of `file`.
FitsHeader CurrentHeader(const FitsFile& file) {
  int status = 0;
  int count = 0;
  int more = 0;
  if (Cfitsio().fits_get_hdrspace(file.get(), &count, &more, &status)) {
    ThrowFits(file.path(), "cannot read the header", status);
  }
  std::vector<FitsKeyword> keywords;
  keywords.reserve(count);
  for (int i = 1; i <= count; ++i) {
    char name[FLEN_KEYWORD] = {0};
    char value[FLEN_VALUE] = {0};
    char comment[FLEN_COMMENT] = {0};
    if (Cfitsio().fits_read_keyn(file.get(), i, name, value, comment, &status)) {
      ThrowFits(file.path(), "cannot read header card " + std::to_string(i), status);
    }
    FitsKeyword k;
    k.key = name;
    k.comment = comment;
    k.is_string = value[0] == '\'';
    k.value = k.is_string ? Unquote(value) : std::string(value);
    keywords.push_back(std::move(k));
  }
  return FitsHeader(std::move(keywords));
}
}  // namespace

FitsHeader ReadFitsHeader(const std::filesystem::path& path, int hdu) {
  SKYREG_REQUIRE(std::filesystem::exists(path), path.string() << ": no such file");
  FitsFile file = FitsFile::OpenRead(path);
  MoveToImageHdu(file, hdu);
  return CurrentHeader(file);
}

std::vector<FitsHduInfo> ReadFitsHdus(const std::filesystem::path& path) {
  SKYREG_REQUIRE(std::filesystem::exists(path), path.string() << ": no such file");
  FitsFile file = FitsFile::OpenRead(path);
  std::error_code error;
  const long long file_bytes = static_cast<long long>(std::filesystem::file_size(path, error));
  int status = 0;
  int count = 0;
  if (Cfitsio().fits_get_num_hdus(file.get(), &count, &status)) {
    ThrowFits(path, "cannot count HDUs", status);
  }
  std::vector<FitsHduInfo> hdus;
  for (int i = 1; i <= count; ++i) {
    int type = 0;
    if (Cfitsio().fits_movabs_hdu(file.get(), i, &type, &status)) {
      ThrowFits(path, "cannot move to HDU " + std::to_string(i), status);
    }
    FitsHduInfo info;
    info.hdu = i;
    info.binary_table = type == BINARY_TBL;
    info.header = CurrentHeader(file);
    long long head_start = 0, data_start = 0, data_end = 0;
    if (Cfitsio().fits_get_hduaddrll(file.get(), &head_start, &data_start, &data_end, &status)) {
      ThrowFits(path, "cannot locate the data of HDU " + std::to_string(i), status);
    }
    info.data_offset = data_start;
    if (info.binary_table) {
      const long long row = info.header.GetInt("NAXIS1").value_or(-1);
      const long long rows = info.header.GetInt("NAXIS2").value_or(-1);
      SKYREG_REQUIRE(row >= 0 && rows >= 0 && (row == 0 || rows <= (1LL << 50) / row),
                     path.string() << ": HDU " << i << ": binary table of bad size NAXIS1 " << row
                                   << " x NAXIS2 " << rows);
      info.data_bytes = row * rows;
    } else {
      info.data_bytes = std::max(0LL, data_end - data_start);
    }
    SKYREG_REQUIRE(file_bytes < 0 || info.data_offset + info.data_bytes <= file_bytes,
                   path.string() << ": HDU " << i << ": its data (" << info.data_bytes
                                 << " bytes at offset " << info.data_offset
                                 << ") runs past the end of the file (" << file_bytes
                                 << " bytes): truncated");
    hdus.push_back(std::move(info));
  }
  return hdus;
}

std::vector<double> ReadFitsColumn(const std::filesystem::path& path, int hdu,
                                   const std::string& column, long long max_rows) {
  SKYREG_REQUIRE(std::filesystem::exists(path), path.string() << ": no such file");
  FitsFile file = FitsFile::OpenRead(path);
  const std::string where = path.string() + ": HDU " + std::to_string(hdu);
  int status = 0;
  int type = 0;
  if (Cfitsio().fits_movabs_hdu(file.get(), hdu, &type, &status)) {
    ThrowFits(path, "cannot move to HDU " + std::to_string(hdu), status);
  }
  SKYREG_REQUIRE(type == BINARY_TBL, where << " is not a binary table");
  std::string name = column;  // fits_get_colnum wants a writable template
  int number = 0;
  if (Cfitsio().fits_get_colnum(file.get(), CASEINSEN, name.data(), &number, &status)) {
    throw InputError(where + ": no column '" + column + "'");
  }
  int code = 0;
  long long repeat = 0, width = 0;
  if (Cfitsio().fits_get_coltypell(file.get(), number, &code, &repeat, &width, &status)) {
    ThrowFits(path, "cannot read the type of column '" + column + "'", status);
  }
  SKYREG_REQUIRE(code != TSTRING && code != TLOGICAL && code != TBIT && code > 0 && repeat == 1,
                 where << ": column '" << column << "' is not a numeric scalar column (type "
                       << code << ", repeat " << repeat << ")");
  long long rows = 0;
  if (Cfitsio().fits_get_num_rowsll(file.get(), &rows, &status)) {
    ThrowFits(path, "cannot count the rows", status);
  }
  SKYREG_REQUIRE(rows >= 0 && rows <= max_rows,
                 where << ": " << rows << " rows, more than the " << max_rows << " accepted");
  std::vector<double> values(static_cast<size_t>(rows));
  if (rows == 0) return values;
  double null_value = std::numeric_limits<double>::quiet_NaN();
  int any_null = 0;
  if (Cfitsio().fits_read_col(file.get(), TDOUBLE, number, 1, 1, rows, &null_value, values.data(),
                              &any_null, &status)) {
    ThrowFits(path, "cannot read column '" + column + "'", status);
  }
  return values;
}

namespace {

// Appends `cards` to the current HDU's header.
void WriteFitsCards(fitsfile* file, const std::filesystem::path& path,
                    const std::vector<FitsCard>& cards) {
  int status = 0;
  for (const FitsCard& card : cards) {
    SKYREG_REQUIRE(!card.key.empty(),
                   path.string() << ": empty FITS keyword");
    char* key = const_cast<char*>(card.key.c_str());
    char* comment = card.comment.empty() ? nullptr : const_cast<char*>(card.comment.c_str());
    const std::string upper = Upper(card.key);
    if ((upper == "COMMENT" || upper == "HISTORY") &&
        std::holds_alternative<std::string>(card.value)) {
      const char* text = std::get<std::string>(card.value).c_str();
      if (upper == "COMMENT")
        Cfitsio().fits_write_comment(file, text, &status);
      else
        Cfitsio().fits_write_history(file, text, &status);
    } else if (const auto* s = std::get_if<std::string>(&card.value)) {
      Cfitsio().fits_update_key(
          file, TSTRING, key, const_cast<char*>(s->c_str()), comment, &status);
    } else if (const auto* d = std::get_if<double>(&card.value)) {
      double v = *d;
      Cfitsio().fits_update_key(file, TDOUBLE, key, &v, comment, &status);
    } else if (const auto* i = std::get_if<long long>(&card.value)) {
      LONGLONG v = *i;
      Cfitsio().fits_update_key(file, TLONGLONG, key, &v, comment, &status);
    } else if (const auto* b = std::get_if<bool>(&card.value)) {
      int v = *b ? 1 : 0;
      Cfitsio().fits_update_key(file, TLOGICAL, key, &v, comment, &status);
    }
    if (status) ThrowFits(path, "cannot write header card " + card.key, status);
  }
}

}  // namespace

void WriteFits(const std::filesystem::path& path,
               const Image& image,
               const std::vector<FitsCard>& cards,
               FitsPixelType type) {
  SKYREG_REQUIRE(!image.empty() && image.pixels.size() == size_t(image.width) * image.height,
                 path.string() << ": cannot write an empty or inconsistent image");
  // A plain path (never cfitsio's extended file-name syntax), written atomically.
  OutputFile output(path);
  output.RemoveTemporary();  // fits_create_diskfile creates the file itself
  {
    FitsFile file = FitsFile::Create(output.temporary(), path);
    int status = 0;
    long naxes[2] = {image.width, image.height};
    const int bitpix = type == FitsPixelType::kUint16 ? USHORT_IMG : FLOAT_IMG;
    if (Cfitsio().fits_create_img(file.get(), bitpix, 2, naxes, &status)) {
      ThrowFits(path, "cannot create the image HDU", status);
    }
    WriteFitsCards(file.get(), path, cards);
    long first[2] = {1, 1};
    const LONGLONG count = static_cast<LONGLONG>(image.pixels.size());
    if (type == FitsPixelType::kUint16) {
      std::vector<unsigned short, PixelAllocator<unsigned short>> values(image.pixels.size());
      for (size_t i = 0; i < values.size(); ++i) {
        float v = image.pixels[i];
        v = std::isfinite(v) ? std::clamp(std::round(v), 0.0f, 65535.0f) : 0.0f;
        values[i] = static_cast<unsigned short>(v);
      }
      Cfitsio().fits_write_pix(file.get(), TUSHORT, first, count, values.data(), &status);
    } else {
      PixelVector values = image.pixels;  // cfitsio takes a non-const pointer
      Cfitsio().fits_write_pix(file.get(), TFLOAT, first, count, values.data(), &status);
    }
    if (status) ThrowFits(path, "cannot write the pixels", status);
    file.Close();
  }
  output.Commit();
}

namespace {

// " (No space left on device)" when the last system call failed, else "": cfitsio reports a
// failed write only as "error writing to FITS file", without the system's reason.
std::string SystemReason() {
  return errno == 0 ? std::string() : std::string(" (") + std::strerror(errno) + ")";
}

}  // namespace

void WriteFitsPlanes(const std::filesystem::path& path,
                     const std::vector<FitsCard>& primary_cards,
                     const std::vector<FitsPlane>& planes,
                     FitsPlaneType type) {
  SKYREG_REQUIRE(!planes.empty(), path.string() << ": no image planes to write");
  for (const FitsPlane& plane : planes) {
    SKYREG_REQUIRE(plane.width > 0 && plane.height > 0 &&
                       plane.values.size() == size_t(plane.width) * plane.height,
                   path.string() << ": plane " << plane.name << " is empty or inconsistent");
  }
  OutputFile output(path);
  output.RemoveTemporary();  // fits_create_diskfile creates the file itself
  {
    FitsFile file = FitsFile::Create(output.temporary(), path);
    int status = 0;
    // An empty primary HDU (NAXIS = 0) holding the cards shared by every plane.
    if (Cfitsio().fits_create_img(file.get(), BYTE_IMG, 0, nullptr, &status)) {
      ThrowFits(path, "cannot create the primary HDU", status);
    }
    WriteFitsCards(file.get(), path, primary_cards);
    for (const FitsPlane& plane : planes) {
      long naxes[2] = {plane.width, plane.height};
      const int bitpix = type == FitsPlaneType::kFloat64 ? DOUBLE_IMG : FLOAT_IMG;
      if (Cfitsio().fits_create_img(file.get(), bitpix, 2, naxes, &status)) {
        ThrowFits(path, "cannot create the image extension " + plane.name, status);
      }
      std::vector<FitsCard> cards = {{"EXTNAME", plane.name, ""}};
      cards.insert(cards.end(), plane.cards.begin(), plane.cards.end());
      WriteFitsCards(file.get(), path, cards);
      // Row by row through one row's buffer (cfitsio takes a non-const pointer, and a whole
      // plane's copy would be 34 MB for a 2048 x 2048 map).
      std::vector<double> row64(type == FitsPlaneType::kFloat64 ? plane.width : 0);
      std::vector<float> row32(type == FitsPlaneType::kFloat64 ? 0 : plane.width);
      errno = 0;  // cfitsio's message does not say why a write failed; errno does (ENOSPC, EFBIG)
      for (int y = 0; y < plane.height && status == 0; ++y) {
        long first[2] = {1, y + 1};
        const double* source = plane.values.data() + static_cast<size_t>(y) * plane.width;
        if (type == FitsPlaneType::kFloat64) {
          std::copy(source, source + plane.width, row64.begin());
          Cfitsio().fits_write_pix(file.get(), TDOUBLE, first, plane.width, row64.data(), &status);
        } else {
          std::copy(source, source + plane.width, row32.begin());
          Cfitsio().fits_write_pix(file.get(), TFLOAT, first, plane.width, row32.data(), &status);
        }
      }
      if (status) ThrowFits(path, "cannot write the pixels of " + plane.name + SystemReason(), status);
    }
    errno = 0;
    try {
      file.Close();  // cfitsio writes its last buffered rows here
    } catch (const InputError& e) {
      throw InputError(e.what() + SystemReason());
    }
  }
  output.Commit();
}

}  // namespace skyreg
