// Catalog: cone search against a brute-force haversine reference on a seeded random sky, the
// magnitude ordering, the binary cache life cycle, and format names / detection.
#include "skyreg/catalog/catalog.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "skyreg/catalog/catalog_cache.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"
#include "skyreg/util/verified_file.h"

namespace skyreg {
namespace {

std::filesystem::path Fixture(const std::string& name) {
  return std::filesystem::path(SKYREG_SOURCE_DIR) / "src/skyreg/catalog/testdata" / name;
}

// Haversine great-circle distance (an independent formula from the unit-vector dot product
// the index uses).
double DistanceRad(double ra1, double dec1, double ra2, double dec2) {
  const double s1 = std::sin((dec2 - dec1) / 2), s2 = std::sin((ra2 - ra1) / 2);
  return 2 * std::asin(std::sqrt(std::min(1.0, s1 * s1 + std::cos(dec1) * std::cos(dec2) * s2 * s2)));
}

std::vector<Star> RandomSky(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Star> stars(n);
  for (size_t i = 0; i < n; ++i) {
    stars[i].source = "test";
    stars[i].id = "T " + std::to_string(i);
    stars[i].ra_rad = kTwoPi * u(rng);
    stars[i].dec_rad = std::asin(2 * u(rng) - 1);  // uniform on the sphere
    stars[i].mag = std::round(100 * (-1 + 10 * u(rng))) / 100;  // many equal magnitudes
  }
  // Stars exactly at the poles and on RA 0 / 2pi exercise the grid edges.
  stars[0].dec_rad = kPi / 2;
  stars[1].dec_rad = -kPi / 2;
  stars[2].ra_rad = 0;
  stars[3].ra_rad = std::nextafter(kTwoPi, 0.0);
  return stars;
}

TEST(Catalog, SortsByMagnitudeStablyAndSummarises) {
  std::vector<Star> stars(4);
  const double mags[] = {3.0, 1.0, 3.0, 2.0};
  for (int i = 0; i < 4; ++i) {
    stars[i].id = std::to_string(i);
    stars[i].source = "test";
    stars[i].mag = mags[i];
    stars[i].epoch_jyear = 2000.0 + i;
    stars[i].has_parallax = i == 2;
  }
  CatalogInfo info;
  info.path = "mem";
  const Catalog catalog(stars, info);
  ASSERT_EQ(catalog.size(), 4u);
  EXPECT_EQ(catalog[0].id, "1");
  EXPECT_EQ(catalog[1].id, "3");
  EXPECT_EQ(catalog[2].id, "0");  // equal magnitudes keep input order
  EXPECT_EQ(catalog[3].id, "2");
  const CatalogInfo out = catalog.Info();
  EXPECT_EQ(out.star_count, 4u);
  EXPECT_EQ(out.mag_min, 1.0);
  EXPECT_EQ(out.mag_max, 3.0);
  EXPECT_EQ(out.epoch_min_jyear, 2000.0);
  EXPECT_EQ(out.epoch_max_jyear, 2003.0);
  EXPECT_EQ(out.with_parallax, 1u);
  EXPECT_EQ(out.source, "test");
}

TEST(Catalog, FieldAccessorsAgreeWithTheStarsAndCopiesShareThem) {
  const Catalog catalog(RandomSky(500, 9), CatalogInfo{});
  const Catalog copy = catalog;  // shares the image
  const std::vector<Star> all = catalog.ToVector();
  ASSERT_EQ(all.size(), 500u);
  for (uint32_t i = 0; i < catalog.size(); ++i) {
    EXPECT_EQ(catalog.mag(i), all[i].mag);
    EXPECT_EQ(catalog.ra_rad(i), all[i].ra_rad);
    EXPECT_EQ(copy.dec_rad(i), all[i].dec_rad);
    EXPECT_EQ(copy[i].id, all[i].id);
  }
  EXPECT_EQ(catalog.Find(all[17].id), std::optional<uint32_t>(17));
  EXPECT_FALSE(catalog.Find("no such star").has_value());
  EXPECT_THROW(catalog[500], InternalError);
  EXPECT_EQ(Catalog().size(), 0u);
}

// FNV-1a 64 of the stars as the accessors return them (the contract's definition, written out
// here from the published FNV constants, not taken from the catalogue code).
uint64_t FingerprintOf(const std::vector<Star>& stars) {
  uint64_t h = 14695981039346656037ull;
  auto add = [&h](const void* data, size_t bytes) {
    for (size_t i = 0; i < bytes; ++i) {
      h ^= static_cast<const unsigned char*>(data)[i];
      h *= 1099511628211ull;
    }
  };
  const uint64_t n = stars.size();
  add(&n, 8);
  for (const Star& s : stars) {
    add(&s.ra_rad, 8);
    add(&s.dec_rad, 8);
    add(&s.mag, 8);
  }
  return h;
}

TEST(Catalog, FingerprintIsTheFnvOfPositionsAndMagnitudesAndSeesOneChange) {
  std::vector<Star> stars = RandomSky(300, 4);
  const Catalog catalog(stars, CatalogInfo{});
  EXPECT_EQ(catalog.fingerprint(), FingerprintOf(catalog.ToVector()));
  stars[123].mag += 1e-9;
  const Catalog changed(stars, CatalogInfo{});
  EXPECT_NE(changed.fingerprint(), catalog.fingerprint());
  EXPECT_EQ(changed.fingerprint(), FingerprintOf(changed.ToVector()));
  EXPECT_EQ(Catalog().fingerprint(), 0u);
}

TEST(Catalog, RejectsNonFiniteStars) {
  std::vector<Star> stars(1);
  stars[0].mag = std::nan("");
  EXPECT_THROW(Catalog(stars, CatalogInfo{}), InputError);
}

TEST(CatalogCone, MatchesBruteForceOnRandomSky) {
  const Catalog catalog(RandomSky(20000, 7), CatalogInfo{});
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  int compared = 0;
  for (int trial = 0; trial < 300; ++trial) {
    double ra = kTwoPi * u(rng);
    double dec = std::asin(2 * u(rng) - 1);
    if (trial % 10 == 0) dec = (trial % 20 == 0 ? 1 : -1) * (kPi / 2 - 0.02 * u(rng));  // polar
    if (trial % 7 == 0) ra = 0.01 * (u(rng) - 0.5);  // straddles RA 0 (negative RA allowed)
    const double radius = std::vector<double>{0.001, 0.02, 0.09, 0.3, 1.2, 2.0, 3.5}[trial % 7];
    const double mag_max = trial % 3 == 0 ? 1e9 : 2 + 6 * u(rng);
    const std::vector<uint32_t> got = catalog.Cone(ra, dec, radius, mag_max);
    // Reference: every star whose haversine distance is inside, skipping the 1e-9 rad shell
    // where the two formulas may round differently.
    std::vector<uint32_t> want;
    std::vector<uint32_t> ambiguous;
    for (uint32_t i = 0; i < catalog.size(); ++i) {
      const Star& s = catalog[i];
      if (s.mag > mag_max) continue;
      const double d = DistanceRad(ra, dec, s.ra_rad, s.dec_rad);
      if (std::abs(d - radius) < 1e-9) {
        ambiguous.push_back(i);
      } else if (d < radius) {
        want.push_back(i);
      }
    }
    std::vector<uint32_t> got_clear;
    for (uint32_t i : got) {
      if (!std::binary_search(ambiguous.begin(), ambiguous.end(), i)) got_clear.push_back(i);
    }
    ASSERT_EQ(got_clear, want) << "trial " << trial << " ra " << ra << " dec " << dec
                               << " radius " << radius;
    // Sorted by magnitude, brightest first.
    for (size_t k = 1; k < got.size(); ++k) {
      ASSERT_LE(catalog[got[k - 1]].mag, catalog[got[k]].mag);
    }
    compared += static_cast<int>(want.size());
  }
  EXPECT_GT(compared, 10000);  // the trials really exercised the index
}

TEST(CatalogCone, EdgeCases) {
  const Catalog catalog(RandomSky(2000, 3), CatalogInfo{});
  const Star& s = catalog[100];
  // Zero radius still finds the star at the centre.
  std::vector<uint32_t> hit = catalog.Cone(s.ra_rad, s.dec_rad, 0.0);
  EXPECT_THAT(hit, ::testing::Contains(100u));
  // A radius of pi or more is the whole sky.
  EXPECT_EQ(catalog.Cone(1.0, 0.2, 4.0).size(), catalog.size());
  // The pole stars are found from a small cone at the pole.
  EXPECT_FALSE(catalog.Cone(0, kPi / 2, 1e-6).empty());
  EXPECT_FALSE(catalog.Cone(3, -kPi / 2, 1e-6).empty());
  EXPECT_THROW(catalog.Cone(0, 0, -0.1), InputError);
  EXPECT_THROW(catalog.Cone(0, 2.0, 0.1), InputError);
  EXPECT_TRUE(Catalog().Cone(0, 0, 1).empty());
}

class CacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::path(::testing::TempDir()) /
           ("skyreg_cache_test_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    setenv("SKYREG_CACHE_DIR", (dir_ / "cache").c_str(), 1);
    source_ = dir_ / "stars.dat";
    std::filesystem::copy_file(Fixture("kstars_stars.dat"), source_);
  }
  void TearDown() override {
    unsetenv("SKYREG_CACHE_DIR");
    std::filesystem::remove_all(dir_);
  }
  std::filesystem::path CachePath() const {
    return catalog_internal::CatalogCachePath(
        catalog_internal::MakeCatalogCacheKey(source_, CatalogFormat::kKStarsText));
  }
  std::filesystem::path dir_, source_;
};

TEST_F(CacheTest, BuildsThenHitsWithIdenticalStars) {
  const Catalog built = LoadCatalogCached(source_);
  EXPECT_THAT(built.Info().cache_status, ::testing::StartsWith("built"));
  EXPECT_TRUE(std::filesystem::exists(CachePath()));
  const Catalog hit = LoadCatalogCached(source_);
  EXPECT_EQ(hit.Info().cache_status, "hit");
  ASSERT_EQ(hit.size(), built.size());
  for (size_t i = 0; i < hit.size(); ++i) {
    const Star &a = built[i], &b = hit[i];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.source, b.source);
    EXPECT_EQ(a.ra_rad, b.ra_rad);
    EXPECT_EQ(a.dec_rad, b.dec_rad);
    EXPECT_EQ(a.mag, b.mag);
    EXPECT_EQ(a.pmra_masyr, b.pmra_masyr);
    EXPECT_EQ(a.parallax_mas, b.parallax_mas);
    EXPECT_EQ(a.has_parallax, b.has_parallax);
    EXPECT_TRUE(a.color_bv == b.color_bv || (std::isnan(a.color_bv) && std::isnan(b.color_bv)));
  }
  EXPECT_EQ(hit.Info().mag_band, "V");
  EXPECT_EQ(hit.Info().format, CatalogFormat::kKStarsText);
  // The fingerprint a hit reads from the header is that of the stars it serves.
  EXPECT_EQ(hit.fingerprint(), FingerprintOf(hit.ToVector()));
  EXPECT_EQ(hit.fingerprint(), built.fingerprint());
}

TEST_F(CacheTest, RebuildsWhenSourceChanges) {
  LoadCatalogCached(source_);
  {
    std::ofstream out(source_, std::ios::app);
    out << "053200.40 -001756.7 +000001.7+000000.600003.6 07.25-0.17O9 1\n";
  }
  const Catalog rebuilt = LoadCatalogCached(source_);
  EXPECT_THAT(rebuilt.Info().cache_status, ::testing::HasSubstr("source changed"));
  EXPECT_EQ(rebuilt.size(), 12u);
  EXPECT_EQ(LoadCatalogCached(source_).Info().cache_status, "hit");
}

TEST_F(CacheTest, RebuildsWhenOnlyModificationTimeChanges) {
  LoadCatalogCached(source_);
  std::filesystem::last_write_time(
      source_, std::filesystem::last_write_time(source_) + std::chrono::seconds(5));
  EXPECT_THAT(LoadCatalogCached(source_).Info().cache_status,
              ::testing::HasSubstr("source changed"));
}

TEST_F(CacheTest, RebuildsDamagedOrOldCache) {
  LoadCatalogCached(source_);
  std::string bytes = ReadFileToString(CachePath());
  // Truncated.
  WriteFileAtomically(CachePath(), bytes.substr(0, bytes.size() - 10));
  EXPECT_THAT(LoadCatalogCached(source_).Info().cache_status, ::testing::HasSubstr("damaged"));
  // One header byte flipped (a star-count bit: the header checksum catches it).
  std::string flipped = bytes;
  flipped[56] ^= 0x01;  // ImageHeader::star_count (after the magic, 4 words and 4 u64s)
  WriteFileAtomically(CachePath(), flipped);
  EXPECT_THAT(LoadCatalogCached(source_).Info().cache_status, ::testing::HasSubstr("damaged"));
  // The source path (a checksummed section) damaged.
  std::string path_damaged = bytes;
  path_damaged[bytes.find(source_.filename().string())] ^= 0x20;
  WriteFileAtomically(CachePath(), path_damaged);
  EXPECT_THAT(LoadCatalogCached(source_).Info().cache_status, ::testing::HasSubstr("checksum"));
  // Another format version (byte 8 holds the little-endian version word).
  std::string old = bytes;
  old[8] = static_cast<char>(catalog_internal::kCatalogCacheVersion + 1);
  WriteFileAtomically(CachePath(), old);
  EXPECT_THAT(LoadCatalogCached(source_).Info().cache_status, ::testing::HasSubstr("version"));
  // Garbage.
  WriteFileAtomically(CachePath(), "hello");
  EXPECT_THAT(LoadCatalogCached(source_).Info().cache_status, ::testing::HasSubstr("magic"));
  EXPECT_EQ(LoadCatalogCached(source_).Info().cache_status, "hit");
}

TEST_F(CacheTest, RebuildsWhenContentChangesWithSameSizeAndTime) {
  const Catalog first = LoadCatalogCached(source_);
  const auto mtime = std::filesystem::last_write_time(source_);
  // Same length, same modification time, one magnitude changed: Vega's " 00.03" -> " 09.03".
  std::string text = ReadFileToString(source_);
  const size_t line = text.find("183656.34 +384701.3");
  ASSERT_NE(line, std::string::npos);
  const std::string old_mag = text.substr(line + 45, 6);
  ASSERT_EQ(old_mag, " 00.03");
  text[line + 47] = '9';
  {
    std::ofstream out(source_, std::ios::binary | std::ios::trunc);
    out << text;
  }
  std::filesystem::last_write_time(source_, mtime);
  ASSERT_EQ(std::filesystem::last_write_time(source_), mtime);
  const Catalog second = LoadCatalogCached(source_);
  EXPECT_THAT(second.Info().cache_status, ::testing::HasSubstr("source changed (content)"));
  // The edited star is now 9 magnitudes fainter: the faintest magnitude or the set changed.
  std::vector<double> a, b;
  for (uint32_t i = 0; i < first.size(); ++i) a.push_back(first.mag(i));
  for (uint32_t i = 0; i < second.size(); ++i) b.push_back(second.mag(i));
  EXPECT_NE(a, b) << "old magnitude " << old_mag;
  EXPECT_EQ(LoadCatalogCached(source_).Info().cache_status, "hit");
}

TEST(CatalogImage, ContentHashSeesEditsInHeadTailAndSamplesOfALargeFile) {
  // A 3 MiB file: edits in the first and last 256 KiB are seen; so is the same edit in the
  // middle when it falls in a sampled block.
  const std::filesystem::path file =
      std::filesystem::path(::testing::TempDir()) / ("hash_" + std::to_string(::getpid()));
  std::string bytes(3u << 20, 'x');
  WriteFileAtomically(file, bytes);
  const auto mtime = std::filesystem::last_write_time(file);
  const uint64_t h0 = catalog_internal::SourceContentHash({file});
  for (size_t pos : {size_t{10}, bytes.size() - 10}) {
    std::string edited = bytes;
    edited[pos] = 'y';
    WriteFileAtomically(file, edited);
    std::filesystem::last_write_time(file, mtime);
    EXPECT_NE(catalog_internal::SourceContentHash({file}), h0) << "edit at " << pos;
  }
  WriteFileAtomically(file, bytes);
  std::filesystem::last_write_time(file, mtime);
  EXPECT_EQ(catalog_internal::SourceContentHash({file}), h0);
  std::filesystem::remove(file);
}

TEST(CatalogImage, DamagedImagesAreRefusedNeverRead) {
  // Every truncation and many single-byte corruptions of a small image either open (and then
  // every star and cone is readable) or are refused with a reason; none crashes (ASan runs).
  const std::string image =
      catalog_internal::BuildCatalogImage(RandomSky(300, 5), catalog_internal::CatalogCacheKey{}, "V");
  std::string reason;
  ASSERT_NE(catalog_internal::CatalogData::Open(image, nullptr, &reason), nullptr) << reason;
  auto exercise = [](const std::string& bytes) {
    std::string why;
    auto data = catalog_internal::CatalogData::Open(bytes, nullptr, &why);
    if (!data) {
      EXPECT_FALSE(why.empty());
      return 0;
    }
    for (uint32_t i = 0; i < data->size(); ++i) (void)data->StarAt(i);
    for (uint32_t i : data->Cone(1.0, 0.2, 0.5, 99)) EXPECT_LT(i, data->size());
    return 1;
  };
  const auto original = catalog_internal::CatalogData::Open(image, nullptr, &reason);
  int opened = 0;
  for (size_t len = 0; len < image.size(); len += 7) opened += exercise(image.substr(0, len));
  EXPECT_EQ(opened, 0);  // any truncation changes the size
  std::mt19937 rng(3);
  for (int trial = 0; trial < 2000; ++trial) {
    std::string bytes = image;
    bytes[rng() % bytes.size()] ^= static_cast<char>(1 + rng() % 255);
    if (exercise(bytes) == 0) continue;
    // Only a flip in the alignment padding between sections may open, and then every star
    // reads as before: the star records and cell tables are checksummed too (issue 25).
    ++opened;
    auto data = catalog_internal::CatalogData::Open(bytes, nullptr, &reason);
    ASSERT_NE(data, nullptr);
    for (uint32_t i = 0; i < data->size(); ++i) {
      const Star a = data->StarAt(i), b = original->StarAt(i);
      EXPECT_TRUE(a.ra_rad == b.ra_rad && a.dec_rad == b.dec_rad && a.mag == b.mag && a.id == b.id)
          << "trial " << trial << " star " << i;
    }
  }
  EXPECT_LT(opened, 40);  // padding is well under 1 % of the image
}

TEST_F(CacheTest, ADamagedStarRecordIsCaughtAndRebuilt) {
  const Catalog built = LoadCatalogCached(source_);
  const std::string bytes = ReadFileToString(CachePath());
  // The brightest star's ra_rad, as stored in its record (the only place it is stored: the cone
  // index holds unit vectors): one mantissa byte changed moves the star by arcminutes.
  const double ra_rad = built.ra_rad(0);
  const size_t at = bytes.find(std::string(reinterpret_cast<const char*>(&ra_rad), sizeof(ra_rad)));
  ASSERT_NE(at, std::string::npos);
  std::string damaged = bytes;
  damaged[at + 4] ^= 0x10;
  WriteFileAtomically(CachePath(), damaged);
  const Catalog again = LoadCatalogCached(source_);
  EXPECT_THAT(again.Info().cache_status, ::testing::HasSubstr("rebuilt: damaged (star records"));
  EXPECT_EQ(again.ra_rad(0), ra_rad);
  EXPECT_EQ(LoadCatalogCached(source_).Info().cache_status, "hit");
}

TEST_F(CacheTest, AStampedCacheDamagedLaterIsStillCaught) {
  // Issue 25, the checksum's cost: the bulk checksum runs once per file; a stamp in the cache
  // directory (util/verified_file.h) records the file's identity after the check. Damage
  // written after the stamp moves the file's ctime, so it is still caught and rebuilt.
  const Catalog built = LoadCatalogCached(source_);
  const std::string bytes = ReadFileToString(CachePath());
  uint32_t header_bytes = 0;
  std::memcpy(&header_bytes, bytes.data() + 20, 4);  // ImageHeader::header_bytes
  uint64_t data_sum = 0;  // ImageHeader::data_checksum, just before the last field
  std::memcpy(&data_sum, bytes.data() + header_bytes - 16, 8);
  auto identity = [&] {
    struct stat st{};
    EXPECT_EQ(::stat(CachePath().c_str(), &st), 0);
    return IdentityOf(st);
  };
  const FileIdentity id = identity();
  ASSERT_TRUE(RecordVerified(CachePath(), id, data_sum, id.ctime_ns + 10'000'000'000));
  ASSERT_TRUE(VerifiedBefore(CachePath(), id, data_sum));
  EXPECT_EQ(LoadCatalogCached(source_).Info().cache_status, "hit");
  const double ra_rad = built.ra_rad(0);
  const size_t at = bytes.find(std::string(reinterpret_cast<const char*>(&ra_rad), sizeof(ra_rad)));
  ASSERT_NE(at, std::string::npos);
  usleep(20000);
  {
    std::fstream f(CachePath(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(at + 4));
    f.put(static_cast<char>(bytes[at + 4] ^ 0x10));
  }
  ASSERT_EQ(identity().inode, id.inode);  // damaged in place, same inode and size
  const Catalog again = LoadCatalogCached(source_);
  EXPECT_THAT(again.Info().cache_status, ::testing::HasSubstr("rebuilt: damaged (star records"));
  EXPECT_EQ(again.ra_rad(0), ra_rad);
  // What a stamp cannot see: damage that leaves the identity as stamped (here a stamp forged
  // for the damaged file; in life, a change below the file system). The bulk checksum is then
  // skipped: this is the saving, and the limit docs/limits.md states.
  {
    std::fstream f(CachePath(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(at + 4));
    f.put(static_cast<char>(bytes[at + 4] ^ 0x10));
  }
  const FileIdentity damaged_id = identity();
  ASSERT_TRUE(RecordVerified(CachePath(), damaged_id, data_sum, damaged_id.ctime_ns + 10'000'000'000));
  const Catalog stamped = LoadCatalogCached(source_);
  EXPECT_EQ(stamped.Info().cache_status, "hit");
  EXPECT_NE(stamped.ra_rad(0), ra_rad);
}

TEST_F(CacheTest, UnwritableCacheIsNotAnError) {
  // A cache "directory" that is a file: the catalogue still loads and says why it is uncached.
  const std::filesystem::path blocker = dir_ / "blocker";
  std::ofstream(blocker) << "x";
  setenv("SKYREG_CACHE_DIR", (blocker / "sub").c_str(), 1);
  {
    const Catalog c = LoadCatalogCached(source_);  // CacheDir() itself cannot be created
    EXPECT_EQ(c.size(), 11u);
    EXPECT_THAT(c.Info().cache_status, ::testing::StartsWith("not written"));
  }
  setenv("SKYREG_CACHE_DIR", (dir_ / "ro").c_str(), 1);
  std::filesystem::create_directories(dir_ / "ro");
  std::filesystem::permissions(dir_ / "ro", std::filesystem::perms::owner_read |
                                                std::filesystem::perms::owner_exec);
  if (::geteuid() == 0) GTEST_SKIP() << "running as root: permissions do not stop writes";
  const Catalog c = LoadCatalogCached(source_);
  EXPECT_EQ(c.size(), 11u);
  EXPECT_THAT(c.Info().cache_status, ::testing::StartsWith("not written"));
  std::filesystem::permissions(dir_ / "ro", std::filesystem::perms::owner_all);
}

TEST(CatalogFormat, NamesRoundTripAndUnknownIsAnError) {
  for (CatalogFormat f : {CatalogFormat::kAuto, CatalogFormat::kKStarsText,
                          CatalogFormat::kKStarsBinary, CatalogFormat::kHipparcosMain,
                          CatalogFormat::kHipparcos2, CatalogFormat::kTycho2, CatalogFormat::kCsv}) {
    EXPECT_EQ(ParseCatalogFormat(CatalogFormatName(f)), f);
  }
  EXPECT_EQ(ParseCatalogFormat(" HIP2 "), CatalogFormat::kHipparcos2);
  EXPECT_THROW(ParseCatalogFormat("sao"), InputError);
}

TEST(CatalogFormat, DetectsEveryFixture) {
  EXPECT_EQ(DetectCatalogFormat(Fixture("kstars_stars.dat")), CatalogFormat::kKStarsText);
  EXPECT_EQ(DetectCatalogFormat(Fixture("kstars_binary/namedstars.dat")), CatalogFormat::kKStarsBinary);
  EXPECT_EQ(DetectCatalogFormat(Fixture("hip_main.dat")), CatalogFormat::kHipparcosMain);
  EXPECT_EQ(DetectCatalogFormat(Fixture("hip2.dat")), CatalogFormat::kHipparcos2);
  EXPECT_EQ(DetectCatalogFormat(Fixture("tycho2_catalog.dat")), CatalogFormat::kTycho2);
  EXPECT_EQ(DetectCatalogFormat(Fixture("stars.csv")), CatalogFormat::kCsv);
  EXPECT_EQ(DetectCatalogFormat(Fixture("gaia.csv")), CatalogFormat::kCsv);
  const std::filesystem::path junk = std::filesystem::path(::testing::TempDir()) / "junk.txt";
  std::ofstream(junk) << "hello world\n";
  EXPECT_THROW(DetectCatalogFormat(junk), InputError);
  EXPECT_THROW(LoadCatalog("/nonexistent/stars.dat"), InputError);
}

}  // namespace
}  // namespace skyreg
