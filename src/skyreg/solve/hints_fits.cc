// skyreg/solve/hints_fits.cc: the hints a FITS header carries (HintsFromFitsHeader, hints.h).
//
// Headers come as capture software and archives wrote them: the legacy time forms are read
// (DATE-OBS 'dd/mm/yy' with TIME-OBS / UT / UTC, a date-only DATE-OBS, DATE when nothing else
// dates the frame), and a card that cannot be read is a warning naming it and its value: that
// hint is dropped and the solve goes on with the others (docs/solve.md "Hints from the FITS
// header"). Only the caller's own hints (flags, manifests, Python) are refused.
#include <cctype>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "skyreg/solve/hints.h"
#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

bool AllDigits(std::string_view text, size_t min_size, size_t max_size) {
  if (text.size() < min_size || text.size() > max_size) return false;
  for (char c : text) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

// Built by append, not "0" + string: GCC 12 raises a false -Wrestrict on that operator+.
std::string TwoDigits(std::string_view digits) {
  std::string out(digits.size() == 1 ? 1 : 0, '0');
  out.append(digits);
  return out;
}

// A time-of-day card (TIME-OBS, UT, UTC): "hh:mm:ss[.s]" or "hh mm ss[.s]", as "hh:mm:ss[.s]"
// with two-digit fields (the ranges are checked by eraDtf2d, through ParseIso*).
std::string ReadTimeOfDay(std::string_view value) {
  const std::string_view text = Trim(value);
  std::vector<std::string> fields;
  const bool colons = text.find(':') != std::string_view::npos;
  std::string current;
  bool in_field = false;
  for (char c : text) {
    const bool separator = colons ? c == ':' : std::isspace(static_cast<unsigned char>(c)) != 0;
    if (separator) {
      if (colons || in_field) fields.push_back(current);
      current.clear();
      in_field = false;
    } else {
      current += c;
      in_field = true;
    }
  }
  fields.push_back(current);
  const std::string_view seconds = fields.size() == 3 ? std::string_view(fields[2]) : "";
  const size_t point = seconds.find('.');
  const std::string_view whole = seconds.substr(0, point);
  const bool ok = fields.size() == 3 && AllDigits(fields[0], 1, 2) && AllDigits(fields[1], 1, 2) &&
                  AllDigits(whole, 1, 2) &&
                  (point == std::string_view::npos || AllDigits(seconds.substr(point + 1), 1, 12));
  SKYREG_REQUIRE(ok, "expected a time of day 'hh:mm:ss[.s]' or 'hh mm ss[.s]', got '"
                         << BoundedText(text, 60) << "'");
  return TwoDigits(fields[0]) + ":" + TwoDigits(fields[1]) + ":" + TwoDigits(whole) +
         std::string(seconds.substr(whole.size()));
}

// A date card's value as ISO 8601 text: "YYYY-MM-DD[Thh:mm:ss[.s][zone]]" as it is, or the
// form FITS used before 1999, "dd/mm/yy", as "19yy-mm-dd" (the years 1900-1999; the 1997 FITS
// date agreement). `has_time` says whether a time of day came with it.
std::string ReadDateCard(std::string_view value, bool* has_time, bool* legacy) {
  const std::string_view text = Trim(value);
  *legacy = false;
  if (text.size() >= 10 && AllDigits(text.substr(0, 4), 4, 4) && text[4] == '-' &&
      AllDigits(text.substr(5, 2), 2, 2) && text[7] == '-' && AllDigits(text.substr(8, 2), 2, 2)) {
    *has_time = text.size() > 10;
    return std::string(text);  // ParseIso* checks the rest
  }
  const size_t slash1 = text.find('/');
  const size_t slash2 = slash1 == std::string_view::npos ? slash1 : text.find('/', slash1 + 1);
  SKYREG_REQUIRE(slash2 != std::string_view::npos,
                 "expected 'YYYY-MM-DD[Thh:mm:ss[.s]]' or 'dd/mm/yy' (FITS before 1999), got '"
                     << BoundedText(text, 60) << "'");
  const std::string_view dd = text.substr(0, slash1);
  const std::string_view mm = text.substr(slash1 + 1, slash2 - slash1 - 1);
  const std::string_view yy = text.substr(slash2 + 1);
  SKYREG_REQUIRE(AllDigits(dd, 1, 2) && AllDigits(mm, 1, 2) && AllDigits(yy, 2, 2),
                 "expected 'dd/mm/yy' (FITS before 1999) or 'YYYY-MM-DD[Thh:mm:ss[.s]]', got '"
                     << BoundedText(text, 60) << "'");
  const int day = std::stoi(std::string(dd));
  const int month = std::stoi(std::string(mm));
  // ERFA checks the fields; say here what a US-order date would have meant, since that is the
  // usual reason for a month past 12.
  SKYREG_REQUIRE(month >= 1 && month <= 12 && day >= 1 && day <= 31,
                 "'" << text << "' as dd/mm/yy (the only order FITS defined) has "
                     << (month < 1 || month > 12 ? "month " + std::to_string(month)
                                                 : "day " + std::to_string(day))
                     << (month > 12 && month <= 31 && day >= 1 && day <= 12
                             ? "; as mm/dd/yy it would be 19" + std::string(yy) + "-" +
                                   TwoDigits(dd) + "-" + TwoDigits(mm) +
                                   ", but which was meant is not known"
                             : std::string()));
  *has_time = false;
  *legacy = true;
  std::string iso = "19";
  iso.append(yy).append("-").append(TwoDigits(mm)).append("-").append(TwoDigits(dd));
  return iso;
}

// "KEY = 'value'" (or KEY = value for a number), the value cut to 60 characters.
std::string Card(const FitsHeader& header, const char* key) {
  const FitsKeyword* k = header.Find(key);
  if (k == nullptr) return std::string(key) + " (absent)";
  const std::string v = BoundedText(Trim(k->value), 60);
  return std::string(key) + " = " + (k->is_string ? "'" + v + "'" : v);
}

// Reads one hint from `keys`; when it throws InputError the hint is dropped with a warning
// naming the cards, their values, why and `consequence`.
class TolerantReader {
 public:
  TolerantReader(const FitsHeader& header, const std::string& file_name,
                 std::vector<std::string>* warnings)
      : header_(header), file_name_(file_name), warnings_(warnings) {}

  template <typename Read>
  bool Try(const std::vector<const char*>& keys, const std::string& consequence, Read read) {
    try {
      read();
      return true;
    } catch (const InputError& e) {
      Warn(keys, e.what(), consequence);
      return false;
    }
  }

  void Warn(const std::vector<const char*>& keys, const std::string& reason,
            const std::string& consequence) {
    std::string cards;
    for (const char* key : keys) {
      if (header_.Find(key) == nullptr) continue;
      cards += (cards.empty() ? "" : ", ") + Card(header_, key);
    }
    // The reason may start with the card's name (ParseDouble's "SITELAT: expected a number").
    std::string_view why = reason;
    for (const char* key : keys) {
      const std::string lead = std::string(key) + ": ";
      if (why.substr(0, lead.size()) == lead) why.remove_prefix(lead.size());
    }
    if (why.substr(0, 2) == ": ") why.remove_prefix(2);  // an empty source's prefix
    warnings_->push_back(file_name_ + ": FITS " + cards + ": " + BoundedText(why, 240) + "; " +
                         consequence);
  }

 private:
  const FitsHeader& header_;
  const std::string& file_name_;
  std::vector<std::string>* warnings_;
};

// The first time-of-day card present, or nullptr.
const char* TimeOfDayKey(const FitsHeader& header) {
  for (const char* key : {"TIME-OBS", "UT", "UTC"}) {
    if (header.Find(key) != nullptr) return key;
  }
  return nullptr;
}

// The instant a date card (DATE-OBS or DATE) gives, with the time of day from TIME-OBS / UT /
// UTC when the card has none, on `scale`. `*time_key` is the time card used (nullptr if none).
UtcTime ReadDateAndTime(const FitsHeader& header, const char* date_key, TimeScale scale,
                        const char** time_key) {
  bool has_time = false, legacy = false;
  std::string text = ReadDateCard(header.Find(date_key)->value, &has_time, &legacy);
  *time_key = nullptr;
  if (!has_time) {
    *time_key = TimeOfDayKey(header);
    SKYREG_REQUIRE(*time_key != nullptr,
                   date_key << " gives a date without a time of day and there is no TIME-OBS, UT "
                               "or UTC card");
    text += 'T';
    text += ReadTimeOfDay(header.Find(*time_key)->value);
  }
  if (scale == TimeScale::kUtc) {
    // Capture software often writes DATE-OBS without a zone; FITS says it is UTC.
    if (text.back() != 'Z' && text.find('+', 10) == std::string::npos) text += "Z";
    return ParseIsoUtc(text);
  }
  if (text.back() == 'Z') text.pop_back();  // the scale is TIMESYS's
  return ParseIsoInScale(text, scale);
}

// The observation time: DATE-OBS (with a time card when it is a date only), else MJD-OBS (also
// when DATE-OBS cannot be read), else DATE, the file's date, when nothing else dates the frame.
void ReadTime(const FitsHeader& header, const std::string& file_name, TolerantReader& reader,
              SolveHints* hints) {
  const bool date_obs = header.Find("DATE-OBS") != nullptr;
  const bool mjd_obs = header.Find("MJD-OBS") != nullptr;
  const bool date = header.Find("DATE") != nullptr;
  if (!date_obs && !mjd_obs && !date) return;
  TimeScale scale = TimeScale::kUtc;
  std::string scale_text = "UTC";
  if (const FitsKeyword* k = header.Find("TIMESYS")) {
    scale_text = std::string(Trim(k->value));
    const std::optional<TimeScale> named = TimeScaleFromName(scale_text);
    if (!named) {
      // A time on an unknown clock is not used: a wrong time would move az/el silently.
      hints->warnings.push_back(file_name + ": FITS TIMESYS '" + BoundedText(scale_text, 60) +
                                "' is not a time scale skyreg converts (UTC, TAI, TT, GPS, UT1); "
                                "the " + (date_obs ? "DATE-OBS" : mjd_obs ? "MJD-OBS" : "DATE") +
                                " time hint is not used (give --time)");
      return;
    }
    scale = *named;
  }
  const std::string scale_note =
      scale == TimeScale::kUtc ? "" : std::string(" (TIMESYS ") + TimeScaleName(scale) + ")";
  auto from_date = [&](const char* key) {
    const char* time_key = nullptr;
    // The cards the message shows: the date, its time-of-day card when it has no time, TIMESYS.
    std::vector<const char*> cards = {key};
    if (header.Find(key)->value.find('T') == std::string::npos && TimeOfDayKey(header)) {
      cards.push_back(TimeOfDayKey(header));
    }
    cards.push_back("TIMESYS");
    return reader.Try(cards,
                      std::string("the ") + key + " time hint is not used",
                      [&] {
                        hints->time = ReadDateAndTime(header, key, scale, &time_key);
                        hints->time_source = std::string("FITS ") + key +
                                             (time_key ? std::string("/") + time_key : "") +
                                             scale_note;
                      });
  };
  bool have = date_obs && from_date("DATE-OBS");
  if (!have && mjd_obs) {
    have = reader.Try({"MJD-OBS", "TIMESYS"}, "the MJD-OBS time hint is not used", [&] {
      hints->time = UtcFromMjdInScale(ParseDouble(header.Find("MJD-OBS")->value, "MJD-OBS"), scale);
      hints->time_source = "FITS MJD-OBS" + scale_note;
    });
  }
  if (!have && !date_obs && !mjd_obs) {
    have = from_date("DATE");
    if (have) {
      hints->warnings.push_back(
          file_name + ": FITS DATE (the date the file was written) is taken as the observation "
                      "time: the header has no DATE-OBS or MJD-OBS; give --time if it is not");
    }
  }
  if (have && scale == TimeScale::kUt1) {
    hints->warnings.push_back(file_name + ": FITS TIMESYS '" + BoundedText(scale_text, 60) +
                              "': the time is taken as UT1 with UT1 - UTC = 0 (|dUT1| < 0.9 s)");
  }
}

}  // namespace

SolveHints HintsFromFitsHeader(const FitsHeader& header, const std::string& file_name) {
  SolveHints hints;
  TolerantReader reader(header, file_name, &hints.warnings);
  auto number = [&](const char* key) -> std::optional<double> {
    const FitsKeyword* k = header.Find(key);
    if (k == nullptr) return std::nullopt;
    return ParseSexagesimalDegrees(k->value, key) * kRadToDeg;
  };
  auto plain = [&](const char* key) -> std::optional<double> {
    const FitsKeyword* k = header.Find(key);
    if (k == nullptr) return std::nullopt;
    return ParseDouble(k->value, key);
  };
  // Each hint is read and checked on its own (CheckHintValues on a SolveHints holding only it),
  // so that a bad one drops only itself.
  // The sources are cleared for the check: the warning names the cards already.
  auto checked = [&](SolveHints one) {
    one.site_source = one.time_source = one.pointing_source = one.focal_source = "";
    one.pixel_source = "";
    CheckHintValues(one, "");
  };

  ReadTime(header, file_name, reader, &hints);

  if (header.Has("SITELAT") && header.Has("SITELONG")) {
    reader.Try({"SITELAT", "SITELONG"}, "the site hint is not used", [&] {
      SolveHints one;
      one.site = Site{*number("SITELONG") * kDegToRad, *number("SITELAT") * kDegToRad, 0};
      one.site_source = "FITS SITELAT/SITELONG";
      checked(one);
      hints.site = one.site;
      hints.site_source = one.site_source;
    });
  }
  if (hints.site && header.Has("SITEELEV")) {
    reader.Try({"SITEELEV"}, "the site is used at height 0 m", [&] {
      SolveHints one;
      one.site = hints.site;
      one.site->height_m = *plain("SITEELEV");
      one.site_source = "FITS SITEELEV";
      checked(one);
      hints.site = one.site;
    });
  }
  double roll_deg = 0;
  reader.Try({"OBJCTROL"}, "the roll is taken as 0",
             [&] { roll_deg = plain("OBJCTROL").value_or(0.0); });
  if (header.Has("OBJCTAZ") && header.Has("OBJCTALT")) {
    reader.Try({"OBJCTAZ", "OBJCTALT"}, "the az/el pointing hint is not used", [&] {
      SolveHints one;
      one.mount = MountPointing{*plain("OBJCTAZ") * kDegToRad, *plain("OBJCTALT") * kDegToRad,
                                roll_deg * kDegToRad};
      one.pointing_source = "FITS OBJCTAZ/OBJCTALT";
      checked(one);
      hints.mount = one.mount;
      hints.pointing_source = one.pointing_source;
    });
  }
  if (header.Has("OBJCTRA") && header.Has("OBJCTDEC")) {
    reader.Try({"OBJCTRA", "OBJCTDEC"}, "the RA/Dec pointing hint is not used", [&] {
      SolveHints one;
      one.equatorial = EquatorialPointing{ParseRightAscension(header.Find("OBJCTRA")->value, "OBJCTRA"),
                                          ParseSexagesimalDegrees(header.Find("OBJCTDEC")->value, "OBJCTDEC"),
                                          roll_deg * kDegToRad};
      one.pointing_source = "FITS OBJCTRA/OBJCTDEC";
      checked(one);
      hints.equatorial = one.equatorial;
      if (hints.pointing_source.empty()) hints.pointing_source = one.pointing_source;
    });
  }
  if (header.Has("PRESSURE")) {
    // Weather keywords as N.I.N.A. writes them: PRESSURE hPa, AMBTEMP deg C, HUMIDITY %.
    reader.Try({"PRESSURE", "AMBTEMP", "HUMIDITY"},
               "the standard atmosphere is assumed (give --pressure-hpa)",
               [&] {
                 Weather w;
                 w.pressure_hpa = *plain("PRESSURE");
                 if (std::optional<double> t = plain("AMBTEMP")) w.temperature_c = *t;
                 if (std::optional<double> h = plain("HUMIDITY")) w.relative_humidity = *h / 100.0;
                 w.Check();
                 hints.weather = w;
                 hints.weather_source = "FITS PRESSURE";
               });
  }
  // A present FOCALLEN / XPIXSZ must be valid: 0 is an invalid value, not an absent one.
  // XPIXSZ is the binned pixel size in the SBIG/ASCOM convention; XBINNING is informational.
  auto lens = [&](const char* key, std::optional<double> SolveHints::*value,
                  std::string SolveHints::*source, const char* consequence) {
    if (!header.Has(key)) return;
    reader.Try({key}, consequence, [&] {
      SolveHints one;
      one.*value = plain(key);
      checked(one);
      hints.*value = one.*value;
      hints.*source = std::string("FITS ") + key;
    });
  };
  lens("FOCALLEN", &SolveHints::focal_mm, &SolveHints::focal_source,
       "the focal length hint is not used");
  lens("XPIXSZ", &SolveHints::pixel_um, &SolveHints::pixel_source,
       "the pixel size hint is not used");
  return hints;
}

}  // namespace skyreg
