#include "skyreg/util/paths.h"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <system_error>
#include <unistd.h>

#include "skyreg/util/error.h"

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
  std::ifstream in(path, std::ios::binary);
  SKYREG_REQUIRE(in, path.string() << ": cannot open for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  SKYREG_REQUIRE(!in.bad(), path.string() << ": read error");
  return ss.str();
}

void WriteFileAtomically(const std::filesystem::path& path, const std::string& contents) {
  std::filesystem::path tmp = path;
  tmp += ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    SKYREG_REQUIRE(out, tmp.string() << ": cannot open for writing");
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    SKYREG_REQUIRE(out, tmp.string() << ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) std::filesystem::remove(tmp);
  SKYREG_REQUIRE(!ec, path.string() << ": cannot rename temporary file: " << ec.message());
}

}  // namespace skyreg
