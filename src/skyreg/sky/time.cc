// ERFA facade for time scales. erfa.h is included only in the sky module's .cc files.
#include "skyreg/sky/time.h"

#include <erfa.h>

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>

#include "skyreg/util/error.h"

namespace skyreg {
namespace {

constexpr double kSecondsPerDay = 86400.0;
// Earliest year accepted: Delta T stays within ~35 s of ERFA's pre-1960 TT = UT + 32.184 s
// from here on (see time.h).
constexpr int kMinYear = 1800;
// First year of ERFA's UTC (its leap-second/drift table starts on 1960-01-01).
constexpr int kFirstUtcYear = 1960;

// Digits text[pos, pos+count) as an integer; false when any is not a digit.
bool ReadDigits(std::string_view text, size_t pos, size_t count, int* value) {
  if (pos + count > text.size()) return false;
  int v = 0;
  for (size_t i = pos; i < pos + count; ++i) {
    if (!std::isdigit(static_cast<unsigned char>(text[i]))) return false;
    v = v * 10 + (text[i] - '0');
  }
  *value = v;
  return true;
}

// eraDtf2d / eraD2dtf status to text.
const char* CalendarStatusText(int status) {
  switch (status) {
    case -1:
      return "year out of range";
    case -2:
      return "month out of range 1..12";
    case -3:
      return "day out of range for the month";
    case -4:
      return "hour out of range 0..23";
    case -5:
      return "minute out of range 0..59";
    case -6:
      return "second out of range (60 is allowed only on a leap-second day)";
    default:
      return "invalid calendar date";
  }
}

}  // namespace

UtcTime UtcFromCalendar(int year, int month, int day, int hour, int minute, double second) {
  UtcTime t;
  // Year range guard first: eraDtf2d accepts any year (before 1960 it only warns, and
  // TimeScaleWarnings() says what that means).
  SKYREG_REQUIRE(year >= kMinYear && year <= 9999,
                 "UTC year " << year << " out of range: skyreg supports " << kMinYear
                             << "..9999 (before 1960 as UT, see TimeScaleWarnings)");
  SKYREG_REQUIRE(std::isfinite(second), "UTC second must be finite");
  int status = eraDtf2d("UTC", year, month, day, hour, minute, second, &t.jd1_utc, &t.jd2_utc);
  // Status +1 (dubious year) is accepted (see time.h); +2 means the second runs past the end
  // of the day (60 on a day without a leap second, or 61+): an error for us.
  if (status >= 2) status = -6;
  SKYREG_REQUIRE(status >= 0,
                 "UTC " << year << "-" << month << "-" << day << " " << hour << ":" << minute << ":"
                        << second << ": " << CalendarStatusText(status));
  return t;
}

namespace {

// The fields of "YYYY-MM-DDTHH:MM:SS[.fff...]<zone>"; `zone` is the rest of the text.
struct IsoFields {
  int year = 0, month = 0, day = 0, hour = 0, minute = 0;
  double second = 0;
  std::string_view zone;
};

IsoFields ParseIsoFields(std::string_view text, std::string_view expected) {
  IsoFields f;
  int whole_second = 0;
  bool ok = ReadDigits(text, 0, 4, &f.year) && text.size() > 4 && text[4] == '-' &&
            ReadDigits(text, 5, 2, &f.month) && text.size() > 7 && text[7] == '-' &&
            ReadDigits(text, 8, 2, &f.day) && text.size() > 10 && text[10] == 'T' &&
            ReadDigits(text, 11, 2, &f.hour) && text.size() > 13 && text[13] == ':' &&
            ReadDigits(text, 14, 2, &f.minute) && text.size() > 16 && text[16] == ':' &&
            ReadDigits(text, 17, 2, &whole_second);
  SKYREG_REQUIRE(ok, "time '" << text << "': " << expected);
  size_t pos = 19;
  f.second = whole_second;
  if (pos < text.size() && text[pos] == '.') {
    size_t end = pos + 1;
    while (end < text.size() && std::isdigit(static_cast<unsigned char>(text[end]))) ++end;
    SKYREG_REQUIRE(end > pos + 1,
                   "time '" << text << "': no digits after the decimal point; " << expected);
    double fraction = 0;
    std::string_view digits = text.substr(pos, end - pos);  // ".fff"
    // Built by append, not "0" + string: GCC 12 raises a false -Wrestrict on the operator+.
    std::string with_zero(1, '0');
    with_zero.append(digits);
    auto [ptr, ec] =
        std::from_chars(with_zero.data(), with_zero.data() + with_zero.size(), fraction);
    SKYREG_CHECK(ec == std::errc() && ptr == with_zero.data() + with_zero.size(),
                 "fraction '" << digits << "'");
    f.second += fraction;
    pos = end;
  }
  f.zone = text.substr(pos);
  return f;
}

// A two-part Julian date on `scale` (not UTC) to UTC.
UtcTime UtcFromScaleJd(double jd1, double jd2, TimeScale scale, double dut1_s) {
  constexpr double kTtMinusTaiDays = 32.184 / kSecondsPerDay;
  constexpr double kTaiMinusGpsDays = 19.0 / kSecondsPerDay;
  switch (scale) {
    case TimeScale::kUtc:
      return UtcTime{jd1, jd2};
    case TimeScale::kTai:
      return UtcFromTai(TaiTime{jd1, jd2});
    case TimeScale::kTt:
      return UtcFromTai(TaiTime{jd1, jd2 - kTtMinusTaiDays});
    case TimeScale::kGps:
      return UtcFromTai(TaiTime{jd1, jd2 + kTaiMinusGpsDays});
    case TimeScale::kUt1: {
      SKYREG_REQUIRE(std::isfinite(dut1_s) && std::abs(dut1_s) <= 1.0,
                     "dUT1 = UT1 - UTC must be within +-1 s, got " << dut1_s << " s");
      UtcTime out;
      const int status = eraUt1utc(jd1, jd2, dut1_s, &out.jd1_utc, &out.jd2_utc);
      SKYREG_REQUIRE(status >= 0, "UT1 Julian date " << jd1 << " + " << jd2
                                                      << " has no acceptable UTC (ERFA)");
      return out;
    }
  }
  SKYREG_CHECK(false, "unknown time scale");
  return {};
}

}  // namespace

UtcTime ParseIsoUtc(std::string_view text) {
  const std::string_view expected =
      "expected ISO 8601 UTC 'YYYY-MM-DDTHH:MM:SS[.fff]Z' (or '+00:00' instead of 'Z')";
  const IsoFields f = ParseIsoFields(text, expected);
  SKYREG_REQUIRE(f.zone == "Z" || f.zone == "+00:00",
                 "time '" << text << "': "
                          << (f.zone.empty() ? "no time zone designator (UTC must be explicit)"
                                             : "time zone '" + std::string(f.zone) + "' is not UTC")
                          << "; " << expected);
  try {
    return UtcFromCalendar(f.year, f.month, f.day, f.hour, f.minute, f.second);
  } catch (const InputError& e) {
    throw InputError("time '" + std::string(text) + "': " + e.what());
  }
}

std::optional<TimeScale> TimeScaleFromName(std::string_view name) {
  std::string upper;
  for (char c : name) upper += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (upper == "UTC") return TimeScale::kUtc;
  if (upper == "TAI" || upper == "IAT") return TimeScale::kTai;
  if (upper == "TT" || upper == "TDT" || upper == "ET" || upper == "TDB") return TimeScale::kTt;
  if (upper == "GPS") return TimeScale::kGps;
  if (upper == "UT1" || upper == "UT") return TimeScale::kUt1;
  return std::nullopt;
}

const char* TimeScaleName(TimeScale scale) {
  switch (scale) {
    case TimeScale::kUtc:
      return "UTC";
    case TimeScale::kTai:
      return "TAI";
    case TimeScale::kTt:
      return "TT";
    case TimeScale::kGps:
      return "GPS";
    case TimeScale::kUt1:
      return "UT1";
  }
  return "?";
}

UtcTime ParseIsoInScale(std::string_view text, TimeScale scale, double dut1_s) {
  if (scale == TimeScale::kUtc) return ParseIsoUtc(text);
  const std::string expected = std::string("expected ISO 8601 'YYYY-MM-DDTHH:MM:SS[.fff]' on the ") +
                               TimeScaleName(scale) + " scale, without a zone";
  const IsoFields f = ParseIsoFields(text, expected);
  SKYREG_REQUIRE(f.zone.empty(), "time '" << text << "': a zone designator ('" << f.zone
                                          << "') names UTC; " << expected);
  SKYREG_REQUIRE(f.year >= kMinYear && f.year <= 9999,
                 "time '" << text << "': year out of range: skyreg supports " << kMinYear
                          << "..9999");
  SKYREG_REQUIRE(f.year >= kFirstUtcYear || scale == TimeScale::kUt1,
                 "time '" << text << "': " << TimeScaleName(scale)
                          << " before 1960 has no UTC to convert to; give the time as UT");
  double jd1 = 0, jd2 = 0;
  // Scales other than UTC have no leap seconds: eraDtf2d takes every day as 86400 s.
  const int status =
      eraDtf2d(TimeScaleName(scale), f.year, f.month, f.day, f.hour, f.minute, f.second, &jd1, &jd2);
  SKYREG_REQUIRE(status == 0 || status == 1,
                 "time '" << text << "': " << CalendarStatusText(status >= 2 ? -6 : status));
  try {
    return UtcFromScaleJd(jd1, jd2, scale, dut1_s);
  } catch (const InputError& e) {
    throw InputError("time '" + std::string(text) + "': " + e.what());
  }
}

UtcTime UtcFromMjdInScale(double mjd, TimeScale scale, double dut1_s) {
  // Years 1800..9999 as for calendar input (MJD -21504 .. 2973483).
  SKYREG_REQUIRE(std::isfinite(mjd) && mjd >= -21504.0 && mjd < 2973484.0,
                 "MJD " << mjd << " out of range: skyreg supports the years " << kMinYear
                        << "..9999");
  SKYREG_REQUIRE(mjd >= 36934.0 || scale == TimeScale::kUt1 || scale == TimeScale::kUtc,
                 TimeScaleName(scale) << " MJD " << mjd
                                      << " is before 1960 and has no UTC to convert to");
  const double jd1 = 2400000.5 + std::floor(mjd);
  const double jd2 = mjd - std::floor(mjd);
  if (scale == TimeScale::kUtc) {
    // ERFA's quasi-JD UTC: on a leap-second day the fraction covers 86401 s; MJD-OBS (FITS)
    // is the plain day count, so go through the calendar to land on the same clock reading.
    int year = 0, month = 0, day = 0;
    double fraction = 0;
    SKYREG_REQUIRE(eraJd2cal(jd1, jd2, &year, &month, &day, &fraction) == 0,
                   "MJD " << mjd << " has no calendar date");
    const double seconds = fraction * kSecondsPerDay;
    const int hour = static_cast<int>(seconds / 3600.0);
    const int minute = static_cast<int>((seconds - hour * 3600.0) / 60.0);
    return UtcFromCalendar(year, month, day, hour, minute, seconds - hour * 3600.0 - minute * 60.0);
  }
  return UtcFromScaleJd(jd1, jd2, scale, dut1_s);
}

std::string FormatIsoUtc(const UtcTime& time, int decimals) {
  SKYREG_REQUIRE(decimals >= 0 && decimals <= 9,
                 "FormatIsoUtc: decimals must be 0..9, got " << decimals);
  int year = 0, month = 0, day = 0;
  int hmsf[4] = {0, 0, 0, 0};
  int status = eraD2dtf("UTC", decimals, time.jd1_utc, time.jd2_utc, &year, &month, &day, hmsf);
  SKYREG_REQUIRE(status >= 0,
                 "FormatIsoUtc: Julian date " << time.jd1_utc << " + " << time.jd2_utc
                                              << " is not a valid UTC instant");
  char buffer[64];
  if (decimals == 0) {
    std::snprintf(buffer,
                  sizeof(buffer),
                  "%04d-%02d-%02dT%02d:%02d:%02dZ",
                  year,
                  month,
                  day,
                  hmsf[0],
                  hmsf[1],
                  hmsf[2]);
  } else {
    std::snprintf(buffer,
                  sizeof(buffer),
                  "%04d-%02d-%02dT%02d:%02d:%02d.%0*dZ",
                  year,
                  month,
                  day,
                  hmsf[0],
                  hmsf[1],
                  hmsf[2],
                  decimals,
                  hmsf[3]);
  }
  return buffer;
}

TaiTime TaiFromUtc(const UtcTime& time) {
  TaiTime out;
  int status = eraUtctai(time.jd1_utc, time.jd2_utc, &out.jd1_tai, &out.jd2_tai);
  SKYREG_REQUIRE(status >= 0,
                 "UTC Julian date " << time.jd1_utc << " + " << time.jd2_utc
                                    << " is not an acceptable UTC date (ERFA)");
  return out;
}

UtcTime UtcFromTai(const TaiTime& time) {
  UtcTime out;
  int status = eraTaiutc(time.jd1_tai, time.jd2_tai, &out.jd1_utc, &out.jd2_utc);
  SKYREG_REQUIRE(status >= 0,
                 "TAI Julian date " << time.jd1_tai << " + " << time.jd2_tai
                                    << " has no acceptable UTC (ERFA)");
  return out;
}

TtTime TtFromUtc(const UtcTime& time) {
  TaiTime tai = TaiFromUtc(time);
  TtTime out;
  int status = eraTaitt(tai.jd1_tai, tai.jd2_tai, &out.jd1_tt, &out.jd2_tt);
  SKYREG_CHECK(status == 0, "eraTaitt status " << status);
  return out;
}

Ut1Time Ut1FromUtc(const UtcTime& time, double dut1_s) {
  SKYREG_REQUIRE(
      std::isfinite(dut1_s) && std::abs(dut1_s) <= 1.0,
      "dUT1 = UT1 - UTC must be within +-1 s (IERS keeps it below 0.9 s), got " << dut1_s << " s");
  Ut1Time out;
  int status = eraUtcut1(time.jd1_utc, time.jd2_utc, dut1_s, &out.jd1_ut1, &out.jd2_ut1);
  SKYREG_REQUIRE(status >= 0,
                 "UTC Julian date " << time.jd1_utc << " + " << time.jd2_utc
                                    << " is not an acceptable UTC date (ERFA)");
  return out;
}

std::vector<std::string> TimeScaleWarnings(const UtcTime& time) {
  std::vector<std::string> warnings;
  int year = 0, month = 0, day = 0;
  double fraction = 0;
  if (eraJd2cal(time.jd1_utc, time.jd2_utc, &year, &month, &day, &fraction) != 0) {
    warnings.push_back("Julian date " + std::to_string(time.jd1_utc + time.jd2_utc) +
                       " has no calendar date (ERFA)");
    return warnings;
  }
  double dat_s = 0;
  const int status = eraDat(year, month, day, fraction, &dat_s);
  if (status == 1 && year < kFirstUtcYear) {
    warnings.push_back(
        "date " + FormatIsoUtc(time, 0) +
        " is before 1960, when UTC began: the time is taken as UT (mean solar time, = UT1 to "
        "the clock's accuracy) and TT as UT + 32.184 s (the true TT - UT1 is Delta T, e.g. "
        "+10 s in 1910); the effect on star places is below 1 mas, the time's own error "
        "(15 arcsec of hour angle per second) is what matters");
  } else if (status == 1) {
    warnings.push_back("date " + FormatIsoUtc(time, 0) +
                       " is beyond ERFA's leap-second table (dubious year): leap seconds "
                       "announced after the table would be missing, ~1 s of UTC each");
  }
  return warnings;
}

double JulianEpochTt(const UtcTime& time) {
  TtTime tt = TtFromUtc(time);
  return eraEpj(tt.jd1_tt, tt.jd2_tt);
}

UtcTime AddSeconds(const UtcTime& time, double seconds) {
  SKYREG_REQUIRE(std::isfinite(seconds), "AddSeconds: seconds must be finite");
  TaiTime tai = TaiFromUtc(time);
  tai.jd2_tai += seconds / kSecondsPerDay;
  return UtcFromTai(tai);
}

double SecondsBetween(const UtcTime& from, const UtcTime& to) {
  TaiTime a = TaiFromUtc(from);
  TaiTime b = TaiFromUtc(to);
  return ((b.jd1_tai - a.jd1_tai) + (b.jd2_tai - a.jd2_tai)) * kSecondsPerDay;
}

}  // namespace skyreg
