#include <iostream>

#include "skyreg/cli/command.h"
#include "skyreg/version.h"

namespace skyreg::cli {

void AddVersionCommand(CLI::App& app, int& exit_code) {
  CLI::App* sub = app.add_subcommand("version", "Print the skyreg version");
  sub->callback([&exit_code]() {
    std::cout << "skyreg " << SKYREG_VERSION << "\n";
    exit_code = kExitOk;
  });
}

}  // namespace skyreg::cli
