#include "skyreg/util/verified_file.h"

#include <xxhash.h>

#include <cinttypes>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>

#include "skyreg/util/paths.h"

namespace skyreg {
namespace {

constexpr const char* kStampTag = "skyreg-verified-v1";

// The stamp of `path`: CacheDir()/verified-<XXH3 of the absolute path>.txt; empty when there is
// no cache directory.
std::filesystem::path StampPath(const std::filesystem::path& path) {
  try {
    std::error_code ec;
    std::filesystem::path abs = std::filesystem::absolute(path, ec);
    if (ec) return {};
    const std::string text = abs.lexically_normal().string();
    char name[64];
    std::snprintf(name, sizeof(name), "verified-%016" PRIx64 ".txt",
                  static_cast<uint64_t>(XXH3_64bits(text.data(), text.size())));
    return CacheDir() / name;
  } catch (...) {
    return {};
  }
}

std::string StampLine(const std::filesystem::path& path, const FileIdentity& id,
                      uint64_t checksum) {
  std::ostringstream os;
  os << kStampTag << ' ' << id.device << ' ' << id.inode << ' ' << id.size << ' ' << id.mtime_ns
     << ' ' << id.ctime_ns << ' ' << checksum << ' '
     << std::filesystem::absolute(path).lexically_normal().string() << '\n';
  return os.str();
}

}  // namespace

uint64_t BodyChecksum(std::string_view bytes, uint64_t seed) {
  return XXH3_64bits_withSeed(bytes.data(), bytes.size(), seed);
}

FileIdentity IdentityOf(const struct stat& st) {
  FileIdentity id;
  id.device = static_cast<uint64_t>(st.st_dev);
  id.inode = static_cast<uint64_t>(st.st_ino);
  id.size = static_cast<uint64_t>(st.st_size);
  id.mtime_ns = int64_t{st.st_mtim.tv_sec} * 1000000000 + st.st_mtim.tv_nsec;
  id.ctime_ns = int64_t{st.st_ctim.tv_sec} * 1000000000 + st.st_ctim.tv_nsec;
  return id;
}

bool VerifiedBefore(const std::filesystem::path& path, const FileIdentity& identity,
                    uint64_t checksum) {
  try {
    const std::filesystem::path stamp = StampPath(path);
    if (stamp.empty()) return false;
    std::ifstream in(stamp, std::ios::binary);
    if (!in) return false;
    std::string line;
    std::getline(in, line);
    return line + '\n' == StampLine(path, identity, checksum);
  } catch (...) {
    return false;
  }
}

bool RecordVerified(const std::filesystem::path& path, const FileIdentity& identity,
                    uint64_t checksum) {
  return RecordVerified(path, identity, checksum, int64_t{std::time(nullptr)} * 1000000000);
}

bool RecordVerified(const std::filesystem::path& path, const FileIdentity& identity,
                    uint64_t checksum, int64_t now_ns) {
  try {
    if (now_ns - identity.ctime_ns <= int64_t{kStampMinAgeSeconds} * 1000000000) return false;
    const std::filesystem::path stamp = StampPath(path);
    if (stamp.empty()) return false;
    WriteFileAtomically(stamp, StampLine(path, identity, checksum));
    return true;
  } catch (...) {
    return false;
  }
}

}  // namespace skyreg
