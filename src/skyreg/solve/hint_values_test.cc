// The one hints reader (solve/hints.h): CLI text and JSON give the same hints, every value is
// parsed strictly, and the caller's hints win over a FITS header's field by field.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "skyreg/image/image_io.h"
#include "skyreg/solve/hints.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

TEST(HintsReader, TextAndJsonGiveTheSameHints) {
  const SolveHints t = HintsFromText({{"--site", "116.4075,39.904,50"},
                                      {"--time", "2016-12-07T15:09:29Z"},
                                      {"--pointing-azel", "146.3578, 43.5525, -24.3"},
                                      {"focal_mm", "400"},
                                      {"--pixel-um", "6.5"},
                                      {"--pressure-hpa", "1010"},
                                      {"--humidity", "0.25"},
                                      {"--dut1-s", "-0.2"}});
  const SolveHints j = HintsFromJson({{"site", {116.4075, 39.904, 50}},
                                      {"time", "2016-12-07T15:09:29Z"},
                                      {"pointing_azel", {146.3578, 43.5525, -24.3}},
                                      {"focal_mm", 400},
                                      {"pixel_um", 6.5},
                                      {"pressure_hpa", 1010},
                                      {"humidity", 0.25},
                                      {"dut1_s", -0.2}},
                                     "night.txt:3 manifest hints");
  for (const SolveHints* h : {&t, &j}) {
    ASSERT_TRUE(h->site && h->time && h->mount && h->focal_mm && h->pixel_um);
    EXPECT_DOUBLE_EQ(h->site->lat_rad, 39.904 * M_PI / 180);
    EXPECT_DOUBLE_EQ(h->site->height_m, 50);
    EXPECT_DOUBLE_EQ(h->mount->roll_rad, -24.3 * M_PI / 180);
    EXPECT_EQ(*h->focal_mm, 400);
    EXPECT_EQ(h->weather.pressure_hpa, 1010);
    EXPECT_EQ(h->weather.relative_humidity, 0.25);
    EXPECT_EQ(h->earth_orientation.dut1_s, -0.2);
    EXPECT_FALSE(h->equatorial);
  }
  EXPECT_EQ(FormatIsoUtc(*t.time), FormatIsoUtc(*j.time));
  EXPECT_EQ(t.site_source, "--site");
  EXPECT_EQ(t.focal_source, "--focal-mm");
  EXPECT_EQ(j.site_source, "night.txt:3 manifest hints");
}

TEST(HintsReader, ValuesAreParsedStrictlyAndNamed) {
  for (const char* bad : {"inf", "1e400", "0x1p3", "400mm", "", "-5", "0"}) {
    try {
      HintsFromText({{"--focal-mm", bad}});
      ADD_FAILURE() << "accepted " << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--focal-mm"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(HintsFromText({{"--site", "1,2"}}), InputError);
  EXPECT_THROW(HintsFromText({{"--site", "10,95,0"}}), InputError);
  EXPECT_THROW(HintsFromText({{"--pointing-azel", "1,2,3"}, {"--pointing-radec", "1,2,3"}}), InputError);
  EXPECT_THROW(HintsFromText({{"--focal", "400"}}), InputError);
  EXPECT_THROW(HintsFromJson({{"foca_mm", 400}}, "m"), InputError);
  EXPECT_THROW(HintsFromJson({{"focal_mm", "400"}}, "m"), InputError);
  EXPECT_THROW(HintsFromJson({{"site", {1, 2}}}, "m"), InputError);
  EXPECT_THROW(HintsFromJson({{"site", {1, "2", 3}}}, "m"), InputError);
  EXPECT_THROW(HintsFromJson({{"humidity", 1.5}}, "m"), InputError);
  EXPECT_THROW(HintsFromJson(nlohmann::json::array(), "m"), InputError);
  EXPECT_FALSE(HintsFromJson(nullptr, "m").site);
  try {
    HintsFromJson({{"pixel_um", -1}}, "night.txt:7 manifest hints");
    ADD_FAILURE();
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("night.txt:7"), std::string::npos) << m;
    EXPECT_NE(m.find("pixel_um"), std::string::npos) << m;
  }
}

TEST(HintsReader, CallerWinsOverTheFitsHeaderFieldByField) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "skyreg_hints_reader_test";
  std::filesystem::create_directories(dir);
  const std::filesystem::path fits = dir / "h.fits";
  WriteFitsF32(fits, Image(16, 16, 1.0f),
               {{"FOCALLEN", 400.0, ""}, {"XPIXSZ", 6.5, ""}, {"DATE-OBS", std::string("2016-12-07T15:09:29"), ""}});
  const SolveHints caller = HintsFromText({{"--focal-mm", "393"}});
  const SolveHints h = HintsForImageFile(caller, fits);
  ASSERT_TRUE(h.focal_mm && h.pixel_um && h.time);
  EXPECT_EQ(*h.focal_mm, 393);  // the caller's
  EXPECT_EQ(h.focal_source, "--focal-mm");
  EXPECT_EQ(*h.pixel_um, 6.5);  // the header's
  EXPECT_NE(h.pixel_source.find("XPIXSZ"), std::string::npos) << h.pixel_source;
  EXPECT_EQ(FormatIsoUtc(*h.time), FormatIsoUtc(ParseIsoUtc("2016-12-07T15:09:29Z")));
  // A file that is not FITS carries no hints.
  const std::filesystem::path png = dir / "h.png";
  WritePng16(png, Image(16, 16, 1.0f));
  EXPECT_FALSE(HintsForImageFile(caller, png).pixel_um);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace skyreg
