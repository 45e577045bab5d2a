// solve-field: astrometry.net's command line on skyreg (dropin/solve_field.h). Parses, runs,
// prints, exits.
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "skyreg/dropin/solve_field.h"
#include "skyreg/version.h"

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv, argv + argc);
  try {
    const skyreg::SolveFieldArgs parsed = skyreg::ParseSolveFieldArgs(args);
    if (parsed.version) {
      std::cout << "skyreg-" << SKYREG_VERSION << " (solve-field command line)\n";
      return 0;
    }
    if (parsed.help) {
      std::cout << skyreg::SolveFieldHelp();
      return 0;
    }
    const skyreg::SolveFieldRun run = skyreg::RunSolveField(parsed);
    for (const std::string& line : run.lines) std::cout << line << "\n";
    return run.exit_code;
  } catch (const std::exception& e) {
    std::cerr << "solve-field: " << e.what() << "\n";
    return 1;
  }
}
