// skyreg/image/readers.h: the per-format readers behind ReadImage (internal to the module).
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

// Rec. 709 luminance weights used for every colour input.
inline constexpr float kLumaR = 0.2126f;
inline constexpr float kLumaG = 0.7152f;
inline constexpr float kLumaB = 0.0722f;

}  // namespace skyreg::image_internal
