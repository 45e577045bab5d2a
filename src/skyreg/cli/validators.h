// skyreg/cli/validators.h: CLI11 validators for option values, so that every value a user
// gives is checked and either used or refused with exit 2 (never silently dropped).
// CLI11's own PositiveNumber / Range let NaN through (every comparison with NaN is false);
// these parse the text strictly (util/strings.h) and require a finite number.
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"
#include "skyreg/util/strings.h"

namespace skyreg::cli {

// A finite number in [lo, hi] (or (lo, hi] when lo_open): "nan", "inf", "" and text refused.
inline CLI::Validator FiniteIn(double lo, double hi, bool lo_open = false) {
  std::ostringstream name;
  name << (lo_open ? "(" : "[") << lo << ", " << hi << "]";
  return CLI::Validator(
      [lo, hi, lo_open](std::string& text) -> std::string {
        try {
          const double v = ParseDouble(text, "value");
          std::ostringstream os;
          if (lo_open ? !(v > lo) : !(v >= lo)) {
            os << "must be " << (lo_open ? "> " : ">= ") << lo << ", got '" << text << "'";
            return os.str();
          }
          if (!(v <= hi)) {
            os << "must be <= " << hi << ", got '" << text << "'";
            return os.str();
          }
        } catch (const InputError&) {
          return "expected a finite number, got '" + text + "'";
        }
        return {};
      },
      "NUMBER in " + name.str());
}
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
// parent directory), checked before any work is done. `stdout_ok`: "-" means stdout.
inline CLI::Validator OutputPath(const std::string& what, bool stdout_ok = false) {
  return CLI::Validator(
      [what, stdout_ok](std::string& text) -> std::string {
        if (stdout_ok && text == "-") return {};
        try {
          CheckOutputPath(text, what);
        } catch (const InputError& e) {
          return e.what();
        }
        return {};
      },
      "FILE");
}

}  // namespace skyreg::cli
