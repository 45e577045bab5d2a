// skyreg/serve/session_store.h: the login sessions of `skyreg serve`, kept in DATA/sessions.json.
//
// A session is a random key handed out by /api/login. Each one remembers when it was last used
// (a login or any request that names it), to the minute: a use is written to the file only when
// the recorded time is a minute or more old, so a busy client does not rewrite the file on every
// request. A session unused for longer than the lifetime (ServeOptions::session_lifetime_days,
// default 7) has expired: it is refused and removed from the file, at start and when it is
// named. The file holds at most `max_sessions` sessions: a login beyond that drops the least
// recently used. Every write is atomic (util/paths.h WriteFileAtomically).
// File: {"sessions": {"<key>": <last use, Unix seconds>, ...}}; the earlier form (a JSON array of
// keys) is read as sessions last used at start.
// Thread-safe (one mutex). Failure: a sessions.json that is not one of those forms throws
// InputError naming the file; a write that fails throws InputError (the request gets a 500).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <string>

namespace skyreg {

enum class SessionState { kValid, kUnknown, kExpired };

class SessionStore {
 public:
  // `now_s` returns the time in Unix seconds (tests pass their own clock; default the system's).
  SessionStore(std::filesystem::path path, int64_t lifetime_s, size_t max_sessions,
               std::function<int64_t()> now_s = {});

  std::string Create();  // a new key (32 hex digits), recorded as used now
  // kValid (and the use recorded), kUnknown, or kExpired (and removed from the file).
  SessionState Use(const std::string& key);
  size_t size() const;

 private:
  void DropExpiredAndOverCapLocked(int64_t now, size_t cap);  // mutex_ held
  void WriteLocked();                                         // mutex_ held

  std::filesystem::path path_;
  int64_t lifetime_s_;
  size_t max_sessions_;
  std::function<int64_t()> now_s_;
  mutable std::mutex mutex_;
  std::map<std::string, int64_t> last_used_s_;  // as in the file
};

}  // namespace skyreg
