// skyreg/util/output_file.h: the one way skyreg writes a file the user named.
//
// Every writer (FITS images, PNG rasters and overlays, JSON, WCS headers, rig files) goes
// through OutputFile, so every output path has the same rules:
//  - It is a plain path. No library sees the user's text as anything else: cfitsio's extended
//    file-name syntax ("!x", "x[1]", "mem://", "f(template)") is never parsed, because the
//    libraries are only ever handed the temporary file's name, which skyreg makes up.
//  - An existing directory, a name ending in '/', an existing non-regular file (device, FIFO,
//    socket) and a missing or non-directory parent are refused (InputError naming the path).
//  - Writing is atomic: the bytes go to a temporary file in the same directory
//    (".<name>.skyreg-XXXXXX", created exclusively by mkstemp), which is renamed over the
//    target only when complete. A failed write leaves the target as it was and removes only
//    the temporary file. Nothing else is ever deleted.
//  - A symbolic link is followed: the file it points to is replaced, the link stays.
//  - The new file gets mode 0666 minus the umask (as a plain fopen would).
#pragma once

#include <filesystem>
#include <string>

namespace skyreg {

// Throws InputError (naming `what`, e.g. "--wcs", and the path) unless `path` can be the target
// of an OutputFile (rules above). Returns the path that will really be replaced (symbolic
// links resolved). Lets a command refuse a bad output path before doing any work.
std::filesystem::path CheckOutputPath(const std::filesystem::path& path,
                                      const std::string& what = "output file");

class OutputFile {
 public:
  // Checks `path` (CheckOutputPath) and creates the temporary file beside it.
  explicit OutputFile(const std::filesystem::path& path, const std::string& what = "output file");
  ~OutputFile();  // removes the temporary file unless Commit() succeeded
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  // The temporary file to write (it exists and is empty). Libraries that insist on creating
  // the file themselves (cfitsio's fits_create_diskfile) may call RemoveTemporary() first.
  const std::filesystem::path& temporary() const { return temporary_; }
  void RemoveTemporary();
  // The file that Commit() replaces (symbolic links resolved) and the name the user gave.
  const std::filesystem::path& target() const { return target_; }
  const std::filesystem::path& path() const { return path_; }

  // Flushes the temporary file to disk and renames it over the target.
  void Commit();

 private:
  std::filesystem::path path_;
  std::filesystem::path target_;
  std::filesystem::path temporary_;
  bool committed_ = false;
};

}  // namespace skyreg
