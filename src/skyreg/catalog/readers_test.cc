// CDS, CSV and KStars-binary readers on the fixtures in testdata/ (written by make_fixtures.py
// in the exact formats, with published catalogue values), and their error reports.
#include "skyreg/catalog/readers.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "skyreg/catalog/catalog.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using ::testing::HasSubstr;

std::filesystem::path Fixture(const std::string& name) {
  return std::filesystem::path(SKYREG_SOURCE_DIR) / "src/skyreg/catalog/testdata" / name;
}

// Writes `text` to a temporary file and returns its path.
std::filesystem::path TempFile(const std::string& name, const std::string& text) {
  const std::filesystem::path path = std::filesystem::path(::testing::TempDir()) / name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

// The fixture with line `line_number` (1-based) passed through `edit`.
std::string EditedFixture(const std::string& name, int line_number,
                          void (*edit)(std::string& line)) {
  std::string text = ReadFileToString(Fixture(name));
  std::string out;
  int n = 0;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    std::string line = text.substr(start, end - start);
    if (++n == line_number) edit(line);
    out += line + "\n";
    start = end + 1;
  }
  return out;
}

// Expects InputError whose message contains every piece.
template <typename F>
void ExpectInputError(F f, std::initializer_list<std::string> pieces) {
  try {
    f();
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    for (const std::string& p : pieces) EXPECT_THAT(e.what(), HasSubstr(p));
  }
}

double Deg(double rad) { return rad * kRadToDeg; }

TEST(HipparcosMain, FixtureValues) {
  const std::vector<Star> stars = ReadHipparcosMain(Fixture("hip_main.dat"));
  ASSERT_EQ(stars.size(), 7u);
  const Star& sirius = stars[0];
  // I/239 HIP 32349: RAdeg 101.28854105, DEdeg -16.71314306 (J1991.25), Plx 379.21, pmRA
  // -546.01, pmDE -1223.08, B-V 0.009, Hp -1.0876 (the fixture's numbers, parsed exactly).
  EXPECT_EQ(sirius.id, "HIP 32349");
  EXPECT_EQ(sirius.source, "hip1");
  EXPECT_NEAR(Deg(sirius.ra_rad), 101.28854105, 1e-12);
  EXPECT_NEAR(Deg(sirius.dec_rad), -16.71314306, 1e-12);
  EXPECT_DOUBLE_EQ(sirius.epoch_jyear, 1991.25);
  EXPECT_DOUBLE_EQ(sirius.parallax_mas, 379.21);
  EXPECT_DOUBLE_EQ(sirius.pmra_masyr, -546.01);
  EXPECT_DOUBLE_EQ(sirius.pmdec_masyr, -1223.08);
  EXPECT_DOUBLE_EQ(sirius.color_bv, 0.009);
  EXPECT_DOUBLE_EQ(sirius.mag, -1.0876);  // Hp, not V (-1.44)
  EXPECT_TRUE(sirius.has_proper_motion && sirius.has_parallax);
  // No astrometric solution: position from RAhms/DEdms "12 00 00.00" "-45 30 00.0", mag from V.
  const Star& blank = stars[5];
  EXPECT_NEAR(Deg(blank.ra_rad), 180.0, 1e-12);
  EXPECT_NEAR(Deg(blank.dec_rad), -45.5, 1e-12);
  EXPECT_FALSE(blank.has_proper_motion || blank.has_parallax);
  EXPECT_DOUBLE_EQ(blank.mag, 10.50);
  EXPECT_TRUE(std::isnan(blank.color_bv));
  // A negative Hipparcos parallax is not a usable parallax.
  EXPECT_FALSE(stars[6].has_parallax);
  EXPECT_EQ(stars[6].parallax_mas, 0.0);
}

TEST(HipparcosMain, ErrorsNameFileLineAndField) {
  ExpectInputError(
      [] {
        ReadHipparcosMain(TempFile("hip_bad_plx.dat",
                                   EditedFixture("hip_main.dat", 3, [](std::string& l) {
                                     l.replace(79, 7, "  2.4x3");  // Plx, bytes 80-86
                                   })));
      },
      {"hip_bad_plx.dat:3", "Plx"});
  ExpectInputError(
      [] {
        ReadHipparcosMain(TempFile("hip_short.dat",
                                   EditedFixture("hip_main.dat", 2,
                                                 [](std::string& l) { l.resize(200); })));
      },
      {"hip_short.dat:2", "at least 281 bytes"});
}

TEST(Hipparcos2, FixtureValues) {
  const std::vector<Star> stars = ReadHipparcos2(Fixture("hip2.dat"));
  ASSERT_EQ(stars.size(), 4u);
  const Star& vega = stars[3];
  // I/311 HIP 91262: Plx 130.23, pmRA 200.94, pmDE 286.23, Hp 0.0868; the fixture stores
  // RA/Dec in radians with 10 decimals (5e-11 rad = 1e-5").
  EXPECT_EQ(vega.id, "HIP 91262");
  EXPECT_EQ(vega.source, "hip2");
  EXPECT_NEAR(Deg(vega.ra_rad), 279.23410163, 1e-8);
  EXPECT_NEAR(Deg(vega.dec_rad), 38.78299453, 1e-8);
  EXPECT_DOUBLE_EQ(vega.epoch_jyear, 1991.25);
  EXPECT_DOUBLE_EQ(vega.parallax_mas, 130.23);
  EXPECT_DOUBLE_EQ(vega.pmra_masyr, 200.94);
  EXPECT_DOUBLE_EQ(vega.pmdec_masyr, 286.23);
  EXPECT_DOUBLE_EQ(vega.mag, 0.0868);
  EXPECT_DOUBLE_EQ(vega.color_bv, -0.001);
}

TEST(Hipparcos2, ErrorsNameFileLineAndField) {
  ExpectInputError(
      [] {
        ReadHipparcos2(TempFile("hip2_bad.dat", EditedFixture("hip2.dat", 4, [](std::string& l) {
                                  l.replace(129, 7, "       ");  // Hpmag blank
                                })));
      },
      {"hip2_bad.dat:4", "Hpmag"});
}

TEST(Tycho2, FixtureValues) {
  const std::vector<Star> stars = ReadTycho2(Fixture("tycho2_catalog.dat"));
  ASSERT_EQ(stars.size(), 4u);
  // TYC 1-8-1, the first record of catalog.dat: mean position 2.31750494, 2.23184345 (J2000),
  // pm -16.3, -9.0 mas/yr, BT = VT = 12.146 so V = 12.146 and B-V = 0.
  const Star& t = stars[0];
  EXPECT_EQ(t.id, "TYC 1-8-1");
  EXPECT_EQ(t.source, "tycho2");
  EXPECT_NEAR(Deg(t.ra_rad), 2.31750494, 1e-12);
  EXPECT_NEAR(Deg(t.dec_rad), 2.23184345, 1e-12);
  EXPECT_DOUBLE_EQ(t.epoch_jyear, 2000.0);
  EXPECT_DOUBLE_EQ(t.pmra_masyr, -16.3);
  EXPECT_DOUBLE_EQ(t.pmdec_masyr, -9.0);
  EXPECT_NEAR(t.mag, 12.146, 1e-12);
  EXPECT_NEAR(t.color_bv, 0.0, 1e-12);
  // Polaris: BT 2.756, VT 2.067 -> V = 2.067 - 0.090 * 0.689 = 2.00499, B-V = 0.58565
  // (ReadMe note 7), hand-computed.
  EXPECT_EQ(stars[1].id, "TYC 4628-237-1");
  EXPECT_NEAR(stars[1].mag, 2.00499, 1e-9);
  EXPECT_NEAR(stars[1].color_bv, 0.58565, 1e-9);
  // pflag X: observed position at epoch 1990 + (1.55 + 1.61) / 2, no motion, VT only.
  const Star& x = stars[2];
  EXPECT_NEAR(Deg(x.ra_rad), 120.5, 1e-12);
  EXPECT_NEAR(x.epoch_jyear, 1991.58, 1e-9);
  EXPECT_FALSE(x.has_proper_motion);
  EXPECT_DOUBLE_EQ(x.mag, 11.320);
  EXPECT_TRUE(std::isnan(x.color_bv));
  EXPECT_DOUBLE_EQ(stars[3].mag, 12.870);  // BT only
}

TEST(Tycho2, ErrorsNameFileLineAndField) {
  ExpectInputError(
      [] {
        ReadTycho2(TempFile("tyc_bad.dat", EditedFixture("tycho2_catalog.dat", 2,
                                                         [](std::string& l) { l[13] = 'Q'; })));
      },
      {"tyc_bad.dat:2", "pflag"});
  ExpectInputError(
      [] {
        ReadTycho2(TempFile("tyc_nomag.dat",
                            EditedFixture("tycho2_catalog.dat", 3, [](std::string& l) {
                              l.replace(123, 6, "      ");  // the only magnitude, VT
                            })));
      },
      {"tyc_nomag.dat:3", "neither BTmag"});
}

TEST(StarCsv, GenericColumnsAnyCase) {
  const std::vector<Star> stars = ReadStarCsv(Fixture("stars.csv"));
  ASSERT_EQ(stars.size(), 3u);
  EXPECT_EQ(stars[0].id, "HIP 32349");
  EXPECT_EQ(stars[0].name, "Sirius");
  EXPECT_EQ(stars[0].source, "csv");
  EXPECT_NEAR(Deg(stars[0].ra_rad), 101.28715533, 1e-12);
  EXPECT_DOUBLE_EQ(stars[0].pmdec_masyr, -1223.07);
  EXPECT_DOUBLE_EQ(stars[0].epoch_jyear, 2000.0);
  EXPECT_EQ(stars[1].name, "Betelgeuse, alpha Ori");  // quoted comma
  EXPECT_DOUBLE_EQ(stars[1].color_bv, 1.85);
  EXPECT_FALSE(stars[2].has_proper_motion);  // empty pm / parallax cells
  EXPECT_FALSE(stars[2].has_parallax);
}

TEST(StarCsv, GaiaArchiveNames) {
  const std::vector<Star> stars = ReadStarCsv(Fixture("gaia.csv"));
  ASSERT_EQ(stars.size(), 2u);
  // Barnard's star, Gaia DR3 4472832130942575872: parallax 546.976 mas, pmdec 10362.39 mas/yr.
  EXPECT_EQ(stars[0].id, "Gaia 4472832130942575872");
  EXPECT_EQ(stars[0].source, "gaia");
  EXPECT_DOUBLE_EQ(stars[0].epoch_jyear, 2016.0);
  EXPECT_DOUBLE_EQ(stars[0].mag, 8.193557);
  EXPECT_NEAR(stars[0].parallax_mas, 546.975939730948, 1e-9);
  EXPECT_NEAR(stars[0].pmdec_masyr, 10362.394206546573, 1e-9);
  EXPECT_EQ(stars[1].id, "Gaia 4472832130942575873");  // quoted id
  EXPECT_FALSE(stars[1].has_proper_motion);
}

TEST(StarCsv, Errors) {
  ExpectInputError([] { ReadStarCsv(TempFile("nomag.csv", "ra,dec,v\n1,2,3\n")); },
                   {"nomag.csv:1", "no 'mag"});
  ExpectInputError([] { ReadStarCsv(TempFile("short.csv", "ra,dec,mag\n1,2,3\n4,5\n")); },
                   {"short.csv:3", "expected 3"});
  ExpectInputError([] { ReadStarCsv(TempFile("badnum.csv", "ra,dec,mag\n1,2,3\n4,5,x6\n")); },
                   {"badnum.csv:3 mag"});
  ExpectInputError([] { ReadStarCsv(TempFile("emptyra.csv", "ra,dec,mag\n,2,3\n")); },
                   {"emptyra.csv:2 ra", "empty"});
  ExpectInputError([] { ReadStarCsv(TempFile("dec.csv", "ra,dec,mag\n10,95,3\n")); },
                   {"dec.csv:2", "out of range"});
  ExpectInputError([] { ReadStarCsv(TempFile("quote.csv", "ra,dec,mag\n\"10,5,3\n")); },
                   {"quote.csv:2", "quote"});
  ExpectInputError([] { ReadStarCsv(TempFile("header.csv", "ra,dec,mag\n")); }, {"no star rows"});
}

TEST(KStarsBinaryFixture, ReadsRecordsAndNames) {
  const std::vector<Star> stars = ReadKStarsBinary(Fixture("kstars_binary/namedstars.dat"));
  ASSERT_EQ(stars.size(), 3u);
  // Sirius record: RA 6.752569 h*1e6, Dec -16.71314 deg*1e5, pm -546.0/-1223.1, plx 379.2.
  EXPECT_EQ(stars[0].name, "Sirius");
  EXPECT_EQ(stars[0].id, "HD 48915");
  EXPECT_NEAR(Deg(stars[0].ra_rad), 6.752569 * 15, 1e-9);
  EXPECT_NEAR(Deg(stars[0].dec_rad), -16.71314, 1e-9);
  EXPECT_DOUBLE_EQ(stars[0].pmra_masyr, -546.0);
  EXPECT_DOUBLE_EQ(stars[0].pmdec_masyr, -1223.1);
  EXPECT_DOUBLE_EQ(stars[0].parallax_mas, 379.2);
  EXPECT_DOUBLE_EQ(stars[0].mag, -1.44);
  EXPECT_DOUBLE_EQ(stars[0].epoch_jyear, 1991.25);
  EXPECT_EQ(stars[2].name, "Polaris");
  EXPECT_DOUBLE_EQ(stars[2].color_bv, 0.64);
}

TEST(KStarsBinaryFixture, TruncatedFileIsAnError) {
  std::string bytes = ReadFileToString(Fixture("kstars_binary/namedstars.dat"));
  ExpectInputError(
      [&] { ReadKStarsBinary(TempFile("trunc_named.dat", bytes.substr(0, bytes.size() - 5))); },
      {"trunc_named.dat", "records ending at byte"});
  std::string bad_tag = bytes;
  bad_tag[124] = 'X';
  ExpectInputError([&] { ReadKStarsBinary(TempFile("tag_named.dat", bad_tag)); },
                   {"tag_named.dat", "endianness"});
}

TEST(LoadCatalog, EveryFixtureThroughAutoDetection) {
  struct Case {
    const char* file;
    CatalogFormat format;
    size_t count;
    const char* band;
  };
  for (const Case& c : {Case{"kstars_stars.dat", CatalogFormat::kKStarsText, 11, "V"},
                        Case{"kstars_binary/namedstars.dat", CatalogFormat::kKStarsBinary, 3, "V"},
                        Case{"hip_main.dat", CatalogFormat::kHipparcosMain, 7, "Hp"},
                        Case{"hip2.dat", CatalogFormat::kHipparcos2, 4, "Hp"},
                        Case{"tycho2_catalog.dat", CatalogFormat::kTycho2, 4, "V"},
                        Case{"stars.csv", CatalogFormat::kCsv, 3, "mag"},
                        Case{"gaia.csv", CatalogFormat::kCsv, 2, "G"}}) {
    SCOPED_TRACE(c.file);
    const Catalog catalog = LoadCatalog(Fixture(c.file));
    EXPECT_EQ(catalog.Info().format, c.format);
    EXPECT_EQ(catalog.size(), c.count);
    EXPECT_EQ(catalog.Info().mag_band, c.band);
  }
}

}  // namespace
}  // namespace skyreg
