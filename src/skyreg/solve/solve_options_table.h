// skyreg/solve/solve_options_table.h: the one list of the solve options a user can set.
//
// Every row names one SolveOptions field (or a field of its nested DetectionOptions), its kind,
// its accepted range, its unit, a one-line doc, its `skyreg solve` / `skyreg batch` flag and its
// JSON key (also the Python keyword). From this table come: the CLI flags and their --help text
// (cli/solve_option_flags.h), SolveOptionsToJson / SolveOptionsFromJson (solve_json.h), the
// Python SolveOptions properties and skyreg.solve_options()'s keywords and docstring
// (python/src/solve_bindings.cc, python/skyreg/solving.py). The default is the struct's own
// (SolveOptions{}), so it is never written twice. A new SolveOptions field must get a row here:
// solve_options_table_test.cc counts the struct's fields and fails otherwise.
//
// Values travel as doubles (integers, booleans as 0/1 and choices as their index are exact in
// a double). Parsing is strict everywhere: text must be a whole decimal number (no "inf",
// "nan", "1e400", hex floats "0x1p3", trailing junk); counts are non-negative integers; every
// value is checked against the row's range. Failures throw InputError naming `where` (the flag,
// the JSON document and key, the Python keyword) and the accepted range.
#pragma once

#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <string_view>

#include "skyreg/solve/solve.h"

namespace skyreg {

enum class OptionKind {
  kNumber,   // a finite double in [lo, hi] (open ends as the row says)
  kInteger,  // a whole number in [lo, hi] (counts: lo = 0)
  kFlags,    // a bit mask, an integer in [0, 2^32 - 1]
  kBool,     // true / false
  kChoice,   // one of `choices` (text; stored as its index)
};

struct SolveOptionField {
  const char* name;      // JSON key and Python keyword (snake_case, unit in the name)
  const char* cli_flag;  // `skyreg solve` / `skyreg batch` flag ("--focal-tol")
  OptionKind kind;
  double lo, hi;         // accepted range (kNumber, kInteger)
  bool lo_open, hi_open; // (lo, ... / ..., hi)
  // kNumber only: the default infinity means "off / no limit"; JSON null and Python None stand
  // for it (reference_mag_max); a given value must still be finite and in range.
  bool infinity_is_unset;
  const char* unit;      // "deg", "px", "sigma", "" (dimensionless)
  const char* choices;   // kChoice: "auto|hinted|blind"
  const char* doc;       // one line
  double (*get)(const SolveOptions&);
  void (*set)(SolveOptions&, double);
};

// The rows, in --help order.
std::span<const SolveOptionField> SolveOptionTable();
// The row named `name` (JSON key / Python keyword), or nullptr.
const SolveOptionField* FindSolveOption(std::string_view name);

// "[0, 0.5)", "an integer in [0, 100000]", "true or false", "auto, hinted or blind".
std::string OptionRangeText(const SolveOptionField& field);
// The field's default (SolveOptions{}) as the CLI and docs print it ("1", "0.1", "none", "auto").
std::string OptionDefaultText(const SolveOptionField& field);
// The --help text: doc, range, unit and default.
std::string OptionHelpText(const SolveOptionField& field);

// Throws InputError("<where>: must be <range>, got <value>") unless `value` fits the row.
void CheckOptionValue(const SolveOptionField& field, double value, std::string_view where);
// Parses a CLI value strictly (see above) and checks it; kBool accepts true/false/1/0.
double ParseOptionText(const SolveOptionField& field, std::string_view text, std::string_view where);
// JSON value <-> field value (JSON numbers for kNumber, integers for kInteger/kFlags, booleans,
// choice strings; null for an unset infinity_is_unset number).
nlohmann::json OptionValueToJson(const SolveOptionField& field, double value);
double OptionValueFromJson(const SolveOptionField& field, const nlohmann::json& value,
                           std::string_view where);

}  // namespace skyreg
