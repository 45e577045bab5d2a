// skyreg index build | info: the pattern index of blind identification (selftest: skyreg-eval).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "skyreg/blind/blind.h"
#include "skyreg/blind/pattern_index.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/cli/command.h"
#include "skyreg/cli/validators.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg::cli {
namespace {

Catalog LoadIndexCatalog(const std::string& path, const std::string& format) {
  if (path.empty()) return LoadDefaultCatalog();
  return LoadCatalogCached(path, ParseCatalogFormat(format));
}

}  // namespace

void AddIndexCommand(CLI::App& app, int& exit_code) {
  CLI::App* idx = app.add_subcommand(
      "index", "Pattern index of blind identification: build, info, selftest (docs/blind.md)");
  idx->require_subcommand(1);

  struct BuildArgs {
    std::string catalog_path, format = "auto", out;
    PatternIndexBuildOptions options;
  };
  auto build_args = std::make_shared<BuildArgs>();
  CLI::App* build = idx->add_subcommand(
      "build", "Build a pattern index from a catalogue (4-star patterns, multi-scale, whole sky)");
  build->add_option("--catalog", build_args->catalog_path,
                    "Catalogue file (default: the KStars stars.dat of kstars-data)")
      ->check(InputPath("--catalog"));
  build->add_option("--format", build_args->format,
                    "auto, kstars, kstars-binary, hip1, hip2, tycho2 or csv (default auto)");
  build->add_option("--fov-min-deg", build_args->options.fov_min_deg,
                    "Smallest field served, degrees across the longer image side (default 1)")
      ->check(FiniteIn(0, 180));
  build->add_option("--fov-max-deg", build_args->options.fov_max_deg,
                    "Largest field served, degrees (default 90)")
      ->check(FiniteIn(0, 180));
  build->add_option("--stars-per-cell", build_args->options.stars_per_cell,
                    "Brightest stars kept per equal-area cell of side fov/2 (default 5)")
      ->check(Count(1000000));
  build->add_option("--neighbours", build_args->options.neighbours_per_star,
                    "Neighbours each star forms patterns with (default 6)")
      ->check(Count(1000));
  build->add_option("--out", build_args->out, "Index file to write (atomically)")
      ->required()
      ->check(OutputPath("--out"));
  build->callback([build_args, &exit_code]() {
    build_args->options.Check();
    Stopwatch watch;
    const Catalog catalog = LoadIndexCatalog(build_args->catalog_path, build_args->format);
    BuildPatternIndex(catalog, build_args->options, build_args->out);
    const PatternIndex index = PatternIndex::Open(build_args->out);
    std::cout << index.Info().Report();
    std::printf("# built in %.2f s (catalogue load included)\n", watch.ElapsedMs() / 1000.0);
    exit_code = kExitOk;
  });

  auto info_path = std::make_shared<std::string>();
  CLI::App* info = idx->add_subcommand("info", "Describe a pattern index file (exit 2 if invalid)");
  info->add_option("INDEX", *info_path, "Pattern index file")->required();
  info->callback([info_path, &exit_code]() {
    Stopwatch watch;
    const PatternIndex index = PatternIndex::Open(*info_path);
    const double open_ms = watch.ElapsedMs();
    std::cout << index.Info().Report();
    std::printf("# opened in %.3f ms\n", open_ms);
    exit_code = kExitOk;
  });

  // `skyreg index selftest` runs skyreg-eval (eval_forward.h): a placeholder for --help.
  idx->add_subcommand("selftest",
                      "Blind identification of simulated star lists and random star fields; "
                      "prints success, false solutions and time percentiles (run by skyreg-eval)")
      ->allow_extras();
}

}  // namespace skyreg::cli
