// skyreg/bench/solve_bench.h: the `skyreg bench solve` run (issue 6), as a library call the CLI
// only prints; also the options it shares with `skyreg bench register` (register_bench.h).
//
// A simulated frame (4608 x 3702 in the default scenario) is solved from its FITS file to a WCS
// file by the library's file flow (solve/solve_file.h SolveFile, as `skyreg solve FILE --wcs
// OUT` does it), timed in process, then as a separate process (`skyreg solve FILE --wcs OUT
// --quiet`) ALTERNATELY with astrometry.net's solve-field (the peer) given the hints its users
// give it (scale within 10 %, RA/Dec and a radius, downsampling), after one untimed warm-up of
// each: warm against warm; the ratio is the median of the per-pair ratios. Both WCS files are
// read back by astropy.wcs and compared with the simulator's truth on a 17 x 13 grid, so the
// ratio is between two solutions whose accuracy is also measured.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "eval/bench/peer.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/sky/observed.h"
#include "skyreg/solve/hints.h"

namespace skyreg::bench {

// Options `bench solve` and `bench register` both take.
struct PeerBenchOptions {
  std::string scenario = "paper-orion";
  int reps = 5;  // timed in-process runs; (reps + 1) / 2 alternating rounds with the peer
  int seed = 1;
  bool run_peer = true;  // run solve-field (it must be installed: HaveSolveField)
  int peer_downsample = 2;
  double peer_radius_deg = 2.0;
  int peer_cpulimit_s = 300;
  std::string python = "/usr/bin/python3";
  std::filesystem::path work_dir;  // frames and outputs (created when missing)
};

// The set-up of a peer bench (solve, register): solve-field checked when the peer runs, the work
// directory made, the default catalogue, and the scenario simulated (options.seed) and written
// there. `bench` names the bench in messages ("bench solve").
struct SimulatedScenario {
  Catalog catalog;
  simulate::SimulationResult simulation;
};
SimulatedScenario SimulateScenario(const PeerBenchOptions& options, const std::string& bench);

struct SolveBenchOptions : PeerBenchOptions {
  int camera = 0;   // index of the scenario's image
  int threads = 0;  // detection threads (0 = all cores)
};

// The simulated frame, known before any solve (for a progress line).
struct SolveBenchFrame {
  std::string stem;
  int width = 0, height = 0;
};

struct SolveBenchResult {
  SolveBenchFrame frame;
  // skyreg in process: medians over `runs` runs (after one untimed warm-up), ms.
  int runs = 0;
  int threads = 0;  // detection threads used
  double read_ms = 0, detect_ms = 0, predict_ms = 0, identify_ms = 0, calibrate_ms = 0;
  double pipeline_ms = 0;  // SolveResult's total (detect to calibrate)
  double wcs_ms = 0;       // TAN-SIP fit and write
  double total_ms = 0;     // file to WCS file
  // skyreg as a separate process: median over `pairs` warm runs, wall.
  int pairs = 0;
  double process_ms = 0;
  std::string brief_report;  // the last run's SolveSummary::BriefReport
  // skyreg's WCS vs the truth over the grid (astropy.wcs), and the focal lengths in mm.
  double rms_px = 0, max_px = 0;
  double focal_mm = 0, true_focal_mm = 0;
  // The peer (when run): its last run, the timed runs that solved, the pair ratios
  // (solve-field / skyreg process), its WCS vs the truth (when its last run solved).
  bool peer_ran = false;
  PeerRun peer;
  std::vector<double> peer_ms, pair_ratios;
  double peer_rms_px = 0, peer_max_px = 0;
};

// Runs the benchmark. `on_frame` (optional) is called once the frame is simulated and written.
// Throws InputError for a bad camera index, a frame skyreg does not solve, a failing `skyreg
// solve` process or astropy check.
SolveBenchResult RunSolveBench(const SolveBenchOptions& options,
                               const std::function<void(const SolveBenchFrame&)>& on_frame = {});

// The observing frame of complete hints (site and time set).
ObservedFrame FrameOfHints(const SolveHints& hints);

// solve-field with the hints its users give it: the scale within 10 %, RA/Dec and a radius,
// downsampling, a CPU limit.
SolveFieldOptions HintedSolveFieldOptions(double scale_arcsec, const RaDec& hint, double radius_deg,
                                          int downsample, int cpulimit_s);

}  // namespace skyreg::bench
