// skyreg index build | info | selftest: the pattern index of blind identification.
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
#include "skyreg/bench/blind_selftest.h"
#include "skyreg/bench/score.h"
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

  struct SelftestArgs {
    std::string catalog_path, format = "auto", index_path;
    bool verbose = false;
    bench::BlindSelftestOptions options;
  };
  auto st = std::make_shared<SelftestArgs>();
  CLI::App* selftest = idx->add_subcommand(
      "selftest",
      "Blind identification of simulated star lists (random pointing, roll, parity, focal, k1) "
      "and of random star fields; prints success, false solutions and time percentiles. Exit 1 "
      "if any false solution");
  selftest->add_option("--catalog", st->catalog_path, "Catalogue file (default: the default)");
  selftest->add_option("--format", st->format, "Catalogue format (default auto)");
  selftest->add_option("--index", st->index_path,
                       "Pattern index (default: the cached default index, built on first use)");
  selftest->add_option("--fields", st->options.fields, "Simulated sky fields (default 200)")
      ->check(Count(100000000));
  selftest->add_option("--random-fields", st->options.random_fields,
                       "Random star fields, uniform positions (default 1000)")
      ->check(Count(100000000));
  selftest->add_option("--fov-min-deg", st->options.fov_min_deg, "Smallest simulated field (default 8)")
      ->check(FiniteIn(0, 180));
  selftest->add_option("--fov-max-deg", st->options.fov_max_deg, "Largest simulated field (default 60)")
      ->check(FiniteIn(0, 180));
  selftest->add_option("--k1-max", st->options.k1_max, "Simulated |k1| at most (default 0.05)")
      ->check(FiniteIn(0, 1));
  selftest->add_option("--seed", st->options.seed, "Random seed (default 1)");
  selftest->add_flag("--verbose", st->verbose, "Print every field's result");
  selftest->add_option("--time-budget-ms", st->options.blind.time_budget_ms,
                       "Per-field time budget (default none)")
      ->check(FiniteIn(0, 1e9));
  selftest->callback([st, &exit_code]() {
    const Catalog catalog = LoadIndexCatalog(st->catalog_path, st->format);
    const PatternIndex index =
        st->index_path.empty() ? OpenOrBuildDefaultIndex(catalog) : PatternIndex::Open(st->index_path);
    const bench::BlindSelftestOptions& o = st->options;
    const bench::BlindSelftestResult r = bench::RunBlindSelftest(catalog, index, o);
    for (const bench::BlindSelftestField& f : r.fields) {
      if (!f.random && !f.identified) {
        std::printf("field %d fov %.2f k1 %+.3f parity %+d stars %d: %s\n", f.index, f.fov_deg, f.k1,
                    f.parity, f.stars, f.report.c_str());
      } else if (!f.random && f.wrong) {
        std::printf("field %d fov %.2f: WRONG (%.1f arcsec): %s\n", f.index, f.fov_deg,
                    f.error_arcsec, f.report.c_str());
      } else if (!f.random && st->verbose) {
        std::printf("field %d fov %.2f k1 %+.3f parity %+d stars %d: %s\n", f.index, f.fov_deg, f.k1,
                    f.parity, f.stars, f.report.c_str());
      } else if (f.random && (f.wrong || st->verbose)) {
        std::printf("random field %d, %d stars: %s%s\n", f.index, f.stars, f.wrong ? "FALSE " : "",
                    f.report.c_str());
      }
    }
    auto pct = [](const std::vector<double>& v, double q) { return bench::Percentile(v, q); };
    std::printf("sky fields:    %d of %d identified, %d wrong (fov %.1f..%.1f deg, |k1| <= %.3f "
                "above 30 deg, both parities, %d stars, %dx%d px)\n",
                r.identified, r.sky_fields, r.wrong, o.fov_min_deg, o.fov_max_deg, o.k1_max, o.stars,
                o.width_px, o.height_px);
    std::printf("  time identified: median %.2f ms, p90 %.2f ms, p99 %.2f ms, max %.2f ms\n",
                bench::Median(r.ms_identified), pct(r.ms_identified, 0.9),
                pct(r.ms_identified, 0.99), pct(r.ms_identified, 1.0));
    std::printf("  time all:        median %.2f ms, p99 %.2f ms\n", bench::Median(r.ms_sky),
                pct(r.ms_sky, 0.99));
    std::printf("random fields: %d false of %d (10..59 uniform stars)\n", r.false_random,
                r.random_fields);
    std::printf("  time: median %.2f ms, p99 %.2f ms, max %.2f ms\n", bench::Median(r.ms_random),
                pct(r.ms_random, 0.99), pct(r.ms_random, 1.0));
    exit_code = r.Clean() ? kExitOk : kExitNotSolved;
  });
}

}  // namespace skyreg::cli
