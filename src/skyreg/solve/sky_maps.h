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
// How (the one mapping is calibrate/sky_direction.h): per pixel, exactly, the lens
//   (CamFromImg), the attitude and AZ / EL. RA / DEC of a horizontal solution are NOT one ERFA
//   call per pixel (about 3 us: the inverse of ERFA's refraction takes several), but
//    - the refraction undone through a table of ERFA's own refraction in elevation (cubic
//      interpolation; refraction depends on the elevation alone),
//    - then the frame's rigid ICRS <- ENU rotation (Earth rotation, polar motion,
//      precession-nutation: ObservedFrame::EnuFromIcrsRotation),
//    - plus the rest (aberration, light deflection: a smooth field of <= 22") interpolated
//      bilinearly from its exact value (ObservedToIcrs minus the two steps above) at the
//      nodes of a grid of cells sized for ~1e-5 px (8 to 64 px).
//   Each cell's centre pixel is compared with ObservedToIcrs; a cell that misses by more than
//   5e-5 px (at the central pixel scale), or lacks a node, is computed by ERFA per pixel, as
//   are pixels beyond the table (10 deg and more below the horizon). sky_maps_test measures
//   the maps against ObservedToIcrs at random pixels (all-sky, meteor and narrow cameras, the
//   zenith, the celestial pole, the horizon). A sky-frame solve has no ERFA per pixel: exact.
// Cost: a few atan2 and CamFromImg per pixel, on `threads` threads (docs/solve.md).
#pragma once

#include <filesystem>
#include <vector>

#include "skyreg/calibrate/sky_direction.h"
#include "skyreg/image/pixel_buffer.h"
#include "skyreg/solve/solve.h"

namespace skyreg {

// The solution's sky direction of a pixel (calibrate/sky_direction.h) for a solved result: a
// horizontal solution's cam_from_enu and ObservedFrame (the hints' site, time, weather, Earth
// orientation), or a sky-frame one's cam_from_icrs and plane correction. Throws InputError
// when the result is not solved.
SkyDirection SkyDirectionOf(const SolveResult& result);

struct SkyMapsOptions {
  int threads = 0;  // 0 = one per hardware thread (util/threads.h ClampThreads)
  void Check() const;
};

// A plane of width * height values (image/pixel_buffer.h: huge pages, default-initialised).
using SkyMapPlane = std::vector<double, PixelAllocator<double>>;

struct SkyMaps {
  int width = 0;
  int height = 0;
  bool has_horizontal = false;   // az_deg / el_deg filled
  SkyMapPlane az_deg;            // width * height, or empty without a horizontal solution
  SkyMapPlane el_deg;
  SkyMapPlane ra_deg;            // width * height
  SkyMapPlane dec_deg;
  long long n_defined = 0;       // pixels with a direction
  long long n_above_horizon = 0; // of those, EL >= 0 (horizontal solutions)
  long long n_by_erfa = 0;       // of those, RA / DEC by ERFA per pixel (not interpolated)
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
