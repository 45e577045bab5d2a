// KStars readers against the installed Debian kstars-data files (skipped when absent) and a
// small fixture. Ground truth: published SIMBAD ICRS J2000 positions and V magnitudes of famous
// stars, Hipparcos HD cross-identifications, and the record count of stars.dat.
#include <cmath>
#include <filesystem>
#include <map>
#include <iostream>
#include <set>
#include <fstream>
#include <string>

#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "skyreg/catalog/catalog.h"
#include "skyreg/catalog/readers.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

const std::filesystem::path kStarsDat = "/usr/share/kstars/stars.dat";
const std::filesystem::path kNamedStars = "/usr/share/kstars/namedstars.dat";
const std::filesystem::path kUnnamedStars = "/usr/share/kstars/unnamedstars.dat";

std::filesystem::path Fixture(const std::string& name) {
  return std::filesystem::path(SKYREG_SOURCE_DIR) / "src/skyreg/catalog/testdata" / name;
}

// Great-circle separation by the haversine formula (independent of the catalogue code).
double SeparationArcsec(double ra1_deg, double dec1_deg, double ra2_deg, double dec2_deg) {
  const double d2r = std::acos(-1.0) / 180.0;
  const double s1 = std::sin((dec2_deg - dec1_deg) * d2r / 2);
  const double s2 = std::sin((ra2_deg - ra1_deg) * d2r / 2);
  const double h = s1 * s1 + std::cos(dec1_deg * d2r) * std::cos(dec2_deg * d2r) * s2 * s2;
  return 2 * std::asin(std::sqrt(h)) / d2r * 3600.0;
}

double HmsToDeg(double h, double m, double s) { return (h + m / 60 + s / 3600) * 15; }
double DmsToDeg(int sign, double d, double m, double s) { return sign * (d + m / 60 + s / 3600); }

// SIMBAD ICRS J2000 positions (epoch 2000) and V magnitudes.
struct Reference {
  const char* name;
  const char* hd;
  double ra_deg, dec_deg, v_mag;
  double v_tolerance;  // catalogue V vs SIMBAD V: 0.06 mag, 0.2 for the variable Betelgeuse
                       // (V 0.0..1.6; stars.dat says 0.45, namedstars.dat 0.57)
};
const Reference kReferences[] = {
    {"Sirius", "HD 48915", HmsToDeg(6, 45, 8.91728), DmsToDeg(-1, 16, 42, 58.0171), -1.46, 0.06},
    {"Betelgeuse", "HD 39801", HmsToDeg(5, 55, 10.30536), DmsToDeg(1, 7, 24, 25.4304), 0.42, 0.2},
    {"Alnilam", "HD 37128", 84.05338894, -1.20191914, 1.69, 0.06},
    {"Polaris", "HD 8890", HmsToDeg(2, 31, 49.09456), DmsToDeg(1, 89, 15, 50.7923), 1.98, 0.06},
    {"Vega", "HD 172167", HmsToDeg(18, 36, 56.33635), DmsToDeg(1, 38, 47, 1.2802), 0.03, 0.06},
};

const Star* FindByName(const std::vector<Star>& stars, const std::string& name) {
  for (const Star& s : stars) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

// Compares with the J2000 reference after moving the star linearly by its proper motion from
// its catalogue epoch to 2000.0 (enough for < 10 yr and the stars used here).
void ExpectMatchesReference(const Star& s, const Reference& ref, double expected_epoch) {
  SCOPED_TRACE(ref.name);
  EXPECT_DOUBLE_EQ(s.epoch_jyear, expected_epoch);
  const double dt_yr = 2000.0 - s.epoch_jyear;
  const double dec_deg = s.dec_rad * kRadToDeg + dt_yr * s.pmdec_masyr / 3.6e6;
  const double ra_deg = s.ra_rad * kRadToDeg + dt_yr * s.pmra_masyr / 3.6e6 / std::cos(s.dec_rad);
  // 0.3": stars.dat rounds RA to 0.01 s (0.15") and Dec to 0.1"; KStars positions come from
  // the 1997 Hipparcos catalogue, SIMBAD's from the 2007 reduction (tens of mas apart). Taking
  // the wrong epoch (1991.25 vs 2000.0) puts Sirius 11.7" off and Vega 3.1".
  EXPECT_LT(SeparationArcsec(ra_deg, dec_deg, ref.ra_deg, ref.dec_deg), 0.3);
  EXPECT_NEAR(s.mag, ref.v_mag, ref.v_tolerance);
}

TEST(KStarsText, InstalledStarsDatHasKnownStars) {
  if (!std::filesystem::exists(kStarsDat)) GTEST_SKIP() << kStarsDat << " absent (kstars-data)";
  const std::vector<Star> stars = ReadKStarsText(kStarsDat);
  // The Debian kstars-data 3.6 stars.dat has 125982 records (grep -vc '^#').
  EXPECT_EQ(stars.size(), 125982u);
  for (const Reference& ref : kReferences) {
    const Star* s = FindByName(stars, ref.name);
    ASSERT_NE(s, nullptr) << ref.name;
    ExpectMatchesReference(*s, ref, 2000.0);  // stars.dat is at epoch J2000.0
    EXPECT_TRUE(s->has_proper_motion);
    // HD numbers (SIMBAD's, in kReferences) come from the binary files beside stars.dat.
    if (std::filesystem::exists(kNamedStars)) {
      EXPECT_EQ(s->id, ref.hd) << ref.name;
    }
  }
  // Ids are unique, and every star has an HD number or the position fallback.
  std::set<std::string> ids;
  size_t with_hd = 0;
  for (const Star& s : stars) {
    EXPECT_TRUE(ids.insert(s.id).second) << "duplicate id " << s.id;
    with_hd += s.id.rfind("HD ", 0) == 0;
    if (s.id.rfind("HD ", 0) != 0) {
      ASSERT_EQ(s.id.rfind("KS J", 0), 0u) << s.id;
    }
  }
  // The binary files hold 42864 stars to V 8, 37838 of them with an HD number that matches a
  // stars.dat star (34357 by the place carried from J1991.25 alone; the others have HD 0: alpha Cen A and B, for
  // one).
  std::cout << with_hd << " of " << stars.size() << " stars.dat stars have an HD number\n";
  if (std::filesystem::exists(kNamedStars)) {
    EXPECT_GT(with_hd, 37500u);
  }
  // Sirius: Hipparcos pmRA*cos(dec) -546.01, pmDec -1223.08 mas/yr, parallax 379.21 mas,
  // B-V 0.009; stars.dat keeps 0.1 mas(/yr) and 0.01 mag.
  const Star& sirius = *FindByName(stars, "Sirius");
  EXPECT_NEAR(sirius.pmra_masyr, -546.01, 0.051);
  EXPECT_NEAR(sirius.pmdec_masyr, -1223.08, 0.051);
  EXPECT_NEAR(sirius.parallax_mas, 379.21, 0.051);
  EXPECT_NEAR(sirius.color_bv, 0.009, 0.006);
  EXPECT_EQ(sirius.source, "kstars");
}

TEST(KStarsBinary, InstalledNamedStarsMatchReferencesAndHd) {
  if (!std::filesystem::exists(kNamedStars)) GTEST_SKIP() << kNamedStars << " absent";
  const std::vector<Star> stars = ReadKStarsBinary(kNamedStars);
  // 1615 records: (58138 bytes - 6458 header) / 32-byte records, and 1615 names in starnames.dat.
  EXPECT_EQ(stars.size(), 1615u);
  for (const Reference& ref : kReferences) {
    const Star* s = FindByName(stars, ref.name);
    ASSERT_NE(s, nullptr) << ref.name;
    ExpectMatchesReference(*s, ref, 1991.25);  // the binary files keep Hipparcos' J1991.25
    EXPECT_EQ(s->id, ref.hd);
  }
}

TEST(KStarsBinary, InstalledUnnamedStarsReachMagnitudeEight) {
  if (!std::filesystem::exists(kUnnamedStars)) GTEST_SKIP() << kUnnamedStars << " absent";
  const std::vector<Star> stars = ReadKStarsBinary(kUnnamedStars);
  // (1326426 - 6458) / 32 = 41249 records; the expansion field says faint limit 8.00.
  EXPECT_EQ(stars.size(), 41249u);
  double faintest = -10;
  for (const Star& s : stars) faintest = std::max(faintest, s.mag);
  EXPECT_LE(faintest, 8.0);
  EXPECT_GT(faintest, 7.5);
}

TEST(KStarsText, TakesHdNumbersFromTheBinaryFilesBesideIt) {
  // The fixture stars.dat beside the fixture namedstars.dat (Sirius, Betelgeuse, Polaris with
  // their HD numbers at J1991.25): those three get HD numbers, the others keep "KS J...".
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / ("kstars_hd_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(Fixture("kstars_stars.dat"), dir / "stars.dat",
                             std::filesystem::copy_options::overwrite_existing);
  std::filesystem::copy_file(Fixture("kstars_binary/namedstars.dat"), dir / "namedstars.dat",
                             std::filesystem::copy_options::overwrite_existing);
  const std::vector<Star> stars = ReadKStarsText(dir / "stars.dat");
  std::filesystem::remove_all(dir);
  std::map<std::string, std::string> id_of;
  for (const Star& s : stars) id_of[s.name] = s.id;
  EXPECT_EQ(id_of["Sirius"], "HD 48915");
  EXPECT_EQ(id_of["Polaris"], "HD 8890");
  EXPECT_EQ(id_of["Betelgeuse"], "HD 39801");
  EXPECT_EQ(id_of["Vega"], "KS J183656.34+384701.3");  // not in the fixture binary file
}

TEST(KStarsText, FixtureParsesEveryField) {
  const std::vector<Star> stars = ReadKStarsText(Fixture("kstars_stars.dat"));
  ASSERT_EQ(stars.size(), 11u);
  const Star& polaris = stars[6];
  EXPECT_EQ(polaris.name, "Polaris");
  EXPECT_EQ(polaris.id, "KS J023149.09+891550.8");  // no binary files beside the fixture
  // 023149.09 +891550.8 written by hand: 2h31m49.09s, +89d15m50.8s.
  EXPECT_NEAR(polaris.ra_rad * kRadToDeg, HmsToDeg(2, 31, 49.09), 1e-9);
  EXPECT_NEAR(polaris.dec_rad * kRadToDeg, DmsToDeg(1, 89, 15, 50.8), 1e-9);
  EXPECT_DOUBLE_EQ(polaris.pmra_masyr, 44.2);
  EXPECT_DOUBLE_EQ(polaris.pmdec_masyr, -11.7);
  EXPECT_DOUBLE_EQ(polaris.parallax_mas, 7.6);
  EXPECT_DOUBLE_EQ(polaris.mag, 1.97);
  EXPECT_DOUBLE_EQ(polaris.color_bv, 0.64);
  EXPECT_EQ(stars[0].name, "Sirius");
  EXPECT_DOUBLE_EQ(stars[0].mag, -1.44);
  EXPECT_DOUBLE_EQ(stars[0].dec_rad * kRadToDeg, DmsToDeg(-1, 16, 42, 58.0));
  EXPECT_EQ(stars[8].name, "");  // an unnamed record
  EXPECT_DOUBLE_EQ(stars[10].mag, 8.99);
}

TEST(KStarsText, MalformedLineNamesFileAndLine) {
  const std::filesystem::path path =
      std::filesystem::path(::testing::TempDir()) / "kstars_bad.dat";
  {
    std::ifstream in(Fixture("kstars_stars.dat"));
    std::ofstream out(path);
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      if (++n == 16) line.replace(20, 9, "+0000x6.0");  // corrupt pmRA of Rigel
      out << line << "\n";
    }
  }
  try {
    ReadKStarsText(path);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("kstars_bad.dat:16 pmRA"));
  }
}

TEST(KStarsText, TruncatedRecordIsAnError) {
  const std::filesystem::path path =
      std::filesystem::path(::testing::TempDir()) / "kstars_short.dat";
  {
    std::ofstream out(path);
    out << "# comment\n064508.92 -164258.0 -000546.0-001223.100379.2 -1.4400.01A0 1\n"
        << "062357.11 -524144.4 +000020.0+000023.700010.4 -0.6200.1\n";
  }
  EXPECT_THROW(ReadKStarsText(path), InputError);
}

TEST(DefaultCatalog, OrionBeltConeFindsTheBeltStars) {
  if (!std::filesystem::exists(kStarsDat)) GTEST_SKIP() << kStarsDat << " absent (kstars-data)";
  const std::filesystem::path cache_dir =
      std::filesystem::path(::testing::TempDir()) / "skyreg_default_cache";
  setenv("SKYREG_CACHE_DIR", cache_dir.c_str(), 1);
  const Catalog catalog = LoadDefaultCatalog();
  EXPECT_EQ(catalog.size(), 125982u);
  // Alnitak is 1.36 deg and Mintaka 1.39 deg from Alnilam; nothing else within 2 deg is
  // brighter than sigma Ori (V 3.8), so the belt stars are the three brightest.
  const std::vector<uint32_t> cone =
      catalog.Cone(84.05338894 * kDegToRad, -1.20191914 * kDegToRad, 2.0 * kDegToRad, 4.0);
  ASSERT_GE(cone.size(), 3u);
  EXPECT_EQ(catalog[cone[0]].name, "Alnilam");
  std::vector<std::string> top = {catalog[cone[1]].name, catalog[cone[2]].name};
  EXPECT_THAT(top, ::testing::UnorderedElementsAre("Alnitak", "Mintaka"));
  // A second load is served by the cache built by the first one.
  const Catalog again = LoadDefaultCatalog();
  EXPECT_EQ(again.Info().cache_status, "hit");
  EXPECT_EQ(again.size(), catalog.size());
  unsetenv("SKYREG_CACHE_DIR");
}

}  // namespace
}  // namespace skyreg
