// skyreg/cli/solve_option_flags.h: the CLI flags of the solve options, generated from the one
// options table (solve/solve_options_table.h): flag name, --help text (doc, range, unit,
// default) and the strict parse and range check of each row. `skyreg solve` and `skyreg batch`
// call it, so both take the same flags with the same checks. Also the flags several commands
// share: --deep-catalog (solve, batch) and --mask (solve, detect, batch).
#pragma once

#include <CLI/CLI.hpp>
#include <set>
#include <string>

#include "skyreg/cli/validators.h"
#include "skyreg/solve/catalog_depth.h"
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

// --deep-catalog (skyreg solve and skyreg batch): the deeper catalogue of narrow fields
// (solve/catalog_depth.h), a file or directory, or "none".
inline void AddDeepCatalogOption(CLI::App* sub, std::string* deep_catalog) {
  sub->add_option("--deep-catalog", *deep_catalog,
                  "Deeper catalogue for narrow fields: used instead when a hinted frame holds fewer than 25 stars "
                  "of the catalogue (default, without --catalog: /usr/share/astrometry's Tycho-2 index files, then "
                  "Stellarium's stars, when installed; none = never). docs/catalog.md")
      ->check(NonEmpty())
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            if (text == "none") return {};
            try {
              RegisterInputFile(text, "--deep-catalog");
            } catch (const InputError& e) {
              return e.what();
            }
            return {};
          },
          "FILE|none"));
}

// --mask (skyreg solve, detect and batch): a sky mask image (detect/sky_mask.h), an existing
// file. `effect` ends the --help text: what the command does with the masked pixels.
inline void AddSkyMaskOption(CLI::App* sub, std::string* mask, const std::string& effect) {
  sub->add_option("--mask", *mask,
                  "Sky mask: an image of the frame's size, white where it sees sky, black where trees, "
                  "buildings or the ground hide it (below half its maximum = masked); " + effect)
      ->check(InputPath("--mask"));
}

// The deeper catalogues for --deep-catalog's value and --catalog's (empty = not given): the
// named one; none; or, when neither is given, those installed.
inline std::vector<std::filesystem::path> DeeperCatalogsFor(const std::string& deep_catalog,
                                                            const std::string& catalog_path) {
  if (deep_catalog == "none") return {};
  if (!deep_catalog.empty()) return {deep_catalog};
  return catalog_path.empty() ? InstalledDeeperCatalogs() : std::vector<std::filesystem::path>{};
}

}  // namespace skyreg::cli
