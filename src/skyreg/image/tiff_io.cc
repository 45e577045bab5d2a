// The libtiff facade: TIFF reading. tiffio.h stays in this file.
#include <tiffio.h>

#include <cstdarg>
#include <cstdio>
#include <algorithm>
#include <cstring>
#include <memory>

#include "skyreg/image/readers.h"
#include "skyreg/util/luminance.h"

namespace skyreg::image_internal {
namespace {

// libtiff reports through global handlers; collect the first error message per thread.
thread_local std::string tiff_error;

void TiffErrorHandler(const char* module, const char* fmt, va_list args) {
  char buffer[512];
  std::vsnprintf(buffer, sizeof(buffer), fmt, args);
  if (tiff_error.empty()) tiff_error = std::string(module ? module : "libtiff") + ": " + buffer;
}

void TiffWarningHandler(const char*, const char*, va_list) {}  // unknown tags etc.: ignored

struct TiffCloser {
  void operator()(TIFF* tiff) const { TIFFClose(tiff); }
};

[[noreturn]] void ThrowTiff(const std::filesystem::path& path, const std::string& what) {
  std::string message = path.string() + ": " + what;
  if (!tiff_error.empty()) message += ": libtiff: " + tiff_error;
  throw InputError(message);
}

// Value of sample `s` of pixel `i` in a decoded row, as float.
float Sample(const std::vector<uint8_t>& row, int bits, int format, size_t index) {
  switch (bits) {
    case 8: return static_cast<float>(row[index]);
    case 16: {
      uint16_t v;
      std::memcpy(&v, row.data() + 2 * index, 2);
      return static_cast<float>(v);
    }
    case 32: {
      if (format == SAMPLEFORMAT_IEEEFP) {
        float v;
        std::memcpy(&v, row.data() + 4 * index, 4);
        return v;
      }
      uint32_t v;
      std::memcpy(&v, row.data() + 4 * index, 4);
      return static_cast<float>(v);
    }
  }
  return 0.0f;
}

}  // namespace

Image ReadTiffImage(const std::filesystem::path& path) {
  TIFFSetErrorHandler(TiffErrorHandler);
  TIFFSetWarningHandler(TiffWarningHandler);
  tiff_error.clear();
  std::unique_ptr<TIFF, TiffCloser> tiff(TIFFOpen(path.c_str(), "r"));
  if (!tiff) ThrowTiff(path, "cannot open as TIFF");
  uint32_t width = 0, height = 0;
  uint16_t bits = 8, samples = 1, planar = PLANARCONFIG_CONTIG, format = SAMPLEFORMAT_UINT;
  uint16_t photometric = PHOTOMETRIC_MINISBLACK;
  TIFFGetField(tiff.get(), TIFFTAG_IMAGEWIDTH, &width);
  TIFFGetField(tiff.get(), TIFFTAG_IMAGELENGTH, &height);
  TIFFGetFieldDefaulted(tiff.get(), TIFFTAG_BITSPERSAMPLE, &bits);
  TIFFGetFieldDefaulted(tiff.get(), TIFFTAG_SAMPLESPERPIXEL, &samples);
  TIFFGetFieldDefaulted(tiff.get(), TIFFTAG_PLANARCONFIG, &planar);
  TIFFGetFieldDefaulted(tiff.get(), TIFFTAG_SAMPLEFORMAT, &format);
  TIFFGetFieldDefaulted(tiff.get(), TIFFTAG_PHOTOMETRIC, &photometric);
  SKYREG_REQUIRE(width > 0 && height > 0,
                 path.string() << ": TIFF has no image (" << width << " x " << height << ")");
  // The declared size against the file before any pixel buffer exists, with the largest
  // expansion the compression can produce (docs/limits.md).
  uint16_t compression = COMPRESSION_NONE;
  TIFFGetFieldDefaulted(tiff.get(), TIFFTAG_COMPRESSION, &compression);
  double expansion = 4096;  // other codecs (JPEG, CCITT, ...): skyreg's ceiling
  const char* codec = "compressed; skyreg accepts at most 4096:1";
  if (compression == COMPRESSION_NONE) {
    expansion = 1;
    codec = "uncompressed";
  } else if (compression == COMPRESSION_ADOBE_DEFLATE || compression == COMPRESSION_DEFLATE) {
    expansion = 1032;
    codec = "deflate expands at most 1032:1";
  } else if (compression == COMPRESSION_PACKBITS) {
    expansion = 64;
    codec = "PackBits expands at most 64:1";
  } else if (compression == COMPRESSION_LZW) {
    expansion = 3641;
    codec = "LZW expands at most 4096 bytes per 9-bit code";
  }
  const double stored_bits = std::max<double>(1, bits) * std::max<double>(1, samples);
  CheckDeclaredSize(path, "TIFF", width, height,
                    double(width) * height * stored_bits / 8.0, expansion, codec);
  const bool simple = (bits == 8 || bits == 16 || bits == 32) && !TIFFIsTiled(tiff.get()) &&
                      (photometric == PHOTOMETRIC_MINISBLACK || photometric == PHOTOMETRIC_RGB ||
                       photometric == PHOTOMETRIC_MINISWHITE) &&
                      (samples == 1 || samples == 2 || samples >= 3);
  Image image(static_cast<int>(width), static_cast<int>(height));
  if (!simple) {
    // Tiled, palette, YCbCr, 1-bit ...: libtiff's RGBA path (8 bits per channel).
    std::vector<uint32_t> rgba(size_t(width) * height);
    if (!TIFFReadRGBAImageOriented(tiff.get(), width, height, rgba.data(), ORIENTATION_TOPLEFT,
                                   0)) {
      ThrowTiff(path, "cannot decode the TIFF image (truncated or unsupported layout?)");
    }
    for (size_t i = 0; i < rgba.size(); ++i) {
      image.pixels[i] = Luminance(TIFFGetR(rgba[i]), TIFFGetG(rgba[i]), TIFFGetB(rgba[i]));
    }
    return image;
  }
  const bool colour = samples >= 3;
  const float white = bits == 8 ? 255.0f : bits == 16 ? 65535.0f : 1.0f;
  std::vector<uint8_t> row(TIFFScanlineSize(tiff.get()));
  auto read_row = [&](uint32_t v, uint16_t plane) {
    if (TIFFReadScanline(tiff.get(), row.data(), v, plane) < 0) {
      ThrowTiff(path, "cannot read row " + std::to_string(v) + " (truncated or corrupt file?)");
    }
  };
  if (planar == PLANARCONFIG_CONTIG || samples == 1) {
    for (uint32_t v = 0; v < height; ++v) {
      read_row(v, 0);
      float* out = &image.pixels[size_t(v) * width];
      for (uint32_t u = 0; u < width; ++u) {
        size_t base = size_t(u) * samples;
        out[u] = colour ? Luminance(Sample(row, bits, format, base),
                                   Sample(row, bits, format, base + 1),
                                   Sample(row, bits, format, base + 2))
                        : Sample(row, bits, format, base);
      }
    }
  } else {
    for (uint16_t plane = 0; plane < (colour ? 3 : 1); ++plane) {
      const float w = colour ? kLuminanceWeights[plane] : 1.0f;
      for (uint32_t v = 0; v < height; ++v) {
        read_row(v, plane);
        float* out = &image.pixels[size_t(v) * width];
        for (uint32_t u = 0; u < width; ++u) out[u] += w * Sample(row, bits, format, u);
      }
    }
  }
  if (photometric == PHOTOMETRIC_MINISWHITE) {
    for (float& p : image.pixels) p = white - p;
  }
  return image;
}

}  // namespace skyreg::image_internal
