// skyreg/cli/command.h: how a subcommand plugs into the `skyreg` program.
//
// Each subcommand lives in its own <name>_command.cc and exposes one function
//   void AddXxxCommand(CLI::App& app, int& exit_code);
// that adds a CLI11 subcommand with its options and a callback. The callback does the work and
// sets exit_code (kExitOk, kExitNotSolved, ...). Library errors are exceptions; main() turns them
// into a message on stderr and kExitError. Printing and exit codes live only here in cli/.
#pragma once

#include <CLI/CLI.hpp>

namespace skyreg::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitNotSolved = 1;  // a correct "no" answer: not identified / not solved
inline constexpr int kExitError = 2;      // bad input or usage; the message says why

using AddCommandFn = void (*)(CLI::App& app, int& exit_code);

// One row per subcommand, in the order `skyreg --help` lists them. Defined in main.cc.
struct CommandEntry {
  const char* name;
  AddCommandFn add;
};

// The `bench` parent command (created by the first bench subcommand that asks for it).
inline CLI::App* BenchCommand(CLI::App& app) {
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    if (sub->get_name() == "bench") return sub;
  }
  CLI::App* bench = app.add_subcommand("bench", "Benchmarks against peer tools (they print ratios)");
  bench->require_subcommand(1);
  return bench;
}

void AddVersionCommand(CLI::App& app, int& exit_code);
void AddSolveCommand(CLI::App& app, int& exit_code);
void AddDetectCommand(CLI::App& app, int& exit_code);
void AddBenchDetectCommand(CLI::App& app, int& exit_code);
void AddBenchSolveCommand(CLI::App& app, int& exit_code);
void AddBenchBlindCommand(CLI::App& app, int& exit_code);
void AddCatalogCommand(CLI::App& app, int& exit_code);
void AddSkyCommand(CLI::App& app, int& exit_code);
void AddSimulateCommand(CLI::App& app, int& exit_code);
void AddRegisterCommand(CLI::App& app, int& exit_code);
void AddStackCommand(CLI::App& app, int& exit_code);
void AddExperimentCommand(CLI::App& app, int& exit_code);
void AddIndexCommand(CLI::App& app, int& exit_code);
void AddBatchCommand(CLI::App& app, int& exit_code);

}  // namespace skyreg::cli
