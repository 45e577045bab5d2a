// astap_cli: ASTAP's command line on skyreg (dropin/astap.h). Parses, runs, prints, exits.
#include <cstdio>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "skyreg/dropin/astap.h"

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv, argv + argc);
  try {
    const skyreg::AstapArgs parsed = skyreg::ParseAstapArgs(args);
    if (parsed.help) {
      std::cout << skyreg::AstapHelp();
      return 0;
    }
    const skyreg::AstapRunResult run = skyreg::RunAstap(parsed);
    for (const std::string& m : run.messages) std::cout << m << "\n";
    return run.exit_code;
  } catch (const std::exception& e) {
    // An output that could not be written: ASTAP has no code for it; 1 (no solution delivered).
    std::cerr << "astap_cli: " << e.what() << "\n";
    return 1;
  }
}
