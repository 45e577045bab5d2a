// skyreg/cli/eval_forward.h: `skyreg bench ...`, `skyreg experiment ...` and
// `skyreg index selftest ...` run the evaluation program `skyreg-eval` (eval/), found next to
// this executable, with the same arguments: the product links no evaluation code (issue 23
// section 4) while the documented commands keep working.
#pragma once

#include <CLI/CLI.hpp>

namespace skyreg::cli {

// `skyreg --help` lists bench and experiment: placeholders that are never parsed, since main()
// hands those commands to RunEval first (`skyreg bench --help` is skyreg-eval's help).
void AddBenchForwardCommand(CLI::App& app, int& exit_code);
void AddExperimentForwardCommand(CLI::App& app, int& exit_code);

// True when the arguments name an evaluation command (bench, experiment, index selftest).
bool IsEvalCommand(int argc, char** argv);

// Replaces this process with skyreg-eval and the same arguments. Returns only when that is
// impossible (skyreg-eval missing or not executable), after a message on stderr, with kExitError.
int RunEval(int argc, char** argv);

}  // namespace skyreg::cli
