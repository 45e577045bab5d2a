// skyreg/util/output_file.h: the one way skyreg writes a file the user named.
//
// Every writer (FITS images, PNG rasters and overlays, JSON, WCS headers, rig files) goes
// through OutputFile, so every output path has the same rules:
//  - It is a plain path. No library sees the user's text as anything else: cfitsio's extended
//    file-name syntax ("!x", "x[1]", "mem://", "f(template)") is never parsed, because the
//    libraries are only ever handed the temporary file's name, which skyreg makes up.
//  - An existing directory, a name ending in '/' and a missing or non-directory parent are
//    refused (InputError naming the path).
//  - Writing a file is atomic: the bytes go to a temporary file in the same directory
//    (".<name>.skyreg-XXXXXX", created exclusively by mkstemp), which is renamed over the
//    target only when complete. A failed write leaves the target as it was and removes only
//    the temporary file. Nothing else is ever deleted.
//  - A symbolic link is followed: the file it points to is replaced, the link stays.
//  - The new file gets mode 0666 minus the umask (as a plain fopen would).
//  - Streams are written as streams, never renamed over: /dev/stdout, /dev/stderr,
//    /dev/fd/N and /proc/self/fd/N are written to the process's already open descriptor
//    (so `--json /dev/stdout >> log` appends to the log, and `> log` writes where the shell
//    put it), and a path that is (or links to) a character device, a FIFO or a socket
//    (/dev/null, a named pipe) is opened for writing and written to. The bytes still go to a
//    temporary file first (in $TMPDIR, else /tmp) and are copied to the stream by Commit(), so a
//    failed writer sends nothing. Streams are exempt from the file-role rules below.
//  - File roles: a command registers the files it reads (RegisterInputFile) and writes
//    (RegisterOutputFile; the CLI's OutputPath validator does it for every output option).
//    An output that is an input (same st_dev and st_ino as the existing file, symbolic links
//    resolved; also a hard link) or another output of the same command (the same file, or the
//    same resolved path when it does not exist yet) is refused with an InputError naming both,
//    whichever of the two is registered second, so a command refuses it before any work.
//    CheckOutputPath (and so every OutputFile) refuses a registered input as well.
//    RegisterOutputFile also makes (and removes at once) the temporary file the write will
//    need, so a directory that takes no new file (read-only, /proc, /sys) is refused before
//    any work too. A full device is found only when the bytes are written: the write fails,
//    the target is left as it was, and the message names the file and the system's reason.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace skyreg {

// Throws InputError (naming `what`, e.g. "--wcs", and the path) unless `path` can be the target
// of an OutputFile (rules above). Returns the path that will really be replaced (symbolic
// links resolved; for a stream, `path` itself). Lets a command refuse a bad output path before
// doing any work.
std::filesystem::path CheckOutputPath(const std::filesystem::path& path,
                                      const std::string& what = "output file");

// True when `path` is written as a stream (rules above).
bool IsStreamOutput(const std::filesystem::path& path);

// A set of file roles (rules above): the files one piece of work reads and writes. `what` names
// the role in messages ("image", "--json"). AddInput ignores a missing input (its reader reports
// it) and a stream; AddOutput checks the path (CheckOutputPath) and that its directory takes a
// new file. Both throw InputError when the new file clashes with one added before. Thread-safe.
//  - The running command's roles are one process-wide set (RegisterInputFile and
//    RegisterOutputFile below); every OutputFile refuses an input registered there.
//  - A library call that writes files (Python's skyreg.stack and calibrate_night, and the CLI
//    commands through their own set) makes a FileRoles of its own, adds its inputs and its
//    outputs before any work, and so refuses an output that would replace an input without
//    sharing state with other calls in the same process.
class FileRoles {
 public:
  FileRoles();
  ~FileRoles();
  FileRoles(const FileRoles&) = delete;
  FileRoles& operator=(const FileRoles&) = delete;

  void AddInput(const std::filesystem::path& path, const std::string& what);
  void AddOutput(const std::filesystem::path& path, const std::string& what);
  // An output folder: creates `dir` when missing (InputError naming `what` when it cannot be, or
  // is not a directory) and adds dir/name for each of `names` as an output ("<what>/<name>").
  void AddOutputsIn(const std::filesystem::path& dir, const std::vector<std::string>& names,
                    const std::string& what);
  // The name and role of the added input that `path` is (the same file, links resolved), or
  // nullopt.
  std::optional<std::pair<std::string, std::string>> InputAt(const std::filesystem::path& path) const;
  void Clear();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// The running command's roles (process-wide).
FileRoles& CommandFileRoles();
void RegisterInputFile(const std::filesystem::path& path, const std::string& what);
void RegisterOutputFile(const std::filesystem::path& path, const std::string& what);
// Forgets every registered file (tests; a long-lived process between commands).
void ClearFileRoles();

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
  bool is_stream() const { return stream_; }

  // Flushes the temporary file to disk and renames it over the target (a stream: copies it to
  // the stream and removes it).
  void Commit();

 private:
  void CopyToStream();

  std::filesystem::path path_;
  std::filesystem::path target_;
  std::filesystem::path temporary_;
  bool stream_ = false;
  bool committed_ = false;
};

}  // namespace skyreg
