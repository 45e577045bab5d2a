// `skyreg bench solve`: a full solve (FITS file to WCS) of a simulated 4608 x 3702 frame, timed,
// and the same frame solved by astrometry.net's solve-field (the peer) in the same run, with
// the hints its users give it (scale range, RA/Dec and radius, downsampling). Both WCS files are
// read back with astropy.wcs (/usr/bin/python3) and compared with the simulator's truth on a
// grid over the frame, so the ratio is between two solutions whose accuracy is also printed.
// Issue 6 target: a full solve in < 300 ms on 2 cores.
// `skyreg bench register`: the whole rig registered from its FITS files (skyreg register) against
// solve-field run on every camera (the hand-rolled alternative: one astrometry.net WCS per
// camera, cameras mapped through the sky), timed in the same run; the inter-camera error of both
// is measured on the simulator's TRUE star pixels through the WCS files (astropy.wcs).
// Issue 7 target: register three 4608 x 3702 cameras in < 1 s wall on 2 cores.
// The runs are bench/solve_bench.h's RunSolveBench and bench/register_bench.h's
// RunRegisterBench; this file parses and prints.
#include <unistd.h>

#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <string>

#include "eval/bench/peer.h"
#include "eval/bench/register_bench.h"
#include "eval/bench/score.h"
#include "eval/bench/solve_bench.h"
#include "eval/cli/eval_command.h"

namespace skyreg::cli {
namespace {

namespace fs = std::filesystem;

template <typename Options>
struct BenchPeerArgs {
  Options options;
  std::string keep_dir;
};

using BenchSolveArgs = BenchPeerArgs<bench::SolveBenchOptions>;
using BenchRegisterArgs = BenchPeerArgs<bench::RegisterBenchOptions>;

template <typename Options>
void AddPeerOptions(CLI::App* sub, BenchPeerArgs<Options>& args, const std::string& reps_help) {
  bench::PeerBenchOptions& o = args.options;
  sub->add_option("--scenario", o.scenario, "Simulation scenario")->capture_default_str();
  sub->add_option("--reps", o.reps, reps_help)->capture_default_str();
  sub->add_option("--seed", o.seed)->capture_default_str();
  sub->add_option("--peer-downsample", o.peer_downsample, "solve-field --downsample")
      ->capture_default_str();
  sub->add_option("--peer-radius", o.peer_radius_deg, "solve-field --radius, degrees")
      ->capture_default_str();
  sub->add_option("--peer-cpulimit", o.peer_cpulimit_s, "solve-field --cpulimit, seconds")
      ->capture_default_str();
  sub->add_flag("!--no-peer", o.run_peer, "Do not run solve-field");
  sub->add_option("--python", o.python, "Python with astropy")->capture_default_str();
  sub->add_option("--keep", args.keep_dir, "Keep the frames and outputs in this directory");
}

// The work directory (--keep's, or a temporary one removed afterwards) and whether the peer
// runs: asked for and installed (else the line saying so, printed after the header).
template <typename Options>
void PrepareRun(BenchPeerArgs<Options>& args, const std::string& name, std::string& peer_missing) {
  args.options.work_dir =
      args.keep_dir.empty()
          ? fs::temp_directory_path() / ("skyreg_bench_" + name + "_" + std::to_string(getpid()))
          : fs::path(args.keep_dir);
  if (args.options.run_peer && !bench::HaveSolveField()) {
    args.options.run_peer = false;
    peer_missing = "peer: solve-field not installed (tools/install_deps.sh --peers); skipped\n";
  }
}

using bench::Median;

void RunBenchSolve(BenchSolveArgs& args, int& exit_code) {
  std::string peer_missing;
  PrepareRun(args, "solve", peer_missing);
  const bench::SolveBenchOptions& o = args.options;
  const bench::SolveBenchResult r = bench::RunSolveBench(o, [&](const bench::SolveBenchFrame& f) {
    std::cout << "skyreg bench solve: scenario " << o.scenario << ", " << f.stem << ".fits (" << f.width
              << " x " << f.height << "), seed " << o.seed << "; frames in " << o.work_dir.string()
              << std::endl;
  });
  std::cout << peer_missing;
  std::cout << std::fixed << std::setprecision(1);
  std::cout << "\nskyreg (" << r.threads << " threads), median of " << r.runs
            << " in-process runs, FITS file to WCS file:\n"
            << "  read " << r.read_ms << "  detect " << r.detect_ms << "  predict " << r.predict_ms
            << "  identify " << r.identify_ms << "  calibrate " << r.calibrate_ms << "  (pipeline "
            << r.pipeline_ms << ")  wcs " << r.wcs_ms << "  total " << r.total_ms << " ms\n"
            << "  as a separate process (`skyreg solve FILE --wcs OUT --quiet`, median of " << r.pairs << ", warm): "
            << r.process_ms << " ms wall\n"
            << "  " << r.brief_report << "\n";
  std::cout << std::setprecision(4) << "  WCS vs truth over the frame (astropy.wcs): RMS "
            << r.rms_px << " px, max " << r.max_px << " px; focal " << r.focal_mm << " mm (truth "
            << r.true_focal_mm << ")\n";
  std::cout << std::setprecision(1) << "  target (issue 6): pipeline < 300 ms on 2 cores: "
            << (r.pipeline_ms < 300 ? "met" : "NOT met") << "\n";
  if (r.peer_ran && !r.peer.command.empty()) {
    std::cout << "\nastrometry.net solve-field (" << r.pairs << " timed runs after a warm-up, wall, image2xy + index search):\n  "
              << r.peer.command << "\n  " << (r.peer.solved ? "solved" : "NOT solved");
    if (!r.peer_ms.empty()) std::cout << ", median " << Median(r.peer_ms) << " ms";
    std::cout << "\n";
    if (r.peer.solved) {
      std::cout << std::setprecision(4) << "  WCS vs truth over the frame (astropy.wcs): RMS "
                << r.peer_rms_px << " px, max " << r.peer_max_px << " px\n";
    }
    if (!r.pair_ratios.empty()) {
      std::cout << std::setprecision(1) << "\nspeed ratio solve-field / skyreg: "
                << Median(r.pair_ratios) << "x (median of " << r.pair_ratios.size()
                << " alternating pairs of processes, file to WCS, warm against warm), "
                << Median(r.peer_ms) / r.total_ms << "x against skyreg in-process\n";
    }
  }
  if (args.keep_dir.empty()) fs::remove_all(o.work_dir);
  exit_code = kExitOk;
}

void RunBenchRegister(BenchRegisterArgs& args, int& exit_code) {
  std::string peer_missing;
  PrepareRun(args, "register", peer_missing);
  const bench::RegisterBenchOptions& o = args.options;
  const bench::RegisterBenchResult r = bench::RunRegisterBench(o, [&](int images) {
    std::cout << "skyreg bench register: scenario " << o.scenario << ", " << images << " images, seed "
              << o.seed << "; frames in " << o.work_dir.string() << std::endl;
  });
  std::cout << peer_missing;
  std::cout << std::fixed << std::setprecision(1);
  std::cout << "\nskyreg register (median of " << r.runs
            << " in-process runs, rig file and FITS files to the registration):\n"
            << "  read " << r.read_ms << "  solves " << r.solve_ms << "  joint " << r.joint_ms << "  pairs "
            << r.pairs_ms << "  total " << r.total_ms << " ms; from images in memory " << r.memory_ms << " ms\n"
            << "  " << r.brief_report << "\n"
            << "  target (issue 7): < 1 s wall on 2 cores: " << (r.total_ms < 1000 ? "met" : "NOT met")
            << " (from files)\n";
  if (r.peer_all || !r.peer_runs.empty()) {
    std::cout << "\nastrometry.net solve-field on each frame (wall, one after the other; last of "
              << r.peer_rounds << " rounds):\n";
    for (const bench::PeerRun& run : r.peer_runs) {
      std::cout << "  " << (run.solved ? "solved" : "NOT solved") << " in " << run.ms << " ms\n";
    }
    std::cout << "  total " << r.peer_total_ms << " ms (median over the rounds)\n";
  }
  std::cout << "\ninter-camera error on the true pixels of common stars, through the WCS files "
               "(astropy.wcs), per-axis RMS / max |r| in px:\n";
  for (const bench::RegisterBenchPair& p : r.pairs) {
    std::cout << std::setprecision(4) << "  " << p.i << " <- " << p.j << " (" << p.stars
              << " stars): skyreg " << p.rms_px << " / " << p.max_px;
    if (r.peer_all) std::cout << "   astrometry.net " << p.peer_rms_px << " / " << p.peer_max_px;
    std::cout << "\n";
  }
  if (r.peer_all) {
    std::cout << std::setprecision(1) << "\nspeed ratio astrometry.net (" << r.images
              << " x solve-field) / skyreg register from files: " << r.ratio << "x (median of "
              << r.ratio_rounds << " alternating rounds)\n";
  }
  if (args.keep_dir.empty()) fs::remove_all(o.work_dir);
  exit_code = kExitOk;
}

}  // namespace

void AddBenchSolveCommand(CLI::App& app, int& exit_code) {
  CLI::App* bench = BenchCommand(app);
  auto args = std::make_shared<BenchSolveArgs>();
  CLI::App* sub = bench->add_subcommand(
      "solve", "Full solve (FITS to WCS) of a simulated frame vs astrometry.net solve-field");
  AddPeerOptions(sub, *args, "Timed in-process solves (median reported); (N+1)/2 alternating process pairs with solve-field give the ratio");
  sub->add_option("--camera", args->options.camera, "Index of the scenario's image")->capture_default_str();
  sub->add_option("--threads", args->options.threads, "Detection threads (0 = all cores)")
      ->capture_default_str();
  sub->callback([args, &exit_code]() { RunBenchSolve(*args, exit_code); });

  auto rargs = std::make_shared<BenchRegisterArgs>();
  rargs->options.reps = 3;
  CLI::App* reg = bench->add_subcommand(
      "register", "Rig registration from FITS files vs astrometry.net solve-field on every camera");
  AddPeerOptions(reg, *rargs, "Timed in-process registrations (median reported); (N+1)/2 alternating rounds with solve-field give the ratio");
  reg->callback([rargs, &exit_code]() { RunBenchRegister(*rargs, exit_code); });
}

}  // namespace skyreg::cli
