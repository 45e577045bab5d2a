#include "skyreg/batch/frame_hints.h"

#include <vector>

#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

constexpr const char* kKeys[] = {"site", "time", "pointing_azel", "pointing_radec", "focal_mm",
                                 "pixel_um", "pressure_hpa", "temperature_c", "humidity",
                                 "wavelength_um", "dut1_s"};

double Number(const nlohmann::json& v, const std::string& what, const char* key) {
  SKYREG_REQUIRE(v.is_number(), what << ": " << key << " must be a number, got " << v.dump());
  return v.get<double>();
}

std::vector<double> Triple(const nlohmann::json& v, const std::string& what, const char* key,
                           const char* form) {
  SKYREG_REQUIRE(v.is_array() && v.size() == 3,
                 what << ": " << key << " must be 3 numbers " << form << ", got " << v.dump());
  std::vector<double> out;
  for (const nlohmann::json& x : v) out.push_back(Number(x, what, key));
  return out;
}

}  // namespace

SolveHints HintsFromJson(const nlohmann::json& j, const std::string& what) {
  SolveHints h;
  if (j.is_null()) return h;
  SKYREG_REQUIRE(j.is_object(), what << ": expected an object, got " << j.dump());
  std::string known;
  for (const char* k : kKeys) known += std::string(known.empty() ? "" : ", ") + k;
  for (const auto& item : j.items()) {
    bool ok = false;
    for (const char* k : kKeys) ok = ok || item.key() == k;
    SKYREG_REQUIRE(ok, what << ": unknown key \"" << item.key() << "\"; known: " << known);
  }
  auto has = [&](const char* key) { return j.contains(key) && !j[key].is_null(); };
  if (has("site")) {
    const std::vector<double> v = Triple(j["site"], what, "site", "(lon_deg, lat_deg, height_m)");
    Site site{v[0] * kDegToRad, v[1] * kDegToRad, v[2]};
    site.Check();
    h.site = site;
    h.site_source = what;
  }
  if (has("time")) {
    SKYREG_REQUIRE(j["time"].is_string(), what << ": time must be an ISO 8601 UTC string, got " << j["time"].dump());
    h.time = ParseIsoUtc(j["time"].get<std::string>());
    h.time_source = what;
  }
  SKYREG_REQUIRE(!(has("pointing_azel") && has("pointing_radec")),
                 what << ": give pointing_azel or pointing_radec, not both");
  if (has("pointing_azel")) {
    const std::vector<double> v = Triple(j["pointing_azel"], what, "pointing_azel", "(az, el, roll deg)");
    h.mount = MountPointing{v[0] * kDegToRad, v[1] * kDegToRad, v[2] * kDegToRad};
    h.pointing_source = what;
  }
  if (has("pointing_radec")) {
    const std::vector<double> v = Triple(j["pointing_radec"], what, "pointing_radec", "(ra, dec, roll deg)");
    h.equatorial = EquatorialPointing{v[0] * kDegToRad, v[1] * kDegToRad, v[2] * kDegToRad};
    h.pointing_source = what;
  }
  if (has("focal_mm")) {
    h.focal_mm = Number(j["focal_mm"], what, "focal_mm");
    SKYREG_REQUIRE(*h.focal_mm > 0, what << ": focal_mm must be positive, got " << *h.focal_mm);
    h.focal_source = what;
  }
  if (has("pixel_um")) {
    h.pixel_um = Number(j["pixel_um"], what, "pixel_um");
    SKYREG_REQUIRE(*h.pixel_um > 0, what << ": pixel_um must be positive, got " << *h.pixel_um);
    h.pixel_source = what;
  }
  if (has("pressure_hpa")) h.weather.pressure_hpa = Number(j["pressure_hpa"], what, "pressure_hpa");
  if (has("temperature_c")) h.weather.temperature_c = Number(j["temperature_c"], what, "temperature_c");
  if (has("humidity")) h.weather.relative_humidity = Number(j["humidity"], what, "humidity");
  if (has("wavelength_um")) h.weather.wavelength_um = Number(j["wavelength_um"], what, "wavelength_um");
  h.weather.Check();
  if (has("dut1_s")) h.earth_orientation.dut1_s = Number(j["dut1_s"], what, "dut1_s");
  h.earth_orientation.Check();
  return h;
}

}  // namespace skyreg
