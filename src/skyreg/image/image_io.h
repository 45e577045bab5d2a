// skyreg/image/image_io.h: reading images of every format the project accepts into an Image.
//
// Formats (detected from the file's first bytes, never from its name alone):
//   FITS  (cfitsio): every BITPIX (8, 16, 32, 64, -32, -64) with BZERO/BSCALE applied, the
//         first HDU that holds a 2-D image or a chosen HDU, tile-compressed images. A 3-plane
//         cube (NAXIS3 = 3) is taken as RGB and converted to luminance.
//   TIFF  (libtiff): 8/16-bit (and 32-bit float) mono, RGB and RGBA, strips or tiles.
//   PNG   (libpng): 8/16-bit grey, grey+alpha, RGB, RGBA, palette.
//   JPEG  (libjpeg): 8-bit grey and RGB.
//   Camera raw (LibRaw: CR2, CR3, NEF, ARW, DNG, ORF, RW2, RAF, PEF, ...): the undemosaiced
//         sensor data, black level subtracted, as 2x2 super-pixels (sum of the Bayer cell; half
//         the resolution) or only the green photosites (mean of the two greens of each cell).
// Colour becomes luminance L = 0.2126 R + 0.7152 G + 0.0722 B (Rec. 709 weights; one home,
// util/luminance.h) of the values as stored (no gamma is undone: star detection only needs a
// monotone brightness).
//
// Pixels follow docs/conventions.md: row 0 of the Image is the first row stored in the file
// (FITS row 1, the top row of a PNG/TIFF/JPEG). Values are in the file's own units (ADU).
//
// Failure: every problem (missing, empty, truncated or corrupt file, a file whose content is
// not the format its extension claims, an unsupported layout) throws InputError whose message
// starts with the path and names the problem; library errors carry the library's own message.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "skyreg/image/image.h"

namespace skyreg {

enum class ImageFormat { kUnknown, kFits, kTiff, kPng, kJpeg, kRaw };

// Resource limit of one image (docs/limits.md): at most 2^28 = 268,435,456 pixels (16384 x
// 16384; 1 GiB of float pixels). Larger declared sizes are refused before anything is
// allocated, and so is a declared size the file is too short to hold: every reader compares
// the declared size with the file's length first (uncompressed data must fit in the file;
// compressed data may not expand more than its codec can, e.g. deflate's 1032:1), or, where
// the codec has no such bound (JPEG), stores rows only as they decode.
inline constexpr long long kMaxImagePixels = 1LL << 28;

// "FITS", "TIFF", "PNG", "JPEG", "raw", "unknown".
const char* ImageFormatName(ImageFormat format);

// How camera raw sensor data becomes a single-channel image.
enum class RawMode {
  kSuperPixel,  // sum of each 2x2 Bayer cell: (W/2) x (H/2) pixels, best SNR
  kGreen,       // mean of the two green photosites of each cell: (W/2) x (H/2) pixels
};

struct ReadImageOptions {
  // FITS HDU to read, 1-based as in FITS (1 = primary). 0 = the first HDU holding an image.
  int hdu = 0;
  // Camera raw: how the Bayer mosaic becomes one channel.
  RawMode raw_mode = RawMode::kSuperPixel;
  // When true, a file whose content is another known format than its extension says is read
  // by its content; when false (default) that mismatch is an InputError.
  bool ignore_extension = false;
};

// Throws InputError naming the path unless it is an existing, non-empty regular file (a
// directory is reported as a directory).
void CheckReadableFile(const std::filesystem::path& path);

// The format of the file from its first bytes (kUnknown when none matches). Throws InputError
// when the file cannot be opened or is empty (CheckReadableFile).
ImageFormat DetectImageFormat(const std::filesystem::path& path);

// The format ReadImage would read the file as, with every refusal ReadImage makes before
// decoding (no such file, a directory, empty, text or another non-image, a name that says
// another format), but without reading pixels: callers that need other inputs (hints, a
// catalogue) call it first so that a file that is not an image is reported as such.
ImageFormat ProbeImage(const std::filesystem::path& path, const ReadImageOptions& options = {});

// Reads any supported image as float luminance. See the top of this file for failures.
Image ReadImage(const std::filesystem::path& path, const ReadImageOptions& options = {});

// ---------------------------------------------------------------------------------------------
// FITS headers.

// One header keyword as read from a file: the value text without quotes (strings unescaped).
struct FitsKeyword {
  std::string key;
  std::string value;
  std::string comment;
  bool is_string = false;  // the value was a quoted string
};

// The keywords of one HDU, in file order. Getters return std::nullopt when the keyword is absent
// or its value is not of the asked type (a string that is not a number, say).
class FitsHeader {
 public:
  FitsHeader() = default;
  explicit FitsHeader(std::vector<FitsKeyword> keywords) : keywords_(std::move(keywords)) {}

  const std::vector<FitsKeyword>& keywords() const { return keywords_; }
  bool Has(const std::string& key) const { return Find(key) != nullptr; }
  const FitsKeyword* Find(const std::string& key) const;  // case-insensitive; first match

  std::optional<std::string> GetString(const std::string& key) const;
  std::optional<double> GetDouble(const std::string& key) const;
  std::optional<long long> GetInt(const std::string& key) const;
  std::optional<bool> GetBool(const std::string& key) const;

 private:
  std::vector<FitsKeyword> keywords_;
};

// Reads the header of HDU `hdu` (1-based; 0 = the first HDU holding an image, as ReadImage).
// For a tile-compressed image: the keywords of the compressed HDU (fpack and cfitsio copy the
// image keywords there, with ZBITPIX/ZNAXISn describing the stored image).
FitsHeader ReadFitsHeader(const std::filesystem::path& path, int hdu = 0);

// FITS binary tables (star lists, astrometry.net index files).

// One HDU as found in the file: its keywords and where its data lies.
struct FitsHduInfo {
  int hdu = 0;                 // 1-based
  bool binary_table = false;   // XTENSION = 'BINTABLE'
  FitsHeader header;           // its keywords, in file order
  long long data_offset = 0;   // byte offset of the data (the main table of a binary table)
  long long data_bytes = 0;    // bytes of the data: NAXIS1 x NAXIS2 for a binary table (the
                               // heap excluded), checked to lie inside the file
};

// Every HDU of the file, in order. Throws InputError naming the file when it is not FITS or a
// header cannot be read (the same structural checks as ReadImage before cfitsio opens it).
std::vector<FitsHduInfo> ReadFitsHdus(const std::filesystem::path& path);

// Column `column` (its TTYPE, case-insensitive) of binary-table HDU `hdu`, every row, converted
// to double by cfitsio (TSCAL/TZERO applied; a null value is NaN). Throws InputError naming the
// file, HDU and column when the HDU is not a binary table, the column is absent or not a
// numeric scalar column, or the table has more than max_rows rows.
std::vector<double> ReadFitsColumn(const std::filesystem::path& path, int hdu,
                                   const std::string& column, long long max_rows);

// ---------------------------------------------------------------------------------------------
// FITS writing.

// A header card to write: KEY = value / comment. Strings are quoted by the writer.
struct FitsCard {
  std::string key;
  std::variant<std::string, double, long long, bool> value;
  std::string comment;
};

enum class FitsPixelType {
  kUint16,   // BITPIX 16 with BZERO 32768: values rounded and clipped to [0, 65535]
  kFloat32,  // BITPIX -32: values as they are
};

// Writes `image` as the primary HDU (row 0 = FITS row 1) with `cards` appended to the header.
// Replaces an existing file (written to a temporary name first, then renamed).
void WriteFits(const std::filesystem::path& path,
               const Image& image,
               const std::vector<FitsCard>& cards,
               FitsPixelType type);
inline void WriteFitsU16(const std::filesystem::path& path,
                         const Image& image,
                         const std::vector<FitsCard>& cards = {}) {
  WriteFits(path, image, cards, FitsPixelType::kUint16);
}
inline void WriteFitsF32(const std::filesystem::path& path,
                         const Image& image,
                         const std::vector<FitsCard>& cards = {}) {
  WriteFits(path, image, cards, FitsPixelType::kFloat32);
}

// One named image plane of a multi-extension FITS file (an IMAGE extension with EXTNAME =
// name), row-major, row 0 = FITS row 1; NaN where a value is undefined. `values` is a view
// (the caller's array, not copied: a 2048 x 2048 plane is 34 MB).
struct FitsPlane {
  std::string name;
  int width = 0;
  int height = 0;
  std::span<const double> values;  // width * height
  std::vector<FitsCard> cards;     // after EXTNAME
};
enum class FitsPlaneType {
  kFloat32,  // BITPIX -32
  kFloat64,  // BITPIX -64
};

// Writes an empty primary HDU with `primary_cards`, then one IMAGE extension per plane.
// Replaces an existing file (written to a temporary name first, then renamed); throws
// InputError naming the path when it cannot be written.
void WriteFitsPlanes(const std::filesystem::path& path,
                     const std::vector<FitsCard>& primary_cards,
                     const std::vector<FitsPlane>& planes,
                     FitsPlaneType type);

// ---------------------------------------------------------------------------------------------
// 8/16-bit rasters and PNG writing.

// Interleaved integer pixels (channels = 1 grey, 3 RGB, 4 RGBA), row-major, row 0 on top.
template <typename T>
struct Raster {
  int width = 0;
  int height = 0;
  int channels = 1;
  std::vector<T> data;  // data[(v * width + u) * channels + c]

  Raster() = default;
  Raster(int w, int h, int c) : width(w), height(h), channels(c), data(size_t(w) * h * c, 0) {}
};
using Raster8 = Raster<uint8_t>;
using Raster16 = Raster<uint16_t>;

void WritePng8(const std::filesystem::path& path, const Raster8& raster);
void WritePng16(const std::filesystem::path& path, const Raster16& raster);
// Grey 16-bit PNG of an Image: values rounded and clipped to [0, 65535].
void WritePng16(const std::filesystem::path& path, const Image& image);

}  // namespace skyreg
