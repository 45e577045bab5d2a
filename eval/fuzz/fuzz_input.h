// eval/fuzz/fuzz_input.h: what every fuzz target shares (docs/fuzzing.md).
//
// The parsers under test read files by path (cfitsio, libtiff, LibRaw insist on it), so each
// input is written to one temporary file per process and the parser is called on its name.
// skyreg::Error (InputError, InternalError) is the expected answer to a bad input; any other
// exception escaping a parser (std::bad_alloc, a library's own exception type) is a finding:
// it aborts, so libFuzzer and the replay driver report it with the input that caused it.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "skyreg/util/error.h"

namespace skyreg::fuzz {

// This process's directory for its inputs, removed when the process exits normally (the
// replay tests start thousands of processes: left behind, their directories filled /tmp).
struct FuzzTempDir {
  std::filesystem::path path;
  FuzzTempDir() {
    const char* tmp = std::getenv("TMPDIR");
    path = std::filesystem::path(tmp && *tmp ? tmp : "/tmp") / ("skyreg-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(path);
  }
  ~FuzzTempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path, ignored);
  }
};

// The temporary file for this process's inputs: $TMPDIR/skyreg-fuzz-<pid>/input<extension>.
inline std::filesystem::path WriteInput(const uint8_t* data, size_t size,
                                        const std::string& extension) {
  static const FuzzTempDir dir;
  const std::filesystem::path path = dir.path / ("input" + extension);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
  return path;
}

// Runs `parse`; skyreg::Error is a correct refusal, everything else aborts (a finding).
template <typename F>
void Guarded(F&& parse) {
  try {
    parse();
  } catch (const skyreg::Error&) {
    // the expected answer to a bad file
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz: FINDING: a non-skyreg exception escaped: %s\n", e.what());
    std::abort();
  }
}

}  // namespace skyreg::fuzz
