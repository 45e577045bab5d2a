// The libpng facade: PNG reading and writing. png.h stays in this file.
#include <png.h>

#include <algorithm>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <memory>

#include "skyreg/image/image_io.h"
#include "skyreg/image/readers.h"
#include "skyreg/util/luminance.h"
#include "skyreg/util/output_file.h"

namespace skyreg {
using image_internal::CheckDeclaredSize;
namespace {

struct FileCloser {
  void operator()(FILE* f) const { std::fclose(f); }
};
using FilePtr = std::unique_ptr<FILE, FileCloser>;

// The libpng error callback: keep the message, then unwind to the setjmp in the caller.
void PngError(png_structp png, png_const_charp message) {
  auto* text = static_cast<std::string*>(png_get_error_ptr(png));
  if (text != nullptr && text->empty()) *text = message;
  png_longjmp(png, 1);
}
void PngWarning(png_structp, png_const_charp) {}

// Decoded PNG: 8 or 16 bits per sample, `channels` samples (grey, grey+alpha, RGB, RGBA).
struct PngDecoded {
  png_uint_32 width = 0;
  png_uint_32 height = 0;
  int bit_depth = 8;
  int channels = 1;
  std::vector<png_byte> data;
  std::vector<png_bytep> rows;
};

// Runs libpng on an open file; returns false (with `error` set) on any libpng error. Keeps all
// state in `out` (memory that survives the longjmp) and only C-style locals.
bool DecodePng(const std::filesystem::path& path, FILE* file, PngDecoded& out,
               std::string& error) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &error, PngError, PngWarning);
  if (png == nullptr) {
    error = "cannot create the libpng reader";
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (info == nullptr || setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, info ? &info : nullptr, nullptr);
    if (error.empty()) error = "libpng failed";
    return false;
  }
  png_init_io(png, file);
  // libpng's own ceiling on ancillary chunks (a lying iCCP/zTXt length): 8 MB.
  png_set_chunk_malloc_max(png, 8u << 20);
  png_read_info(png, info);
  int color_type = png_get_color_type(png, info);
  int bit_depth = png_get_bit_depth(png, info);
  try {
    // The declared size against the file before the pixel buffer exists: the IDAT stream is a
    // deflate stream inside the file, and deflate expands at most 1032:1, so a valid PNG's
    // filtered rows (one filter byte + the packed samples per row) fit in 1032 x its length.
    const double row_bytes_stored =
        1.0 + std::ceil(double(png_get_image_width(png, info)) * bit_depth *
                        png_get_channels(png, info) / 8.0);
    CheckDeclaredSize(path, "PNG", png_get_image_width(png, info),
                      png_get_image_height(png, info),
                      row_bytes_stored * png_get_image_height(png, info), 1032.0,
                      "deflate expands at most 1032:1");
  } catch (...) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw;
  }
  if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (color_type == PNG_COLOR_TYPE_GRAY && bit_depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  png_read_update_info(png, info);
  out.width = png_get_image_width(png, info);
  out.height = png_get_image_height(png, info);
  out.bit_depth = png_get_bit_depth(png, info);
  out.channels = png_get_channels(png, info);
  const size_t row_bytes = png_get_rowbytes(png, info);
  out.data.resize(row_bytes * out.height);
  out.rows.resize(out.height);
  for (png_uint_32 v = 0; v < out.height; ++v) out.rows[v] = out.data.data() + v * row_bytes;
  png_read_image(png, out.rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

// Writes rows of `bit_depth`-bit samples (16-bit already big-endian in `bytes`).
void EncodePng(const std::filesystem::path& path, int width, int height, int channels,
               int bit_depth, const std::vector<png_byte>& bytes) {
  SKYREG_REQUIRE(width > 0 && height > 0, path.string() << ": cannot write an empty PNG");
  SKYREG_REQUIRE(channels >= 1 && channels <= 4,
                 path.string() << ": PNG needs 1-4 channels, got " << channels);
  OutputFile output(path);  // plain path, atomic (util/output_file.h)
  std::string error;
  {
    FilePtr file(std::fopen(output.temporary().c_str(), "wb"));
    SKYREG_REQUIRE(file != nullptr, path.string() << ": cannot create file");
    png_structp png =
        png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, PngError, PngWarning);
    SKYREG_REQUIRE(png != nullptr, path.string() << ": cannot create the libpng writer");
    png_infop info = png_create_info_struct(png);
    const size_t row_bytes = size_t(width) * channels * (bit_depth / 8);
    std::vector<png_bytep> rows(height);
    for (int v = 0; v < height; ++v) rows[v] = const_cast<png_bytep>(bytes.data()) + v * row_bytes;
    static const int kTypes[] = {PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA,
                                 PNG_COLOR_TYPE_RGB, PNG_COLOR_TYPE_RGB_ALPHA};
    if (info == nullptr || setjmp(png_jmpbuf(png))) {
      png_destroy_write_struct(&png, info ? &info : nullptr);
      if (error.empty()) error = "libpng failed";
    } else {
      png_init_io(png, file.get());
      png_set_IHDR(png, info, width, height, bit_depth, kTypes[channels - 1], PNG_INTERLACE_NONE,
                   PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
      // zlib's fastest level and one filter: previews, overlays and maps are written on the
      // way to an answer (a 12 Mpx overlay: 4.9 s through cairo's default writer, 1.6 s so),
      // and the file is barely larger (15.62 against 15.66 MB at level 3 with adaptive filters).
      png_set_compression_level(png, 1);
      png_set_filter(png, 0, PNG_FILTER_SUB);
      png_write_info(png, info);
      png_write_image(png, rows.data());
      png_write_end(png, nullptr);
      png_destroy_write_struct(&png, &info);
    }
    if (error.empty() && std::fflush(file.get()) != 0) error = "write failed (disk full?)";
  }
  if (!error.empty()) throw InputError(path.string() + ": cannot write PNG: libpng: " + error);
  output.Commit();
}

}  // namespace

namespace image_internal {

Image ReadPngImage(const std::filesystem::path& path) {
  FilePtr file(std::fopen(path.c_str(), "rb"));
  SKYREG_REQUIRE(file != nullptr, path.string() << ": cannot open file");
  PngDecoded decoded;
  std::string error;
  if (!DecodePng(path, file.get(), decoded, error)) {
    throw InputError(path.string() + ": cannot read PNG (truncated or corrupt?): libpng: " +
                     error);
  }
  Image image(static_cast<int>(decoded.width), static_cast<int>(decoded.height));
  const int c = decoded.channels;
  const bool wide = decoded.bit_depth == 16;
  auto sample = [&](size_t index) -> float {
    if (!wide) return decoded.data[index];
    return static_cast<float>((decoded.data[2 * index] << 8) | decoded.data[2 * index + 1]);
  };
  for (size_t i = 0; i < image.pixels.size(); ++i) {
    const size_t base = i * c;
    // Alpha (channel 2 of grey+alpha, 4 of RGBA) is ignored.
    image.pixels[i] = c >= 3 ? Luminance(sample(base), sample(base + 1), sample(base + 2))
                             : sample(base);
  }
  return image;
}

}  // namespace image_internal

void WritePng8(const std::filesystem::path& path, const Raster8& raster) {
  SKYREG_REQUIRE(raster.data.size() == size_t(raster.width) * raster.height * raster.channels,
                 path.string() << ": raster size does not match its data");
  EncodePng(path, raster.width, raster.height, raster.channels, 8, raster.data);
}

void WritePng16(const std::filesystem::path& path, const Raster16& raster) {
  SKYREG_REQUIRE(raster.data.size() == size_t(raster.width) * raster.height * raster.channels,
                 path.string() << ": raster size does not match its data");
  std::vector<png_byte> bytes(raster.data.size() * 2);
  for (size_t i = 0; i < raster.data.size(); ++i) {
    bytes[2 * i] = static_cast<png_byte>(raster.data[i] >> 8);
    bytes[2 * i + 1] = static_cast<png_byte>(raster.data[i] & 0xff);
  }
  EncodePng(path, raster.width, raster.height, raster.channels, 16, bytes);
}

void WritePng16(const std::filesystem::path& path, const Image& image) {
  Raster16 raster(image.width, image.height, 1);
  for (size_t i = 0; i < image.pixels.size(); ++i) {
    float v = image.pixels[i];
    v = std::isfinite(v) ? std::min(std::max(std::round(v), 0.0f), 65535.0f) : 0.0f;
    raster.data[i] = static_cast<uint16_t>(v);
  }
  WritePng16(path, raster);
}

}  // namespace skyreg
