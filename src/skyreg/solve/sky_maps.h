// skyreg/solve/sky_maps.h: per-pixel sky maps of a solved camera (issue 20 section 3), the
// standard product of all-sky and meteor networks: for every pixel, the direction its centre
// sees, as observed azimuth / elevation and as astrometric ICRS RA / Dec.
//
// Frames and units (docs/conventions.md):
//  - AZ, EL: OBSERVED horizontal coordinates, degrees: azimuth from north through east in
//    [0, 360), elevation with refraction (where the star appears, as the camera sees it). Only
//    for a solution in the horizontal world (site and time known: SolveResult::has_horizontal).
//  - RA, DEC: astrometric ICRS at the observation epoch, degrees (RA in [0, 360)), what the WCS
//    gives (ObservedFrame::ObservedToIcrs: ERFA eraAtoiq then eraAticq, refraction removed).
//  - Pixel (u, v) of plane index [v * width + u] is the pixel CENTRE (u, v) in skyreg's 0-based
//    pixels, which is FITS pixel (u + 1, v + 1) of the plane.
//  - NaN where the pixel is outside the usable frame (a circular fisheye's image circle) or its
//    ray cannot be computed (beyond the lens model's valid region). Pixels below the horizon
//    keep their values (EL < 0: ground or sky behind the horizon; mask them with EL).
// Cost: one CamFromImg and one ERFA observed-to-ICRS transform per pixel, on `threads` threads.
#pragma once

#include <filesystem>
#include <vector>

#include "skyreg/solve/solve.h"

namespace skyreg {

struct SkyMapsOptions {
  int threads = 0;  // 0 = std::thread::hardware_concurrency()
  void Check() const;
};

struct SkyMaps {
  int width = 0;
  int height = 0;
  bool has_horizontal = false;   // az_deg / el_deg filled
  std::vector<double> az_deg;    // width * height, or empty without a horizontal solution
  std::vector<double> el_deg;
  std::vector<double> ra_deg;    // width * height
  std::vector<double> dec_deg;
  long long n_defined = 0;       // pixels with a direction
  long long n_above_horizon = 0; // of those, EL >= 0 (horizontal solutions)
};

// The maps of a solved result. Throws InputError when the result is not solved.
SkyMaps ComputeSkyMaps(const SolveResult& result, const SkyMapsOptions& options = {});

// Writes the maps as a FITS file: an empty primary HDU with the solve's context (DATE-OBS,
// SITELONG/SITELAT/SITEELEV, the camera's projection) and the image extensions AZ, EL, RA,
// DEC (AZ and EL only with a horizontal solution), BUNIT = 'deg'. BITPIX -64 when a pixel is
// smaller than 10 arcsec (float32's 2e-5 deg step at 360 deg would be 1 % of a pixel there),
// else -32. Replaces `path` atomically; throws InputError when it cannot be written.
void WriteSkyMaps(const std::filesystem::path& path, const SolveResult& result, const SkyMaps& maps);

}  // namespace skyreg
