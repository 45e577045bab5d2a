// The CLI flags generated from the options table: every row is reachable by its flag, parses
// to the value the JSON reader gives for the same text, and refuses what the table refuses.
#include "skyreg/cli/solve_option_flags.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "skyreg/solve/solve_json.h"

namespace skyreg::cli {
namespace {

// Parses `args` (without the program name) into the table's flags; returns the options.
SolveOptions Parse(std::vector<std::string> args) {
  CLI::App app;
  SolveOptions options;
  AddSolveOptionFlags(&app, &options);
  std::vector<const char*> argv = {"skyreg-solve"};
  for (const std::string& a : args) argv.push_back(a.c_str());
  app.parse(static_cast<int>(argv.size()), argv.data());
  return options;
}

TEST(SolveOptionFlags, EveryRowIsReachableAndAgreesWithJson) {
  for (const SolveOptionField& f : SolveOptionTable()) {
    SCOPED_TRACE(f.name);
    // A value different from the default, as JSON and as CLI text.
    nlohmann::json value;
    std::string text;
    switch (f.kind) {
      case OptionKind::kBool: value = f.get(SolveOptions{}) == 0; break;
      case OptionKind::kChoice: value = "blind"; text = "blind"; break;
      case OptionKind::kFlags: value = 5; break;
      case OptionKind::kInteger: value = static_cast<long long>(f.get(SolveOptions{}) == f.hi ? f.lo : f.hi); break;
      case OptionKind::kNumber: value = f.lo + 0.375 * (f.hi - f.lo); break;
    }
    if (text.empty()) text = value.dump();
    const SolveOptions from_json = SolveOptionsFromJson(nlohmann::json{{f.name, value}});
    const std::vector<std::string> args =
        f.kind == OptionKind::kBool
            ? std::vector<std::string>{value.get<bool>() ? f.cli_flag : "--no-" + std::string(f.cli_flag).substr(2)}
            : std::vector<std::string>{f.cli_flag, text};
    const SolveOptions from_cli = Parse(args);
    EXPECT_EQ(f.get(from_cli), f.get(from_json));
    EXPECT_NE(f.get(from_cli), f.get(SolveOptions{}));
  }
}

TEST(SolveOptionFlags, BadValuesAreRefusedNamingTheFlagAndRange) {
  for (const char* bad : {"inf", "nan", "1e400", "0x1p3", "0.2x", "-1"}) {
    try {
      Parse({"--focal-tol", bad});
      ADD_FAILURE() << "accepted " << bad;
    } catch (const CLI::ValidationError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("--focal-tol"), std::string::npos) << m;
      EXPECT_NE(m.find("[0, 0.5)"), std::string::npos) << m;
    }
  }
  for (const char* bad : {"-1", "0x10", "1.5", "inf"}) {
    EXPECT_THROW(Parse({"--max-observed-stars", bad}), CLI::ValidationError) << bad;
  }
  // "010" is ten, not CLI11's octal eight.
  EXPECT_EQ(Parse({"--max-observed-stars", "010"}).max_observed_stars, 10);
  EXPECT_EQ(Parse({"--parity", "-1"}).parity, -1);
  EXPECT_FALSE(Parse({"--no-calibrate"}).calibrate);
  EXPECT_EQ(Parse({"--mode", "hinted"}).mode, SolveMode::kHinted);
}

// The default strict check RequireStrictNumbers gives a numeric option without one.
TEST(SolveOptionFlags, UncheckedNumericOptionsGetTheStrictDefault) {
  for (const char* bad : {"-1", "0x10", "1e3", "inf"}) {
    CLI::App app;
    int count = 3;
    double x = 0;
    app.add_option("--count", count);
    app.add_option("--x", x);
    RequireStrictNumbers(app);
    std::vector<const char*> argv = {"p", "--count", bad};
    EXPECT_THROW(app.parse(3, argv.data()), CLI::ValidationError) << bad;
  }
  for (const char* bad : {"inf", "nan", "1e400", "0x1p3"}) {
    CLI::App app;
    double x = 0;
    app.add_option("--x", x);
    RequireStrictNumbers(app);
    std::vector<const char*> argv = {"p", "--x", bad};
    EXPECT_THROW(app.parse(3, argv.data()), CLI::ValidationError) << bad;
  }
  CLI::App app;
  int count = 3;
  app.add_option("--count", count);
  RequireStrictNumbers(app);
  // CLI11 alone reads "010" as octal 8: refused, not taken as 8.
  std::vector<const char*> octal = {"p", "--count", "010"};
  EXPECT_THROW(app.parse(3, octal.data()), CLI::ValidationError);
  std::vector<const char*> argv = {"p", "--count", "10"};
  app.parse(3, argv.data());
  EXPECT_EQ(count, 10);
}

}  // namespace
}  // namespace skyreg::cli
