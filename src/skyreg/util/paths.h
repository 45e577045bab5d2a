// skyreg/util/paths.h: where skyreg keeps derived files, and small file helpers.
#pragma once

#include <filesystem>
#include <string>

namespace skyreg {

// Directory for caches (the binary catalogue cache): $SKYREG_CACHE_DIR if set, else
// $XDG_CACHE_HOME/skyreg, else $HOME/.cache/skyreg, else /tmp/skyreg-cache. Created on demand.
std::filesystem::path CacheDir();

// Reads a whole file; throws InputError naming the path when it cannot be read.
std::string ReadFileToString(const std::filesystem::path& path);

// Writes a whole file atomically through OutputFile (util/output_file.h: plain path, no
// directory, temporary file + rename); throws InputError on failure.
void WriteFileAtomically(const std::filesystem::path& path, const std::string& contents);

}  // namespace skyreg
