// skyreg: the command-line program. main() is only the table of subcommands; each one lives
// in its own <name>_command.cc (see command.h).
#include <exception>
#include <iostream>
#include <string>

#include "skyreg/cli/command.h"
#include "skyreg/cli/validators.h"
#include "skyreg/util/error.h"
#include "skyreg/version.h"

namespace skyreg::cli {
namespace {

constexpr CommandEntry kCommands[] = {
    {"version", AddVersionCommand},
    {"solve", AddSolveCommand},
    {"detect", AddDetectCommand},
    {"bench-detect", AddBenchDetectCommand},
    {"bench-solve", AddBenchSolveCommand},
    {"bench-blind", AddBenchBlindCommand},
    {"catalog", AddCatalogCommand},
    {"sky", AddSkyCommand},
    {"simulate", AddSimulateCommand},
    {"register", AddRegisterCommand},
    {"stack", AddStackCommand},
    {"experiment", AddExperimentCommand},
    {"index", AddIndexCommand},
    {"batch", AddBatchCommand},
};

}  // namespace
}  // namespace skyreg::cli

int main(int argc, char** argv) {
  using namespace skyreg::cli;
  CLI::App app{
      "skyreg: calibrate cameras from the stars and register several cameras on one mount.\n"
      "Conventions (frames, units, signs): docs/conventions.md."};
  // `skyreg --version` (as `skyreg version`): the project() version of CMakeLists.txt.
  app.set_version_flag("--version", std::string("skyreg ") + SKYREG_VERSION);
  app.require_subcommand(1);
  int exit_code = kExitOk;
  for (const CommandEntry& entry : kCommands) entry.add(app, exit_code);
  // Every numeric option parsed strictly (cli/validators.h), also those a command left unchecked.
  RequireStrictNumbers(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int code = app.exit(e);
    return code == 0 ? kExitOk : kExitError;
  } catch (const skyreg::Error& e) {
    std::cerr << "skyreg: error: " << e.what() << "\n";
    return kExitError;
  } catch (const std::exception& e) {
    std::cerr << "skyreg: error: " << e.what() << "\n";
    return kExitError;
  }
  return exit_code;
}
