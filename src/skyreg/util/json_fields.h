// skyreg/util/json_fields.h: typed reads of JSON documents skyreg wrote, for the readers that
// load them back (solve records, registrations, options). Each throws InputError naming the
// document (`what`) and the key when the key is missing or of the wrong type.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"

namespace skyreg {

// j[key]; InputError when j is not an object or has no such key.
inline const nlohmann::json& JsonNeed(const nlohmann::json& j, const char* key,
                                      const std::string& what) {
  SKYREG_REQUIRE(j.is_object() && j.contains(key), what << ": key \"" << key << "\" missing");
  return j.at(key);
}

inline double JsonNeedNumber(const nlohmann::json& j, const char* key, const std::string& what) {
  const nlohmann::json& v = JsonNeed(j, key, what);
  SKYREG_REQUIRE(v.is_number(), what << ": \"" << key << "\" must be a number, got " << JsonExcerpt(v));
  return v.get<double>();
}

inline int JsonNeedInt(const nlohmann::json& j, const char* key, const std::string& what) {
  const nlohmann::json& v = JsonNeed(j, key, what);
  SKYREG_REQUIRE(v.is_number_integer(),
                 what << ": \"" << key << "\" must be an integer, got " << JsonExcerpt(v));
  return v.get<int>();
}

inline bool JsonNeedBool(const nlohmann::json& j, const char* key, const std::string& what) {
  const nlohmann::json& v = JsonNeed(j, key, what);
  SKYREG_REQUIRE(v.is_boolean(), what << ": \"" << key << "\" must be true or false, got " << JsonExcerpt(v));
  return v.get<bool>();
}

inline std::string JsonNeedString(const nlohmann::json& j, const char* key,
                                  const std::string& what) {
  const nlohmann::json& v = JsonNeed(j, key, what);
  SKYREG_REQUIRE(v.is_string(), what << ": \"" << key << "\" must be a string, got " << JsonExcerpt(v));
  return v.get<std::string>();
}

// The string at key, or "" when absent or not a string.
inline std::string JsonOptString(const nlohmann::json& j, const char* key) {
  return j.is_object() && j.contains(key) && j.at(key).is_string() ? j.at(key).get<std::string>()
                                                                   : std::string();
}

// The number at key, or nullopt when absent or not a number (null stands for "not available").
inline std::optional<double> JsonOptNumber(const nlohmann::json& j, const char* key) {
  if (!j.is_object() || !j.contains(key) || !j.at(key).is_number()) return std::nullopt;
  return j.at(key).get<double>();
}

}  // namespace skyreg
