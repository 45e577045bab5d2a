// skyreg/bench/register_bench.h: the `skyreg bench register` run (issue 7), as a library call
// the CLI only prints.
//
// A simulated rig is registered from its rig file and FITS files (skyreg register's flow:
// ReadRigFile + RegisterRig), timed in process, and from the images in memory (RegisterImages);
// the peer is the hand-rolled alternative: astrometry.net's solve-field on every camera, one
// after the other as a script would, the cameras mapped through the sky. skyreg's registration
// from the files and the peer's round are timed ALTERNATELY in rounds (even rounds skyreg first)
// after one untimed solve-field run on the first frame; the ratio is the median over the rounds.
// The inter-camera error of both is measured on the simulator's TRUE pixels of the stars
// rendered in both images of each camera pair, through the WCS files (astropy.wcs):
// j -> sky -> i against the true pixel in i.
#pragma once

#include <string>
#include <vector>

#include "eval/bench/peer.h"
#include "eval/bench/solve_bench.h"

namespace skyreg::bench {

using RegisterBenchOptions = PeerBenchOptions;  // reps: timed in-process registrations

// One camera pair: the true pixels of `stars` common stars of j mapped into i.
struct RegisterBenchPair {
  std::string i, j;  // view stems
  size_t stars = 0;
  double rms_px = 0, max_px = 0;            // skyreg's WCS files: per-axis RMS, max |r|
  double peer_rms_px = 0, peer_max_px = 0;  // solve-field's (when every frame solved)
};

struct RegisterBenchResult {
  int images = 0;
  // skyreg from the files: medians over `runs` runs (after one untimed warm-up), ms.
  int runs = 0;
  double read_ms = 0, solve_ms = 0, joint_ms = 0, pairs_ms = 0, total_ms = 0;
  double memory_ms = 0;  // from the images in memory, median of `reps`
  std::string brief_report;  // the last run's RegistrationSummary::BriefReport
  // The peer: true when it ran and solved every frame in every round (then the pairs hold its
  // errors); its last round's runs; the median round total; the median round ratio.
  bool peer_all = false;
  std::vector<PeerRun> peer_runs;
  int peer_rounds = 0;
  double peer_total_ms = 0;
  double ratio = 0;
  int ratio_rounds = 0;
  std::vector<RegisterBenchPair> pairs;
};

// Runs the benchmark. `on_simulated` (optional) is called with the number of images once the
// rig is simulated and written. Throws InputError when skyreg fails to register or an astropy
// check fails.
RegisterBenchResult RunRegisterBench(const RegisterBenchOptions& options,
                                     const std::function<void(int images)>& on_simulated = {});

}  // namespace skyreg::bench
