// `skyreg bench|experiment|index selftest`: replaced by skyreg-eval (eval_forward.h).
#include "skyreg/cli/eval_forward.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "skyreg/cli/command.h"

namespace skyreg::cli {
namespace {

constexpr const char* kEvalProgram = "skyreg-eval";

// The directory of the running executable (/proc/self/exe; argv[0] as a fallback).
std::filesystem::path ExecutableDir(const char* argv0) {
  std::error_code ec;
  std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec || self.empty()) self = std::filesystem::absolute(argv0, ec);
  return self.parent_path();
}

}  // namespace

bool IsEvalCommand(int argc, char** argv) {
  if (argc < 2) return false;
  const std::string_view command = argv[1];
  if (command == "bench" || command == "experiment") return true;
  return command == "index" && argc >= 3 && std::string_view(argv[2]) == "selftest";
}

int RunEval(int argc, char** argv) {
  const std::filesystem::path eval = ExecutableDir(argv[0]) / kEvalProgram;
  const std::string eval_path = eval.string();
  std::vector<char*> args;
  args.push_back(const_cast<char*>(eval_path.c_str()));
  for (int i = 1; i < argc; ++i) args.push_back(argv[i]);
  args.push_back(nullptr);
  ::execv(eval_path.c_str(), args.data());
  const int error = errno;  // execv returns only on failure
  std::cerr << "skyreg: error: `skyreg " << argv[1] << "` runs the evaluation program "
            << kEvalProgram << ", expected next to skyreg at " << eval_path << ": "
            << std::strerror(error)
            << (error == ENOENT ? " (build it: cmake --build build --target skyreg-eval)" : "")
            << "\n";
  return kExitError;
}

void AddBenchForwardCommand(CLI::App& app, int&) {
  app.add_subcommand("bench",
                     "Benchmarks against peer tools (they print ratios; run by skyreg-eval)")
      ->allow_extras();
}

void AddExperimentForwardCommand(CLI::App& app, int&) {
  app.add_subcommand("experiment",
                     "Measurement campaigns over simulated frames scored against truth (run by "
                     "skyreg-eval)")
      ->allow_extras();
}

}  // namespace skyreg::cli
