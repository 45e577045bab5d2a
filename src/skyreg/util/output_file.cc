#include "skyreg/util/output_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <system_error>
#include <vector>

#include "skyreg/util/error.h"

namespace skyreg {
namespace fs = std::filesystem;

fs::path CheckOutputPath(const fs::path& path, const std::string& what) {
  const std::string name = path.string();
  SKYREG_REQUIRE(!name.empty(), what << ": empty output file name");
  SKYREG_REQUIRE(name.back() != '/',
                 what << " " << name << ": names a directory (ends in '/'), expected a file name");
  std::error_code ec;
  fs::path target = path;
  // Follow symbolic links (a chain of them) to the file that will be replaced.
  for (int hops = 0; fs::is_symlink(fs::symlink_status(target, ec)); ++hops) {
    SKYREG_REQUIRE(hops < 40, what << " " << name << ": too many levels of symbolic links");
    fs::path link = fs::read_symlink(target, ec);
    SKYREG_REQUIRE(!ec, what << " " << name << ": cannot read the symbolic link: " << ec.message());
    target = link.is_absolute() ? link : target.parent_path() / link;
  }
  const fs::file_status status = fs::status(target, ec);
  if (fs::exists(status)) {
    SKYREG_REQUIRE(!fs::is_directory(status),
                   what << " " << name << ": is a directory, expected a file name");
    SKYREG_REQUIRE(fs::is_regular_file(status),
                   what << " " << name
                        << ": exists and is not a regular file (device, pipe or socket); refusing "
                           "to replace it");
  }
  fs::path parent = target.parent_path();
  if (parent.empty()) parent = ".";
  const fs::file_status parent_status = fs::status(parent, ec);
  SKYREG_REQUIRE(fs::exists(parent_status),
                 what << " " << name << ": directory " << parent.string() << " does not exist");
  SKYREG_REQUIRE(fs::is_directory(parent_status),
                 what << " " << name << ": " << parent.string() << " is not a directory");
  return target;
}

OutputFile::OutputFile(const fs::path& path, const std::string& what) : path_(path) {
  target_ = CheckOutputPath(path, what);
  fs::path parent = target_.parent_path();
  std::string pattern = (parent.empty() ? fs::path(".") : parent) / ("." + target_.filename().string());
  pattern += ".skyreg-XXXXXX";
  std::vector<char> buffer(pattern.begin(), pattern.end());
  buffer.push_back('\0');
  const int fd = ::mkstemp(buffer.data());
  SKYREG_REQUIRE(fd >= 0, what << " " << path.string() << ": cannot create a file in "
                               << (parent.empty() ? "." : parent.string()) << ": "
                               << std::strerror(errno));
  // mkstemp makes the file 0600; give it what fopen would (0666 minus the umask).
  const mode_t mask = ::umask(0);
  ::umask(mask);
  ::fchmod(fd, 0666 & ~mask);
  ::close(fd);
  temporary_ = buffer.data();
}

OutputFile::~OutputFile() {
  if (!committed_ && !temporary_.empty()) {
    std::error_code ec;
    fs::remove(temporary_, ec);
  }
}

void OutputFile::RemoveTemporary() {
  std::error_code ec;
  fs::remove(temporary_, ec);
}

void OutputFile::Commit() {
  SKYREG_CHECK(!committed_, "OutputFile committed twice");
  const int fd = ::open(temporary_.c_str(), O_RDONLY);
  SKYREG_REQUIRE(fd >= 0, path_.string() << ": the temporary file " << temporary_.string()
                                         << " vanished before it was complete");
  const bool synced = ::fsync(fd) == 0;
  ::close(fd);
  SKYREG_REQUIRE(synced, path_.string() << ": cannot write to disk: " << std::strerror(errno));
  std::error_code ec;
  fs::rename(temporary_, target_, ec);
  SKYREG_REQUIRE(!ec, path_.string() << ": cannot replace the file: " << ec.message());
  committed_ = true;
}

}  // namespace skyreg
