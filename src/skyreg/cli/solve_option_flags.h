// skyreg/cli/solve_option_flags.h: the CLI flags of the solve options, generated from the one
// options table (solve/solve_options_table.h): flag name, --help text (doc, range, unit,
// default) and the strict parse and range check of each row. `skyreg solve` and `skyreg batch`
// call it, so both take the same flags with the same checks.
#pragma once

#include <CLI/CLI.hpp>
#include <set>
#include <string>

#include "skyreg/cli/validators.h"
#include "skyreg/solve/solve_options_table.h"
#include "skyreg/util/error.h"

namespace skyreg::cli {

// One flag per table row (except the rows named in `skip`), writing into *options, which must
// outlive the parse. Booleans get --name and --no-name.
inline void AddSolveOptionFlags(CLI::App* sub, SolveOptions* options,
                                const std::set<std::string>& skip = {}) {
  for (const SolveOptionField& field : SolveOptionTable()) {
    if (skip.count(field.name)) continue;
    const SolveOptionField* f = &field;
    const std::string flag = f->cli_flag;
    if (f->kind == OptionKind::kBool) {
      sub->add_flag_function(flag + ",!--no-" + flag.substr(2),
                             [f, options](int64_t n) { f->set(*options, n > 0 ? 1.0 : 0.0); },
                             OptionHelpText(*f));
      continue;
    }
    CLI::Option* option = sub->add_option_function<std::string>(
        flag, [f, options, flag](const std::string& text) { f->set(*options, ParseOptionText(*f, text, flag)); },
        OptionHelpText(*f));
    const char* type = f->kind == OptionKind::kNumber ? "FLOAT" : f->kind == OptionKind::kChoice ? "TEXT" : "INT";
    option->type_name(type);
    option->check(CLI::Validator(
        [f, flag](std::string& text) -> std::string {
          try {
            ParseOptionText(*f, text, flag);
          } catch (const InputError& e) {
            const std::string m = e.what();
            return m.substr(m.find(": ") == std::string::npos ? 0 : m.find(": ") + 2);
          }
          return {};
        },
        "", kStrictValidator));
  }
}

}  // namespace skyreg::cli
