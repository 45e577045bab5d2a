// skyreg/detect/column_pattern.h: a sensor's column pattern (fixed-pattern offsets per column),
// measured and removed before detection.
//
// Machine-vision and CMOS sensors add a constant offset to every pixel of a column (the column
// amplifier's own bias; issue 21 section 2's star trackers). The sky mesh (background.h) is
// 64 px wide and cannot follow it; the matched filter then sums a column's offset over the
// rows of its kernel, and the offsets come out as vertical streaks: on the star-tracker
// scenario at 3 sigma, 460 of 500 detections were such streaks (ellipticity 0.5, along v).
//
// The offset of column u is the clipped mean of image - background over its rows (at most
// ~512 of them, evenly spaced; pixels
// within clip_sigma x the local rms; stars, hot pixels and the saturated left out), less the
// median of all columns' offsets. It is significant when the offsets' variance exceeds what
// the noise alone gives a mean of that many pixels (chi^2 per column > kMinChi2PerColumn) and
// their rms is at least kMinRmsOfNoise of the pixel noise (below, it would not move a
// detection); only then is the image corrected (a copy: the pattern subtracted, saturated
// pixels kept as they are, so the saturation level still finds them).
#pragma once

#include <vector>

#include "skyreg/detect/background.h"
#include "skyreg/image/image.h"

namespace skyreg::detect_internal {

inline constexpr double kMinChi2PerColumn = 3.0;
inline constexpr double kMinRmsOfNoise = 0.1;

struct ColumnPattern {
  std::vector<float> offset_adu;  // per column u (empty when the image has under 16 rows)
  double rms_adu = 0;             // rms of the offsets
  double chi2_per_column = 0;     // sum (offset / sigma of its mean)^2 / columns
  bool significant = false;       // both tests above passed
};

// Measures the pattern of `image` against `bkg` (its background map); `saturation_adu` > 0
// leaves pixels at or above it out. NaN and infinite pixels are left out.
ColumnPattern MeasureColumnPattern(const Image& image,
                                   const BackgroundMap& bkg,
                                   double saturation_adu,
                                   double clip_sigma = 3.0);

// image - offset per column, pixels at or above saturation_adu (> 0) and non-finite unchanged.
Image SubtractColumnPattern(const Image& image, const ColumnPattern& pattern, double saturation_adu);

}  // namespace skyreg::detect_internal
