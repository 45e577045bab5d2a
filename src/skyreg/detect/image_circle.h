// skyreg/detect/image_circle.h: the image circle of a circular fisheye, found from the pixels
// (issue 20 section 1: the usable part of the frame).
//
// A circular fisheye (an all-sky camera, a Sony a7s behind a 8 mm circular lens) images the sky
// into a disc; outside it the sensor sees only its bias and dark current. The disc's edge is
// found as a circle so the camera model can carry it (Intrinsics::image_circle_px): detections
// outside are not used, the WCS, maps and checks cover only the disc.
//
// Method (written here: no library finds a circle in an image this way; OpenCV's HoughCircles
// would be a dependency for one call and finds edges of stars and trees as readily):
//  1. Block medians: the frame cut into square blocks (side about min(width, height) / 200,
//     at least 4 px), each block's median over a lattice of 16 of its pixels (stars and hot
//     pixels do not move it; a few ms on any frame). Before it, the same levels (step 2) on a
//     coarse grid (32 blocks across, well under a ms): a frame with under half the contrast or
//     half the dark fraction step 2 needs is refused there, so a frame without a circle (most
//     frames) pays only that.
//  2. Levels: `dark` = the 5th percentile of the blocks, `sky` = the median of the blocks within
//     a quarter of the frame's smaller side of the centre. No circle unless the contrast
//     sky - dark exceeds `min_contrast_sigma` times the blocks' noise in the dark (1.4826 MAD of
//     the darkest fifth) and at least `min_dark_fraction` of the blocks are dark.
//  3. Rays: from the centroid of the lit blocks (above (dark + sky) / 2), 720 rays; rays lit
//     at the frame's edge (the circle is cut there) give nothing. Each ray walks OUT from the
//     centre to the first place the blocks stay within 5 % of the way from the dark level to
//     the sky's for a block (a real lens's sky fades toward the rim, to a third of the centre's
//     level on the Svalbard frame's last 5 %, and still holds stars: the rim is where it is
//     nearly dark; whatever glows beyond it is not sky); that coarse edge is refined at full
//     resolution: the radial profile along the ray (mean over a 5 px wide strip, 0.5 px steps)
//     falls below 5 % of the way from the dark level to the sky level just inside the edge.
//  4. Fit: the circle through the edge points by linear least squares (Kasa: x^2 + y^2 + D x +
//     E y + F = 0, Eigen), points off by more than max(3 x 1.4826 MAD, 1 px) dropped and the
//     circle refitted until none is dropped (trees and buildings in front of the rim are such
//     points).
//  5. Checks (else no circle): at least `min_points` edge points kept, spread over at least
//     `min_coverage_deg` of angle about the centre; their RMS below max(1.5 px, 0.75 % of the
//     radius) (a vignetted real rim is soft: 0.5 %);
//     at least half of them falling steeply (from 60 % to 10 % of the sky's level within the
//     5-block window: a lens's vignetting falls over a good part of the frame instead); at
//     least 90 % of the blocks wholly outside the circle (and in the frame) dark and at least
//     half of those wholly inside lit.
// Result: the circle's centre and radius (where the level is 5 % of the way up) in skyreg pixels (docs/conventions.md), the fit's
// RMS, points and levels.
#pragma once

#include <optional>
#include <string>

#include "skyreg/image/image.h"

namespace skyreg {

struct ImageCircleOptions {
  double min_contrast_sigma = 10.0;  // sky - dark, in the dark blocks' noise
  double min_dark_fraction = 0.05;   // of all blocks
  int min_points = 60;               // edge points kept by the fit
  double min_coverage_deg = 120.0;   // their spread of angle about the centre
  void Check() const;
};

struct ImageCircle {
  double cx_px = 0;      // centre, skyreg pixels (0-based pixel centres)
  double cy_px = 0;
  double radius_px = 0;  // where the level is 5 % of the way from the dark to the sky
  double rms_px = 0;     // of the kept edge points about the circle
  int n_points = 0;      // edge points kept
  int n_rays = 0;        // rays that reached a dark frame edge
  double coverage_deg = 0;  // angle spanned by the kept points (360 = the whole rim)
  double dark_adu = 0;   // outside level
  double sky_adu = 0;    // inside level (central blocks)
  // The largest disc about (u, v) inside this circle (0 when (u, v) is outside it).
  double RadiusAbout(double u, double v) const;
};

// The circle, or nullopt when the frame is not a circular fisheye's (see the header comment).
// `why_not`, when given, is set to the reason no circle was found.
std::optional<ImageCircle> FindImageCircle(const Image& image,
                                           const ImageCircleOptions& options = {},
                                           std::string* why_not = nullptr);

}  // namespace skyreg
