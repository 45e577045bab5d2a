#include "eval/bench/wide_bench.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "eval/bench/peer.h"
#include "eval/bench/score.h"
#include "eval/bench/solve_bench.h"
#include "eval/bench/wcs_check.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/image/image_io.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/solve.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::bench {

namespace fs = std::filesystem;

void WideBenchOptions::Check() const {
  SKYREG_REQUIRE(pairs >= 1, "bench wide: --pairs must be >= 1, got " << pairs);
  SKYREG_REQUIRE(grid >= 4 && grid <= 400, "bench wide: --grid must be in [4, 400], got " << grid);
}

WideBenchResult RunWideBench(const WideBenchOptions& options,
                             const std::function<void(const WideBenchRow&)>& on_row) {
  options.Check();
  SKYREG_REQUIRE(!options.run_peer || HaveSolveField(), "bench wide: " << SolveFieldInstallHint());
  const fs::path& dir = options.work_dir;
  SKYREG_REQUIRE(!dir.empty(), "bench wide: no work directory");
  fs::create_directories(dir);
  const bool run_peer = options.run_peer;
  const Catalog catalog = LoadDefaultCatalog();
  const std::string self = SelfExecutable().string();
  WideBenchResult result;
  for (const std::string& scenario : options.scenarios) {
    const Rig rig = ParseRig(simulate::ScenarioRig(scenario), "scenario " + scenario);
    simulate::SimulateOptions sim_options;
    sim_options.seed = static_cast<uint64_t>(options.seed);
    const simulate::SimulationResult sim = simulate::SimulateRig(rig, catalog, sim_options);
    SKYREG_REQUIRE(sim.images.size() == 1, "bench wide: scenario " << scenario << " has "
                                                                   << sim.images.size() << " images (one expected)");
    const fs::path sdir = dir / scenario;
    fs::create_directories(sdir);
    simulate::WriteSimulation(sim, sdir);
    const simulate::SimulatedImage& image = sim.images[0];
    const fs::path fits = sdir / (image.stem + ".fits");
    const SolveHints hints = HintsFromFitsHeader(ReadFitsHeader(fits), fits.string());
    RequireCompleteHints(hints);
    const ObservedFrame frame = FrameOfHints(hints);
    TruthGridOptions grid_options;
    grid_options.nu = grid_options.nv = options.grid;
    grid_options.cell_centres = true;
    grid_options.min_elevation_deg = options.min_elevation_deg;
    const TruthGrid grid = TruthGridOf(image.true_intrinsics, image.true_cam_from_enu, frame, grid_options);
    result.last_grid_points = grid.uv.size();
    const Intrinsics& k = image.true_intrinsics;
    const double scale_arcsec = kRadToArcsec / std::abs(k.fx);  // the nominal scale at the centre
    const RaDec reported = ReportedRaDecOf(image.truth, frame);

    for (const bool blind : {false, true}) {
      if (blind && !options.blind) continue;
      WideBenchRow row;
      row.scenario = scenario;
      row.width = k.width;
      row.height = k.height;
      row.mode = blind ? "blind" : "hinted";
      WideRun& ours = row.ours;
      WideRun& peer = row.peer;
      ours.wcs = sdir / (row.mode + ".skyreg.wcs");
      const fs::path json = sdir / (row.mode + ".skyreg.json");
      ours.command = self + " solve " + ShellQuote(fits.string()) + (blind ? " --blind --ignore-header" : "") +
                     " --wcs " + ShellQuote(ours.wcs.string()) + " --json " + ShellQuote(json.string()) +
                     " --quiet";
      SolveFieldOptions peer_options;
      peer_options.scale_low_arcsec = scale_arcsec * (blind ? 0.75 : 0.9);
      peer_options.scale_high_arcsec = scale_arcsec * (blind ? 1.25 : 1.1);
      if (!blind) {
        peer_options.position = reported;
        // solve-field searches only the index cells within --radius of the hint: a radius of a
        // few degrees leaves a wide field unsolved (the meteor frame: not solved at 5 deg, solved
        // at 20), so the default is the field's half diagonal, which its user knows.
        peer_options.radius_deg = options.peer_radius_deg > 0
                                      ? options.peer_radius_deg
                                      : std::min(180.0, k.HalfDiagonalFovRad() * kRadToDeg);
      }
      peer_options.cpulimit_s = options.peer_cpulimit_s;
      peer_options.timeout_s = 2.0 * options.peer_cpulimit_s + 10;
      peer_options.tweak_order = options.peer_tweak_order;
      peer.wcs = sdir / (row.mode + ".astrometry.wcs");
      auto run_ours = [&](bool timed) {
        int status = 0;
        fs::remove(ours.wcs);
        const double ms = RunTimedMs(ours.command, status);
        ours.ran = true;
        // Exit 0 solved, 1 not solved (docs/startup.md); anything else is a failure here.
        SKYREG_REQUIRE(status == 0 || status == 1, "bench wide: `" << ours.command << "` exited " << status);
        ours.solved = status == 0 && fs::exists(ours.wcs);
        if (!timed) return;
        ours.wall_ms.push_back(ms);
        std::ifstream in(json);
        const nlohmann::json doc = nlohmann::json::parse(in, nullptr, false);
        if (doc.is_object() && doc.contains("timings_ms")) {
          ours.in_process_ms.push_back(doc["timings_ms"].value("total", 0.0));
        }
        if (!ours.solved && doc.is_object()) ours.note = doc.value("reason", "");
      };
      auto run_peer_once = [&](bool timed) {
        const PeerRun run = RunSolveField(fits, peer.wcs, sdir, peer_options);
        peer.ran = true;
        peer.solved = run.solved;
        peer.command = run.command;
        if (timed) peer.wall_ms.push_back(run.ms);
        if (run.timed_out) peer.note = "timed out";
      };
      run_ours(false);  // warm-up: catalogue cache, pattern index, page cache
      if (run_peer) run_peer_once(false);
      // A peer that did not solve in its warm-up is timed once more, not over every pair.
      const bool time_peer_pairs = run_peer && peer.solved;
      for (int pair = 0; pair < options.pairs; ++pair) {
        if (pair % 2 == 0) run_ours(true);
        if (time_peer_pairs || (run_peer && pair == 0)) run_peer_once(true);
        if (pair % 2 == 1) run_ours(true);
        if (time_peer_pairs && ours.solved && peer.solved) {
          row.ratios.push_back(peer.wall_ms.back() / ours.wall_ms.back());
        }
      }
      std::map<std::string, fs::path> wcs_files;
      if (ours.solved) wcs_files["skyreg"] = ours.wcs;
      if (peer.solved) wcs_files["astrometry.net"] = peer.wcs;
      if (!wcs_files.empty() && !grid.uv.empty()) {
        const auto mapped = WorldToPixels(options.python, sdir, wcs_files, grid.ra_deg, grid.dec_deg);
        for (auto& [name, run] : std::map<std::string, WideRun*>{{"skyreg", &ours}, {"astrometry.net", &peer}}) {
          if (!mapped.count(name)) continue;
          // Points a WCS cannot map at all (NaN: behind a TAN plane) are counted apart.
          std::vector<Eigen::Vector2d> got, want;
          for (size_t i = 0; i < grid.uv.size(); ++i) {
            if (mapped.at(name)[i].allFinite()) {
              got.push_back(mapped.at(name)[i]);
              want.push_back(grid.uv[i]);
            }
          }
          run->unmapped = static_cast<int>(grid.uv.size() - got.size());
          const GridError e = GridErrorOf(got, want);
          run->rms_px = e.rms_px;
          run->max_px = e.max_px;
        }
      }
      if (result.commands.empty()) {
        result.commands.push_back(ours.command);
        if (!peer.command.empty()) result.commands.push_back(peer.command);
      }
      if (on_row) on_row(row);
      result.rows.push_back(std::move(row));
    }
  }
  return result;
}

}  // namespace skyreg::bench
