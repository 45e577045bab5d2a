// skyreg/serve/job_store.h: the jobs of `skyreg serve`, on disk.
//
// One directory per job under DATA/jobs/<id>/ (id: a server-made positive integer, the only
// thing a path is ever built from; a client's file name is kept as data in job.json and never
// used as a path):
//   job.json   the record (JobRecord: status, settings, times, calibration, the solver's log)
//   upload     the uploaded bytes, when they are an image or a star list (content-checked)
// An upload is received into DATA/incoming/upload-XXXXXX as it arrives (UploadSpool: never held
// whole in memory) and renamed to its job's `upload` when complete; a server stopped while
// receiving leaves such a file, which the next start removes.
//   wcs.fits, new.fits, corr.fits, rdls.fits, annotated.png   the solver's outputs
// Every write is atomic (util/paths.h WriteFileAtomically: a temporary file renamed over the
// target), so a server killed at any moment leaves each job as it was before or after a step:
// a restart (Open) finds the queued and the interrupted jobs (Resumable) and serves the
// finished ones. Submission ids and job ids are the same numbers (one job per submission).
// Thread-safe: one mutex around the id counter and the records.
// Failure: a data directory that cannot be created or a damaged job.json throws InputError
// naming the path.
#pragma once

#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

struct XXH3_state_s;

namespace skyreg {

// What an upload is, by its content (never by its name).
enum class UploadKind { kUnknown, kFitsImage, kStarList, kJpeg, kPng, kTiff };

// The content check: FITS (SIMPLE = T; a star list when its primary HDU holds no image and a
// binary table follows, told apart later by dropin/star_table.h), JPEG, PNG, TIFF magic bytes.
UploadKind SniffUpload(const std::string& bytes);
const char* UploadKindName(UploadKind kind);

// An upload being received: its bytes go to a new file in `incoming_dir` as they come (so memory
// does not grow with the upload), with their XXH3-64 and the first 2880 bytes (a FITS header
// block, enough for SniffUpload) kept on the side. The file is removed by the destructor unless
// JobStore::Create took it. Throws InputError when the file cannot be created.
class UploadSpool {
 public:
  explicit UploadSpool(const std::filesystem::path& incoming_dir);
  ~UploadSpool();
  UploadSpool(const UploadSpool&) = delete;
  UploadSpool& operator=(const UploadSpool&) = delete;

  // Appends (gathered in a 1 MB buffer, so memory stays bounded); false when a write failed (a
  // full disk: write_error() says why).
  bool Write(const char* data, size_t n);
  // Writes what is buffered and closes (no fsync: see job_store.cc); false (and write_error())
  // when that failed.
  bool Finish();
  int64_t bytes() const { return bytes_; }
  const std::string& head() const { return head_; }
  uint64_t hash() const;
  const std::filesystem::path& path() const { return path_; }
  const std::string& write_error() const { return write_error_; }
  void Release() { path_.clear(); }  // the file now belongs to a job

 private:
  static constexpr size_t kBufferBytes = size_t{1} << 20;
  bool Flush();                               // buffer_ to the file
  bool WriteAll(const char* data, size_t n);  // false and write_error_ when a write failed

  std::filesystem::path path_;
  int fd_ = -1;
  std::vector<char> buffer_;  // bytes received and not yet written (< kBufferBytes)
  int64_t bytes_ = 0;
  std::string head_;
  std::string write_error_;
  XXH3_state_s* state_ = nullptr;
};

enum class JobStatus { kQueued, kSolving, kSuccess, kFailure };
const char* JobStatusName(JobStatus status);

struct JobRecord {
  int id = 0;
  JobStatus status = JobStatus::kQueued;
  std::string original_filename;  // as the client sent it: data, never a path
  std::string kind;               // UploadKindName
  nlohmann::json settings = nlohmann::json::object();  // the request-json (session removed)
  std::string submitted_utc, started_utc, finished_utc;
  std::string error_message;      // why a job failed
  nlohmann::json calibration;     // nova's calibration object when solved (null otherwise)
  std::vector<std::string> objects_in_field;  // named catalogue stars the solve identified
  std::vector<std::string> log;   // the solver's lines
};

nlohmann::json JobRecordToJson(const JobRecord& record);
JobRecord JobRecordFromJson(const nlohmann::json& j, const std::string& what);

// "2026-12-24 04:01:02.123456" (UTC, nova's format of its times).
std::string NowUtcText();

class JobStore {
 public:
  // Creates DATA/jobs and DATA/incoming when missing, empties DATA/incoming (uploads cut off by
  // a stop) and reads every job.json under DATA/jobs.
  explicit JobStore(const std::filesystem::path& data_dir);

  // A new job: moves the received upload (when `upload` is given; it must be Finish()ed) to the
  // job's `upload` and writes job.json; returns the record.
  JobRecord Create(JobRecord record, UploadSpool* upload);
  // Replaces the record of record.id (job.json, atomically).
  void Save(const JobRecord& record);
  std::optional<JobRecord> Get(int id) const;
  // Jobs queued or interrupted while solving, oldest first (a restart runs them again).
  std::vector<int> Resumable() const;
  size_t size() const;

  std::filesystem::path JobDir(int id) const;
  std::filesystem::path IncomingDir() const { return data_dir_ / "incoming"; }
  std::filesystem::path UploadPath(int id) const { return JobDir(id) / "upload"; }
  // An output of a job by its fixed name ("wcs.fits", "new.fits", "corr.fits", "rdls.fits",
  // "annotated.png").
  std::filesystem::path OutputPath(int id, const char* name) const { return JobDir(id) / name; }
  const std::filesystem::path& data_dir() const { return data_dir_; }

 private:
  std::filesystem::path data_dir_;
  mutable std::mutex mutex_;
  std::map<int, JobRecord> jobs_;
  int next_id_ = 1;
};

}  // namespace skyreg
