// skyreg/cli/validators.h: CLI11 validators for option values, so that every value a user
// gives is checked and either used or refused with exit 2 (never silently dropped).
// CLI11's own PositiveNumber / Range let NaN through (every comparison with NaN is false), and
// its conversions take "inf", "1e400" (as infinity), hex floats ("0x1p3"), hex and octal
// integers ("0x10", "010" = 8) and "-1" for unsigned counts (as 2^64 - 1). These parse the text
// strictly (util/strings.h: a whole decimal number) and require a finite number or an integer in
// range; CLI11 then converts the same decimal text (integers with leading zeros, which it would
// read as octal, are refused). They are named kStrictValidator; RequireStrictNumbers (main.cc) gives every numeric
// option that has none a default one (any finite number; integers >= 0, counts).
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <string_view>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "skyreg/rig/rig.h"
#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"
#include "skyreg/util/strings.h"

namespace skyreg::cli {

// The name of the strict number validators below (RequireStrictNumbers looks for it).
inline constexpr const char* kStrictValidator = "strict-number";


// A finite number in [lo, hi] (or (lo, hi] when lo_open): "nan", "inf", "" and text refused.
inline CLI::Validator FiniteIn(double lo, double hi, bool lo_open = false) {
  std::ostringstream name_os;
  name_os.precision(15);
  name_os << (lo_open ? "(" : "[") << lo << ", " << hi << "]";
  const std::string name = name_os.str();
  return CLI::Validator(
      [lo, hi, lo_open, name](std::string& text) -> std::string {
        try {
          const double v = ParseDouble(text, "value");
          std::ostringstream os;
          os.precision(15);
          if (lo_open ? !(v > lo) : !(v >= lo)) {
            os << "must be " << (lo_open ? "> " : ">= ") << lo << ", got '" << text << "'";
            return os.str();
          }
          if (!(v <= hi)) {
            os << "must be <= " << hi << ", got '" << text << "'";
            return os.str();
          }
        } catch (const InputError&) {
          return "expected a finite decimal number in " + name + ", got '" + text + "'";
        }
        return {};
      },
      "NUMBER in " + name, kStrictValidator);
}

// A whole decimal integer in [lo, hi] (counts: lo = 0): "-1", "0x10", "1.5", "1e3" refused.
inline CLI::Validator IntIn(long long lo, long long hi) {
  const std::string name = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [lo, hi, name](std::string& text) -> std::string {
        long long v = 0;
        try {
          v = ParseInt(text, "value");
        } catch (const InputError&) {
          return "expected a decimal integer in " + name + ", got '" + text + "'";
        }
        // CLI11 converts with strtoll base 0, which reads "010" as octal 8 (a check cannot
        // rewrite the text it converts): leading zeros are refused instead.
        std::string_view digits = Trim(text);
        if (!digits.empty() && (digits.front() == '-' || digits.front() == '+')) digits.remove_prefix(1);
        if (digits.size() > 1 && digits.front() == '0') {
          return "expected a decimal integer without leading zeros, got '" + text + "'";
        }
        if (v < lo || v > hi) return "must be an integer in " + name + ", got '" + text + "'";
        return {};
      },
      "INTEGER in " + name, kStrictValidator);
}
// A count: an integer in [0, hi].
inline CLI::Validator Count(long long hi = std::numeric_limits<int>::max()) { return IntIn(0, hi); }
// Any finite number.
inline CLI::Validator Finite() { return FiniteIn(-1e300, 1e300); }
// A finite number > 0 (focal lengths, pixel pitches, thresholds).
inline CLI::Validator Positive(double hi = 1e300) { return FiniteIn(0.0, hi, true); }

// A non-empty text (an option given as "" is refused instead of being taken as absent).
inline CLI::Validator NonEmpty() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        return Trim(text).empty() ? std::string("must not be empty") : std::string();
      },
      "TEXT");
}

// "A,B,C": exactly `ranges.size()` finite comma-separated numbers, each in its [lo, hi].
struct Component {
  const char* name;
  double lo, hi;
  bool hi_open = false;  // [lo, hi) (right ascension, azimuth)
};
inline CLI::Validator NumberList(std::vector<Component> parts) {
  return CLI::Validator(
      [parts](std::string& text) -> std::string {
        std::vector<double> v;
        if (Trim(text).empty()) return std::string("must not be empty");
        try {
          v = ParseDoubleList(text, parts.size(), "value");
        } catch (const InputError&) {
          std::string names;
          for (const Component& c : parts) names += (names.empty() ? "" : ",") + std::string(c.name);
          return "expected " + names + " (" + std::to_string(parts.size()) +
                 " finite comma-separated numbers), got '" + text + "'";
        }
        for (size_t i = 0; i < parts.size(); ++i) {
          const Component& c = parts[i];
          const bool ok = v[i] >= c.lo && (c.hi_open ? v[i] < c.hi : v[i] <= c.hi);
          if (!ok) {
            std::ostringstream os;
            os << c.name << " must be within [" << c.lo << ", " << c.hi << (c.hi_open ? ")" : "]")
               << ", got " << v[i] << " in '" << text << "'";
            return os.str();
          }
        }
        return {};
      },
      "LIST");
}

// --site LON,LAT,H: longitude east-positive in [-180, 360], latitude [-90, 90], height as
// Site::Check allows.
inline CLI::Validator SiteList() {
  return NumberList({{"LON", -180, 360}, {"LAT", -90, 90}, {"H", -12000, 100000}});
}
// --pointing-azel AZ,EL,ROLL (degrees).
inline CLI::Validator AzElRollList() {
  return NumberList({{"AZ", -360, 360}, {"EL", -90, 90}, {"ROLL", -360, 360}});
}
// --pointing-radec RA,DEC,ROLL (degrees).
inline CLI::Validator RaDecRollList() {
  return NumberList({{"RA", 0, 360, true}, {"DEC", -90, 90}, {"ROLL", -360, 360}});
}

// An output file name (util/output_file.h rules: a plain path, not a directory, an existing
// parent directory, not an input or another output of the command), checked and registered
// (RegisterOutputFile) before any work is done. `stdout_ok`: "-" means stdout.
inline CLI::Validator OutputPath(const std::string& what, bool stdout_ok = false) {
  return CLI::Validator(
      [what, stdout_ok](std::string& text) -> std::string {
        if (stdout_ok && text == "-") return {};
        try {
          RegisterOutputFile(text, what);
        } catch (const InputError& e) {
          return e.what();
        }
        return {};
      },
      "FILE");
}

// Gives every option of `app` and its subcommands whose value is a number (CLI11 type FLOAT,
// INT or UINT) and that has no strict validator a default one: any finite number, or an
// integer in [0, INT64_MAX] (counts and seeds; an integer option that may be negative declares
// its own IntIn). Call once, after every command is added.
inline void RequireStrictNumbers(CLI::App& app) {
  for (CLI::Option* option : app.get_options()) {
    const std::string type = option->get_type_name();
    const bool is_float = type.rfind("FLOAT", 0) == 0;
    const bool is_int = type.rfind("INT", 0) == 0 || type.rfind("UINT", 0) == 0;
    if (!is_float && !is_int) continue;
    bool strict = false;
    try {
      strict = option->get_validator(kStrictValidator) != nullptr;
    } catch (const CLI::OptionNotFound&) {
    }
    if (strict) continue;
    option->check(is_float ? Finite() : IntIn(0, std::numeric_limits<long long>::max()));
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) RequireStrictNumbers(*sub);
}

// A file the command reads: registered (RegisterInputFile) so that no output of the command
// may replace it. A missing file passes here; its reader names it.
inline CLI::Validator InputPath(const std::string& what) {
  return CLI::Validator(
      [what](std::string& text) -> std::string {
        try {
          RegisterInputFile(text, what);
        } catch (const InputError& e) {
          return e.what();
        }
        return {};
      },
      "FILE");
}

}  // namespace skyreg::cli
