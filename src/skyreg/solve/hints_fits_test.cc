// FITS header hints as headers come (solve/hints_fits.cc, issue 21 section 4): the legacy time
// forms against astropy.time, and every unreadable card a warning naming it, that hint dropped.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "skyreg/image/image_io.h"
#include "skyreg/solve/hints.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

FitsKeyword Text(const char* key, const char* value) { return {key, value, "", true}; }
FitsKeyword Number(const char* key, const char* value) { return {key, value, "", false}; }

SolveHints Read(std::vector<FitsKeyword> keys) {
  return HintsFromFitsHeader(FitsHeader(std::move(keys)), "old.fits");
}

std::string Utc(const SolveHints& h) { return h.time ? FormatIsoUtc(*h.time, 3) : "none"; }

bool AnyWarningHas(const SolveHints& h, const std::string& text) {
  for (const std::string& w : h.warnings) {
    if (w.find(text) != std::string::npos) return true;
  }
  return false;
}

std::string Warnings(const SolveHints& h) {
  std::string all;
  for (const std::string& w : h.warnings) all += w + "\n";
  return all;
}

// Truth: astropy.time (/usr/bin/python3, astropy 5.2):
//   Time('1996-12-07T15:09:29.5', scale='utc').isot        = '1996-12-07T15:09:29.500'
//   Time('1996-12-07T15:09:29', scale='tai').utc.isot      = '1996-12-07T15:08:59.000'
//   Time('1996-12-07T15:09:29', scale='tt').utc.isot       = '1996-12-07T15:08:26.816'
//   (Time('1996-12-07T15:09:29', scale='tai') + 19 s).utc  = '1996-12-07T15:09:18.000' (GPS)
//   Time('1998-12-31T23:59:60.5', scale='utc').isot        = '1998-12-31T23:59:60.500'
//   Time('1955-03-15T21:30:00', scale='utc').isot          = '1955-03-15T21:30:00.000'
//   Time(51179.25, format='mjd', scale='utc').isot         = '1999-01-01T06:00:00.000'
TEST(FitsLegacyTime, EveryFormMatchesAstropy) {
  // dd/mm/yy (FITS before 1999: 19yy) with the time in TIME-OBS, UT or UTC.
  EXPECT_EQ(Utc(Read({Text("DATE-OBS", "07/12/96"), Text("TIME-OBS", "15:09:29.5")})),
            "1996-12-07T15:09:29.500Z");
  EXPECT_EQ(Utc(Read({Text("DATE-OBS", "07/12/96"), Text("UT", "15 09 29.5")})),
            "1996-12-07T15:09:29.500Z");
  EXPECT_EQ(Utc(Read({Text("DATE-OBS", "7/12/96"), Text("UTC", "15:9:29.5")})),
            "1996-12-07T15:09:29.500Z");
  // A date-only ISO DATE-OBS with TIME-OBS.
  EXPECT_EQ(Utc(Read({Text("DATE-OBS", "1996-12-07"), Text("TIME-OBS", "15:09:29.5")})),
            "1996-12-07T15:09:29.500Z");
  // TIMESYS as for the ISO forms.
  EXPECT_EQ(Utc(Read({Text("DATE-OBS", "07/12/96"), Text("TIME-OBS", "15:09:29"),
                      Text("TIMESYS", "TAI")})),
            "1996-12-07T15:08:59.000Z");
  EXPECT_EQ(Utc(Read({Text("DATE-OBS", "07/12/96"), Text("UT", "15 09 29"),
                      Text("TIMESYS", "TT")})),
            "1996-12-07T15:08:26.816Z");
  EXPECT_EQ(Utc(Read({Text("DATE-OBS", "1996-12-07"), Text("TIME-OBS", "15:09:29"),
                      Text("TIMESYS", "GPS")})),
            "1996-12-07T15:09:18.000Z");
  // The leap second at the end of 1998, written the old way.
  EXPECT_EQ(Utc(Read({Text("DATE-OBS", "31/12/98"), Text("TIME-OBS", "23:59:60.5")})),
            "1998-12-31T23:59:60.500Z");
  // A plate from 1955 (UT, before UTC existed: see sky/time.h).
  EXPECT_EQ(Utc(Read({Text("DATE-OBS", "15/03/55"), Text("UT", "21:30:00")})),
            "1955-03-15T21:30:00.000Z");
  // A full DATE-OBS wins over TIME-OBS, as FITS says.
  EXPECT_EQ(Utc(Read({Text("DATE-OBS", "1996-12-07T15:09:29.5"), Text("TIME-OBS", "01:00:00")})),
            "1996-12-07T15:09:29.500Z");
  // The source names the cards.
  EXPECT_EQ(Read({Text("DATE-OBS", "07/12/96"), Text("UT", "15 09 29")}).time_source,
            "FITS DATE-OBS/UT");
}

TEST(FitsLegacyTime, DateIsUsedOnlyWhenNothingElseAndSaysSo) {
  const SolveHints date = Read({Text("DATE", "1999-01-01T06:00:00")});
  EXPECT_EQ(Utc(date), "1999-01-01T06:00:00.000Z");
  EXPECT_EQ(date.time_source, "FITS DATE");
  EXPECT_TRUE(AnyWarningHas(date, "FITS DATE (the date the file was written)")) << Warnings(date);
  const SolveHints legacy = Read({Text("DATE", "01/01/99"), Text("TIME-OBS", "06:00:00")});
  EXPECT_EQ(Utc(legacy), "1999-01-01T06:00:00.000Z");
  // With MJD-OBS (or DATE-OBS) present DATE is not looked at.
  const SolveHints mjd = Read({Text("DATE", "2005-01-01T00:00:00"), Number("MJD-OBS", "51179.25")});
  EXPECT_EQ(Utc(mjd), "1999-01-01T06:00:00.000Z");
  EXPECT_TRUE(mjd.warnings.empty()) << Warnings(mjd);
}

TEST(FitsLegacyTime, AmbiguousAndBadFormsAreWarningsNotRefusals) {
  // Neither order is a date.
  const SolveHints bad = Read({Text("DATE-OBS", "32/13/99"), Text("TIME-OBS", "01:02:03")});
  EXPECT_FALSE(bad.time);
  ASSERT_EQ(bad.warnings.size(), 1u) << Warnings(bad);
  EXPECT_NE(bad.warnings[0].find("DATE-OBS = '32/13/99', TIME-OBS = '01:02:03'"),
            std::string::npos) << bad.warnings[0];
  EXPECT_NE(bad.warnings[0].find("time hint is not used"), std::string::npos) << bad.warnings[0];
  // US order: a date only as mm/dd/yy, which FITS never defined; said, and not guessed.
  const SolveHints us = Read({Text("DATE-OBS", "12/31/99"), Text("TIME-OBS", "01:02:03")});
  EXPECT_FALSE(us.time);
  EXPECT_TRUE(AnyWarningHas(us, "as mm/dd/yy it would be 1999-12-31")) << Warnings(us);
  // A day past the month's end (ERFA's check), a date without a time of day, a bad time.
  EXPECT_FALSE(Read({Text("DATE-OBS", "31/02/99"), Text("UT", "01:02:03")}).time);
  const SolveHints no_time = Read({Text("DATE-OBS", "07/12/96")});
  EXPECT_FALSE(no_time.time);
  EXPECT_TRUE(AnyWarningHas(no_time, "without a time of day")) << Warnings(no_time);
  const SolveHints bad_time = Read({Text("DATE-OBS", "07/12/96"), Text("UT", "15h")});
  EXPECT_FALSE(bad_time.time);
  EXPECT_TRUE(AnyWarningHas(bad_time, "UT = '15h'")) << Warnings(bad_time);
  EXPECT_FALSE(Read({Text("DATE-OBS", "07/12/96"), Text("UT", "25:00:00")}).time);
  EXPECT_FALSE(Read({Text("DATE-OBS", "1996/12/07"), Text("UT", "01:00:00")}).time);
  // An unreadable DATE-OBS falls back to MJD-OBS, with the warning.
  const SolveHints fallback = Read({Text("DATE-OBS", "12/31/99"), Number("MJD-OBS", "51179.25")});
  EXPECT_EQ(Utc(fallback), "1999-01-01T06:00:00.000Z");
  EXPECT_EQ(fallback.warnings.size(), 1u) << Warnings(fallback);
}

TEST(FitsHeaderHints, EachUnreadableCardIsDroppedWithAWarningNamingIt) {
  const std::vector<FitsKeyword> good = {
      Text("DATE-OBS", "2016-12-07T15:09:29"), Text("SITELAT", "+39 54 14.4"),
      Number("SITELONG", "116.4075"), Number("SITEELEV", "50"), Number("OBJCTAZ", "146.3578"),
      Number("OBJCTALT", "43.5525"), Text("OBJCTRA", "05 36 12.81"),
      Text("OBJCTDEC", "-01 12 06.9"), Number("FOCALLEN", "400"), Number("XPIXSZ", "6.5"),
      Number("PRESSURE", "1010")};
  const SolveHints all = Read(good);
  ASSERT_TRUE(all.site && all.time && all.mount && all.equatorial && all.focal_mm && all.pixel_um);
  EXPECT_TRUE(all.warnings.empty()) << Warnings(all);
  // {card, bad value, what the warning shows}; each only drops its own hint.
  struct Case {
    const char* key;
    FitsKeyword bad;
    const char* shown;
  };
  const std::vector<Case> cases = {
      {"DATE-OBS", Text("DATE-OBS", "yesterday"), "DATE-OBS = 'yesterday'"},
      {"SITELAT", Text("SITELAT", "abc"), "SITELAT = 'abc'"},
      {"SITELAT", Number("SITELAT", "95"), "SITELAT = 95"},
      {"SITEELEV", Number("SITEELEV", "1e9"), "SITEELEV = 1e9"},
      {"OBJCTALT", Number("OBJCTALT", "95"), "OBJCTALT = 95"},
      {"OBJCTRA", Text("OBJCTRA", "25 00 00"), "OBJCTRA = '25 00 00'"},
      {"OBJCTDEC", Text("OBJCTDEC", "+91 00 00"), "OBJCTDEC = '+91 00 00'"},
      {"FOCALLEN", Number("FOCALLEN", "0"), "FOCALLEN = 0"},
      {"XPIXSZ", Text("XPIXSZ", "n/a"), "XPIXSZ = 'n/a'"},
      {"PRESSURE", Number("PRESSURE", "-5"), "PRESSURE = -5"},
  };
  for (const Case& c : cases) {
    std::vector<FitsKeyword> keys;
    for (const FitsKeyword& k : good) keys.push_back(k.key == c.key ? c.bad : k);
    const SolveHints h = Read(keys);
    ASSERT_EQ(h.warnings.size(), 1u) << c.shown << "\n" << Warnings(h);
    EXPECT_EQ(h.warnings[0].rfind("old.fits: FITS ", 0), 0u) << h.warnings[0];
    EXPECT_NE(h.warnings[0].find(c.shown), std::string::npos)
        << h.warnings[0];
    const std::string key = c.key;
    EXPECT_EQ(bool(h.time), key != "DATE-OBS") << c.shown;
    EXPECT_EQ(bool(h.site), key != "SITELAT") << c.shown;
    EXPECT_EQ(bool(h.mount), key != "OBJCTALT") << c.shown;
    EXPECT_EQ(bool(h.equatorial), key != "OBJCTRA" && key != "OBJCTDEC") << c.shown;
    EXPECT_EQ(bool(h.focal_mm), key != "FOCALLEN") << c.shown;
    EXPECT_EQ(bool(h.pixel_um), key != "XPIXSZ") << c.shown;
    EXPECT_EQ(h.weather.pressure_hpa, key == "PRESSURE" ? 0 : 1010) << c.shown;
    if (key == "SITEELEV") {
      EXPECT_EQ(h.site->height_m, 0);
    } else if (h.site) {
      EXPECT_EQ(h.site->height_m, 50);
    }
  }
  // An unknown TIMESYS drops the time only (as before).
  std::vector<FitsKeyword> local = good;
  local.push_back(Text("TIMESYS", "LOCAL"));
  const SolveHints l = Read(local);
  EXPECT_FALSE(l.time);
  EXPECT_TRUE(l.site && l.mount && l.focal_mm);
  EXPECT_TRUE(AnyWarningHas(l, "TIMESYS 'LOCAL'")) << Warnings(l);
}

TEST(FitsHeaderHints, AWarningShowsABoundedValue) {
  const std::string long_value(300, '7');
  const SolveHints h = Read({Text("SITELAT", long_value.c_str()), Number("SITELONG", "1")});
  ASSERT_EQ(h.warnings.size(), 1u);
  EXPECT_LT(h.warnings[0].size(), 400u) << h.warnings[0];
  EXPECT_NE(h.warnings[0].find("SITELAT = '777"), std::string::npos) << h.warnings[0];
}

}  // namespace
}  // namespace skyreg
