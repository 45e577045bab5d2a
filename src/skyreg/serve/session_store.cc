// skyreg/serve/session_store.cc: see session_store.h.
#include "skyreg/serve/session_store.h"

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>
#include <random>
#include <system_error>
#include <utility>

#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/paths.h"

namespace skyreg {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int64_t kUseResolutionS = 60;  // a use is written when the recorded one is this old

int64_t SystemNowS() {
  return std::chrono::duration_cast<std::chrono::seconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string RandomKey() {
  std::random_device device;
  static const char* kHex = "0123456789abcdef";
  std::string out;
  for (int i = 0; i < 16; ++i) {
    const unsigned v = device() & 0xFF;
    out += kHex[v >> 4];
    out += kHex[v & 15];
  }
  return out;
}

}  // namespace

SessionStore::SessionStore(fs::path path, int64_t lifetime_s, size_t max_sessions, std::function<int64_t()> now_s)
    : path_(std::move(path)),
      lifetime_s_(lifetime_s),
      max_sessions_(max_sessions),
      now_s_(now_s ? std::move(now_s) : std::function<int64_t()>(SystemNowS)) {
  std::error_code ec;
  if (!fs::exists(path_, ec)) return;
  const json j = ParseJson(ReadFileToString(path_), path_.string());
  const int64_t now = now_s_();
  if (j.is_array()) {  // the first form: keys only
    for (const json& k : j) {
      if (k.is_string()) last_used_s_[k.get<std::string>()] = now;
    }
  } else if (j.is_object() && j.contains("sessions") && j["sessions"].is_object()) {
    for (const auto& [key, t] : j["sessions"].items()) {
      if (!t.is_number_integer()) {
        throw InputError(path_.string() + ": sessions." + JsonExcerpt(json(key)) +
                         ": expected the last use in Unix seconds (an integer)");
      }
      last_used_s_[key] = std::min(t.get<int64_t>(), now);  // a clock set back: not in the future
    }
  } else {
    throw InputError(path_.string() + ": expected {\"sessions\": {KEY: LAST_USE_UNIX_S, ...}}");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  const size_t before = last_used_s_.size();
  DropExpiredAndOverCapLocked(now, max_sessions_);
  if (last_used_s_.size() != before || j.is_array()) WriteLocked();
}

void SessionStore::DropExpiredAndOverCapLocked(int64_t now, size_t cap) {
  std::erase_if(last_used_s_, [&](const auto& entry) { return now - entry.second > lifetime_s_; });
  // The least recently used go first (a linear scan each: the cap is at most 10^6 and logins
  // are rare next to solves).
  while (last_used_s_.size() > cap) {
    last_used_s_.erase(std::min_element(last_used_s_.begin(), last_used_s_.end(),
                                        [](const auto& a, const auto& b) { return a.second < b.second; }));
  }
}

std::string SessionStore::Create() {
  std::lock_guard<std::mutex> lock(mutex_);
  const int64_t now = now_s_();
  DropExpiredAndOverCapLocked(now, max_sessions_ - 1);
  std::string key = RandomKey();
  last_used_s_[key] = now;
  WriteLocked();
  return key;
}

SessionState SessionStore::Use(const std::string& key) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = last_used_s_.find(key);
  if (it == last_used_s_.end()) return SessionState::kUnknown;
  const int64_t now = now_s_();
  if (now - it->second > lifetime_s_) {
    last_used_s_.erase(it);
    WriteLocked();
    return SessionState::kExpired;
  }
  if (now - it->second >= kUseResolutionS) {
    it->second = now;
    WriteLocked();
  }
  return SessionState::kValid;
}

size_t SessionStore::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_used_s_.size();
}

void SessionStore::WriteLocked() {
  json sessions = json::object();
  for (const auto& [key, t] : last_used_s_) sessions[key] = t;
  WriteFileAtomically(path_, json({{"sessions", sessions}}).dump(1) + "\n");
}

}  // namespace skyreg
