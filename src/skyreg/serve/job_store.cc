// skyreg/serve/job_store.cc: see job_store.h.
#include "skyreg/serve/job_store.h"

#include <fcntl.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>
#include <system_error>

#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/paths.h"

namespace skyreg {

namespace fs = std::filesystem;

namespace {

constexpr JobStatus kStatuses[] = {JobStatus::kQueued, JobStatus::kSolving, JobStatus::kSuccess,
                                   JobStatus::kFailure};

// A directory name that is a job id: 1..9 digits, no leading zero (so "007" or "1e3" is never
// taken for a job).
std::optional<int> JobIdFromName(const std::string& name) {
  if (name.empty() || name.size() > 9 || name[0] == '0') return std::nullopt;
  for (char c : name) {
    if (c < '0' || c > '9') return std::nullopt;
  }
  return std::stoi(name);
}

}  // namespace

UploadSpool::UploadSpool(const fs::path& incoming_dir) {
  std::string name = (incoming_dir / "upload-XXXXXX").string();
  fd_ = ::mkostemp(name.data(), O_CLOEXEC);
  if (fd_ < 0) throw InputError(incoming_dir.string() + ": cannot create an upload file: " + std::strerror(errno));
  path_ = name;
  state_ = XXH3_createState();
  XXH3_64bits_reset(state_);
  buffer_.reserve(kBufferBytes);
}

UploadSpool::~UploadSpool() {
  if (fd_ >= 0) ::close(fd_);
  if (!path_.empty()) ::unlink(path_.c_str());
  XXH3_freeState(state_);
}

bool UploadSpool::Write(const char* data, size_t n) {
  if (!write_error_.empty()) return false;
  if (head_.size() < 2880) head_.append(data, std::min(n, 2880 - head_.size()));
  XXH3_64bits_update(state_, data, n);
  bytes_ += static_cast<int64_t>(n);
  // cpp-httplib hands the body over in 4 kB pieces: gathered into kBufferBytes before a write,
  // so a 24 MB upload costs ~24 write calls instead of ~6000.
  if (buffer_.size() + n > kBufferBytes && !Flush()) return false;
  if (n >= kBufferBytes) return WriteAll(data, n);
  buffer_.insert(buffer_.end(), data, data + n);
  return true;
}

bool UploadSpool::Flush() {
  const bool ok = WriteAll(buffer_.data(), buffer_.size());
  buffer_.clear();
  return ok;
}

bool UploadSpool::WriteAll(const char* data, size_t n) {
  while (n > 0) {
    const ssize_t written = ::write(fd_, data, n);
    if (written < 0 && errno == EINTR) continue;
    if (written <= 0) {
      write_error_ = std::string("cannot store the upload: ") + std::strerror(errno);
      return false;
    }
    data += written;
    n -= static_cast<size_t>(written);
  }
  return true;
}

bool UploadSpool::Finish() {
  if (write_error_.empty()) Flush();
  // No fsync: the store survives a killed server (the kernel keeps the written pages), as the
  // job.json writes do (util/paths.h WriteFileAtomically does not sync either); it does not
  // claim to survive a power cut. An fsync here cost ~40 ms per 24 MB upload
  // (tools/latency_bench.py, docs/serve.md), more than the rest of receiving it.
  if (::close(fd_) != 0 && write_error_.empty()) {
    write_error_ = std::string("cannot store the upload: ") + std::strerror(errno);
  }
  fd_ = -1;
  return write_error_.empty();
}

uint64_t UploadSpool::hash() const { return XXH3_64bits_digest(state_); }

UploadKind SniffUpload(const std::string& bytes) {
  auto starts = [&bytes](const char* magic, size_t n) { return bytes.size() >= n && bytes.compare(0, n, magic, n) == 0; };
  if (starts("SIMPLE  =", 9)) {
    // A FITS primary header: a star list has NAXIS = 0 and an extension (the reader decides).
    const size_t end = std::min<size_t>(bytes.size(), 2880);
    const std::string header = bytes.substr(0, end);
    for (size_t card = 0; card + 80 <= header.size(); card += 80) {
      if (header.compare(card, 8, "NAXIS   ") == 0) {
        const size_t eq = header.find('=', card);
        if (eq != std::string::npos && eq < card + 80) {
          const std::string value = header.substr(eq + 1, 30);
          if (value.find_first_not_of(' ') != std::string::npos &&
              value[value.find_first_not_of(' ')] == '0') {
            return UploadKind::kStarList;
          }
        }
        break;
      }
    }
    return UploadKind::kFitsImage;
  }
  if (starts("\xFF\xD8\xFF", 3)) return UploadKind::kJpeg;
  if (starts("\x89PNG\r\n\x1A\n", 8)) return UploadKind::kPng;
  if (starts("II*\0", 4) || starts("MM\0*", 4)) return UploadKind::kTiff;
  return UploadKind::kUnknown;
}

const char* UploadKindName(UploadKind kind) {
  switch (kind) {
    case UploadKind::kFitsImage: return "fits";
    case UploadKind::kStarList: return "xyls";
    case UploadKind::kJpeg: return "jpeg";
    case UploadKind::kPng: return "png";
    case UploadKind::kTiff: return "tiff";
    case UploadKind::kUnknown: break;
  }
  return "unknown";
}

const char* JobStatusName(JobStatus status) {
  switch (status) {
    case JobStatus::kQueued: return "queued";
    case JobStatus::kSolving: return "solving";
    case JobStatus::kSuccess: return "success";
    case JobStatus::kFailure: return "failure";
  }
  return "failure";
}

std::string NowUtcText() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const long micro = static_cast<long>(
      std::chrono::duration_cast<std::chrono::microseconds>(now.time_since_epoch()).count() % 1000000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char text[64];
  std::snprintf(text, sizeof text, "%04d-%02d-%02d %02d:%02d:%02d.%06ld", tm.tm_year + 1900, tm.tm_mon + 1,
                tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, micro);
  return text;
}

nlohmann::json JobRecordToJson(const JobRecord& r) {
  return {{"id", r.id},
          {"status", JobStatusName(r.status)},
          {"original_filename", r.original_filename},
          {"kind", r.kind},
          {"settings", r.settings},
          {"submitted_utc", r.submitted_utc},
          {"started_utc", r.started_utc},
          {"finished_utc", r.finished_utc},
          {"error_message", r.error_message},
          {"calibration", r.calibration},
          {"objects_in_field", r.objects_in_field},
          {"log", r.log}};
}

JobRecord JobRecordFromJson(const nlohmann::json& j, const std::string& what) {
  try {
    JobRecord r;
    r.id = j.at("id").get<int>();
    const std::string status = j.at("status").get<std::string>();
    bool known = false;
    for (JobStatus s : kStatuses) {
      if (status == JobStatusName(s)) {
        r.status = s;
        known = true;
      }
    }
    if (!known) throw InputError(what + ": field 'status': expected queued, solving, success or failure, got '" + status + "'");
    r.original_filename = j.at("original_filename").get<std::string>();
    r.kind = j.at("kind").get<std::string>();
    r.settings = j.at("settings");
    r.submitted_utc = j.at("submitted_utc").get<std::string>();
    r.started_utc = j.at("started_utc").get<std::string>();
    r.finished_utc = j.at("finished_utc").get<std::string>();
    r.error_message = j.at("error_message").get<std::string>();
    r.calibration = j.at("calibration");
    r.log = j.at("log").get<std::vector<std::string>>();
    r.objects_in_field = j.value("objects_in_field", std::vector<std::string>{});
    return r;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(what + ": not a job record: " + e.what());
  }
}

JobStore::JobStore(const fs::path& data_dir) : data_dir_(data_dir) {
  std::error_code ec;
  fs::create_directories(data_dir_ / "jobs", ec);
  if (ec || !fs::is_directory(data_dir_ / "jobs")) {
    throw InputError("--data " + data_dir_.string() + ": cannot create the jobs directory: " + ec.message());
  }
  fs::create_directories(IncomingDir(), ec);
  if (ec || !fs::is_directory(IncomingDir())) {
    throw InputError("--data " + data_dir_.string() + ": cannot create the incoming directory: " + ec.message());
  }
  // Uploads cut off by a stop: the store owns this directory and its "upload-" files.
  for (const fs::directory_entry& file : fs::directory_iterator(IncomingDir())) {
    if (file.path().filename().string().rfind("upload-", 0) == 0) fs::remove(file.path(), ec);
  }
  for (const fs::directory_entry& entry : fs::directory_iterator(data_dir_ / "jobs")) {
    const std::optional<int> id = JobIdFromName(entry.path().filename().string());
    if (!id || !entry.is_directory()) continue;
    // A write cut short by a kill leaves its temporary file (".job.json.skyreg-XXXXXX",
    // util/output_file.h), never a half-written target: the store owns these directories and
    // removes such leftovers.
    for (const fs::directory_entry& file : fs::directory_iterator(entry.path())) {
      const std::string name = file.path().filename().string();
      if (name.size() > 1 && name[0] == '.' && name.find(".skyreg-") != std::string::npos) fs::remove(file.path(), ec);
    }
    const fs::path record_path = entry.path() / "job.json";
    if (!fs::exists(record_path)) continue;  // a job being created when the server stopped
    JobRecord record = JobRecordFromJson(ParseJson(ReadFileToString(record_path), record_path.string()),
                                         record_path.string());
    if (record.id != *id) throw InputError(record_path.string() + ": field 'id' is not the directory's number");
    jobs_[*id] = std::move(record);
    next_id_ = std::max(next_id_, *id + 1);
  }
}

fs::path JobStore::JobDir(int id) const { return data_dir_ / "jobs" / std::to_string(id); }

JobRecord JobStore::Create(JobRecord record, UploadSpool* upload) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    record.id = next_id_++;
  }
  std::error_code ec;
  fs::create_directories(JobDir(record.id), ec);
  if (ec) throw InputError(JobDir(record.id).string() + ": cannot create the job directory: " + ec.message());
  if (upload != nullptr) {
    // The same file system (both under --data), so a rename: whole or not there.
    fs::rename(upload->path(), UploadPath(record.id), ec);
    if (ec) throw InputError(UploadPath(record.id).string() + ": cannot store the upload: " + ec.message());
    upload->Release();
  }
  Save(record);
  return record;
}

void JobStore::Save(const JobRecord& record) {
  std::lock_guard<std::mutex> lock(mutex_);
  WriteFileAtomically(JobDir(record.id) / "job.json", JobRecordToJson(record).dump(1) + "\n");
  jobs_[record.id] = record;
}

std::optional<JobRecord> JobStore::Get(int id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = jobs_.find(id);
  if (it == jobs_.end()) return std::nullopt;
  return it->second;
}

std::vector<int> JobStore::Resumable() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<int> ids;
  for (const auto& [id, record] : jobs_) {
    if (record.status == JobStatus::kQueued || record.status == JobStatus::kSolving) ids.push_back(id);
  }
  return ids;
}

size_t JobStore::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return jobs_.size();
}

}  // namespace skyreg
