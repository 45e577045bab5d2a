// `skyreg bench wide` (issue 20 section 5: "skyreg bench grows a wide-field row against
// astrometry.net on the same frames"): the wide and fisheye scenarios (a 2048 x 2048 circular
// equisolid all-sky camera at the zenith, a 15 mm diagonal fisheye at 35 deg elevation with
// ground in the frame, a 1920 x 1080 meteor camera) simulated, then solved by skyreg and by
// astrometry.net's solve-field, each as a separate process, ALTERNATELY (even pairs skyreg
// first) after one untimed warm-up of each (warm against warm), in two modes:
//  - hinted: skyreg from the FITS header (site, time, pointing, focal length, pixel size);
//    solve-field with what its users give it: the pixel scale within 10 %, the reported
//    pointing's RA/Dec and a radius, its SIP order (--tweak-order);
//  - blind: skyreg with --blind --ignore-header; solve-field with the scale within 25 % only.
// Each WCS is read back by astropy.wcs (/usr/bin/python3) and compared with the simulator's
// TRUE camera at the pixels of a grid that see the sky above 5 deg elevation (inside the image
// circle): the error issue 20 sets targets on (<= 0.05 px RMS, meteor <= 0.02 px).
// The ratio is the median over the pairs of solve-field's wall time over skyreg's.
// The run is bench/wide_bench.h's RunWideBench; this file parses and prints.
#include <unistd.h>

#include <filesystem>
#include <iostream>
#include <iomanip>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "eval/bench/peer.h"
#include "eval/bench/score.h"
#include "eval/bench/wide_bench.h"
#include "eval/cli/eval_command.h"

namespace skyreg::cli {
namespace {

namespace fs = std::filesystem;

struct BenchWideArgs {
  bench::WideBenchOptions options;
  std::string keep_dir;
};

std::string Fixed(double x, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << x;
  return s.str();
}

double MedianOr(const std::vector<double>& v, double fallback) {
  return v.empty() ? fallback : bench::Median(v);
}

// One tool's three cells: verdict, wall ms (in process), WCS vs truth.
std::string Cells(const bench::WideRun& r) {
  if (!r.ran) return std::string("- | - | -");
  std::string verdict = r.solved ? "solved" : "not";
  if (!r.note.empty() && !r.solved) verdict += " (" + r.note.substr(0, 60) + ")";
  std::string wall = Fixed(MedianOr(r.wall_ms, 0), 0);
  if (!r.in_process_ms.empty()) wall += " (" + Fixed(bench::Median(r.in_process_ms), 0) + ")";
  std::string err = r.solved && r.rms_px >= 0 ? Fixed(r.rms_px, 4) + " / " + Fixed(r.max_px, 3) : "-";
  if (r.unmapped > 0) err += " (" + std::to_string(r.unmapped) + " points unmapped)";
  return verdict + " | " + wall + " | " + err;
}

void RunBenchWide(BenchWideArgs& args, int& exit_code) {
  bench::WideBenchOptions& o = args.options;
  o.Check();
  o.work_dir = args.keep_dir.empty()
                   ? fs::temp_directory_path() / ("skyreg_bench_wide_" + std::to_string(getpid()))
                   : fs::path(args.keep_dir);
  if (o.run_peer && !bench::HaveSolveField()) {
    std::cout << "peer: " << bench::SolveFieldInstallHint() << "; skipped\n";
    o.run_peer = false;
  }
  std::cout << "skyreg bench wide: " << o.scenarios.size() << " scenarios, " << o.pairs
            << " alternating pairs per mode after a warm-up of each tool; WCS vs the simulator's "
               "truth above "
            << o.min_elevation_deg << " deg elevation (astropy.wcs); load " << bench::LoadAverageText()
            << "; frames in " << o.work_dir.string() << "\n\n";
  std::cout << "| scenario | size | mode | skyreg | wall ms (in process) | WCS vs truth RMS / max px | "
               "solve-field | wall ms | WCS vs truth RMS / max px | ratio |\n"
               "|---|---|---|---|---|---|---|---|---|---|\n";
  const bench::WideBenchResult r = bench::RunWideBench(o, [](const bench::WideBenchRow& row) {
    std::cout << "| " << row.scenario << " | " << row.width << "x" << row.height << " | " << row.mode << " | "
              << Cells(row.ours) << " | " << Cells(row.peer) << " | "
              << (row.ratios.empty() ? std::string("-") : Fixed(bench::Median(row.ratios), 1) + "x") << " |"
              << std::endl;
  });
  std::cout << "\nThe grid: " << o.grid << " x " << o.grid
            << " pixels, those whose true ray is in the usable frame and above " << o.min_elevation_deg
            << " deg (" << r.last_grid_points << " on the last frame). Wall: median of the timed process runs; in process: skyreg's JSON timings_ms.total.\n"
               "A peer that did not solve in its warm-up run is timed once. Commands (first frame):\n";
  for (const std::string& c : r.commands) std::cout << "  " << c << "\n";
  if (args.keep_dir.empty()) fs::remove_all(o.work_dir);
  exit_code = kExitOk;
}

}  // namespace

void AddBenchWideCommand(CLI::App& app, int& exit_code) {
  CLI::App* bench = BenchCommand(app);
  auto args = std::make_shared<BenchWideArgs>();
  CLI::App* sub = bench->add_subcommand(
      "wide", "Wide, fisheye and all-sky frames (simulated) solved hinted and blind by skyreg and solve-field: time ratio and WCS vs truth above 5 deg (issue 20)");
  sub->add_option("--scenarios", args->options.scenarios, "Simulation scenarios (one camera each)")
      ->delimiter(',')
      ->capture_default_str();
  sub->add_option("--pairs", args->options.pairs, "Alternating timed pairs per mode (after a warm-up of each)")
      ->capture_default_str();
  sub->add_option("--seed", args->options.seed)->capture_default_str();
  sub->add_flag("!--no-peer", args->options.run_peer, "Do not run solve-field");
  sub->add_flag("!--no-blind", args->options.blind, "Only the hinted mode");
  sub->add_option("--peer-tweak-order", args->options.peer_tweak_order, "solve-field --tweak-order (its SIP order)")
      ->capture_default_str();
  sub->add_option("--peer-radius", args->options.peer_radius_deg, "solve-field --radius (hinted), degrees (0 = half the field's diagonal)")
      ->capture_default_str();
  sub->add_option("--peer-cpulimit", args->options.peer_cpulimit_s, "solve-field --cpulimit, seconds")
      ->capture_default_str();
  sub->add_option("--min-elevation", args->options.min_elevation_deg, "Grid pixels below this true elevation are not scored, deg")
      ->capture_default_str();
  sub->add_option("--grid", args->options.grid, "Grid pixels per side over the frame")->capture_default_str();
  sub->add_option("--python", args->options.python, "Python with astropy")->capture_default_str();
  sub->add_option("--keep", args->keep_dir, "Keep the frames and outputs in this directory");
  sub->callback([args, &exit_code]() { RunBenchWide(*args, exit_code); });
}

}  // namespace skyreg::cli
