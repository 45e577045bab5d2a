// Stellarium star files: small files built here from the format description (stellarium_reader.cc
// header), and, when Debian's stellarium-data is installed, known bright stars against the
// default catalogue (KStars stars.dat, an independent reduction of the same Hipparcos data).
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "skyreg/catalog/catalog.h"
#include "skyreg/catalog/readers.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

const std::filesystem::path kStellariumDir = "/usr/share/stellarium/stars/default";

struct V3 {
  double x, y, z;
};
V3 Add(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
V3 Unit(V3 a) {
  const double n = std::sqrt(a.x * a.x + a.y * a.y + a.z * a.z);
  return {a.x / n, a.y / n, a.z / n};
}

// Icosahedron corner k and face f as the format description gives them.
V3 Corner(int k) {
  const double g = (1 + std::sqrt(5.0)) / 2, b = 1 / std::sqrt(1 + g * g), a = b * g;
  const V3 c[12] = {{a, -b, 0}, {a, b, 0},  {-a, b, 0}, {-a, -b, 0}, {0, a, -b}, {0, a, b},
                    {0, -a, b}, {0, -a, -b}, {-b, 0, a}, {b, 0, a},  {b, 0, -a}, {-b, 0, -a}};
  return c[k];
}
V3 FaceCentroid(int f) {
  const int faces[20][3] = {{1, 0, 10}, {0, 1, 9}, {0, 9, 6}, {9, 8, 6}, {0, 7, 10},
                            {6, 7, 0},  {7, 6, 3}, {6, 8, 3}, {11, 10, 7}, {7, 3, 11},
                            {3, 2, 11}, {2, 3, 8}, {10, 11, 4}, {2, 4, 11}, {5, 4, 2},
                            {2, 8, 5},  {4, 1, 10}, {4, 5, 1}, {5, 9, 1}, {8, 9, 5}};
  return Unit(Add(Add(Corner(faces[f][0]), Corner(faces[f][1])), Corner(faces[f][2])));
}

double SeparationArcsec(double ra1, double dec1, double ra2, double dec2) {
  const double s1 = std::sin((dec2 - dec1) / 2), s2 = std::sin((ra2 - ra1) / 2);
  return 2 * std::asin(std::sqrt(s1 * s1 + std::cos(dec1) * std::cos(dec2) * s2 * s2)) *
         kRadToArcsec;
}

template <typename T>
void Put(std::string& out, T v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

// Header + zone table; `counts` has one entry per zone.
std::string Header(uint32_t type, uint32_t level, const std::vector<uint32_t>& counts) {
  std::string out;
  for (uint32_t v : {0x835f040au, type, 0u, 8u, level}) Put(out, v);
  Put<int32_t>(out, -2000);  // mag_min -2.000
  Put<int32_t>(out, 12800);  // mag_range 12.8
  Put<int32_t>(out, 256);    // mag_steps
  for (uint32_t c : counts) Put(out, c);
  return out;
}

std::filesystem::path WriteTemp(const std::string& name, const std::string& bytes) {
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / ("stellarium_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
  return dir / name;
}

TEST(Stellarium, ConstructedLevel0Star1FileDecodes) {
  // Two Star1 records at the centres of faces 0 and 7 (x0 = x1 = 0): their directions are the
  // faces' centroids whatever the position scale.
  std::vector<uint32_t> counts(20, 0);
  counts[0] = 1;
  counts[7] = 1;
  std::string bytes = Header(0, 0, counts);
  auto star1 = [&](uint32_t hip, uint8_t bv, uint8_t mag, int32_t plx) {
    Put<uint32_t>(bytes, hip | (0u << 24));
    Put<int32_t>(bytes, 0);  // x0
    Put<int32_t>(bytes, 0);  // x1
    Put<uint8_t>(bytes, bv);
    Put<uint8_t>(bytes, mag);
    Put<uint16_t>(bytes, 0);
    Put<int32_t>(bytes, 0);  // dx0
    Put<int32_t>(bytes, 0);  // dx1
    Put<int32_t>(bytes, plx);
  };
  star1(32349, 16, 11, 37921);  // B-V 16*4/127-0.5 = 0.004; V -2 + 11*0.05 = -1.45
  star1(0, 127, 255, 0);        // no HIP: position id; V -2 + 255*0.05 = 10.75
  const std::filesystem::path file = WriteTemp("stars_0_0v0_8.cat", bytes);
  EXPECT_EQ(DetectCatalogFormat(file), CatalogFormat::kStellarium);
  const std::vector<Star> stars = ReadStellarium(file);
  ASSERT_EQ(stars.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const V3 c = FaceCentroid(i == 0 ? 0 : 7);
    const double ra = std::atan2(c.y, c.x), dec = std::asin(c.z);
    // 1e-6": both sides compute the same centroid in double precision.
    EXPECT_LT(SeparationArcsec(stars[i].ra_rad, stars[i].dec_rad, ra, dec), 1e-6) << i;
    EXPECT_EQ(stars[i].epoch_jyear, 2000.0);
    EXPECT_EQ(stars[i].source, "stellarium");
  }
  EXPECT_EQ(stars[0].id, "HIP 32349");
  EXPECT_NEAR(stars[0].mag, -1.45, 1e-12);
  EXPECT_NEAR(stars[0].color_bv, 16 * 4.0 / 127 - 0.5, 1e-12);
  EXPECT_NEAR(stars[0].parallax_mas, 379.21, 1e-9);
  EXPECT_TRUE(stars[0].has_parallax);
  EXPECT_NEAR(stars[1].mag, 10.75, 1e-12);
  EXPECT_EQ(stars[1].id.rfind("STL J", 0), 0u) << stars[1].id;
  EXPECT_FALSE(stars[1].has_parallax);
  std::filesystem::remove_all(file.parent_path());
}

TEST(Stellarium, ConstructedLevel1Star2FileUsesTheZoneOrder) {
  // Level 1: zone 4f+3 is the middle child of face f, whose centre is face f's centroid. One
  // Star2 record (10 bytes of bit fields) there, with x0 > 0: east of the centre (axis0 =
  // north x centre points to increasing RA), at the same declination to first order.
  std::vector<uint32_t> counts(80, 0);
  counts[4 * 5 + 3] = 1;
  std::string bytes = Header(1, 1, counts);
  uint64_t lo = 0, hi = 0;  // bits 0-63 and 64-79
  const uint64_t x0 = 1000, x1 = 0, dx0 = 0, dx1 = 0, bv = 40, mag = 20;
  lo |= x0 & 0xFFFFF;
  lo |= (x1 & 0xFFFFF) << 20;
  lo |= (dx0 & 0x3FFF) << 40;
  lo |= (dx1 & 0x3FFF) << 54;  // bits 54..63 here, 64..67 in hi
  hi |= (dx1 & 0x3FFF) >> 10;
  hi |= (bv & 0x7F) << 4;
  hi |= (mag & 0x1F) << 11;
  Put<uint64_t>(bytes, lo);
  Put<uint16_t>(bytes, static_cast<uint16_t>(hi));
  const std::filesystem::path file = WriteTemp("stars_1_1v0_4.cat", bytes);
  const std::vector<Star> stars = ReadStellarium(file);
  ASSERT_EQ(stars.size(), 1u);
  const V3 c = FaceCentroid(5);
  const double ra = std::atan2(c.y, c.x), dec = std::asin(c.z);
  const double dra = std::remainder(stars[0].ra_rad - ra, kTwoPi);
  EXPECT_GT(dra, 0);
  // 1000 of 2^19 - 1 steps of a scale below 1: within 0.5 deg of the centre.
  EXPECT_LT(SeparationArcsec(stars[0].ra_rad, stars[0].dec_rad, ra, dec), 1800);
  EXPECT_NEAR(stars[0].mag, -2 + 20 * 0.05, 1e-12);
  EXPECT_NEAR(stars[0].color_bv, 40 * 4.0 / 127 - 0.5, 1e-12);
  EXPECT_TRUE(stars[0].has_proper_motion);
  EXPECT_EQ(stars[0].pmra_masyr, 0.0);
  // Truncated and lying files are refused with the file named.
  const std::filesystem::path cut = WriteTemp("cut.cat", bytes.substr(0, bytes.size() - 3));
  try {
    ReadStellarium(cut);
    ADD_FAILURE() << "accepted a truncated file";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cut.cat"), std::string::npos) << e.what();
  }
  std::string bad_level = bytes;
  bad_level[16] = 30;
  EXPECT_THROW(ReadStellarium(WriteTemp("level.cat", bad_level)), InputError);
  EXPECT_THROW(ReadStellarium(WriteTemp("short.cat", bytes.substr(0, 20))), InputError);
  std::filesystem::remove_all(file.parent_path());
}

TEST(Stellarium, InstalledDefaultCatalogueAgreesWithKStars) {
  if (!std::filesystem::exists(kStellariumDir / "stars_0_0v0_8.cat") ||
      !std::filesystem::exists(DefaultCatalogPath())) {
    GTEST_SKIP() << "stellarium-data (tools/install_deps.sh --deep) or kstars-data absent";
  }
  const Catalog deep = LoadCatalogCached(kStellariumDir);
  const Catalog reference = LoadDefaultCatalog();
  EXPECT_EQ(deep.Info().format, CatalogFormat::kStellarium);
  // stellarium-data 0.22: stars_0..3 hold 603418 stars (to V ~10.5; a few fainter).
  EXPECT_GT(deep.size(), 600000u);
  EXPECT_GT(deep.Info().mag_max, 10.4);
  size_t compared = 0;
  for (const char* name : {"Sirius", "Vega", "Polaris", "Arcturus", "Procyon", "Capella",
                           "Rigel", "Deneb", "Altair", "Aldebaran"}) {
    SCOPED_TRACE(name);
    const std::optional<uint32_t> k = reference.Find(name);
    ASSERT_TRUE(k.has_value());
    const Star ks = reference[*k];
    const std::vector<uint32_t> near = deep.Cone(ks.ra_rad, ks.dec_rad, 2 * kArcsecToRad);
    ASSERT_FALSE(near.empty());
    const Star s = deep[near[0]];  // brightest within 2"
    // 0.5": both are Hipparcos at J2000.0, stars.dat rounded to 0.01 s / 0.1"; most agree to
    // < 0.08", Polaris to 0.38" (the two files come from different reductions).
    EXPECT_LT(SeparationArcsec(s.ra_rad, s.dec_rad, ks.ra_rad, ks.dec_rad), 0.5);
    // 0.25 mag: the files' 0.05-mag step plus Hp/V and variability differences.
    EXPECT_NEAR(s.mag, ks.mag, 0.25);
    // hip_pm.dat holds the 2007 Hipparcos proper motions, stars.dat the 1997 ones: they differ
    // by up to ~1.3 mas/yr (Vega's pmDec 286.23 vs 287.5). The files' own decoded values are
    // off by tens to thousands of mas/yr for these stars, so 3 mas/yr still tells them apart.
    EXPECT_NEAR(s.pmra_masyr, ks.pmra_masyr, 3.0);
    EXPECT_NEAR(s.pmdec_masyr, ks.pmdec_masyr, 3.0);
    EXPECT_EQ(s.id.rfind("HIP ", 0), 0u) << s.id;
    ++compared;
  }
  EXPECT_EQ(compared, 10u);
  EXPECT_EQ(deep[deep.Find("HIP 32349").value()].id, "HIP 32349");  // Sirius
}

}  // namespace
}  // namespace skyreg
