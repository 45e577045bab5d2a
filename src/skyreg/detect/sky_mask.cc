#include "skyreg/detect/sky_mask.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"

namespace skyreg {

SkyMask SkyMaskFromImage(const Image& mask, const std::string& name) {
  SKYREG_REQUIRE(!mask.empty() && mask.width > 0 && mask.height > 0, "sky mask " << name << ": empty image");
  float top = -std::numeric_limits<float>::infinity();
  for (float x : mask.pixels) {
    SKYREG_REQUIRE(std::isfinite(x), "sky mask " << name << ": holds a blank or non-finite pixel (expected white "
                                                          "for sky, black for masked)");
    top = std::max(top, x);
  }
  SKYREG_REQUIRE(top > 0, "sky mask " << name << ": no pixel above 0, so no sky (white = sky, black = masked)");
  SkyMask out;
  out.width = mask.width;
  out.height = mask.height;
  out.sky.resize(mask.pixels.size());
  const float half = 0.5f * top;
  for (size_t i = 0; i < mask.pixels.size(); ++i) {
    out.sky[i] = mask.pixels[i] >= half ? 1 : 0;
    out.masked_px += out.sky[i] == 0;
  }
  return out;
}

SkyMask ReadSkyMask(const std::filesystem::path& path) {
  return SkyMaskFromImage(ReadImage(path), path.string());
}

void ApplySkyMask(const SkyMask& mask, Image* image) {
  SKYREG_REQUIRE(image != nullptr && mask.width == image->width && mask.height == image->height,
                 "sky mask is " << mask.width << " x " << mask.height << " px but the image is "
                                << (image ? image->width : 0) << " x " << (image ? image->height : 0)
                                << " px: draw the mask at the frame's size");
  const float blank = std::numeric_limits<float>::quiet_NaN();
  for (size_t i = 0; i < mask.sky.size(); ++i) {
    if (!mask.sky[i]) image->pixels[i] = blank;
  }
}

}  // namespace skyreg
