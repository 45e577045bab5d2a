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

}  // namespace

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

ImageFormat DetectImageFormat(const std::filesystem::path& path) {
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

Image ReadImage(const std::filesystem::path& path, const ReadImageOptions& options) {
  SKYREG_REQUIRE(std::filesystem::exists(path), path.string() << ": no such file");
  SKYREG_REQUIRE(!std::filesystem::is_directory(path), path.string() << ": is a directory");
  SKYREG_REQUIRE(std::filesystem::file_size(path) > 0, path.string() << ": file is empty");
  ImageFormat content = DetectImageFormat(path);
  const ImageFormat named = FormatFromExtension(LowerExtension(path));
  // TIFF-based raw files (NEF, DNG, ARW, ...) carry the TIFF signature: the name decides.
  if (content == ImageFormat::kTiff && named == ImageFormat::kRaw) content = ImageFormat::kRaw;
  if (content == ImageFormat::kUnknown) {
    SKYREG_REQUIRE(named == ImageFormat::kRaw || named == ImageFormat::kUnknown,
                   path.string() << ": not a " << ImageFormatName(named)
                                 << " file (its first bytes match no known image format)");
    content = ImageFormat::kRaw;  // LibRaw recognises many more signatures than we list
  }
  if (!options.ignore_extension && named != ImageFormat::kUnknown) {
    SKYREG_REQUIRE(named == content,
                   path.string() << ": the name says " << ImageFormatName(named)
                                 << " but the content is " << ImageFormatName(content));
  }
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
