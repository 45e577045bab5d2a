// skyreg/image/readers.h: the per-format readers behind ReadImage (internal header of image).
// Each one lives in its library's facade .cc file; each throws InputError naming the path.
#pragma once

#include <filesystem>

#include "skyreg/image/image.h"
#include "skyreg/image/image_io.h"

namespace skyreg::image_internal {

Image ReadFitsImage(const std::filesystem::path& path, int hdu);
Image ReadTiffImage(const std::filesystem::path& path);
Image ReadPngImage(const std::filesystem::path& path);
Image ReadJpegImage(const std::filesystem::path& path);
Image ReadRawImage(const std::filesystem::path& path, RawMode mode);

// Throws InputError naming the path, the format and both sizes unless width x height is
// within kMaxImagePixels and `decoded_bytes` (what the declared size decodes to) is at most
// `max_expansion` times the file's length (1 for uncompressed data; the codec's largest
// possible expansion otherwise; 0 = no file-length check). `codec` names the bound
// ("uncompressed", "deflate, at most 1032:1").
void CheckDeclaredSize(const std::filesystem::path& path, const char* format, long long width,
                       long long height, double decoded_bytes, double max_expansion,
                       const char* codec);
// The file's length in bytes.
unsigned long long FileBytes(const std::filesystem::path& path);

}  // namespace skyreg::image_internal
