// skyreg-eval: the evaluation program (eval/). main() is only the table of subcommands, as in
// skyreg's src/skyreg/cli/main.cc; `skyreg bench|experiment|index selftest` run this program.
#include "eval/cli/eval_command.h"
#include "skyreg/cli/validators.h"

namespace skyreg::cli {
namespace {

constexpr CommandEntry kEvalCommands[] = {
    {"bench-detect", AddBenchDetectCommand},
    {"bench-solve", AddBenchSolveCommand},
    {"bench-blind", AddBenchBlindCommand},
    {"bench-wide", AddBenchWideCommand},
    {"experiment", AddExperimentCommand},
    {"index-selftest", AddIndexSelftestCommand},
};

}  // namespace
}  // namespace skyreg::cli

int main(int argc, char** argv) {
  using namespace skyreg::cli;
  CLI::App app{
      "skyreg-eval: skyreg's evaluation program: benchmarks against peer tools, experiments "
      "scored against the simulator's truth, the pattern index's self-test. `skyreg bench`, "
      "`skyreg experiment` and `skyreg index selftest` run it with the same arguments."};
  app.require_subcommand(1);
  int exit_code = kExitOk;
  for (const CommandEntry& entry : kEvalCommands) entry.add(app, exit_code);
  RequireStrictNumbers(app);
  return ParseAndRun(app, argc, argv, exit_code);
}
