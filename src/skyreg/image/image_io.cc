// Format detection by content and the ReadImage dispatcher.
#include "skyreg/image/image_io.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cstring>
#include <fstream>

#include "skyreg/image/readers.h"

namespace skyreg {
namespace {

std::string LowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) {
    return static_cast<char>(std::tolower(c));
  });
  return ext;
}

// The format a file name claims, from its extension (kUnknown for other extensions).
ImageFormat FormatFromExtension(const std::string& ext) {
  static const char* const kFits[] = {".fits", ".fit", ".fts", ".fz"};
  static const char* const kTiff[] = {".tif", ".tiff"};
  static const char* const kRaw[] = {".cr2", ".cr3", ".crw", ".nef", ".nrw", ".arw", ".srf",
                                     ".sr2", ".dng", ".orf", ".rw2", ".raf", ".pef", ".srw",
                                     ".erf", ".kdc", ".dcr", ".mrw", ".3fr", ".iiq", ".x3f"};
  for (const char* e : kFits) if (ext == e) return ImageFormat::kFits;
  for (const char* e : kTiff) if (ext == e) return ImageFormat::kTiff;
  for (const char* e : kRaw) if (ext == e) return ImageFormat::kRaw;
  if (ext == ".png") return ImageFormat::kPng;
  if (ext == ".jpg" || ext == ".jpeg" || ext == ".jpe") return ImageFormat::kJpeg;
  return ImageFormat::kUnknown;
}

// True when the first 512 bytes are printable ASCII/UTF-8 text (no NUL, few control bytes).
bool LooksLikeText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  char buffer[512];
  in.read(buffer, sizeof buffer);
  const std::streamsize n = in.gcount();
  if (n <= 0) return false;
  for (std::streamsize i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(buffer[i]);
    if (c == 0) return false;
    if (c < 0x20 && c != '\n' && c != '\r' && c != '\t' && c != '\f') return false;
  }
  return true;
}

}  // namespace

namespace image_internal {

unsigned long long FileBytes(const std::filesystem::path& path) {
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(path, ec);
  SKYREG_REQUIRE(!ec, path.string() << ": cannot read the file's size: " << ec.message());
  return bytes;
}

void CheckDeclaredSize(const std::filesystem::path& path, const char* format, long long width,
                       long long height, double decoded_bytes, double max_expansion,
                       const char* codec) {
  SKYREG_REQUIRE(width > 0 && height > 0,
                 path.string() << ": " << format << " declares an empty image (" << width
                               << " x " << height << " pixels)");
  const double pixels = static_cast<double>(width) * static_cast<double>(height);
  SKYREG_REQUIRE(pixels <= static_cast<double>(kMaxImagePixels),
                 path.string() << ": " << format << " declares " << width << " x " << height
                               << " = " << static_cast<long long>(pixels)
                               << " pixels, more than skyreg's limit of " << kMaxImagePixels
                               << " pixels per image (docs/limits.md)");
  if (max_expansion <= 0) return;
  const double file_bytes = static_cast<double>(FileBytes(path));
  SKYREG_REQUIRE(decoded_bytes <= file_bytes * max_expansion,
                 path.string() << ": " << format << " declares " << width << " x " << height
                               << " pixels (" << static_cast<long long>(decoded_bytes)
                               << " bytes of data) but the file is only "
                               << static_cast<long long>(file_bytes) << " bytes (" << codec
                               << "): truncated, or the declared size is false");
}

}  // namespace image_internal

const char* ImageFormatName(ImageFormat format) {
  switch (format) {
    case ImageFormat::kFits: return "FITS";
    case ImageFormat::kTiff: return "TIFF";
    case ImageFormat::kPng: return "PNG";
    case ImageFormat::kJpeg: return "JPEG";
    case ImageFormat::kRaw: return "raw";
    case ImageFormat::kUnknown: break;
  }
  return "unknown";
}

void CheckReadableFile(const std::filesystem::path& path) {
  std::error_code ec;
  const std::filesystem::file_status status = std::filesystem::status(path, ec);
  SKYREG_REQUIRE(std::filesystem::exists(status), path.string() << ": no such file");
  SKYREG_REQUIRE(!std::filesystem::is_directory(status),
                 path.string() << ": is a directory, expected an image file");
  SKYREG_REQUIRE(std::filesystem::is_regular_file(status),
                 path.string() << ": is not a regular file (device, pipe or socket)");
  SKYREG_REQUIRE(image_internal::FileBytes(path) > 0, path.string() << ": file is empty");
}

ImageFormat DetectImageFormat(const std::filesystem::path& path) {
  CheckReadableFile(path);
  std::ifstream in(path, std::ios::binary);
  SKYREG_REQUIRE(in.good(), path.string() << ": cannot open file");
  std::array<unsigned char, 16> b{};
  in.read(reinterpret_cast<char*>(b.data()), b.size());
  const std::streamsize n = in.gcount();
  SKYREG_REQUIRE(n > 0, path.string() << ": file is empty");
  auto starts = [&](const char* magic, size_t len) {
    return static_cast<size_t>(n) >= len && std::memcmp(b.data(), magic, len) == 0;
  };
  if (starts("SIMPLE  =", 9)) return ImageFormat::kFits;
  if (starts("\x89PNG\r\n\x1a\n", 8)) return ImageFormat::kPng;
  if (starts("\xff\xd8\xff", 3)) return ImageFormat::kJpeg;
  if (starts("II*\0", 4) || starts("MM\0*", 4) || starts("II+\0", 4) || starts("MM\0+", 4)) {
    // TIFF container; Canon CR2 and the TIFF-based raws (NEF, DNG, ARW, PEF) also start so.
    if (n >= 10 && b[8] == 'C' && b[9] == 'R') return ImageFormat::kRaw;  // CR2
    return ImageFormat::kTiff;
  }
  if (starts("FUJIFILM", 8) || starts("IIRO", 4) || starts("IIRS", 4) || starts("IIU\0", 4) ||
      starts("MMOR", 4)) {
    return ImageFormat::kRaw;  // RAF, ORF, RW2 variants
  }
  if (n >= 12 && std::memcmp(b.data() + 4, "ftypcrx", 7) == 0) return ImageFormat::kRaw;  // CR3
  return ImageFormat::kUnknown;
}

ImageFormat ProbeImage(const std::filesystem::path& path, const ReadImageOptions& options) {
  CheckReadableFile(path);
  ImageFormat content = DetectImageFormat(path);
  const ImageFormat named = FormatFromExtension(LowerExtension(path));
  // TIFF-based raw files (NEF, DNG, ARW, ...) carry the TIFF signature: the name decides.
  if (content == ImageFormat::kTiff && named == ImageFormat::kRaw) content = ImageFormat::kRaw;
  if (content == ImageFormat::kUnknown) {
    SKYREG_REQUIRE(named == ImageFormat::kRaw || named == ImageFormat::kUnknown,
                   path.string() << ": not a " << ImageFormatName(named)
                                 << " file (its first bytes match no known image format)");
    // Text (a JSON, CSV or header file given by mistake) is not an image: say so rather than
    // letting LibRaw guess.
    SKYREG_REQUIRE(!LooksLikeText(path),
                   path.string() << ": not an image file (it holds text; expected FITS, TIFF, "
                                    "PNG, JPEG or camera raw)");
    content = ImageFormat::kRaw;  // LibRaw recognises many more signatures than we list
  }
  if (!options.ignore_extension && named != ImageFormat::kUnknown) {
    SKYREG_REQUIRE(named == content,
                   path.string() << ": the name says " << ImageFormatName(named)
                                 << " but the content is " << ImageFormatName(content));
  }
  return content;
}

Image ReadImage(const std::filesystem::path& path, const ReadImageOptions& options) {
  const ImageFormat content = ProbeImage(path, options);
  switch (content) {
    case ImageFormat::kFits: return image_internal::ReadFitsImage(path, options.hdu);
    case ImageFormat::kTiff: return image_internal::ReadTiffImage(path);
    case ImageFormat::kPng: return image_internal::ReadPngImage(path);
    case ImageFormat::kJpeg: return image_internal::ReadJpegImage(path);
    case ImageFormat::kRaw: return image_internal::ReadRawImage(path, options.raw_mode);
    case ImageFormat::kUnknown: break;
  }
  SKYREG_CHECK(false, "unreachable format");
}

}  // namespace skyreg
