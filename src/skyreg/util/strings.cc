#include "skyreg/util/strings.h"

#include <charconv>
#include <cmath>

#include "skyreg/util/error.h"

namespace skyreg {

std::string_view Trim(std::string_view text) {
  const char* ws = " \t\r\n\f\v";
  size_t b = text.find_first_not_of(ws);
  if (b == std::string_view::npos) return {};
  size_t e = text.find_last_not_of(ws);
  return text.substr(b, e - b + 1);
}

bool IsBlank(std::string_view text) { return Trim(text).empty(); }

double ParseDouble(std::string_view text, std::string_view what) {
  std::string_view t = Trim(text);
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  double value = 0;
  auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), value);
  SKYREG_REQUIRE(!t.empty() && ec == std::errc() && ptr == t.data() + t.size() &&
                     std::isfinite(value),
                 what << ": expected a number, got '" << Trim(text) << "'");
  return value;
}

long long ParseInt(std::string_view text, std::string_view what) {
  std::string_view t = Trim(text);
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  long long value = 0;
  auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), value);
  SKYREG_REQUIRE(!t.empty() && ec == std::errc() && ptr == t.data() + t.size(),
                 what << ": expected an integer, got '" << Trim(text) << "'");
  return value;
}

std::vector<std::string> Split(std::string_view text, char sep) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    size_t pos = text.find(sep, start);
    if (pos == std::string_view::npos) {
      out.emplace_back(text.substr(start));
      return out;
    }
    out.emplace_back(text.substr(start, pos - start));
    start = pos + 1;
  }
}

std::vector<double> ParseDoubleList(std::string_view text, size_t count, std::string_view what) {
  std::vector<std::string> parts = Split(text, ',');
  SKYREG_REQUIRE(parts.size() == count, what << ": expected " << count
                                             << " comma-separated numbers, got '" << text << "'");
  std::vector<double> out;
  out.reserve(count);
  for (const std::string& p : parts) out.push_back(ParseDouble(p, what));
  return out;
}

}  // namespace skyreg
