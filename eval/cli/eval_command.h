// eval/cli/eval_command.h: the subcommands of `skyreg-eval`, the evaluation program (benchmarks
// against peer tools, experiments scored against the simulator's truth, the pattern index's
// self-test). `skyreg bench|experiment|index selftest ...` run it with the same arguments
// (skyreg/cli/eval_forward.h). Each subcommand plugs in as in skyreg/cli/command.h.
#pragma once

#include <CLI/CLI.hpp>

#include "skyreg/cli/command.h"

namespace skyreg::cli {

// The `bench` parent command (created by the first bench subcommand that asks for it).
inline CLI::App* BenchCommand(CLI::App& app) {
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    if (sub->get_name() == "bench") return sub;
  }
  CLI::App* bench = app.add_subcommand("bench", "Benchmarks against peer tools (they print ratios)");
  bench->require_subcommand(1);
  return bench;
}

void AddBenchDetectCommand(CLI::App& app, int& exit_code);
void AddBenchSolveCommand(CLI::App& app, int& exit_code);
void AddBenchBlindCommand(CLI::App& app, int& exit_code);
void AddBenchWideCommand(CLI::App& app, int& exit_code);
void AddExperimentCommand(CLI::App& app, int& exit_code);
// `index selftest` (the `index` parent holds only it here; build and info are skyreg's).
void AddIndexSelftestCommand(CLI::App& app, int& exit_code);

}  // namespace skyreg::cli
