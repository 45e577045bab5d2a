// skyreg/cli/command.h: how a subcommand plugs into the `skyreg` program.
//
// Each subcommand lives in its own <name>_command.cc and exposes one function
//   void AddXxxCommand(CLI::App& app, int& exit_code);
// that adds a CLI11 subcommand with its options and a callback. The callback does the work and
// sets exit_code (kExitOk, kExitNotSolved, ...). Library errors are exceptions; main() turns them
// into a message on stderr and kExitError. Printing and exit codes live only here in cli/.
#pragma once

#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>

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

// Parses the command line and runs the chosen subcommand's callback; returns the exit code
// (library errors and usage errors: a message on stderr and kExitError). The one main() body of
// skyreg and skyreg-eval (eval/cli/main.cc).
inline int ParseAndRun(CLI::App& app, int argc, char** argv, const int& exit_code) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitError;
  } catch (const std::exception& e) {  // skyreg::Error and anything else
    std::cerr << "skyreg: error: " << e.what() << "\n";
    return kExitError;
  }
  return exit_code;
}

void AddVersionCommand(CLI::App& app, int& exit_code);
void AddSolveCommand(CLI::App& app, int& exit_code);
void AddDetectCommand(CLI::App& app, int& exit_code);
void AddCatalogCommand(CLI::App& app, int& exit_code);
void AddSkyCommand(CLI::App& app, int& exit_code);
void AddSimulateCommand(CLI::App& app, int& exit_code);
void AddRegisterCommand(CLI::App& app, int& exit_code);
void AddStackCommand(CLI::App& app, int& exit_code);
void AddIndexCommand(CLI::App& app, int& exit_code);
void AddBatchCommand(CLI::App& app, int& exit_code);
void AddServeCommand(CLI::App& app, int& exit_code);
void AddNightCommand(CLI::App& app, int& exit_code);

}  // namespace skyreg::cli
