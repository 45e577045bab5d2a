// The options table: every SolveOptions field has a row (or is a nested options struct named
// below), every row round-trips through JSON and the CLI text parser, and the strict parsing
// refuses what CLI11's and JSON's own conversions let through.
#include "skyreg/solve/solve_options_table.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>
#include <utility>

#include "skyreg/solve/solve_json.h"
#include "skyreg/util/error.h"

namespace skyreg {
namespace {

// The number of fields of an aggregate: the largest N for which T{x1, ..., xN} compiles with
// xi convertible to anything (C++20 aggregates; no brace elision since each xi converts).
struct AnyField {
  template <class T>
  operator T() const;  // declared only: used in unevaluated context
};
template <class T, class... A>
constexpr size_t FieldCount() {
  if constexpr (requires { T{A{}..., AnyField{}}; }) {
    return FieldCount<T, A..., AnyField>();
  } else {
    return sizeof...(A);
  }
}

// SolveOptions' nested option structs: not rows themselves. detection is reached through its
// own fields (detection_threshold_sigma here; the rest through detect's flags and Python's
// detection=dict); identify is set from the top-level rows; calibration is library-only.
constexpr size_t kNestedStructs = 3;  // detection, identify, calibration

TEST(SolveOptionsTable, EveryFieldOfSolveOptionsHasARow) {
  size_t top_level_rows = 0;
  for (const SolveOptionField& f : SolveOptionTable()) {
    if (std::string(f.name).rfind("detection_", 0) != 0) ++top_level_rows;
  }
  EXPECT_EQ(FieldCount<SolveOptions>(), top_level_rows + kNestedStructs)
      << "SolveOptions gained or lost a field: give it a row in solve/solve_options_table.cc "
         "(CLI flag, JSON key, Python keyword and check come from there)";
  // The guard can fail: a struct with one field more than the rows counts differently.
  struct Probe {
    int a = 0;
    double b = 0;
    SolveOptions nested;
  };
  EXPECT_EQ(FieldCount<Probe>(), 3u);
}

TEST(SolveOptionsTable, NamesAndFlagsAreUniqueAndDocumented) {
  std::set<std::string> names, flags;
  for (const SolveOptionField& f : SolveOptionTable()) {
    EXPECT_TRUE(names.insert(f.name).second) << f.name;
    EXPECT_TRUE(flags.insert(f.cli_flag).second) << f.cli_flag;
    EXPECT_EQ(std::string(f.cli_flag).rfind("--", 0), 0u) << f.cli_flag;
    EXPECT_GT(std::string(f.doc).size(), 10u) << f.name;
    EXPECT_EQ(FindSolveOption(f.name), &f);
    // The default is in range (SolveOptions{} passes its own check).
    EXPECT_NO_THROW(CheckOptionValue(f, f.get(SolveOptions{}), f.name)) << f.name;
  }
  EXPECT_NO_THROW(SolveOptions{}.Check());
}

// A value of the row different from the default and inside the range.
double OtherValue(const SolveOptionField& f) {
  const double d = f.get(SolveOptions{});
  switch (f.kind) {
    case OptionKind::kBool: return d == 0 ? 1 : 0;
    case OptionKind::kChoice: return d == 0 ? 2 : 0;
    case OptionKind::kFlags: return d == 5 ? 6 : 5;
    case OptionKind::kInteger: return d == f.hi ? f.lo : f.hi;
    case OptionKind::kNumber: break;
  }
  if (std::isinf(d)) return 12.5;
  const double v = f.lo + 0.25 * (f.hi - f.lo);
  return v == d ? f.lo + 0.5 * (f.hi - f.lo) : v;
}

TEST(SolveOptionsTable, EveryRowRoundTripsThroughJsonAndText) {
  for (const SolveOptionField& f : SolveOptionTable()) {
    SCOPED_TRACE(f.name);
    SolveOptions o;
    const double v = OtherValue(f);
    f.set(o, v);
    ASSERT_EQ(f.get(o), v);
    // JSON: the writer's key is the row's name, and the reader gives the value back.
    const nlohmann::json j = SolveOptionsToJson(o);
    ASSERT_TRUE(j.contains(f.name));
    const SolveOptions back = SolveOptionsFromJson(nlohmann::json::parse(j.dump()));
    EXPECT_EQ(f.get(back), v);
    // Only this field changed: every other row still has its default.
    for (const SolveOptionField& g : SolveOptionTable()) {
      if (&g != &f) {
        EXPECT_EQ(g.get(back), g.get(SolveOptions{})) << g.name;
      }
    }
    // Text (the CLI's parser): the JSON text of the value parses to the same value.
    const nlohmann::json jv = OptionValueToJson(f, v);
    const std::string text = jv.is_string() ? jv.get<std::string>() : jv.dump();
    EXPECT_EQ(ParseOptionText(f, text, f.cli_flag), v) << text;
  }
  // The writer lists exactly the rows.
  EXPECT_EQ(SolveOptionsToJson(SolveOptions{}).size(), SolveOptionTable().size());
}

TEST(SolveOptionsTable, TextIsParsedStrictly) {
  const SolveOptionField& tol = *FindSolveOption("focal_tolerance");
  const SolveOptionField& count = *FindSolveOption("max_observed_stars");
  const SolveOptionField& mag = *FindSolveOption("reference_mag_max");
  EXPECT_EQ(ParseOptionText(tol, " 0.25 ", "--focal-tol"), 0.25);
  EXPECT_EQ(ParseOptionText(count, "120", "--max-observed-stars"), 120);
  for (const char* bad : {"inf", "-inf", "nan", "1e400", "0x1p3", "0.1junk", "", "0.5", "-0.1", "1,5"}) {
    try {
      ParseOptionText(tol, bad, "--focal-tol");
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("--focal-tol"), std::string::npos) << m;
      EXPECT_NE(m.find("[0, 0.5)"), std::string::npos) << m;
    }
  }
  for (const char* bad : {"-1", "0x10", "1.5", "1e3", "inf", "99999999999999999999", "12abc"}) {
    EXPECT_THROW(ParseOptionText(count, bad, "--max-observed-stars"), InputError) << bad;
  }
  // An "unset" limit is unset only in JSON (null) and by default, never by text.
  EXPECT_THROW(ParseOptionText(mag, "inf", "--reference-mag-max"), InputError);
  EXPECT_EQ(ParseOptionText(mag, "11.5", "--reference-mag-max"), 11.5);
  EXPECT_THROW(ParseOptionText(*FindSolveOption("mode"), "Blind", "--mode"), InputError);
  EXPECT_THROW(ParseOptionText(*FindSolveOption("calibrate"), "yes", "--calibrate"), InputError);
}

TEST(SolveOptionsTable, JsonIsReadStrictly) {
  EXPECT_THROW(SolveOptionsFromJson(nlohmann::json{{"pointing_tolerence_deg", 2}}), InputError);
  EXPECT_THROW(SolveOptionsFromJson(nlohmann::json{{"parity", 3}}), InputError);
  EXPECT_THROW(SolveOptionsFromJson(nlohmann::json{{"max_observed_stars", -1}}), InputError);
  EXPECT_THROW(SolveOptionsFromJson(nlohmann::json{{"max_observed_stars", 2.5}}), InputError);
  EXPECT_THROW(SolveOptionsFromJson(nlohmann::json{{"max_observed_stars", "10"}}), InputError);
  EXPECT_THROW(SolveOptionsFromJson(nlohmann::json{{"calibrate", 1}}), InputError);
  EXPECT_THROW(SolveOptionsFromJson(nlohmann::json{{"focal_tolerance", nullptr}}), InputError);
  EXPECT_THROW(SolveOptionsFromJson(nlohmann::json{{"exclude_flags", -1}}), InputError);
  // 1e400 and hex are not JSON numbers: the parser itself refuses them.
  for (const char* text : {R"({"focal_tolerance": 1e400})", R"({"focal_tolerance": 0x1p3})"}) {
    EXPECT_THROW(
        {
          const nlohmann::json j = nlohmann::json::parse(text);
          ADD_FAILURE() << j.dump();
        },
        nlohmann::json::exception)
        << text;
  }
  EXPECT_TRUE(std::isinf(SolveOptionsFromJson(nlohmann::json{{"reference_mag_max", nullptr}}).reference_mag_max));
  try {
    SolveOptionsFromJson(nlohmann::json{{"rematch_gate_px", 0}}, "night.json options");
    ADD_FAILURE();
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("night.json options \"rematch_gate_px\""), std::string::npos) << m;
    EXPECT_NE(m.find("(0, 1000]"), std::string::npos) << m;
  }
  // Check() goes through the table too: a value set in code is refused the same way.
  SolveOptions o;
  o.refined_gate_px = std::numeric_limits<double>::infinity();
  EXPECT_THROW(o.Check(), InputError);
}

}  // namespace
}  // namespace skyreg
