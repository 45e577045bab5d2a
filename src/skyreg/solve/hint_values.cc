// The caller's hints, as JSON (manifests, Python dicts) or as CLI text, through one table of
// keys (hints.h); the FITS header reader is HintsFromFitsHeader in hints.cc.
#include <nlohmann/json.hpp>
#include <string_view>
#include <utility>
#include <vector>

#include "skyreg/solve/hints.h"
#include "skyreg/util/error.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

enum class HintForm { kTriple, kNumber, kText };

struct HintKey {
  const char* key;   // JSON key
  const char* flag;  // CLI flag
  HintForm form;
  const char* shape; // for messages
};

constexpr HintKey kHintKeys[] = {
    {"site", "--site", HintForm::kTriple, "(lon_deg, lat_deg, height_m)"},
    {"time", "--time", HintForm::kText, "an ISO 8601 UTC string"},
    {"pointing_azel", "--pointing-azel", HintForm::kTriple, "(az, el, roll deg)"},
    {"pointing_radec", "--pointing-radec", HintForm::kTriple, "(ra, dec, roll deg)"},
    {"focal_mm", "--focal-mm", HintForm::kNumber, "a number > 0"},
    {"pixel_um", "--pixel-um", HintForm::kNumber, "a number > 0"},
    {"projection", "--projection", HintForm::kText,
     "perspective, equidistant, equisolid, stereographic or orthographic"},
    {"pressure_hpa", "--pressure-hpa", HintForm::kNumber, "a number"},
    {"temperature_c", "--temperature-c", HintForm::kNumber, "a number"},
    {"humidity", "--humidity", HintForm::kNumber, "a number in [0, 1]"},
    {"wavelength_um", "--wavelength-um", HintForm::kNumber, "a number"},
    {"dut1_s", "--dut1-s", HintForm::kNumber, "a number"},
};

const HintKey* FindKey(std::string_view key) {
  for (const HintKey& k : kHintKeys) {
    if (key == k.key || key == k.flag) return &k;
  }
  return nullptr;
}

std::string KnownKeys() {
  std::string known;
  for (const HintKey& k : kHintKeys) known += std::string(known.empty() ? "" : ", ") + k.key;
  return known;
}

// One hint value, already parsed: numbers (1 or 3) or a text. `where` names it in messages
// ("night.txt:3 manifest hints: site", "--site"); `source` is what the result records.
struct HintValue {
  const HintKey* key;
  std::vector<double> numbers;
  std::string text;
};

// Applies the values in order; throws InputError naming `where` and the key.
SolveHints Apply(const std::vector<HintValue>& values, const std::string& source,
                 const std::string& where, bool source_is_flag) {
  SolveHints h;
  bool azel = false, radec = false;
  for (const HintValue& v : values) {
    const std::string key = v.key->key;
    const std::string src = source_is_flag ? std::string(v.key->flag) : source;
    const std::string at = where.empty() ? src : where + ": " + key;
    const std::vector<double>& n = v.numbers;
    if (key == "site") {
      Site site{n[0] * kDegToRad, n[1] * kDegToRad, n[2]};
      site.Check();
      h.site = site;
      h.site_source = src;
    } else if (key == "time") {
      h.time = ParseIsoUtc(v.text);
      h.time_source = src;
    } else if (key == "pointing_azel") {
      azel = true;
      h.mount = MountPointing{n[0] * kDegToRad, n[1] * kDegToRad, n[2] * kDegToRad};
      h.pointing_source = src;
    } else if (key == "pointing_radec") {
      radec = true;
      h.equatorial = EquatorialPointing{n[0] * kDegToRad, n[1] * kDegToRad, n[2] * kDegToRad};
      h.pointing_source = src;
    } else if (key == "focal_mm" || key == "pixel_um") {
      SKYREG_REQUIRE(n[0] > 0, at << ": must be positive, got " << n[0]);
      (key == "focal_mm" ? h.focal_mm : h.pixel_um) = n[0];
      (key == "focal_mm" ? h.focal_source : h.pixel_source) = src;
    } else if (key == "projection") {
      h.projection = ParseProjection(v.text, at);
      h.projection_source = src;
    } else if (key == "pressure_hpa") {
      h.weather.pressure_hpa = n[0];
      h.weather_source = src;
    } else if (key == "temperature_c") {
      h.weather.temperature_c = n[0];
    } else if (key == "humidity") {
      h.weather.relative_humidity = n[0];
    } else if (key == "wavelength_um") {
      h.weather.wavelength_um = n[0];
    } else if (key == "dut1_s") {
      h.earth_orientation.dut1_s = n[0];
    }
  }
  SKYREG_REQUIRE(!(azel && radec), (where.empty() ? std::string("hints") : where)
                                       << ": give " << (source_is_flag ? "--pointing-azel or --pointing-radec" : "pointing_azel or pointing_radec")
                                       << ", not both");
  h.weather.Check();
  h.earth_orientation.Check();
  CheckHintValues(h, where);
  return h;
}

}  // namespace

SolveHints HintsFromJson(const nlohmann::json& j, const std::string& what) {
  if (j.is_null()) return SolveHints{};
  SKYREG_REQUIRE(j.is_object(), what << ": expected an object, got a " << j.type_name());
  std::vector<HintValue> values;
  // Keys in the table's order (not the document's), so the result does not depend on it.
  for (const auto& item : j.items()) {
    const HintKey* k = FindKey(item.key());
    SKYREG_REQUIRE(k != nullptr && item.key() == k->key,
                   what << ": unknown key \"" << item.key().substr(0, 80) << "\"; known: " << KnownKeys());
  }
  for (const HintKey& k : kHintKeys) {
    if (!j.contains(k.key) || j[k.key].is_null()) continue;
    const nlohmann::json& v = j[k.key];
    HintValue out{&k, {}, {}};
    const std::string at = what + ": " + k.key;
    switch (k.form) {
      case HintForm::kText:
        SKYREG_REQUIRE(v.is_string(), at << " must be " << k.shape << ", got a " << v.type_name());
        out.text = v.get<std::string>();
        break;
      case HintForm::kNumber:
        SKYREG_REQUIRE(v.is_number(), at << " must be " << k.shape << ", got a " << v.type_name());
        out.numbers = {v.get<double>()};
        break;
      case HintForm::kTriple:
        SKYREG_REQUIRE(v.is_array() && v.size() == 3,
                       at << " must be 3 numbers " << k.shape << ", got " << (v.is_array() ? std::to_string(v.size()) + " values" : std::string("a ") + v.type_name()));
        for (const nlohmann::json& x : v) {
          SKYREG_REQUIRE(x.is_number(), at << " must be 3 numbers " << k.shape << ", got a " << x.type_name());
          out.numbers.push_back(x.get<double>());
        }
        break;
    }
    values.push_back(std::move(out));
  }
  return Apply(values, what, what, false);
}

SolveHints HintsFromText(const std::vector<std::pair<std::string, std::string>>& key_values) {
  std::vector<HintValue> values;
  for (const HintKey& k : kHintKeys) {
    for (const auto& [key, text] : key_values) {
      const HintKey* found = FindKey(key);
      SKYREG_REQUIRE(found != nullptr, "unknown hint \"" << key.substr(0, 80) << "\"; known: " << KnownKeys());
      if (found != &k) continue;
      HintValue out{&k, {}, {}};
      switch (k.form) {
        case HintForm::kText:
          SKYREG_REQUIRE(!Trim(text).empty(), k.flag << ": must not be empty");
          out.text = text;
          break;
        case HintForm::kNumber:
          out.numbers = {ParseDouble(text, k.flag)};
          break;
        case HintForm::kTriple:
          out.numbers = ParseDoubleList(text, 3, std::string(k.flag) + " " + k.shape);
          break;
      }
      values.push_back(std::move(out));
    }
  }
  return Apply(values, "", "", true);
}

SolveHints HintsForImageFile(const SolveHints& caller, const std::filesystem::path& image_path, int hdu) {
  if (DetectImageFormat(image_path) != ImageFormat::kFits) return caller;
  const SolveHints header = HintsFromFitsHeader(ReadFitsHeader(image_path, hdu), image_path.string());
  SolveHints merged = MergeHints(caller, header);
  // An az/el pointing needs the site and the time. When the header is why they are missing
  // (its cards could not be read) or the pointing is the header's own, the image is not refused
  // (issue 21 section 4): the pointing is dropped and the solve goes on without it. A caller's
  // pointing with the caller's site and time missing stays an error (RequireCompleteHints).
  if (merged.mount && !merged.equatorial && !(merged.site && merged.time)) {
    std::string dropped;
    for (const std::string& w : header.warnings) {
      for (const char* card : {"FITS SITELAT", "FITS DATE", "FITS MJD-OBS", "FITS TIMESYS"}) {
        if (dropped.empty() && w.find(card) != std::string::npos) {
          dropped = card == std::string("FITS SITELAT") ? "site" : "time";
        }
      }
    }
    const bool from_header = merged.pointing_source.rfind("FITS", 0) == 0;
    if (!dropped.empty() || from_header) {
      merged.warnings.push_back(
          image_path.string() + ": the az/el pointing (" + merged.pointing_source +
          ") is not used: it needs the site and the time, and " +
          (dropped.empty() ? std::string("the header gives no ") + (merged.site ? "time" : "site")
                           : "the header's " + dropped + " could not be read") +
          " (give --site and --time, or --pointing-radec)");
      merged.mount.reset();
      merged.pointing_source.clear();
    }
  }
  return merged;
}

}  // namespace skyreg
