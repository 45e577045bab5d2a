#include "skyreg/util/paths.h"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <system_error>
#include <unistd.h>

#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"

namespace skyreg {

std::filesystem::path CacheDir() {
  std::filesystem::path dir;
  if (const char* env = std::getenv("SKYREG_CACHE_DIR"); env && *env) {
    dir = env;
  } else if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg) {
    dir = std::filesystem::path(xdg) / "skyreg";
  } else if (const char* home = std::getenv("HOME"); home && *home) {
    dir = std::filesystem::path(home) / ".cache" / "skyreg";
  } else {
    dir = "/tmp/skyreg-cache";
  }
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  SKYREG_REQUIRE(!ec, "cannot create cache directory " << dir << ": " << ec.message());
  return dir;
}

std::string ReadFileToString(const std::filesystem::path& path) {
  std::error_code ec;
  SKYREG_REQUIRE(!std::filesystem::is_directory(path, ec),
                 path.string() << ": is a directory, expected a file");
  std::ifstream in(path, std::ios::binary);
  SKYREG_REQUIRE(in, path.string() << ": cannot open for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  SKYREG_REQUIRE(!in.bad(), path.string() << ": read error");
  return ss.str();
}

void WriteFileAtomically(const std::filesystem::path& path, const std::string& contents) {
  OutputFile output(path);
  {
    std::ofstream out(output.temporary(), std::ios::binary | std::ios::trunc);
    SKYREG_REQUIRE(out, path.string() << ": cannot open for writing");
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    SKYREG_REQUIRE(out, path.string() << ": write failed (disk full?)");
  }
  output.Commit();
}

}  // namespace skyreg
