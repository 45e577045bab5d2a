// skyreg-eval index selftest (also `skyreg index selftest`): blind identification of simulated
// star lists and random star fields against the pattern index, scored against the truth.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "eval/bench/blind_selftest.h"
#include "eval/bench/score.h"
#include "eval/cli/eval_command.h"
#include "skyreg/blind/blind.h"
#include "skyreg/blind/pattern_index.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/cli/validators.h"
#include "skyreg/util/error.h"

namespace skyreg::cli {

void AddIndexSelftestCommand(CLI::App& app, int& exit_code) {
  CLI::App* index = app.add_subcommand(
      "index", "Pattern index of blind identification: selftest (build and info: skyreg index)");
  index->require_subcommand(1);
  struct SelftestArgs {
    std::string catalog_path, format = "auto", index_path;
    bool verbose = false;
    bench::BlindSelftestOptions options;
  };
  auto st = std::make_shared<SelftestArgs>();
  CLI::App* selftest = index->add_subcommand(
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
  selftest->add_option("--random-min-stars", st->options.random_min_stars,
                       "Fewest stars in a random field (default 10)")
      ->check(CLI::Range(4, 100000));
  selftest->add_option("--random-max-stars", st->options.random_max_stars,
                       "Most stars in a random field (default 59)")
      ->check(CLI::Range(4, 100000));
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
    const Catalog catalog = st->catalog_path.empty()
                                ? LoadDefaultCatalog()
                                : LoadCatalogCached(st->catalog_path, ParseCatalogFormat(st->format));
    const PatternIndex index =
        st->index_path.empty() ? OpenOrBuildDefaultIndex(catalog) : PatternIndex::Open(st->index_path);
    const bench::BlindSelftestOptions& o = st->options;
    const bench::BlindSelftestResult r = bench::RunBlindSelftest(catalog, index, o);
    for (const bench::BlindSelftestField& f : r.fields) {
      if (!f.random && !f.identified) {
        std::printf("field %d fov %.2f k1 %+.3f parity %+d stars %d: %s\n", f.index, f.fov_deg, f.k1,
                    f.parity, f.stars, f.report.c_str());
      } else if (!f.random && f.wrong) {
        std::printf("field %d fov %.2f: WRONG (%.1f px at a corner, rotation %.1f arcsec): %s\n", f.index,
                    f.fov_deg, f.error_px, f.error_arcsec, f.report.c_str());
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
    std::printf("random fields: %d false of %d (%d..%d uniform stars; %ld hypotheses took the "
                "leave-one-out test)\n",
                r.false_random, r.random_fields, o.random_min_stars, o.random_max_stars,
                r.random_tight_gate_tests);
    std::printf("  time: median %.2f ms, p99 %.2f ms, max %.2f ms\n", bench::Median(r.ms_random),
                pct(r.ms_random, 0.99), pct(r.ms_random, 1.0));
    exit_code = r.Clean() ? kExitOk : kExitNotSolved;
  });
}

}  // namespace skyreg::cli
