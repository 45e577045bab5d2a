// The catalogue's stars in a hinted frame (solve/catalog_depth.h) against a direct count: every
// star of a synthetic catalogue projected through the nominal pinhole at the pointing, counted
// when it lands in the image; and the choice of a deeper catalogue below the threshold.
#include "skyreg/solve/catalog_depth.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/sky/observed.h"
#include "eval/testing/test_util.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

// `n` stars uniform over the sphere, magnitudes 6-12.
std::vector<Star> UniformSky(int n, uint32_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> z(-1.0, 1.0), phi(0.0, 2 * kPi), mag(6.0, 12.0);
  std::vector<Star> stars(n);
  for (int i = 0; i < n; ++i) {
    stars[i].source = "test";
    stars[i].id = "T " + std::to_string(i);
    stars[i].dec_rad = std::asin(z(rng));
    stars[i].ra_rad = phi(rng);
    stars[i].mag = mag(rng);
  }
  return stars;
}

Catalog MakeCatalog(std::vector<Star> stars, const std::string& path) {
  CatalogInfo info;
  info.path = path;
  info.source = "test";
  return Catalog(std::move(stars), info);
}

// Stars that land in the image of a pinhole at (ra, dec) with roll 0: the direct count.
int CountInImage(const std::vector<Star>& stars, double ra, double dec, const Intrinsics& k) {
  const EquatorialPointing p{ra, dec, 0.0};
  const Eigen::Quaterniond cam_from_icrs = CamFromIcrsFromEquatorial(p);
  int n = 0;
  for (const Star& s : stars) {
    const Eigen::Vector3d d = cam_from_icrs * IcrsFromRaDec(s.ra_rad, s.dec_rad);
    if (d.z() <= 0) continue;
    const Eigen::Vector2d uv = k.ImgFromCam(d);
    n += uv.x() >= -0.5 && uv.y() >= -0.5 && uv.x() <= k.width - 0.5 && uv.y() <= k.height - 0.5;
  }
  return n;
}

TEST(CatalogDepth, CountAtThePointingMatchesTheStarsInTheImage) {
  const std::vector<Star> stars = UniformSky(400000, 11);  // ~9.7 per square degree
  const Catalog catalog = MakeCatalog(stars, "uniform");
  SolveHints hints;
  hints.focal_mm = 200.0;
  hints.pixel_um = 9.0;
  const int width = 2000, height = 1500;  // 5.2 x 3.9 deg: ~190 stars
  const Intrinsics k = Intrinsics::FromNominal(200.0, 9.0, width, height);
  double sum_direct = 0, sum_counted = 0;
  for (int i = 0; i < 12; ++i) {
    const double ra = 0.5 * i, dec = (-60.0 + 10.0 * i) * kDegToRad;
    hints.equatorial = EquatorialPointing{ra, dec, 0.0};
    const CatalogStarsInField c = CountCatalogStarsInField(catalog, hints, width, height);
    ASSERT_TRUE(c.known);
    EXPECT_TRUE(c.at_pointing);
    EXPECT_NEAR(c.width_deg, 2 * std::atan(0.5 * width * 9e-3 / 200.0) * kRadToDeg, 1e-12);
    const int direct = CountInImage(stars, ra, dec, k);
    sum_direct += direct;
    sum_counted += c.stars;
    // The cone's count scaled to the rectangle: Poisson scatter of the cone's extra stars.
    EXPECT_NEAR(c.stars, direct, 4.0 * std::sqrt(direct) + 2) << "pointing " << i;
  }
  EXPECT_NEAR(sum_counted / sum_direct, 1.0, 0.05);
  // No pointing: the mean density, which for a uniform sky is the same.
  hints.equatorial.reset();
  const CatalogStarsInField mean = CountCatalogStarsInField(catalog, hints, width, height);
  ASSERT_TRUE(mean.known);
  EXPECT_FALSE(mean.at_pointing);
  EXPECT_NEAR(mean.stars, sum_direct / 12, 0.05 * sum_direct / 12);
}

TEST(CatalogDepth, UnknownWithoutAFocalLengthOrForAWideField) {
  const Catalog catalog = MakeCatalog(UniformSky(1000, 3), "uniform");
  SolveHints hints;
  EXPECT_FALSE(CountCatalogStarsInField(catalog, hints, 1000, 800).known);
  hints.focal_mm = 8.0;  // 9 um x 1000 px at 8 mm: 64 x 54 deg
  hints.pixel_um = 9.0;
  EXPECT_FALSE(CountCatalogStarsInField(catalog, hints, 1000, 800).known);
}

TEST(CatalogDepth, ANarrowFieldTakesTheDeeperCatalogueThatHoldsMore) {
  testing::TempDir dir("catalog_depth");
  // Shallow: 2,000 stars over the sky; deep: a CSV of 3,000 within 2 deg of the pointing.
  const Catalog shallow = MakeCatalog(UniformSky(2000, 5), "shallow");
  const std::filesystem::path csv = dir.path() / "deep.csv";
  {
    std::ofstream f(csv);
    f << "ra,dec,mag\n";
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<double> d(-2.0, 2.0), mag(9.0, 12.0);
    for (int i = 0; i < 3000; ++i) f << 150.0 + d(rng) << "," << 20.0 + d(rng) << "," << mag(rng) << "\n";
  }
  SolveHints hints;
  hints.focal_mm = 1000.0;
  hints.pixel_um = 5.0;
  hints.equatorial = EquatorialPointing{150.0 * kDegToRad, 20.0 * kDegToRad, 0.0};
  CatalogChoice choice;
  const Catalog* used = ChooseCatalogForField(shallow, hints, 2000, 1500, {csv}, kMinCatalogStarsInField,
                                              &choice);
  ASSERT_NE(used, &shallow);
  EXPECT_EQ(used, &LoadDeeperCatalog(csv));
  EXPECT_TRUE(choice.deeper_used);
  EXPECT_EQ(choice.deeper_path, csv.string());
  EXPECT_LT(choice.given.stars, 1.0);
  // 0.57 x 0.43 deg of a 4 x 4 deg square of 3,000 stars (cos 20 deg on RA): ~49 stars.
  EXPECT_NEAR(choice.deeper.stars, 3000 * (0.573 * 0.430) / (4.0 * 4.0 * std::cos(20 * kDegToRad)), 20.0);
  EXPECT_TRUE(choice.shortfall.empty());
  // Nothing deeper: the given catalogue, and the shortfall said.
  used = ChooseCatalogForField(shallow, hints, 2000, 1500, {}, kMinCatalogStarsInField, &choice);
  EXPECT_EQ(used, &shallow);
  EXPECT_FALSE(choice.deeper_used);
  EXPECT_NE(choice.shortfall.find("fewer than 25"), std::string::npos) << choice.shortfall;
  EXPECT_NE(choice.shortfall.find("astrometry-data-tycho2"), std::string::npos) << choice.shortfall;
  // A field the given catalogue fills: kept, nothing loaded.
  hints.focal_mm = 20.0;  // 28 x 21 deg: ~37 of the 2,000
  used = ChooseCatalogForField(shallow, hints, 2000, 1500, {csv}, kMinCatalogStarsInField, &choice);
  EXPECT_EQ(used, &shallow);
  EXPECT_TRUE(choice.shortfall.empty());
}

}  // namespace
}  // namespace skyreg
