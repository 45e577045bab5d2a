// skyreg/serve/job_store.h: the jobs of `skyreg serve`, on disk.
//
// One directory per job under DATA/jobs/<id>/ (id: a server-made positive integer, the only
// thing a path is ever built from; a client's file name is kept as data in job.json and never
// used as a path):
//   job.json   the record (JobRecord: status, settings, times, calibration, the solver's log)
//   upload     the uploaded bytes, when they are an image or a star list (content-checked)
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

namespace skyreg {

// What an upload is, by its content (never by its name).
enum class UploadKind { kUnknown, kFitsImage, kStarList, kJpeg, kPng, kTiff };

// The content check: FITS (SIMPLE = T; a star list when its primary HDU holds no image and a
// binary table follows, told apart later by dropin/star_table.h), JPEG, PNG, TIFF magic bytes.
UploadKind SniffUpload(const std::string& bytes);
const char* UploadKindName(UploadKind kind);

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
  // Creates DATA/jobs when missing and reads every job.json under it.
  explicit JobStore(const std::filesystem::path& data_dir);

  // A new job: writes the upload (when `upload` is given) and job.json; returns the record.
  JobRecord Create(JobRecord record, const std::string* upload);
  // Replaces the record of record.id (job.json, atomically).
  void Save(const JobRecord& record);
  std::optional<JobRecord> Get(int id) const;
  // Jobs queued or interrupted while solving, oldest first (a restart runs them again).
  std::vector<int> Resumable() const;
  size_t size() const;

  std::filesystem::path JobDir(int id) const;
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
