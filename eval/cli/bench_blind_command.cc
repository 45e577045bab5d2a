// `skyreg bench blind` (issue 11 section 6): skyreg's blind solve against astrometry.net's
// solve-field on the same images in one run, each tool a separate process, alternately; per
// image solved / not / false against the truth, median and worst times, the median pair ratio,
// star-list blind identification times and the 24 Mpx whole solve. The run is
// bench/blind_bench.h's RunBlindBench; this file parses and prints.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "eval/bench/blind_bench.h"
#include "eval/bench/peer.h"
#include "eval/cli/eval_command.h"
#include "skyreg/cli/validators.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"

namespace skyreg::cli {
namespace {

namespace fs = std::filesystem;

struct BenchBlindArgs {
  bench::BlindBenchOptions options;
  std::string real = "default";
  bool skip_peer = false;
  bool no_large = false;
  std::string keep_dir;
  std::string json_out;
};

std::string Ms(double ms) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(ms < 100 ? 1 : 0) << ms;
  return s.str();
}

std::string Answer(const bench::ToolAnswer& a, bool scored) {
  if (!a.ran) return "-";
  if (!scored) return a.reported ? "solved (no reference)" : "not";
  std::string s = bench::VerdictName(a.score.verdict);
  if (a.timed_out) s += " (timeout)";
  return s;
}

std::string Err(const bench::ToolAnswer& a) {
  if (a.error_rms_px < 0) return "";
  std::ostringstream s;
  s << std::fixed << std::setprecision(a.error_rms_px < 10 ? 2 : 0) << a.error_rms_px;
  return s.str();
}

nlohmann::json AnswerJson(const bench::ToolAnswer& a) {
  return {{"ran", a.ran}, {"ms", a.ms}, {"cpu_ms", a.cpu_ms}, {"status", a.status}, {"reported", a.reported},
          {"timed_out", a.timed_out}, {"verdict", bench::VerdictName(a.score.verdict)},
          {"centre_offset_deg", a.score.centre_offset_deg}, {"error_rms_px", a.error_rms_px},
          {"note", a.note}};
}

void RunBenchBlind(BenchBlindArgs& args, int& exit_code) {
  bench::BlindBenchOptions& o = args.options;
  o.run_peer = !args.skip_peer;
  o.large_frame = !args.no_large;
  if (args.real == "default") {
    o.real_dir = bench::DefaultRealDir();
    if (!fs::exists(o.real_dir / "astrometry-net-tycho2-solutions.tsv")) {
      std::cout << "real images: " << o.real_dir.string() << " absent (../shared/data is not part "
                << "of the project); simulated frames only\n";
      o.real_dir.clear();
    }
  } else if (args.real != "none") {
    o.real_dir = args.real;
  }
  if (o.run_peer && !bench::HaveSolveField()) {
    std::cerr << "skyreg bench blind: " << bench::SolveFieldInstallHint() << "\n";
    exit_code = kExitError;
    return;
  }
  const fs::path dir = args.keep_dir.empty()
                           ? fs::temp_directory_path() / ("skyreg_bench_blind_" + std::to_string(getpid()))
                           : fs::path(args.keep_dir);
  fs::create_directories(dir);
  o.work_dir = dir;
  const std::string load_before = bench::LoadAverageText();
  std::cout << "skyreg bench blind: real images " << (o.real_dir.empty() ? "none" : o.real_dir.string())
            << ", " << o.simulated << " simulated frames (fields " << o.sim_fov_min_deg << "-"
            << o.sim_fov_max_deg << " deg, " << o.sim_width << " x " << o.sim_height << ")"
            << (o.large_frame ? " + one 6000 x 4000" : "") << ", seed " << o.seed
            << "; peer " << (o.run_peer ? "solve-field" : "skipped") << "; load average "
            << load_before << "; files in " << dir.string() << std::endl;
  int done = 0;
  const bench::BlindBenchResult r = bench::RunBlindBench(o, [&](const bench::BlindBenchRow& row) {
    std::cerr << "  [" << ++done << "] " << row.name << ": skyreg " << Ms(row.ours.ms) << " ms"
              << (row.ours.reported ? "" : " (no solution)");
    if (row.peer.ran) {
      std::cerr << ", solve-field " << Ms(row.peer.ms) << " ms" << (row.peer.reported ? "" : " (no solution)");
    }
    std::cerr << std::endl;
  });
  const std::string load_after = bench::LoadAverageText();

  std::cout << "\nskyreg:      " << r.ours_command_example << "\n";
  if (o.run_peer) std::cout << "solve-field: " << r.peer_command_example << "\n";
  std::cout << "verdict: the WCS's image centre within " << o.verdict.max_centre_offset_fraction
            << " x field of the truth (simulated) or of astrometry.net's Tycho-2 reference "
               "solution (real: a peer's answer, not ground truth) = solved, beyond = FALSE; "
               "err = RMS px over the frame vs the truth / the reference\n\n";
  std::cout << "| image | kind | size | field deg | k1 | mirrored | skyreg | wall / cpu ms | err px | solve-field | wall / cpu ms | err px | ratio |\n"
            << "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const bench::BlindBenchRow& row : r.rows) {
    std::ostringstream field, k1;
    field << std::fixed << std::setprecision(2) << row.field_deg;
    if (row.kind == "sim") k1 << std::showpos << std::fixed << std::setprecision(3) << row.k1;
    std::string ratio;
    if (row.ours.score.verdict == bench::Verdict::kSolved && row.peer.score.verdict == bench::Verdict::kSolved) {
      std::ostringstream s;
      s << std::fixed << std::setprecision(1) << row.peer.ms / row.ours.ms;
      ratio = s.str();
    }
    std::cout << "| " << row.name << " | " << row.kind << " | " << row.width << "x" << row.height << " | "
              << (row.scored ? field.str() : "-") << " | " << k1.str() << " | "
              << (row.kind == "sim" ? (row.parity < 0 ? "yes" : "no") : "") << " | "
              << Answer(row.ours, row.scored) << " | " << Ms(row.ours.ms) << " / " << Ms(row.ours.cpu_ms)
              << " | " << Err(row.ours) << " | " << Answer(row.peer, row.scored) << " | "
              << (row.peer.ran ? Ms(row.peer.ms) + " / " + Ms(row.peer.cpu_ms) : "-") << " | "
              << Err(row.peer) << " | " << ratio << " |\n";
  }
  const int scored = static_cast<int>(std::count_if(r.rows.begin(), r.rows.end(),
                                                    [](const auto& row) { return row.scored; }));
  std::cout << std::fixed << std::setprecision(1) << "\nscored images: " << scored << " of "
            << r.rows.size() << " (real images without a reference solution are listed, not scored)\n"
            << "skyreg:      " << r.ours.solved << " solved, " << r.ours.not_solved << " not, "
            << r.ours.false_solved << " false; process to process median " << r.ours.median_ms
            << " ms, worst " << r.ours.worst_ms << " ms wall; CPU median " << r.ours.median_cpu_ms
            << " ms, worst " << r.ours.worst_cpu_ms << " ms\n";
  if (o.run_peer) {
    std::cout << "solve-field: " << r.peer.solved << " solved, " << r.peer.not_solved << " not, "
              << r.peer.false_solved << " false; process to process median " << r.peer.median_ms
              << " ms, worst " << r.peer.worst_ms << " ms wall; CPU median " << r.peer.median_cpu_ms
              << " ms, worst " << r.peer.worst_cpu_ms << " ms\n"
              << "ratio solve-field / skyreg: median of the per-image pair ratios " << r.median_ratio
              << "x wall (" << r.median_cpu_ratio << "x CPU) over the " << r.both_solved
              << " images both solved\n";
  }
  if (r.star_list.fields > 0) {
    std::cout << std::setprecision(2) << "star-list blind identification (in process, "
              << r.star_list.fields << " fields 8-60 deg, 1600x1200, 40 stars, |k1| <= 0.05 above 30 deg, "
              << "both parities): " << r.star_list.identified << " identified, " << r.star_list.wrong
              << " wrong; median " << r.star_list.median_ms << " ms, p99 " << r.star_list.p99_ms
              << " ms, max " << r.star_list.max_ms << " ms\n";
  }
  double large_ms = -1;
  if (r.large_row) {
    const bench::BlindBenchRow& row = r.rows[*r.large_row];
    large_ms = row.ours.ms;
    std::cout << std::setprecision(1) << "24 Mpx whole blind solve (" << row.name << ", " << row.width << "x"
              << row.height << "): " << Answer(row.ours, true) << ", " << row.ours.ms
              << " ms process to process (CPU " << row.ours.cpu_ms << " ms), " << r.large_in_process_ms
              << " ms in process (file to WCS)\n";
  }
  std::cout << "load average before " << load_before << ", after " << load_after << " (2 cores)\n";
  auto target = [](bool ok) { return ok ? "met" : "NOT met"; };
  std::cout << "\ntargets (issue 11):\n";
  if (o.run_peer) {
    std::cout << "  at least as many solved as solve-field (" << r.ours.solved << " vs " << r.peer.solved
              << "): " << target(r.ours.solved >= r.peer.solved) << "\n";
  }
  std::cout << "  none false (" << r.ours.false_solved << "): " << target(r.ours.false_solved == 0) << "\n";
  if (o.run_peer) {
    std::cout << "  median >= 20x faster (" << r.median_ratio << "x): " << target(r.median_ratio >= 20) << "\n";
  }
  if (r.star_list.fields > 0) {
    std::cout << std::setprecision(2) << "  star list median <= 5 ms, p99 <= 50 ms (" << r.star_list.median_ms
              << ", " << r.star_list.p99_ms << "): "
              << target(r.star_list.median_ms <= 5 && r.star_list.p99_ms <= 50) << "\n";
  }
  if (r.large_row) {
    std::cout << std::setprecision(1) << "  24 Mpx whole blind solve < 500 ms (" << large_ms
              << " ms process to process): "
              << target(large_ms < 500 && r.rows[*r.large_row].ours.score.verdict == bench::Verdict::kSolved)
              << "\n";
  }
  if (!args.json_out.empty()) {
    nlohmann::json doc{{"rows", nlohmann::json::array()},
                       {"load_before", load_before}, {"load_after", load_after},
                       {"median_ratio", r.median_ratio}, {"median_cpu_ratio", r.median_cpu_ratio},
                       {"both_solved", r.both_solved}};
    for (const bench::BlindBenchRow& row : r.rows) {
      doc["rows"].push_back({{"name", row.name}, {"kind", row.kind}, {"width", row.width},
                             {"height", row.height}, {"field_deg", row.field_deg}, {"k1", row.k1},
                             {"parity", row.parity}, {"scored", row.scored},
                             {"skyreg", AnswerJson(row.ours)}, {"solve_field", AnswerJson(row.peer)}});
    }
    doc["star_list"] = {{"fields", r.star_list.fields}, {"identified", r.star_list.identified},
                        {"wrong", r.star_list.wrong}, {"median_ms", r.star_list.median_ms},
                        {"p99_ms", r.star_list.p99_ms}};
    WriteFileAtomically(args.json_out, doc.dump(2) + "\n");
  }
  if (args.keep_dir.empty()) fs::remove_all(dir);
  exit_code = kExitOk;
}

}  // namespace

void AddBenchBlindCommand(CLI::App& app, int& exit_code) {
  CLI::App* bench_app = BenchCommand(app);
  auto args = std::make_shared<BenchBlindArgs>();
  bench::BlindBenchOptions& o = args->options;
  CLI::App* sub = bench_app->add_subcommand(
      "blind",
      "Blind solves vs astrometry.net solve-field on real images and simulated frames: "
      "solved/not/false, times, ratio (docs/benchmarks.md)");
  sub->footer(
      "Images: ../shared/data/real (reference: astrometry.net's Tycho-2 solutions stored there, "
      "a peer's answer) and simulated frames (fields log-spaced over the --sim-fov range, k1 in "
      "[-0.05, 0.05], every third mirrored, plus one 6000 x 4000). Each tool runs as a separate "
      "process, alternately, timed start to exit (wall and CPU), the image read once into the "
      "page cache before each timed run (warm against warm); a WCS whose image centre is "
      "more than --max-offset x field from the truth is FALSE. Also: star-list blind "
      "identification median/p99 in process, and the 24 Mpx whole solve. Exit 0 when it ran "
      "(targets printed as met / NOT met), 2 when solve-field is missing (without --skip-peer).");
  sub->add_option("--real", args->real,
                  "Real images with astrometry-net-tycho2-solutions.tsv: a directory, or `none` "
                  "(default: ../shared/data/real beside the source tree, when present)")
      ->capture_default_str();
  sub->add_option("--simulated", o.simulated, "Simulated frames besides the 24 Mpx one")->capture_default_str()
      ->check(IntIn(0, 1000));
  sub->add_option("--sim-fov-min-deg", o.sim_fov_min_deg, "Smallest simulated field, degrees (longer side)")
      ->capture_default_str();
  sub->add_option("--sim-fov-max-deg", o.sim_fov_max_deg, "Largest simulated field, degrees")
      ->capture_default_str();
  sub->add_flag("--no-24mpx", args->no_large, "Leave out the 6000 x 4000 frame");
  sub->add_option("--narrow", o.narrow,
                  "Narrow simulated frames (fields log-spaced over --narrow-fov), rendered from the installed "
                  "deeper catalogue (astrometry-data-tycho2's index files); left out when none is installed")
      ->capture_default_str()
      ->check(IntIn(0, 1000));
  sub->add_option("--narrow-fov-min-deg", o.narrow_fov_min_deg, "Smallest narrow field, degrees")
      ->capture_default_str();
  sub->add_option("--narrow-fov-max-deg", o.narrow_fov_max_deg, "Largest narrow field, degrees")
      ->capture_default_str();
  sub->add_option("--seed", o.seed, "Seed of the simulated frames and star lists")->capture_default_str();
  sub->add_option("--fov-range", o.fov_range_factor,
                  "Both tools get the field range [field/F, field*F] (skyreg --fov-min/max-deg, "
                  "solve-field the same as arcsec/px); 0 = no range for either")
      ->capture_default_str();
  sub->add_option("--timeout-s", o.timeout_s,
                  "solve-field --cpulimit; both processes are killed after twice this wall time")
      ->capture_default_str();
  sub->add_flag("--skip-peer", args->skip_peer, "Do not run solve-field (skyreg only)");
  sub->add_option("--peer-downsample", o.peer_downsample, "solve-field --downsample (0 = not given)")
      ->capture_default_str();
  sub->add_option("--star-list-fields", o.star_list_fields,
                  "Star-list blind identification fields (0 = not measured)")
      ->capture_default_str();
  sub->add_option("--max-offset", o.verdict.max_centre_offset_fraction,
                  "A solution whose image centre is farther than this fraction of the field from "
                  "the truth is false")
      ->capture_default_str();
  sub->add_option("--python", o.python, "Python with astropy (scoring)")->capture_default_str();
  sub->add_option("--keep", args->keep_dir, "Keep the frames and outputs in this directory");
  sub->add_option("--json", args->json_out, "Also write the rows and figures as JSON to this file");
  sub->callback([args, &exit_code]() { RunBenchBlind(*args, exit_code); });
}

}  // namespace skyreg::cli
