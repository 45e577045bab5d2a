// Tests of the pattern index file: build, open, contents, and damaged files.
#include "skyreg/blind/pattern_index.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "eval/testing/blind_synthetic.h"
#include "skyreg/blind/blind.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"
#include "skyreg/util/verified_file.h"

namespace skyreg {
namespace {

std::filesystem::path TempPath(const std::string& name) {
  return std::filesystem::temp_directory_path() /
         ("skyreg-blind-" + std::to_string(::getpid()) + "-" + name);
}

std::string ReadAll(const std::filesystem::path& p) { return ReadFileToString(p); }

void WriteAll(const std::filesystem::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(s.data(), static_cast<std::streamsize>(s.size()));
}

// Layout facts of the version-3 file (pattern_index.cc): a 600-byte header ending in the body
// checksum (offset 584) and the header checksum (592), then 96 bytes per band.
constexpr size_t kHeaderBytes = 600, kBandBytes = 96;

// Makes damaged bytes pass the checksums again (body: XXH3-64; header: FNV-1a of the header
// with its checksum field zero, then the band table), so that the tests below still reach the
// lookup path with damaged records, as a stale stamp or a change below the file system would.
void Reseal(std::string& bytes, size_t bands) {
  const size_t body = kHeaderBytes + bands * kBandBytes;
  const uint64_t body_sum = BodyChecksum(std::string_view(bytes).substr(body));
  std::memcpy(bytes.data() + 584, &body_sum, 8);
  std::memset(bytes.data() + 592, 0, 8);
  uint64_t h = 14695981039346656037ull;
  for (size_t i = 0; i < body; ++i) {
    h ^= static_cast<unsigned char>(bytes[i]);
    h *= 1099511628211ull;
  }
  std::memcpy(bytes.data() + 592, &h, 8);
}

// Overwrites `bytes.size()` bytes at `offset` of an existing file in place (same inode).
void PatchInPlace(const std::filesystem::path& p, size_t offset, const std::string& bytes) {
  std::fstream f(p, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(static_cast<std::streamoff>(offset));
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

class PatternIndexFile : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    catalog_ = new Catalog(blind_test::RandomSkyCatalog(20000, 7));
    path_ = new std::filesystem::path(TempPath("small.idx"));
    PatternIndexBuildOptions options;
    options.fov_min_deg = 10;
    options.fov_max_deg = 40;
    BuildPatternIndex(*catalog_, options, *path_);
  }
  static void TearDownTestSuite() {
    std::filesystem::remove(*path_);
    delete path_;
    delete catalog_;
  }
  static Catalog* catalog_;
  static std::filesystem::path* path_;
};
Catalog* PatternIndexFile::catalog_ = nullptr;
std::filesystem::path* PatternIndexFile::path_ = nullptr;

TEST_F(PatternIndexFile, UnwritableCacheBuildsTheIndexInMemory) {
  // Issue 25: a blind solve exited 2 when the index cache could not be written (read-only home
  // on a cluster node). A cache "directory" under a regular file cannot be created, as root
  // too: the index is built in memory, says so, and works.
  const std::filesystem::path blocker = TempPath("blocker");
  std::ofstream(blocker) << "x";
  const char* old = std::getenv("SKYREG_CACHE_DIR");
  const std::string saved = old ? old : "";
  setenv("SKYREG_CACHE_DIR", (blocker / "sub").c_str(), 1);
  const PatternIndex index = OpenOrBuildDefaultIndex(*catalog_);
  if (old) {
    setenv("SKYREG_CACHE_DIR", saved.c_str(), 1);
  } else {
    unsetenv("SKYREG_CACHE_DIR");
  }
  std::filesystem::remove(blocker);
  EXPECT_EQ(index.Info().cache_status.rfind("not written", 0), 0u) << index.Info().cache_status;
  ASSERT_GT(index.band_count(), 0u);
  // The same index as a file built with the default options would hold.
  const std::filesystem::path file = TempPath("default.idx");
  BuildPatternIndex(*catalog_, PatternIndexBuildOptions{}, file);
  const PatternIndex from_file = PatternIndex::Open(file);
  std::filesystem::remove(file);
  ASSERT_EQ(index.band_count(), from_file.band_count());
  for (size_t b = 0; b < index.band_count(); ++b) {
    EXPECT_EQ(index.band(b).pattern_radius_rad, from_file.band(b).pattern_radius_rad) << b;
  }
}

TEST_F(PatternIndexFile, ADamagedCachedIndexIsRebuiltAndStillSolves) {
  // Issue 25: the cached index's body had no checksum, so damaged records were used. Bytes
  // flipped in place in the body of a cache file that a stamp says was verified (the worst
  // case: the stamp was written before the damage) are caught, the cache is rebuilt, and a
  // blind solve on it finds the simulator's true attitude.
  const std::filesystem::path dir = TempPath("cache-damage");
  std::filesystem::create_directories(dir);
  const char* old = std::getenv("SKYREG_CACHE_DIR");
  const std::string saved = old ? old : "";
  setenv("SKYREG_CACHE_DIR", dir.c_str(), 1);
  const std::filesystem::path cached = PatternIndexPathFor(*catalog_);
  std::string first_body;
  {
    const PatternIndex index = OpenOrBuildDefaultIndex(*catalog_);
    ASSERT_TRUE(index.Info().cache_status.empty()) << index.Info().cache_status;
    ASSERT_TRUE(std::filesystem::exists(cached));
    first_body = ReadAll(cached).substr(kHeaderBytes + index.band_count() * kBandBytes);
  }
  struct stat st{};
  ASSERT_EQ(::stat(cached.c_str(), &st), 0);
  FileIdentity id = IdentityOf(st);
  uint64_t body_sum = 0;
  std::memcpy(&body_sum, ReadAll(cached).data() + 584, 8);
  ASSERT_TRUE(RecordVerified(cached, id, body_sum, id.ctime_ns + 10'000'000'000));
  ASSERT_TRUE(VerifiedBefore(cached, id, body_sum));
  // A few bytes of the star table and of a pattern record, in place.
  usleep(20000);
  const size_t bands = PatternIndex::Open(cached).band_count();
  PatchInPlace(cached, kHeaderBytes + bands * kBandBytes + 12 * 77, std::string("\x3f\x80", 2));
  PatchInPlace(cached, st.st_size / 2, std::string("\x01\x02\x03\x04", 4));
  try {
    PatternIndex::Open(cached);
    ADD_FAILURE() << "the damaged cache was opened";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("body checksum"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(cached.string()), std::string::npos) << e.what();
  }
  const PatternIndex rebuilt = OpenOrBuildDefaultIndex(*catalog_);
  EXPECT_TRUE(rebuilt.Info().cache_status.empty()) << rebuilt.Info().cache_status;
  EXPECT_EQ(ReadAll(cached).substr(kHeaderBytes + bands * kBandBytes), first_body);
  std::mt19937_64 rng(3);
  blind_test::FieldSpec spec;
  spec.fov_deg = 20;
  const blind_test::TrueField truth = blind_test::MakeTrueField(*catalog_, spec, rng);
  const BlindResult r = IdentifyBlind(truth.uv, spec.width, spec.height, rebuilt, *catalog_, {});
  EXPECT_TRUE(r.identified) << r.reason;
  EXPECT_LT(r.cam_from_icrs.angularDistance(truth.cam_from_icrs) * kRadToDeg * 3600, 60.0);
  if (old) {
    setenv("SKYREG_CACHE_DIR", saved.c_str(), 1);
  } else {
    unsetenv("SKYREG_CACHE_DIR");
  }
  std::filesystem::remove_all(dir);
}

TEST_F(PatternIndexFile, HeaderDescribesTheBuild) {
  const PatternIndex index = PatternIndex::Open(*path_);
  const PatternIndexInfo& info = index.Info();
  EXPECT_EQ(info.catalog_star_count, 20000u);
  EXPECT_EQ(info.catalog_hash, catalog_->fingerprint());
  EXPECT_EQ(info.options.fov_min_deg, 10);
  EXPECT_EQ(info.options.fov_max_deg, 40);
  // 10..40 deg with bands of ratio <= 2: exactly two bands, 10-20 and 20-40.
  ASSERT_EQ(index.band_count(), 2u);
  EXPECT_NEAR(index.band(0).fov_lo_deg, 10, 1e-9);
  EXPECT_NEAR(index.band(0).fov_hi_deg, 20, 1e-9);
  EXPECT_NEAR(index.band(1).fov_hi_deg, 40, 1e-9);
  for (size_t b = 0; b < 2; ++b) {
    const PatternBandInfo& band = index.band(b);
    EXPECT_GT(band.pattern_count, 100u);
    // Patterns: a star and neighbours within 0.4 fov_lo, so the largest chord is at most
    // 0.8 fov_lo (chord <= angle).
    EXPECT_LE(band.edge_max_rad, 0.8 * band.fov_lo_deg * kDegToRad + 1e-9);
  }
  EXPECT_NO_THROW(index.CheckCatalog(*catalog_));
  EXPECT_THROW(index.CheckCatalog(blind_test::RandomSkyCatalog(20000, 8)), InputError);
  EXPECT_THROW(index.CheckCatalog(blind_test::RandomSkyCatalog(100, 7)), InputError);
}

TEST_F(PatternIndexFile, StarSelectionIsEvenOverTheSky) {
  // Equal-area cells of side fov_lo / 2 with 5 stars each: the selected count is
  // ~5 * 4 pi / side^2 (cells are rounded per dec zone: within 10 %).
  const PatternIndex index = PatternIndex::Open(*path_);
  for (size_t b = 0; b < index.band_count(); ++b) {
    const double side = index.band(b).cell_side_rad;
    const double expected = 5 * 4 * kPi / (side * side);
    EXPECT_NEAR(index.band(b).star_count, expected, 0.1 * expected) << "band " << b;
  }
}

TEST_F(PatternIndexFile, LookupFindsEachStoredPatternByItsOwnKey) {
  // Recompute the key of the catalogue stars of patterns found near a random key, and look
  // every such pattern up again by that key at a tolerance well inside the uint16 rounding.
  const PatternIndex index = PatternIndex::Open(*path_);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  int checked = 0;
  for (int trial = 0; trial < 400 && checked < 200; ++trial) {
    std::array<double, 5> key;
    for (double& k : key) k = uni(rng);
    std::sort(key.begin(), key.end());
    std::vector<PatternRecord> found;
    index.ForEachNear(0, key, 0.04, [&](const PatternRecord& p) { found.push_back(p); });
    for (const PatternRecord& p : found) {
      double xyz[4][3];
      for (int i = 0; i < 4; ++i) {
        const double ra = catalog_->ra_rad(p.star[i]), dec = catalog_->dec_rad(p.star[i]);
        xyz[i][0] = std::cos(dec) * std::cos(ra);
        xyz[i][1] = std::cos(dec) * std::sin(ra);
        xyz[i][2] = std::sin(dec);
      }
      std::array<double, 5> own;
      PatternKey({xyz[0], xyz[1], xyz[2], xyz[3]}, own);
      bool again = false;
      index.ForEachNear(0, own, 2.0 / 65535, [&](const PatternRecord& q) {
        again = again || std::equal(q.star, q.star + 4, p.star);
      });
      EXPECT_TRUE(again);
      ++checked;
    }
  }
  EXPECT_GT(checked, 20);
}

TEST_F(PatternIndexFile, TruncatedFileIsAnInputError) {
  const std::string bytes = ReadAll(*path_);
  const std::filesystem::path bad = TempPath("truncated.idx");
  for (size_t size : {size_t{0}, size_t{7}, size_t{100}, size_t{700}, bytes.size() / 2,
                      bytes.size() - 1}) {
    WriteAll(bad, bytes.substr(0, size));
    EXPECT_THROW(PatternIndex::Open(bad), InputError) << "size " << size;
  }
  std::filesystem::remove(bad);
  EXPECT_THROW(PatternIndex::Open(TempPath("does-not-exist.idx")), InputError);
}

TEST_F(PatternIndexFile, CorruptedHeaderOrBodyNeverCrashes) {
  // Every header byte flipped: Open throws (checksum, magic, sizes). Random body bytes
  // flipped: Open may succeed, but every lookup either works or throws InputError.
  const std::string bytes = ReadAll(*path_);
  const std::filesystem::path bad = TempPath("corrupt.idx");
  // Header and band table (2 bands) are covered by the header checksum.
  const size_t covered = kHeaderBytes + 2 * kBandBytes;
  for (size_t i = 0; i < covered; i += 5) {
    std::string copy = bytes;
    copy[i] = static_cast<char>(copy[i] ^ 0x5a);
    WriteAll(bad, copy);
    EXPECT_THROW(PatternIndex::Open(bad), InputError) << "byte " << i;
  }
  std::mt19937 rng(11);
  std::uniform_int_distribution<size_t> pos(covered, bytes.size() - 1);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  for (int trial = 0; trial < 8; ++trial) {
    std::string copy = bytes;
    for (int k = 0; k < 2000; ++k) copy[pos(rng)] = static_cast<char>(rng());
    WriteAll(bad, copy);
    // Issue 25: a damaged body is refused by its checksum, never used.
    try {
      PatternIndex::Open(bad);
      ADD_FAILURE() << "a damaged body was opened, trial " << trial;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("body checksum"), std::string::npos) << e.what();
    }
    // Resealed (as if the checksum could not see the damage), lookups still never crash.
    Reseal(copy, 2);
    WriteAll(bad, copy);
    try {
      const PatternIndex index = PatternIndex::Open(bad);
      for (int q = 0; q < 50; ++q) {
        std::array<double, 5> key;
        for (double& k : key) k = uni(rng);
        std::sort(key.begin(), key.end());
        for (size_t b = 0; b < index.band_count(); ++b)
          index.ForEachNear(b, key, 0.05, [](const PatternRecord&) {});
      }
    } catch (const InputError&) {
      // a clear error is fine
    }
  }
  std::filesystem::remove(bad);
}

TEST_F(PatternIndexFile, IdentificationOnADamagedIndexNeverCrashes) {
  // Random body damage (patterns, slot table, star vectors): IdentifyBlind either answers or
  // throws InputError. (Under ASan/UBSan this is the crash test of the whole lookup path.)
  const std::string bytes = ReadAll(*path_);
  const std::filesystem::path bad = TempPath("damaged.idx");
  std::mt19937_64 rng(5);
  blind_test::FieldSpec spec;
  spec.fov_deg = 25;
  const blind_test::TrueField field = blind_test::MakeTrueField(*catalog_, spec, rng);
  std::uniform_int_distribution<size_t> pos(kHeaderBytes + 2 * kBandBytes, bytes.size() - 1);
  BlindOptions options;
  options.max_pattern_stars = 8;
  for (int trial = 0; trial < 4; ++trial) {
    std::string copy = bytes;
    const int damaged = trial < 2 ? 20000 : 50;  // heavy damage, then a few bytes
    for (int k = 0; k < damaged; ++k) copy[pos(rng)] = static_cast<char>(rng());
    Reseal(copy, 2);  // past the body checksum, to reach the lookup path
    WriteAll(bad, copy);
    try {
      const PatternIndex index = PatternIndex::Open(bad);
      const BlindResult r = IdentifyBlind(field.uv, spec.width, spec.height, index, *catalog_, options);
      EXPECT_FALSE(r.reason.empty());
    } catch (const InputError&) {
      // a clear error is fine
    }
  }
  std::filesystem::remove(bad);
}

}  // namespace
}  // namespace skyreg
