// skyreg/util/json_read.h: the one way skyreg parses JSON text, and shows a JSON value in a
// message (docs/limits.md "JSON").
//
// Every JSON document skyreg reads (a rig, a registration.json, a batch manifest line, a
// results line read back on resume, a solve JSON, what Python hands over) goes through
// ParseJson, which refuses nesting deeper than kMaxJsonDepth before nlohmann's parser sees the
// text: a value nested 100,000 deep overflowed the stack (nlohmann's dump() and copies recurse
// once per level). Messages show a value with JsonExcerpt, never with dump(): a user's value
// can be megabytes long.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "skyreg/util/error.h"

namespace skyreg {

// Deepest nesting of arrays and objects accepted. skyreg's own documents nest at most 6 levels
// (a rig's simulation object is passed through: 64 leaves it room).
inline constexpr int kMaxJsonDepth = 64;

// At most `max_chars` characters of `text`, with "..." when it was cut.
inline std::string BoundedText(std::string_view text, size_t max_chars = 200) {
  if (text.size() <= max_chars) return std::string(text);
  return std::string(text.substr(0, max_chars)) + "...";
}

// j.dump(indent) that never throws: a string that is not UTF-8 (a file name with Latin-1 bytes,
// a cut excerpt ending inside a character) is written with U+FFFD for each invalid byte, so a
// JSON output never fails after the work. Every JSON writer and excerpt goes through it.
inline std::string DumpJson(const nlohmann::json& j, int indent = -1) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

namespace util_internal {

inline void AppendExcerpt(const nlohmann::json& value, size_t budget, int depth,
                          std::string& out) {
  if (out.size() >= budget) return;
  if (value.is_object() || value.is_array()) {
    const bool object = value.is_object();
    out += object ? '{' : '[';
    if (depth >= 2 && !value.empty()) {
      out += "...";
    } else {
      bool first = true;
      for (auto it = value.begin(); it != value.end() && out.size() < budget; ++it) {
        if (!first) out += ", ";
        first = false;
        if (object) out += DumpJson(BoundedText(it.key(), budget)) + ": ";
        AppendExcerpt(*it, budget, depth + 1, out);
      }
    }
    out += object ? '}' : ']';
  } else if (value.is_string()) {
    out += DumpJson(BoundedText(value.get_ref<const std::string&>(), budget));
  } else {
    out += DumpJson(value);  // a number, true, false or null: short
  }
}
}  // namespace util_internal

// A short, single-line rendering of `value` for a message: at most about `max_chars`
// characters, nested values beyond two levels shown as "...". Never recurses more than three
// levels, whatever the value's depth.
inline std::string JsonExcerpt(const nlohmann::json& value, size_t max_chars = 80) {
  std::string out;
  util_internal::AppendExcerpt(value, max_chars, 0, out);
  return BoundedText(out, max_chars);
}

// Throws InputError "`what`: JSON nested deeper than kMaxJsonDepth levels (at byte N)" when
// arrays and objects in `text` nest deeper than that. A scan of the bytes (strings skipped),
// before any parser recursion.
inline void CheckJsonDepth(std::string_view text, const std::string& what) {
  int depth = 0;
  bool in_string = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') {
        ++i;  // the escaped character
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      SKYREG_REQUIRE(++depth <= kMaxJsonDepth,
                     what << ": JSON nested deeper than " << kMaxJsonDepth << " levels (at byte "
                          << i << ")");
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
}

// `text` parsed as one JSON document. InputError naming `what` when it is not JSON (nlohmann's
// message, cut to 200 characters) or nests too deep (CheckJsonDepth).
inline nlohmann::json ParseJson(std::string_view text, const std::string& what) {
  CheckJsonDepth(text, what);
  try {
    return nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::exception& error) {
    throw InputError(what + ": not valid JSON: " + BoundedText(error.what()));
  }
}

}  // namespace skyreg
