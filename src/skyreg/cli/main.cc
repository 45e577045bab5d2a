// skyreg: the command-line program. main() is only the table of subcommands; each one lives
// in its own <name>_command.cc (see command.h).
#include <string>

#include "skyreg/cli/command.h"
#include "skyreg/cli/eval_forward.h"
#include "skyreg/cli/validators.h"
#include "skyreg/version.h"

namespace skyreg::cli {
namespace {

constexpr CommandEntry kCommands[] = {
    {"version", AddVersionCommand},
    {"solve", AddSolveCommand},
    {"detect", AddDetectCommand},
    {"bench", AddBenchForwardCommand},  // skyreg-eval (eval_forward.h)
    {"catalog", AddCatalogCommand},
    {"sky", AddSkyCommand},
    {"simulate", AddSimulateCommand},
    {"register", AddRegisterCommand},
    {"stack", AddStackCommand},
    {"experiment", AddExperimentForwardCommand},  // skyreg-eval
    {"index", AddIndexCommand},
    {"batch", AddBatchCommand},
    {"serve", AddServeCommand},
    {"night", AddNightCommand},
};

}  // namespace
}  // namespace skyreg::cli

int main(int argc, char** argv) {
  using namespace skyreg::cli;
  // bench, experiment and index selftest are the evaluation program's (eval/): hand them over
  // before parsing, with the same arguments (their --help too).
  if (IsEvalCommand(argc, argv)) return RunEval(argc, argv);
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
  return ParseAndRun(app, argc, argv, exit_code);
}
