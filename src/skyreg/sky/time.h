// skyreg/sky/time.h: UTC instants and their conversion to the other time scales (through ERFA).
//
// Every instant is an ERFA two-part Julian date (jd1 + jd2, split anywhere; the usual split is
// jd1 = whole days, jd2 = fraction) named for its time scale. UTC is ERFA's "quasi-JD" UTC:
// on a leap-second day the day fraction stretches over 86401 s, so arithmetic on UTC Julian
// dates is not SI-second arithmetic: use AddSeconds()/SecondsBetween(), which go through TAI.
//
// Scales (IAU conventions, ERFA implementation):
//   UTC  input scale of the project (ISO 8601 on the command line and in rig files).
//   TAI  = UTC + leap seconds (eraUtctai; ERFA's built-in leap-second table, eraDat).
//   TT   = TAI + 32.184 s (eraTaitt). Used for precession-nutation, ephemerides, epochs; TDB
//        differs from TT by < 2 ms, which is negligible for everything in skyreg.
//   UT1  = UTC + dUT1 (eraUtcut1); dUT1 from IERS Bulletin A/B, |dUT1| < 0.9 s, default 0.
//        dUT1 = 0.1 s moves the sky by 1.5 arcsec in hour angle.
// Validity: years 1800..9999 are accepted. Two ranges are approximations, which
// TimeScaleWarnings() reports (ERFA's "dubious year" status) so that callers can show them:
//   Before 1960 (old photographic plates) UTC did not exist. The time given is taken as UT
//   (Greenwich mean time as observatories kept it, = UT1 to the clock's own accuracy; give
//   dUT1 = 0), and ERFA's convention TAI - UTC = 0 makes TT = UT + 32.184 s where the truth is
//   TT = UT1 + Delta T (Delta T: -3 s in 1900, +10 s in 1910, +24 s in 1930, +29 s in 1950;
//   Morrison & Stephenson). The TT error, at most ~35 s after 1800, moves precession,
//   nutation, aberration and the proper-motion epoch by < 1 mas (sky_astropy_test measures it
//   against astropy with the true Delta T); what limits old plates is the recorded time
//   itself (1 s of UT = 15 arcsec of hour angle).
//   More than a few years after the leap-second table's last entry (ERFA's table), a leap
//   second announced later would be missing: up to ~1 s of UTC per leap second.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace skyreg {

struct UtcTime {
  double jd1_utc = 0;  // two-part quasi Julian date, UTC
  double jd2_utc = 0;
};

struct TaiTime {
  double jd1_tai = 0;  // two-part Julian date, TAI
  double jd2_tai = 0;
};

struct TtTime {
  double jd1_tt = 0;  // two-part Julian date, TT
  double jd2_tt = 0;
};

struct Ut1Time {
  double jd1_ut1 = 0;  // two-part Julian date, UT1
  double jd2_ut1 = 0;
};

// Parses an ISO 8601 UTC instant: "YYYY-MM-DDTHH:MM:SS[.fff...]" followed by "Z" or "+00:00".
// Fractional seconds of any length; second 60 only on a leap-second day. Anything else (no
// zone, another offset, a date without a time, out-of-range fields) throws InputError naming
// the text and the expected form.
UtcTime ParseIsoUtc(std::string_view text);

// Time scales an instant may be given in (FITS TIMESYS, FITS 4.0 section 9.2.1), converted to
// UTC through ERFA: TAI (= UTC + leap seconds), TT (= TAI + 32.184 s; TDT and ET are its old
// names; TDB, within 2 ms of TT, is taken as TT), GPS (= TAI - 19 s), UT1 (= UTC + dUT1; "UT"
// is taken as UT1, as before 1960).
enum class TimeScale { kUtc, kTai, kTt, kGps, kUt1 };
// The scale a TIMESYS value names (case-insensitive), or nullopt for one skyreg does not convert
// (e.g. "LOCAL", "TCG", "TCB").
std::optional<TimeScale> TimeScaleFromName(std::string_view name);
const char* TimeScaleName(TimeScale scale);
// "YYYY-MM-DDTHH:MM:SS[.fff]" read on `scale` (no zone designator; for kUtc as ParseIsoUtc, which
// needs one), as a UTC instant. `dut1_s` (UT1 - UTC) is used only for kUt1. Years 1960..9999
// (1800..9999 for UT1/UTC). Throws InputError naming the text.
UtcTime ParseIsoInScale(std::string_view text, TimeScale scale, double dut1_s = 0);
// A modified Julian date (JD - 2400000.5, days of 86400 s on the scale's own clock; a UTC MJD is
// read as the clock reading, as FITS MJD-OBS is) on `scale`, as a UTC instant.
UtcTime UtcFromMjdInScale(double mjd, TimeScale scale, double dut1_s = 0);

// Formats as "YYYY-MM-DDTHH:MM:SS.fffZ" with `decimals` (0..9) digits of seconds, rounded
// (eraD2dtf; leap seconds print as :60).
std::string FormatIsoUtc(const UtcTime& time, int decimals = 3);

// A UTC instant from calendar fields (eraDtf2d); throws InputError for invalid fields.
UtcTime UtcFromCalendar(int year, int month, int day, int hour, int minute, double second);

TaiTime TaiFromUtc(const UtcTime& time);
UtcTime UtcFromTai(const TaiTime& time);
TtTime TtFromUtc(const UtcTime& time);
// dut1_s = UT1 - UTC in seconds (IERS); throws InputError when |dut1_s| > 1.
Ut1Time Ut1FromUtc(const UtcTime& time, double dut1_s);

// The approximations that apply to `time` (empty for 1960 up to the leap-second table's
// horizon): ERFA's "dubious year" status of eraDat, as sentences for a user (see Validity).
std::vector<std::string> TimeScaleWarnings(const UtcTime& time);

// Julian epoch of the instant on the TT scale (e.g. 2016.93 for 2016-12-07), as used for
// proper motion (eraEpj).
double JulianEpochTt(const UtcTime& time);

// The instant `seconds` SI seconds later (leap-second aware: via TAI).
UtcTime AddSeconds(const UtcTime& time, double seconds);
// Elapsed SI seconds from `from` to `to` (positive when `to` is later).
double SecondsBetween(const UtcTime& from, const UtcTime& to);

}  // namespace skyreg
