// Tests of util/verified_file.h: the body checksum and the "verified once" stamps.
#include "skyreg/util/verified_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace skyreg {
namespace {

FileIdentity StatOf(const std::filesystem::path& p) {
  struct stat st{};
  EXPECT_EQ(::stat(p.c_str(), &st), 0);
  return IdentityOf(st);
}

TEST(VerifiedFile, BodyChecksumIsXxh3) {
  // Published XXH3_64bits test vector of the empty input (xxHash's sanity tests), and a flipped
  // byte changes the sum.
  EXPECT_EQ(BodyChecksum(""), 0x2D06800538D394C2ull);
  EXPECT_NE(BodyChecksum("abcdefgh"), BodyChecksum("abcdefgi"));
}

TEST(VerifiedFile, AStampHoldsOnlyForTheSameFile) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("skyreg-stamp-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const char* old = std::getenv("SKYREG_CACHE_DIR");
  const std::string saved = old ? old : "";
  setenv("SKYREG_CACHE_DIR", (dir / "cache").c_str(), 1);
  const std::filesystem::path file = dir / "body.bin";
  std::ofstream(file, std::ios::binary) << "0123456789";
  const FileIdentity id = StatOf(file);
  // Too fresh: a write in the same clock tick could hide behind an unchanged ctime.
  EXPECT_FALSE(RecordVerified(file, id, 42, id.ctime_ns + 1000000));
  EXPECT_FALSE(VerifiedBefore(file, id, 42));
  EXPECT_TRUE(RecordVerified(file, id, 42, id.ctime_ns + 10'000'000'000));
  EXPECT_TRUE(VerifiedBefore(file, id, 42));
  EXPECT_FALSE(VerifiedBefore(file, id, 43));            // another checksum in the header
  EXPECT_FALSE(VerifiedBefore(dir / "other.bin", id, 42));  // another path
  // One byte written in place (same inode and size): ctime moves, the stamp no longer holds.
  usleep(20000);
  {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(3);
    f.put('x');
  }
  const FileIdentity changed = StatOf(file);
  EXPECT_EQ(changed.inode, id.inode);
  EXPECT_EQ(changed.size, id.size);
  EXPECT_FALSE(VerifiedBefore(file, changed, 42));
  if (old) {
    setenv("SKYREG_CACHE_DIR", saved.c_str(), 1);
  } else {
    unsetenv("SKYREG_CACHE_DIR");
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace skyreg
