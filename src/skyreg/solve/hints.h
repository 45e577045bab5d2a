// skyreg/solve/hints.h: what the user knows about an image before it is solved.
//
// The paper's input (PAPER.md step 1): site, time, the mount's reported pointing and the
// NOMINAL focal length and pixel size. Each hint may come from the caller (command-line flags,
// a batch manifest line, Python's hints=; HintsFromText / HintsFromJson below) or from the FITS
// header that capture software wrote (HintsFromFitsHeader); the caller wins (MergeHints,
// HintsForImageFile). Every hint records where it
// came from, so the JSON result can say so.
//
// FITS keywords read (docs/solve.md): DATE-OBS (ISO 8601, a date with TIME-OBS / UT / UTC, or
// the pre-1999 'dd/mm/yy' = 19yy), else MJD-OBS, else DATE (with a warning), on the time scale
// TIMESYS names (UTC when absent, also TAI, TT, GPS, UT1/UT; another value is a warning and the
// time is not used; a UTC value without a zone is taken as UTC), SITELAT / SITELONG (degrees,
// east-positive; also accepts "DD MM SS" text) and
// SITEELEV (m), OBJCTAZ / OBJCTALT (degrees) with OBJCTROL (roll, degrees, docs/conventions.md;
// 0 when absent), OBJCTRA / OBJCTDEC ("HH MM SS.s" / "+DD MM SS", or degrees), FOCALLEN (mm),
// XPIXSZ (um, the binned pixel), and the weather for refraction as N.I.N.A. writes it:
// PRESSURE (hPa), AMBTEMP (deg C), HUMIDITY (%). Without any weather the solve assumes the
// standard atmosphere and fits the refraction scale (solve.h RefractionEstimate).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/image/image_io.h"
#include "skyreg/rig/rig.h"
#include "skyreg/sky/observed.h"
#include "skyreg/sky/time.h"

namespace skyreg {

struct SolveHints {
  std::optional<Site> site;
  std::optional<UtcTime> time;
  // The weather for refraction. When nobody gave one (weather_source empty) and the site and
  // time are known, the solve assumes the standard atmosphere for the site's height and fits
  // the refraction scale where the field measures it (solve.h WithAssumedWeather); a weather
  // given with pressure 0 turns refraction off.
  Weather weather;
  EarthOrientation earth_orientation;     // dUT1, polar motion (default 0)
  std::optional<MountPointing> mount;     // reported (az, el, roll) of the camera
  std::optional<EquatorialPointing> equatorial;  // reported (ra, dec, roll)
  std::optional<double> focal_mm;         // nominal focal length
  std::optional<double> pixel_um;         // pixel pitch
  // The lens's projection (camera/intrinsics.h): a fisheye's nominal camera is that projection
  // at the nominal focal length; none given = perspective.
  std::optional<Projection> projection;
  // Where each hint came from ("--site", "FITS SITELAT/SITELONG", ...), for the report.
  std::string site_source, time_source, pointing_source, focal_source, pixel_source,
      projection_source, weather_source;
  // What the user should know about the hints (e.g. a FITS TIMESYS skyreg cannot convert, so
  // the header's time was not used); SolveImage adds them to the result's warnings.
  std::vector<std::string> warnings;
};

// Throws InputError unless every hint present holds a valid value: site longitude in
// [-180, 360] deg, latitude [-90, 90], height [-12000, 100000] m; azimuth and roll within
// +-360 deg, elevation and declination [-90, 90], right ascension [0, 360]; focal length and
// pixel pitch finite and > 0; weather and Earth orientation as their Check() says. The message
// starts with `where` (a file name, may be empty) and names the hint's source ("--site",
// "FITS FOCALLEN"). HintsFromFitsHeader (per hint) and HintsFromRig call it; so should any other
// source.
void CheckHintValues(const SolveHints& hints, const std::string& where = "");

// Hints found in a FITS header (absent keywords leave the field empty; solve/hints_fits.cc).
// Never throws for a card's value: a malformed or invalid one (FOCALLEN 0, OBJCTALT 95,
// SITELAT 'abc', DATE-OBS '12/31/99') is a warning in `warnings` naming the file, the card and
// its value (bounded), and drops that hint only.
SolveHints HintsFromFitsHeader(const FitsHeader& header, const std::string& file_name);

// Hints for camera `camera` in exposure `exposure` of a rig: the rig's site, time, weather and
// dUT1, the camera's nominal pointing (mount pointing + mounting offset, or its own pointing),
// nominal focal length and pixel pitch.
SolveHints HintsFromRig(const Rig& rig, const RigCamera& camera, const RigExposure& exposure);

// `primary` wins field by field; `fallback` fills the gaps (the weather comes from `primary`
// when it gave one, else from the fallback; Earth orientation from `primary` unless it has
// pressure 0 and the fallback has some weather).
SolveHints MergeHints(const SolveHints& primary, const SolveHints& fallback);

// ---- The caller's hints (one reader for the CLI, batch manifests and Python) ----
// Keys (all optional; units in the names, angles in degrees, as the `skyreg solve` flags of the
// same names, --site for "site", --pointing-azel for "pointing_azel", ...):
//   site [lon_deg, lat_deg, height_m] (east-positive longitude, WGS84), time "ISO 8601 UTC",
//   pointing_azel [az, el, roll] or pointing_radec [ra, dec, roll], focal_mm, pixel_um,
//   pressure_hpa (0 = refraction off), temperature_c, humidity (0..1), wavelength_um, dut1_s.
// Precedence, field by field (MergeHints): the caller's hints (CLI flags, a manifest line's
// "hints", Python's hints=) over the FITS header's (HintsFromFitsHeader) over the library
// defaults; batch seeds then replace the pointing and the focal length (batch/batch.h).
// Failure: an unknown key, a wrong type or an out-of-range value throws InputError naming the
// key (and `what`, or the flag).

// From JSON (manifest lines, Python dicts); null = no hints. Every hint given records `what`
// as its source.
SolveHints HintsFromJson(const nlohmann::json& hints, const std::string& what);
// From CLI text: {key or flag, text} pairs ({"site", "116.4,39.9,50"}, {"--focal-mm", "400"});
// numbers are parsed strictly (util/strings.h). Every hint records its flag as its source.
SolveHints HintsFromText(const std::vector<std::pair<std::string, std::string>>& key_values);
// The hints of one image file: `caller` over the FITS header's (HDU `hdu`, 0 = the first
// image HDU) when the file is FITS; other formats carry no hints.
SolveHints HintsForImageFile(const SolveHints& caller, const std::filesystem::path& image_path, int hdu = 0);

// Parses "HH MM SS.s", "HH:MM:SS.s" (hours) or a plain number (degrees) into radians.
double ParseRightAscension(const std::string& text, const std::string& what);
// Parses "+DD MM SS.s", "+DD:MM:SS.s" or a plain number (degrees) into radians.
double ParseSexagesimalDegrees(const std::string& text, const std::string& what);

}  // namespace skyreg
