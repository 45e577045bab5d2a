#include "skyreg/util/output_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <optional>
#include <system_error>
#include <vector>

#include "skyreg/util/error.h"

namespace skyreg {
namespace fs = std::filesystem;
namespace {

// The descriptor a path names by itself (/dev/stdout, /dev/stderr, /dev/fd/N,
// /proc/self/fd/N), before any link is followed: these must be written through the open
// descriptor, never re-opened (a re-open would truncate or overwrite what the shell opened).
std::optional<int> NamedDescriptor(const fs::path& path) {
  const std::string name = path.lexically_normal().string();
  if (name == "/dev/stdout") return 1;
  if (name == "/dev/stderr") return 2;
  for (const char* prefix : {"/dev/fd/", "/proc/self/fd/"}) {
    const std::string p = prefix;
    if (name.size() > p.size() && name.compare(0, p.size(), p) == 0) {
      const std::string digits = name.substr(p.size());
      if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) {
        return std::nullopt;
      }
      return std::atoi(digits.c_str());
    }
  }
  return std::nullopt;
}

bool IsStreamType(const fs::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return false;
  return S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode) || S_ISSOCK(st.st_mode);
}

struct FileId {
  dev_t dev = 0;
  ino_t ino = 0;
};
std::optional<FileId> IdOf(const fs::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return std::nullopt;
  return FileId{st.st_dev, st.st_ino};
}

struct RegisteredFile {
  std::string what;
  std::string name;       // as the user gave it
  std::string canonical;  // resolved absolute path (outputs)
  std::optional<FileId> id;
};

bool SameId(const std::optional<FileId>& a, const std::optional<FileId>& b) {
  return a && b && a->dev == b->dev && a->ino == b->ino;
}

std::string OverwriteMessage(const std::string& out_what, const std::string& out_name,
                             const std::string& in_what, const std::string& in_name) {
  return out_what + " " + out_name + ": is the same file as the " + in_what + " " + in_name +
         "; refusing to overwrite an input (choose another name)";
}

}  // namespace

struct FileRoles::State {
  mutable std::mutex mutex;
  std::vector<RegisteredFile> inputs, outputs;
  // The added input that `id` is, or nullptr. Caller holds the mutex.
  const RegisteredFile* InputWithId(const std::optional<FileId>& id) const {
    for (const RegisteredFile& f : inputs) {
      if (SameId(f.id, id)) return &f;
    }
    return nullptr;
  }
};

FileRoles::FileRoles() : state_(std::make_unique<State>()) {}
FileRoles::~FileRoles() = default;

FileRoles& CommandFileRoles() {
  static FileRoles* roles = new FileRoles;  // never destroyed: used until exit
  return *roles;
}

std::optional<std::pair<std::string, std::string>> FileRoles::InputAt(const fs::path& path) const {
  const std::optional<FileId> id = IdOf(path);
  std::lock_guard<std::mutex> lock(state_->mutex);
  if (const RegisteredFile* input = state_->InputWithId(id)) return std::make_pair(input->name, input->what);
  return std::nullopt;
}

bool IsStreamOutput(const fs::path& path) {
  return NamedDescriptor(path).has_value() || IsStreamType(path);
}

fs::path CheckOutputPath(const fs::path& path, const std::string& what) {
  const std::string name = path.string();
  SKYREG_REQUIRE(!name.empty(), what << ": empty output file name");
  if (std::optional<int> fd = NamedDescriptor(path)) {
    SKYREG_REQUIRE(::fcntl(*fd, F_GETFL) != -1,
                   what << " " << name << ": descriptor " << *fd << " is not open");
    return path;
  }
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
    if (IsStreamType(target)) return path;  // a device, FIFO or socket: written as a stream
    SKYREG_REQUIRE(fs::is_regular_file(status),
                   what << " " << name << ": exists and is not a regular file; refusing to replace it");
    if (const auto input = CommandFileRoles().InputAt(target)) {
      throw InputError(OverwriteMessage(what, name, input->second, input->first));
    }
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

void FileRoles::AddInput(const fs::path& path, const std::string& what) {
  const std::optional<FileId> id = IdOf(path);
  if (!id || IsStreamOutput(path)) return;  // missing (the reader says so) or a stream
  std::lock_guard<std::mutex> lock(state_->mutex);
  for (const RegisteredFile& out : state_->outputs) {
    if (SameId(out.id, id)) throw InputError(OverwriteMessage(out.what, out.name, what, path.string()));
  }
  if (state_->InputWithId(id) == nullptr) state_->inputs.push_back({what, path.string(), "", id});
}

void FileRoles::AddOutput(const fs::path& path, const std::string& what) {
  const fs::path target = CheckOutputPath(path, what);  // refuses the command's inputs
  if (IsStreamOutput(path) || IsStreamOutput(target)) return;
  // The directory must take a new file now, before the work, not only when the result is
  // written (a read-only directory or file system, /proc, /sys, no inodes left): the temporary
  // file the OutputFile will make, created and removed at once.
  { OutputFile probe(path, what); }
  std::error_code ec;
  RegisteredFile file{what, path.string(), fs::weakly_canonical(fs::absolute(target, ec), ec).string(),
                      IdOf(target)};
  if (ec) file.canonical = fs::absolute(target).lexically_normal().string();
  std::lock_guard<std::mutex> lock(state_->mutex);
  if (const RegisteredFile* input = state_->InputWithId(file.id)) {
    throw InputError(OverwriteMessage(what, file.name, input->what, input->name));
  }
  for (const RegisteredFile& out : state_->outputs) {
    if (out.canonical != file.canonical && !SameId(out.id, file.id)) continue;
    if (out.what == what) return;  // the same option checked twice
    throw InputError(what + " " + file.name + ": is the same file as " + out.what + " " + out.name +
                     "; two outputs of one command cannot share a file");
  }
  state_->outputs.push_back(std::move(file));
}

void FileRoles::AddOutputsIn(const fs::path& dir, const std::vector<std::string>& names,
                             const std::string& what) {
  const std::string name = dir.string();
  SKYREG_REQUIRE(!name.empty(), what << ": empty folder name");
  std::error_code ec;
  SKYREG_REQUIRE(!fs::exists(dir, ec) || fs::is_directory(dir, ec),
                 what << " " << name << ": exists and is not a directory (expected an output folder)");
  fs::create_directories(dir, ec);
  SKYREG_REQUIRE(!ec, what << " " << name << ": cannot make the folder: " << ec.message());
  for (const std::string& file : names) AddOutput(dir / file, what + "/" + file);
}

void FileRoles::Clear() {
  std::lock_guard<std::mutex> lock(state_->mutex);
  state_->inputs.clear();
  state_->outputs.clear();
}

void RegisterInputFile(const fs::path& path, const std::string& what) {
  CommandFileRoles().AddInput(path, what);
}

void RegisterOutputFile(const fs::path& path, const std::string& what) {
  CommandFileRoles().AddOutput(path, what);
}

void ClearFileRoles() { CommandFileRoles().Clear(); }

OutputFile::OutputFile(const fs::path& path, const std::string& what) : path_(path) {
  target_ = CheckOutputPath(path, what);
  stream_ = IsStreamOutput(path) || IsStreamOutput(target_);
  fs::path parent = target_.parent_path();
  std::string pattern;
  if (stream_) {
    // A stream has no directory of its own: stage the bytes in the temporary directory.
    const char* tmp = std::getenv("TMPDIR");
    parent = (tmp != nullptr && *tmp != '\0') ? fs::path(tmp) : fs::path("/tmp");
    pattern = (parent / ".stream.skyreg-XXXXXX").string();
  } else {
    // Built by append, not "." + string: GCC 12 raises a false -Wrestrict on the operator+.
    std::string hidden(1, '.');
    hidden.append(target_.filename().string()).append(".skyreg-XXXXXX");
    pattern = ((parent.empty() ? fs::path(".") : parent) / hidden).string();
  }
  std::vector<char> buffer(pattern.begin(), pattern.end());
  buffer.push_back('\0');
  const int fd = ::mkstemp(buffer.data());
  SKYREG_REQUIRE(fd >= 0, what << " " << path.string() << ": cannot create a file in "
                               << (parent.empty() ? "." : parent.string()) << ": "
                               << std::strerror(errno));
  // mkstemp makes the file 0600; give it what fopen would (0666 minus the umask).
  const mode_t mask = ::umask(0);
  ::umask(mask);
  if (!stream_) ::fchmod(fd, 0666 & ~mask);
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

void OutputFile::CopyToStream() {
  const int in = ::open(temporary_.c_str(), O_RDONLY);
  SKYREG_REQUIRE(in >= 0, path_.string() << ": the temporary file " << temporary_.string()
                                         << " vanished before it was complete");
  const std::optional<int> named = NamedDescriptor(path_);
  const int out = named ? *named : ::open(path_.c_str(), O_WRONLY | O_NOCTTY | O_CLOEXEC);
  if (out < 0) {
    const int error = errno;
    ::close(in);
    throw InputError(path_.string() + ": cannot open for writing: " + std::strerror(error));
  }
  std::vector<char> buffer(1 << 16);
  std::string failure;
  for (;;) {
    const ssize_t n = ::read(in, buffer.data(), buffer.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) failure = std::string("cannot read the temporary file: ") + std::strerror(errno);
    if (n <= 0) break;
    for (ssize_t done = 0; done < n && failure.empty();) {
      const ssize_t w = ::write(out, buffer.data() + done, static_cast<size_t>(n - done));
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) failure = std::string("write failed: ") + std::strerror(w < 0 ? errno : ENOSPC);
      if (w > 0) done += w;
    }
    if (!failure.empty()) break;
  }
  ::close(in);
  if (!named) ::close(out);
  RemoveTemporary();
  SKYREG_REQUIRE(failure.empty(), path_.string() << ": " << failure);
}

void OutputFile::Commit() {
  SKYREG_CHECK(!committed_, "OutputFile committed twice");
  if (stream_) {
    CopyToStream();
    committed_ = true;
    return;
  }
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
