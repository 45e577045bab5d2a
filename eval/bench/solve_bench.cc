#include "eval/bench/solve_bench.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "eval/bench/score.h"
#include "eval/bench/wcs_check.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/solve/solve.h"
#include "skyreg/solve/solve_file.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::bench {

namespace fs = std::filesystem;

ObservedFrame FrameOfHints(const SolveHints& hints) {
  return ObservedFrame(*hints.site, *hints.time, hints.weather, hints.earth_orientation);
}

SolveFieldOptions HintedSolveFieldOptions(double scale_arcsec, const RaDec& hint, double radius_deg,
                                          int downsample, int cpulimit_s) {
  SolveFieldOptions options;
  options.scale_low_arcsec = scale_arcsec * 0.9;
  options.scale_high_arcsec = scale_arcsec * 1.1;
  options.position = hint;
  options.radius_deg = radius_deg;
  options.downsample = downsample;
  options.cpulimit_s = cpulimit_s;
  return options;
}

namespace {

// One solve from the file through the library's file flow, as `skyreg solve FILE --wcs OUT`
// does it (solve/solve_file.h SolveFile: header hints, read, solve, TAN-SIP fit, WCS file).
SolveFileResult SolveFrame(const fs::path& fits, const fs::path& wcs_out, const Catalog& catalog, int threads) {
  SolveFileOptions options;
  options.solve.detection.num_threads = threads;
  options.wcs_path = wcs_out;
  return SolveFile(fits, {}, catalog, options);
}

}  // namespace

SimulatedScenario SimulateScenario(const PeerBenchOptions& options, const std::string& bench) {
  SKYREG_REQUIRE(!options.run_peer || HaveSolveField(), bench << ": " << SolveFieldInstallHint());
  SKYREG_REQUIRE(!options.work_dir.empty(), bench << ": no work directory");
  fs::create_directories(options.work_dir);
  SimulatedScenario scenario{LoadDefaultCatalog(), {}};
  const Rig rig = ParseRig(simulate::ScenarioRig(options.scenario), "scenario " + options.scenario);
  simulate::SimulateOptions sim_options;
  sim_options.seed = static_cast<uint64_t>(options.seed);
  scenario.simulation = simulate::SimulateRig(rig, scenario.catalog, sim_options);
  simulate::WriteSimulation(scenario.simulation, options.work_dir);
  return scenario;
}

SolveBenchResult RunSolveBench(const SolveBenchOptions& options,
                               const std::function<void(const SolveBenchFrame&)>& on_frame) {
  const SimulatedScenario scenario = SimulateScenario(options, "bench solve");
  const fs::path& dir = options.work_dir;
  const Catalog& catalog = scenario.catalog;
  const simulate::SimulationResult& sim = scenario.simulation;
  SKYREG_REQUIRE(options.camera >= 0 && options.camera < static_cast<int>(sim.images.size()),
                 "bench solve: --camera " << options.camera << " out of range (the scenario has "
                                          << sim.images.size() << " images)");
  const simulate::SimulatedImage& simulated = sim.images[options.camera];
  const fs::path fits = dir / (simulated.stem + ".fits");
  const Intrinsics& true_k = simulated.true_intrinsics;
  SolveBenchResult result;
  result.frame = {simulated.stem, true_k.width, true_k.height};
  if (on_frame) on_frame(result.frame);

  // skyreg in this process: the first run warms the page cache and the catalogue cache.
  const fs::path our_wcs = dir / (simulated.stem + ".skyreg.wcs");
  std::vector<SolveFileResult> runs;
  for (int rep = 0; rep <= options.reps; ++rep) {
    SolveFileResult f = SolveFrame(fits, our_wcs, catalog, options.threads);
    if (rep > 0) runs.push_back(std::move(f));
  }
  const SolveResult& ours = runs.back().result;
  SKYREG_REQUIRE(ours.solved, "bench solve: skyreg did not solve the frame: " << ours.summary.reason);
  auto median_of = [&](auto field) {
    std::vector<double> v;
    for (const SolveFileResult& f : runs) v.push_back(field(f));
    return Median(v);
  };
  using F = SolveFileResult;
  result.runs = static_cast<int>(runs.size());
  result.threads = ours.detection.summary.threads;
  result.total_ms = median_of([](const F& f) { return f.timings.total_ms; });
  result.read_ms = median_of([](const F& f) { return f.timings.read_ms; });
  result.wcs_ms = median_of([](const F& f) { return f.timings.wcs_ms + f.timings.write_ms; });
  result.detect_ms = median_of([](const F& f) { return f.result.timings.detect_ms; });
  result.predict_ms = median_of([](const F& f) { return f.result.timings.predict_ms; });
  result.identify_ms = median_of([](const F& f) { return f.result.timings.identify_ms; });
  result.calibrate_ms = median_of([](const F& f) { return f.result.timings.calibrate_ms; });
  result.pipeline_ms = median_of([](const F& f) { return f.result.timings.total_ms; });
  result.brief_report = ours.summary.BriefReport();
  const double pixel_um = ours.hints.pixel_um.value_or(0);
  result.focal_mm = ours.intrinsics.fx * 1e-3 * pixel_um;
  result.true_focal_mm = true_k.fx * 1e-3 * pixel_um;

  // skyreg and solve-field as separate processes, timed ALTERNATELY (even runs skyreg first),
  // after one untimed warm-up of each (skyreg's catalogue cache and index, solve-field's index
  // files in the page cache): warm against warm; the ratio is the median of the per-run pairs.
  const std::string self = SelfExecutable().string();
  int status = 0;
  const ObservedFrame frame = FrameOfHints(ours.hints);
  const fs::path peer_wcs = dir / (simulated.stem + ".astrometry.wcs");
  result.peer_ran = options.run_peer;
  auto run_ours = [&] {
    const double ms = RunTimedMs(self + " solve " + fits.string() + " --wcs " +
                                     (dir / "process.wcs").string() + " --quiet",
                                 status);
    SKYREG_REQUIRE(status == 0, "bench solve: `skyreg solve` as a process failed");
    return ms;
  };
  const SolveFieldOptions peer_options = HintedSolveFieldOptions(
      kRadToArcsec / std::abs(ours.nominal_intrinsics.fx), ReportedRaDecOf(simulated.truth, frame),
      options.peer_radius_deg, options.peer_downsample, options.peer_cpulimit_s);
  auto run_peer_once = [&] { return RunSolveField(fits, peer_wcs, dir, peer_options); };
  run_ours();  // warm-up, untimed
  PeerRun& peer = result.peer;
  if (options.run_peer) peer = run_peer_once();  // warm-up, untimed
  std::vector<double> process_ms;
  result.pairs = std::max(1, (options.reps + 1) / 2);
  for (int rep = 0; rep < result.pairs; ++rep) {
    double ours_ms = 0;
    if (rep % 2 == 0) ours_ms = run_ours();
    if (options.run_peer) {
      peer = run_peer_once();
      if (peer.solved) result.peer_ms.push_back(peer.ms);
    }
    if (rep % 2 == 1) ours_ms = run_ours();
    process_ms.push_back(ours_ms);
    if (options.run_peer && peer.solved) result.pair_ratios.push_back(peer.ms / ours_ms);
  }
  result.process_ms = Median(process_ms);

  // Accuracy of both WCS files against the truth, read back by astropy: a 17 x 13 grid of
  // pixels through the TRUE camera to astrometric ICRS, then through each WCS to pixels.
  const TruthGrid grid = TruthGridOf(true_k, simulated.true_cam_from_enu, frame);
  std::map<std::string, fs::path> wcs_files{{"skyreg", our_wcs}};
  if (peer.solved) wcs_files["astrometry.net"] = peer_wcs;
  const auto mapped = WorldToPixels(options.python, dir, wcs_files, grid.ra_deg, grid.dec_deg);
  const GridError e = GridErrorOf(mapped.at("skyreg"), grid.uv);
  result.rms_px = e.rms_px;
  result.max_px = e.max_px;
  if (peer.solved) {
    const GridError p = GridErrorOf(mapped.at("astrometry.net"), grid.uv);
    result.peer_rms_px = p.rms_px;
    result.peer_max_px = p.max_px;
  }
  return result;
}

}  // namespace skyreg::bench
