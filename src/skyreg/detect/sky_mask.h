// skyreg/detect/sky_mask.h: the part of a frame that is sky (issue 20 section 1: what lies
// behind trees and buildings, or below a fixed camera's horizon, masked from the detections,
// not fitted).
//
// A sky mask is an image of the frame's size, as all-sky software draws them (indi-allsky's
// detection mask, a painted PNG): white where the frame sees sky, black where it does not.
// A pixel is sky when its value is at least half the mask's largest value (so an 8-bit PNG of
// 0 and 255, a 16-bit FITS of 0 and 1, or a JPEG's ringing around a painted edge all read as
// meant). Colour masks are read as luminance (image/image_io.h).
//
// Applied to a frame, the masked pixels become blank (NaN): detection never reads a blank pixel
// as signal or as background (detect.h), so nothing in the masked part is detected, its
// brightness (house lights, a lit tree) does not enter the background mesh, and a star whose
// measurement window reaches into the mask is flagged kDetectMasked and dropped. The solve then
// fits only the stars of the sky. The identification's catalogue side is not masked: catalogue
// stars predicted behind the mask count as tested and unmatched, which only lowers the evidence
// (identify/chance.h: never a false match).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "skyreg/image/image.h"

namespace skyreg {

struct SkyMask {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> sky;  // row-major, 1 = sky, 0 = masked
  long long masked_px = 0;   // pixels with sky == 0
  double MaskedFraction() const {
    return sky.empty() ? 0.0 : static_cast<double>(masked_px) / static_cast<double>(sky.size());
  }
};

// The mask of an image read as above; `name` labels the errors. InputError when the image is
// empty, holds a non-finite value, or masks every pixel (no sky: nothing could be solved).
SkyMask SkyMaskFromImage(const Image& mask, const std::string& name);

// The mask of an image file (any format ReadImage reads).
SkyMask ReadSkyMask(const std::filesystem::path& path);

// Blanks the masked pixels of `image` (NaN). InputError naming both sizes when the mask is not
// the image's size.
void ApplySkyMask(const SkyMask& mask, Image* image);

}  // namespace skyreg
