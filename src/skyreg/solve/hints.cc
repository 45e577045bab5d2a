#include "skyreg/solve/hints.h"

#include <cmath>
#include <vector>

#include "skyreg/util/error.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

// Splits "DD MM SS.s" / "DD:MM:SS.s" into up to three numbers; a single field is returned alone.
std::vector<double> SplitSexagesimal(const std::string& text, const std::string& what) {
  std::string normalised = text;
  for (char& c : normalised) {
    if (c == ':' || c == 'h' || c == 'm' || c == 's' || c == 'd' || c == '\'' || c == '"') {
      c = ' ';
    }
  }
  std::vector<double> parts;
  std::string_view rest = Trim(normalised);
  bool negative = false;
  if (!rest.empty() && (rest.front() == '-' || rest.front() == '+')) {
    negative = rest.front() == '-';
    rest.remove_prefix(1);
  }
  while (!rest.empty()) {
    size_t end = rest.find(' ');
    std::string_view field = rest.substr(0, end);
    parts.push_back(ParseDouble(field, what));
    if (end == std::string_view::npos) break;
    rest = Trim(rest.substr(end));
  }
  SKYREG_REQUIRE(!parts.empty() && parts.size() <= 3,
                 what << ": expected 'DD MM SS.s' or a number, got '" << text << "'");
  for (size_t i = 1; i < parts.size(); ++i) {
    SKYREG_REQUIRE(parts[i] >= 0 && parts[i] < 60,
                   what << ": minutes and seconds must be in [0, 60), got '" << text << "'");
  }
  double value = 0;
  double unit = 1;
  for (double p : parts) {
    value += p / unit;
    unit *= 60;
  }
  // {signed value, number of fields}: one field means the text was a plain number.
  return {negative ? -value : value, static_cast<double>(parts.size())};
}

}  // namespace

double ParseRightAscension(const std::string& text, const std::string& what) {
  std::vector<double> v = SplitSexagesimal(text, what);
  const bool sexagesimal = v[1] > 1;
  const double deg = sexagesimal ? v[0] * 15.0 : v[0];
  SKYREG_REQUIRE(deg >= 0 && deg < 360.0 + 1e-9,
                 what << ": right ascension out of range: '" << text << "'");
  return deg * kDegToRad;
}

double ParseSexagesimalDegrees(const std::string& text, const std::string& what) {
  return SplitSexagesimal(text, what)[0] * kDegToRad;
}

void CheckHintValues(const SolveHints& h, const std::string& where) {
  const std::string prefix = where.empty() ? std::string() : where + ": ";
  auto deg = [](double rad) { return rad * kRadToDeg; };
  if (h.site) {
    const Site& s = *h.site;
    SKYREG_REQUIRE(std::isfinite(s.lon_rad) && deg(s.lon_rad) >= -180 && deg(s.lon_rad) <= 360,
                   prefix << h.site_source << ": site longitude must be within [-180, 360] deg, got "
                          << deg(s.lon_rad));
    SKYREG_REQUIRE(std::isfinite(s.lat_rad) && std::abs(deg(s.lat_rad)) <= 90,
                   prefix << h.site_source << ": site latitude must be within [-90, 90] deg, got "
                          << deg(s.lat_rad));
    SKYREG_REQUIRE(std::isfinite(s.height_m) && s.height_m >= -12000 && s.height_m <= 100000,
                   prefix << h.site_source
                          << ": site height must be within [-12000, 100000] m, got " << s.height_m);
  }
  if (h.mount) {
    const MountPointing& m = *h.mount;
    SKYREG_REQUIRE(std::isfinite(m.az_rad) && std::abs(deg(m.az_rad)) <= 360,
                   prefix << h.pointing_source << ": azimuth must be within [-360, 360] deg, got "
                          << deg(m.az_rad));
    SKYREG_REQUIRE(std::isfinite(m.el_rad) && std::abs(deg(m.el_rad)) <= 90,
                   prefix << h.pointing_source << ": elevation must be within [-90, 90] deg, got "
                          << deg(m.el_rad));
    SKYREG_REQUIRE(std::isfinite(m.roll_rad) && std::abs(deg(m.roll_rad)) <= 360,
                   prefix << h.pointing_source << ": roll must be within [-360, 360] deg, got "
                          << deg(m.roll_rad));
  }
  if (h.equatorial) {
    const EquatorialPointing& e = *h.equatorial;
    SKYREG_REQUIRE(std::isfinite(e.ra_rad) && deg(e.ra_rad) >= 0 && deg(e.ra_rad) <= 360,
                   prefix << h.pointing_source
                          << ": right ascension must be within [0, 360] deg, got "
                          << deg(e.ra_rad));
    SKYREG_REQUIRE(std::isfinite(e.dec_rad) && std::abs(deg(e.dec_rad)) <= 90,
                   prefix << h.pointing_source << ": declination must be within [-90, 90] deg, got "
                          << deg(e.dec_rad));
    SKYREG_REQUIRE(std::isfinite(e.roll_rad) && std::abs(deg(e.roll_rad)) <= 360,
                   prefix << h.pointing_source << ": roll must be within [-360, 360] deg, got "
                          << deg(e.roll_rad));
  }
  if (h.focal_mm) {
    SKYREG_REQUIRE(std::isfinite(*h.focal_mm) && *h.focal_mm > 0 && *h.focal_mm <= 1e6,
                   prefix << h.focal_source << ": focal length must be > 0 mm, got "
                          << *h.focal_mm);
  }
  if (h.pixel_um) {
    SKYREG_REQUIRE(std::isfinite(*h.pixel_um) && *h.pixel_um > 0 && *h.pixel_um <= 1e4,
                   prefix << h.pixel_source << ": pixel pitch must be > 0 um, got "
                          << *h.pixel_um);
  }
  try {
    h.weather.Check();
    h.earth_orientation.Check();
  } catch (const InputError& e) {
    throw InputError(prefix + e.what());
  }
}

SolveHints MergeHints(const SolveHints& primary, const SolveHints& fallback) {
  SolveHints out = primary;
  if (!out.site) {
    out.site = fallback.site;
    out.site_source = fallback.site_source;
  }
  if (!out.time) {
    out.time = fallback.time;
    out.time_source = fallback.time_source;
  }
  if (!out.mount && !out.equatorial) {
    out.mount = fallback.mount;
    out.equatorial = fallback.equatorial;
    out.pointing_source = fallback.pointing_source;
  }
  if (!out.focal_mm) {
    out.focal_mm = fallback.focal_mm;
    out.focal_source = fallback.focal_source;
  }
  if (!out.pixel_um) {
    out.pixel_um = fallback.pixel_um;
    out.pixel_source = fallback.pixel_source;
  }
  if (!out.projection) {
    out.projection = fallback.projection;
    out.projection_source = fallback.projection_source;
  }
  out.warnings.insert(out.warnings.end(), fallback.warnings.begin(), fallback.warnings.end());
  if (out.weather_source.empty() && !fallback.weather_source.empty()) {
    out.weather = fallback.weather;
    out.weather_source = fallback.weather_source;
  }
  return out;
}

SolveHints HintsFromRig(const Rig& rig, const RigCamera& camera, const RigExposure& exposure) {
  SolveHints h;
  h.site = SiteOf(rig);
  h.site_source = "rig site";
  h.time = UtcOf(exposure);
  h.time_source = "rig exposure time";
  h.weather = WeatherOf(rig);
  // A rig without weather means no refraction (rig.h): given, not unknown.
  h.weather_source = rig.weather ? "rig weather" : "rig (no weather: refraction off)";
  h.earth_orientation = EarthOrientationOf(rig);
  const RigAttitude attitude = rig.NominalAttitude(camera, exposure);
  if (attitude.frame == RigPointing::Frame::kHorizontal) {
    h.mount = MountFromCamFromEnu(attitude.cam_from_frame);
  } else {
    h.equatorial = EquatorialFromCamFromIcrs(attitude.cam_from_frame);
  }
  h.pointing_source = camera.pointing ? "rig camera pointing" : "rig mount pointing + offset";
  h.focal_mm = camera.focal_mm;
  h.focal_source = "rig focal_mm";
  h.pixel_um = camera.pixel_um;
  h.pixel_source = "rig pixel_um";
  if (camera.projection != Projection::kPerspective) {
    h.projection = camera.projection;
    h.projection_source = "rig projection";
  }
  CheckHintValues(h, "rig camera " + camera.name);
  return h;
}

}  // namespace skyreg
