#include "skyreg/sky/time.h"

#include <gtest/gtest.h>

#include <string>

#include "skyreg/util/error.h"

namespace skyreg {
namespace {

// One millisecond as a fraction of a day: the tolerance for Julian dates built from
// second-resolution calendar fields (a double JD near 2.46e6 resolves ~40 us; two-part keeps
// far more, 1 ms leaves room for any split).
constexpr double kMillisecondDays = 1e-3 / 86400.0;

double Jd(const UtcTime& t) { return t.jd1_utc + t.jd2_utc; }

TEST(ParseIsoUtc, ZuluAndZeroOffsetAreTheSameInstant) {
  // 2016-12-07 0h UTC is JD 2457729.5 (JD 2457754.5 = 2017-01-01, 25 days later); 15:09:29 is
  // 54569 s into the day.
  const double expected = 2457729.5 + 54569.0 / 86400.0;
  EXPECT_NEAR(Jd(ParseIsoUtc("2016-12-07T15:09:29Z")), expected, kMillisecondDays);
  EXPECT_NEAR(Jd(ParseIsoUtc("2016-12-07T15:09:29+00:00")), expected, kMillisecondDays);
}

TEST(ParseIsoUtc, KeepsFractionalSeconds) {
  UtcTime a = ParseIsoUtc("2020-03-01T00:00:00Z");
  UtcTime b = ParseIsoUtc("2020-03-01T00:00:00.123456Z");
  // 0.123456 s to 1 microsecond: the two-part date keeps sub-microsecond resolution.
  EXPECT_NEAR(SecondsBetween(a, b), 0.123456, 1e-6);
}

TEST(ParseIsoUtc, AcceptsTheLeapSecond) {
  // 2016-12-31T23:59:60 existed (the leap second before 2017); 2017-01-01T00:00:00 came 1.5 s
  // after 23:59:59.5.
  UtcTime leap = ParseIsoUtc("2016-12-31T23:59:60.5Z");
  UtcTime next = ParseIsoUtc("2017-01-01T00:00:00Z");
  EXPECT_NEAR(SecondsBetween(leap, next), 0.5, 1e-6);
  EXPECT_THROW(ParseIsoUtc("2016-12-30T23:59:60Z"), InputError);  // not a leap-second day
}

TEST(ParseIsoUtc, RejectsOtherFormsWithAClearMessage) {
  for (const char* bad : {"2016-12-07T15:09:29",
                          "2016-12-07T15:09:29+01:00",
                          "2016-12-07 15:09:29Z",
                          "2016-12-07T15:09Z",
                          "2016-12-07",
                          "2016-13-07T15:09:29Z",
                          "2016-02-30T00:00:00Z",
                          "2016-12-07T24:00:00Z",
                          "2016-12-07T15:09:29.Z",
                          "2016-12-07T15:09:29zz",
                          "",
                          "1799-12-31T00:00:00Z",
                          "2016-12-07T15:09:29Z "}) {
    try {
      ParseIsoUtc(bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const InputError& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find(std::string("'") + bad + "'"), std::string::npos) << message;
    }
  }
}

TEST(FormatIsoUtc, RoundTripsAndRounds) {
  EXPECT_EQ(FormatIsoUtc(ParseIsoUtc("2016-12-07T15:09:29Z")), "2016-12-07T15:09:29.000Z");
  EXPECT_EQ(FormatIsoUtc(ParseIsoUtc("2016-12-07T15:09:29.9996Z"), 3), "2016-12-07T15:09:30.000Z");
  EXPECT_EQ(FormatIsoUtc(ParseIsoUtc("2016-12-31T23:59:60.25Z"), 2), "2016-12-31T23:59:60.25Z");
  EXPECT_EQ(FormatIsoUtc(ParseIsoUtc("2000-01-01T12:00:00Z"), 0), "2000-01-01T12:00:00Z");
}

TEST(TimeScales, TtMinusUtcFollowsTheLeapSeconds) {
  // TT - UTC = 32.184 s + (TAI - UTC); TAI - UTC was 36 s in late 2016 and 37 s from 2017
  // (IERS Bulletin C 52).
  for (auto [iso, tt_minus_utc_s] :
       {std::pair{"2016-12-07T15:09:29Z", 68.184}, std::pair{"2017-06-01T00:00:00Z", 69.184}}) {
    UtcTime utc = ParseIsoUtc(iso);
    TtTime tt = TtFromUtc(utc);
    const double diff_s = ((tt.jd1_tt - utc.jd1_utc) + (tt.jd2_tt - utc.jd2_utc)) * 86400.0;
    // 1 us: the leap-second table gives exact integers; the rest is double rounding.
    EXPECT_NEAR(diff_s, tt_minus_utc_s, 1e-6) << iso;
    TaiTime tai = TaiFromUtc(utc);
    EXPECT_NEAR(((tt.jd1_tt - tai.jd1_tai) + (tt.jd2_tt - tai.jd2_tai)) * 86400.0, 32.184, 1e-6);
  }
}

TEST(TimeScales, Ut1IsUtcPlusDut1) {
  UtcTime utc = ParseIsoUtc("2016-12-07T15:09:29Z");
  Ut1Time ut1 = Ut1FromUtc(utc, -0.45);
  EXPECT_NEAR(((ut1.jd1_ut1 - utc.jd1_utc) + (ut1.jd2_ut1 - utc.jd2_utc)) * 86400.0,
              -0.45,
              1e-6);  // 1 us: double rounding only
  EXPECT_THROW(Ut1FromUtc(utc, 1.5), InputError);
}

TEST(TimeScales, J2000IsNoonTt) {
  // J2000.0 = 2000-01-01 12:00:00 TT = 11:58:55.816 UTC (TT - UTC = 64.184 s then).
  // 1e-9 yr = 32 ms: the tolerance of a 1 ms instant expressed in years, with margin.
  EXPECT_NEAR(JulianEpochTt(ParseIsoUtc("2000-01-01T11:58:55.816Z")), 2000.0, 1e-9);
}

TEST(TimeScales, AddSecondsCountsTheLeapSecond) {
  UtcTime before = ParseIsoUtc("2016-12-31T23:59:59Z");
  EXPECT_EQ(FormatIsoUtc(AddSeconds(before, 1.0)), "2016-12-31T23:59:60.000Z");
  EXPECT_EQ(FormatIsoUtc(AddSeconds(before, 2.0)), "2017-01-01T00:00:00.000Z");
  EXPECT_NEAR(SecondsBetween(before, ParseIsoUtc("2017-01-01T00:00:01Z")), 3.0, 1e-6);
}

}  // namespace
}  // namespace skyreg

namespace skyreg {
namespace {

TEST(TimeScales, DatesBefore1960AreUtWithAWarning) {
  // The M44 plate of ../shared/data/real: 1910-04-01. ERFA's pre-UTC convention TAI - UTC = 0
  // gives TT - UT = 32.184 s exactly, and the time warns (never prints).
  const UtcTime plate = ParseIsoUtc("1910-04-01T02:00:00Z");
  const TtTime tt = TtFromUtc(plate);
  EXPECT_NEAR(((tt.jd1_tt - plate.jd1_utc) + (tt.jd2_tt - plate.jd2_utc)) * 86400.0, 32.184, 1e-6);
  const std::vector<std::string> warnings = TimeScaleWarnings(plate);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("before 1960"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[0].find("1910-04-01T02:00:00Z"), std::string::npos) << warnings[0];
  // 1910.25 as a Julian epoch: 1910-04-01 is day 90 of the year.
  EXPECT_NEAR(JulianEpochTt(plate), 1910.0 + 90.08 / 365.25, 0.01);
  EXPECT_TRUE(TimeScaleWarnings(ParseIsoUtc("2016-12-07T15:09:29Z")).empty());
  // Far beyond the leap-second table: the other "dubious year".
  const std::vector<std::string> future = TimeScaleWarnings(ParseIsoUtc("2200-01-01T00:00:00Z"));
  ASSERT_EQ(future.size(), 1u);
  EXPECT_NE(future[0].find("leap-second table"), std::string::npos) << future[0];
  EXPECT_THROW(ParseIsoUtc("1799-12-31T23:59:59Z"), InputError);
  EXPECT_NO_THROW(ParseIsoUtc("1800-01-01T00:00:00Z"));
}

}  // namespace
}  // namespace skyreg
