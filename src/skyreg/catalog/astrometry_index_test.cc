// The astrometry.net index reader (readers.h ReadAstrometryNetIndex) on a tiny index written by
// astrometry.net's own build-astrometry-index (testdata/anindex/README.md): every star it holds
// is one of the input stars, at its position and magnitude. With Debian's astrometry-data-tycho2
// installed, the Tycho-2 index also against the KStars catalogue.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/catalog/readers.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

std::filesystem::path Fixture(const std::string& name) {
  return std::filesystem::path(SKYREG_SOURCE_DIR) / "src/skyreg/catalog/testdata/anindex" / name;
}

struct InputStar {
  double ra_deg, dec_deg, mag;
};

std::vector<InputStar> ReadInput() {
  std::ifstream in(Fixture("input_stars.csv"));
  std::string line;
  std::getline(in, line);  // header
  std::vector<InputStar> out;
  while (std::getline(in, line)) {
    std::istringstream row(line);
    InputStar s{};
    char comma;
    row >> s.ra_deg >> comma >> s.dec_deg >> comma >> s.mag;
    out.push_back(s);
  }
  return out;
}

double SeparationArcsec(double ra1, double dec1, double ra2, double dec2) {
  const double a = std::sin((dec2 - dec1) / 2), b = std::sin((ra2 - ra1) / 2);
  return 2 * std::asin(std::sqrt(a * a + std::cos(dec1) * std::cos(dec2) * b * b)) * kRadToDeg * 3600;
}

TEST(AstrometryNetIndex, EveryStarOfATinyIndexIsAnInputStarAtItsPlaceAndMagnitude) {
  const std::vector<InputStar> input = ReadInput();
  ASSERT_EQ(input.size(), 620u);
  EXPECT_EQ(DetectCatalogFormat(Fixture("tiny-index.fits")), CatalogFormat::kAstrometryNetIndex);
  const std::vector<Star> stars = ReadAstrometryNetIndex(Fixture("tiny-index.fits"));
  ASSERT_EQ(stars.size(), 389u);  // KDT_NDAT of the file
  std::set<std::string> ids;
  std::set<size_t> used;
  double worst_arcsec = 0;
  for (const Star& s : stars) {
    ids.insert(s.id);
    size_t best = 0;
    double best_sep = 1e9;
    for (size_t i = 0; i < input.size(); ++i) {
      const double sep = SeparationArcsec(s.ra_rad, s.dec_rad, input[i].ra_deg * kDegToRad,
                                          input[i].dec_deg * kDegToRad);
      if (sep < best_sep) {
        best_sep = sep;
        best = i;
      }
    }
    worst_arcsec = std::max(worst_arcsec, best_sep);
    EXPECT_NEAR(s.mag, input[best].mag, 5e-4) << s.id;  // MAG_VT is a float column
    used.insert(best);
    EXPECT_EQ(s.epoch_jyear, 2000.0);
    EXPECT_FALSE(s.has_proper_motion);
  }
  // The kd-tree's u32 coordinates: 1 / 2^31 of a unit vector, 0.1 mas.
  EXPECT_LT(worst_arcsec, 0.001);
  EXPECT_EQ(used.size(), stars.size());  // one input star each
  EXPECT_EQ(ids.size(), stars.size());
  EXPECT_EQ(stars.front().id.rfind("AN 9901 #", 0), 0u) << stars.front().id;

  const Catalog catalog = LoadCatalog(Fixture("tiny-index.fits"));
  EXPECT_EQ(catalog.Info().mag_band, "VT");
  EXPECT_EQ(catalog.size(), 389u);
}

TEST(AstrometryNetIndex, DamagedFilesAreErrorsNamingTheFile) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("skyreg_anindex_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ifstream in(Fixture("tiny-index.fits"), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto write = [&](const std::string& name, const std::string& content) {
    std::ofstream(dir / name, std::ios::binary) << content;
    return dir / name;
  };
  // Cut inside the kd-tree data: FITS sizes no longer fit the file.
  const auto cut = write("cut.fits", bytes.substr(0, bytes.size() - 2880 * 3));
  EXPECT_THROW(ReadAstrometryNetIndex(cut), InputError);
  try {
    ReadAstrometryNetIndex(cut);
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cut.fits"), std::string::npos) << e.what();
  }
  // An unknown ENDIAN tag (every header's).
  std::string swapped = bytes;
  int tags = 0;
  for (size_t at = swapped.find("'04:03:02:01'"); at != std::string::npos;
       at = swapped.find("'04:03:02:01'", at)) {
    swapped.replace(at, 13, "'09:09:09:09'");
    ++tags;
  }
  ASSERT_GT(tags, 0);
  EXPECT_THROW(ReadAstrometryNetIndex(write("endian.fits", swapped)), InputError);
  // Not a FITS index at all.
  EXPECT_THROW(ReadAstrometryNetIndex(write("text.fits", "not fits\n")), InputError);
  // A directory without index files.
  std::filesystem::create_directories(dir / "empty");
  EXPECT_THROW(ReadAstrometryNetIndex(dir / "empty"), InputError);
  std::filesystem::remove_all(dir);
}

// Debian's Tycho-2 index (astrometry-data-tycho2, tools/install_deps.sh --peers) against the
// KStars catalogue, both at J2000.0: the same stars agree to a tenth of an arcsecond.
TEST(AstrometryNetIndex, DebianTycho2IndexAgreesWithKStars) {
  const std::filesystem::path index = "/usr/share/astrometry/index-tycho2-07.littleendian.fits";
  const std::filesystem::path kstars = "/usr/share/kstars/stars.dat";
  if (!std::filesystem::exists(index) || !std::filesystem::exists(kstars)) {
    GTEST_SKIP() << "astrometry-data-tycho2 or kstars-data not installed";
  }
  const Catalog tycho = LoadCatalogCached(index);
  const Catalog reference = LoadCatalogCached(kstars);
  EXPECT_EQ(tycho.size(), 1871011u);
  std::vector<double> sep;
  for (const auto& [ra, dec] : {std::pair{83.8, -5.4}, {10.7, 41.3}, {201.0, -43.0}, {280.0, 60.0}}) {
    for (uint32_t k : reference.Cone(ra * kDegToRad, dec * kDegToRad, 3.0 * kDegToRad, 9.0)) {
      double best = 1e9;
      for (uint32_t j : tycho.Cone(reference.ra_rad(k), reference.dec_rad(k), 5.0 / 3600 * kDegToRad)) {
        best = std::min(best, SeparationArcsec(reference.ra_rad(k), reference.dec_rad(k),
                                               tycho.ra_rad(j), tycho.dec_rad(j)));
      }
      sep.push_back(best);
    }
  }
  ASSERT_GT(sep.size(), 300u);
  std::sort(sep.begin(), sep.end());
  const double median = sep[sep.size() / 2];
  const double within_1 = std::count_if(sep.begin(), sep.end(), [](double s) { return s < 1; }) /
                          double(sep.size());
  EXPECT_LT(median, 0.2) << sep.size() << " KStars stars";
  EXPECT_GT(within_1, 0.85);
}

}  // namespace
}  // namespace skyreg
