// skyreg/util/verified_file.h: checksums of cache bodies, and "verified once" stamps so that a
// large cache (the catalogue image, the pattern index) is read whole only once per file.
//
// BodyChecksum is XXH3-64 (libxxhash): a fast non-cryptographic hash, so it guards against
// accidents (a byte changed by a tool, a stale or partly copied file), not adversaries.
//
// A stamp records that the file with a given identity (device, inode, size, mtime and ctime in
// ns) had a body whose checksum matched. The kernel updates ctime on every write, truncate,
// chmod or utimes through the file system, and no unprivileged process can set it back, so a
// file changed after its stamp was written no longer matches it and is read whole again; a
// file renamed into place is a new inode. A stamp is only written when the file's ctime is more
// than kStampMinAgeSeconds old, so that a write in the same tick of the file system's coarse
// clock as the check cannot hide behind an unchanged ctime. What a stamp does not see: a change
// below the file system (a failing disk returning other bytes for the same file); the file's
// own header checks still run on every open.
// Stamps live in CacheDir() (never beside a user's file), one small text file per verified
// path, written atomically; when they cannot be written the body is simply checked on every
// open.
#pragma once

#include <sys/stat.h>

#include <cstdint>
#include <filesystem>
#include <string_view>

namespace skyreg {

inline constexpr int kStampMinAgeSeconds = 2;

// XXH3-64 of `bytes` with `seed`.
uint64_t BodyChecksum(std::string_view bytes, uint64_t seed = 0);

// What identifies one version of a file (from fstat of the descriptor that was mapped).
struct FileIdentity {
  uint64_t device = 0, inode = 0, size = 0;
  int64_t mtime_ns = 0, ctime_ns = 0;
};
FileIdentity IdentityOf(const struct stat& st);

// True when a stamp says the file at `path` with `identity` had a body of checksum `checksum`.
// Never throws (false when there is no stamp or it cannot be read).
bool VerifiedBefore(const std::filesystem::path& path, const FileIdentity& identity,
                    uint64_t checksum);

// Writes that stamp (best effort: false when the file is too fresh or the stamp cannot be
// written). Never throws.
bool RecordVerified(const std::filesystem::path& path, const FileIdentity& identity,
                    uint64_t checksum);
// The same with the present time given (ns since the epoch; tests).
bool RecordVerified(const std::filesystem::path& path, const FileIdentity& identity,
                    uint64_t checksum, int64_t now_ns);

}  // namespace skyreg
