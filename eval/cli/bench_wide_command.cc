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
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "eval/bench/peer.h"
#include "eval/bench/score.h"
#include "eval/bench/wcs_check.h"
#include "eval/cli/eval_command.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/image/image_io.h"
#include "skyreg/solve/solve.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::cli {
namespace {

namespace fs = std::filesystem;

struct BenchWideArgs {
  std::vector<std::string> scenarios = {"allsky", "fisheye-diagonal", "meteor"};
  int pairs = 3;
  int seed = 1;
  bool peer = true;
  bool blind = true;
  int peer_tweak_order = 4;
  double peer_radius_deg = 0;  // 0: half the field's diagonal (see below)
  int peer_cpulimit_s = 60;
  double min_elevation_deg = 5.0;
  int grid = 48;  // grid x grid pixels over the frame
  std::string python = "/usr/bin/python3";
  std::string keep_dir;
};

// One tool in one mode on one frame.
struct WideRun {
  bool ran = false, solved = false;
  std::vector<double> wall_ms;        // the timed runs (solved or not)
  std::vector<double> in_process_ms;  // skyreg: the JSON's timings_ms.total of each timed run
  double rms_px = -1, max_px = -1;    // WCS vs truth over the grid (solved only)
  int unmapped = 0;                   // grid points the WCS maps to no pixel (NaN)
  std::string command, note;
  fs::path wcs;
};

std::string Fixed(double x, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << x;
  return s.str();
}

double MedianOr(const std::vector<double>& v, double fallback) {
  return v.empty() ? fallback : bench::Median(v);
}

void RunBenchWide(const BenchWideArgs& args, int& exit_code) {
  SKYREG_REQUIRE(args.pairs >= 1, "bench wide: --pairs must be >= 1, got " << args.pairs);
  SKYREG_REQUIRE(args.grid >= 4 && args.grid <= 400, "bench wide: --grid must be in [4, 400], got " << args.grid);
  const fs::path dir = args.keep_dir.empty()
                           ? fs::temp_directory_path() / ("skyreg_bench_wide_" + std::to_string(getpid()))
                           : fs::path(args.keep_dir);
  fs::create_directories(dir);
  const bool run_peer = args.peer && bench::HaveSolveField();
  if (args.peer && !run_peer) std::cout << "peer: " << bench::SolveFieldInstallHint() << "; skipped\n";
  const Catalog catalog = LoadDefaultCatalog();
  const std::string self = bench::SelfExecutable().string();
  std::cout << "skyreg bench wide: " << args.scenarios.size() << " scenarios, " << args.pairs
            << " alternating pairs per mode after a warm-up of each tool; WCS vs the simulator's "
               "truth above "
            << args.min_elevation_deg << " deg elevation (astropy.wcs); load " << bench::LoadAverageText()
            << "; frames in " << dir.string() << "\n\n";
  std::cout << "| scenario | size | mode | skyreg | wall ms (in process) | WCS vs truth RMS / max px | "
               "solve-field | wall ms | WCS vs truth RMS / max px | ratio |\n"
               "|---|---|---|---|---|---|---|---|---|---|\n";
  std::vector<std::string> commands;
  size_t last_grid_points = 0;
  for (const std::string& scenario : args.scenarios) {
    const Rig rig = ParseRig(simulate::ScenarioRig(scenario), "scenario " + scenario);
    simulate::SimulateOptions sim_options;
    sim_options.seed = static_cast<uint64_t>(args.seed);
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
    const ObservedFrame frame(*hints.site, *hints.time, hints.weather, hints.earth_orientation);
    bench::TruthGridOptions grid_options;
    grid_options.nu = grid_options.nv = args.grid;
    grid_options.cell_centres = true;
    grid_options.min_elevation_deg = args.min_elevation_deg;
    const bench::TruthGrid grid =
        bench::TruthGridOf(image.true_intrinsics, image.true_cam_from_enu, frame, grid_options);
    last_grid_points = grid.uv.size();
    const Intrinsics& k = image.true_intrinsics;
    const double scale_arcsec = kRadToArcsec / std::abs(k.fx);  // the nominal scale at the centre
    const RaDec reported = bench::ReportedRaDecOf(image.truth, frame);

    for (const bool blind : {false, true}) {
      if (blind && !args.blind) continue;
      const std::string mode = blind ? "blind" : "hinted";
      WideRun ours, peer;
      ours.wcs = sdir / (mode + ".skyreg.wcs");
      const fs::path json = sdir / (mode + ".skyreg.json");
      ours.command = self + " solve " + bench::ShellQuote(fits.string()) +
                     (blind ? " --blind --ignore-header" : "") + " --wcs " +
                     bench::ShellQuote(ours.wcs.string()) + " --json " + bench::ShellQuote(json.string()) +
                     " --quiet";
      bench::SolveFieldOptions peer_options;
      peer_options.scale_low_arcsec = scale_arcsec * (blind ? 0.75 : 0.9);
      peer_options.scale_high_arcsec = scale_arcsec * (blind ? 1.25 : 1.1);
      if (!blind) {
        peer_options.position = reported;
        // solve-field searches only the index cells within --radius of the hint: a radius of a
        // few degrees leaves a wide field unsolved (the meteor frame: not solved at 5 deg, solved
        // at 20), so the default is the field's half diagonal, which its user knows.
        peer_options.radius_deg = args.peer_radius_deg > 0
                                      ? args.peer_radius_deg
                                      : std::min(180.0, k.HalfDiagonalFovRad() * kRadToDeg);
      }
      peer_options.cpulimit_s = args.peer_cpulimit_s;
      peer_options.timeout_s = 2.0 * args.peer_cpulimit_s + 10;
      peer_options.tweak_order = args.peer_tweak_order;
      peer.wcs = sdir / (mode + ".astrometry.wcs");
      auto run_ours = [&](bool timed) {
        int status = 0;
        fs::remove(ours.wcs);
        const double ms = bench::RunTimedMs(ours.command, status);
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
        const bench::PeerRun run = bench::RunSolveField(fits, peer.wcs, sdir, peer_options);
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
      std::vector<double> ratios;
      for (int pair = 0; pair < args.pairs; ++pair) {
        if (pair % 2 == 0) run_ours(true);
        if (time_peer_pairs || (run_peer && pair == 0)) run_peer_once(true);
        if (pair % 2 == 1) run_ours(true);
        if (time_peer_pairs && ours.solved && peer.solved) {
          ratios.push_back(peer.wall_ms.back() / ours.wall_ms.back());
        }
      }
      std::map<std::string, fs::path> wcs_files;
      if (ours.solved) wcs_files["skyreg"] = ours.wcs;
      if (peer.solved) wcs_files["astrometry.net"] = peer.wcs;
      if (!wcs_files.empty() && !grid.uv.empty()) {
        const auto mapped = bench::WorldToPixels(args.python, sdir, wcs_files, grid.ra_deg, grid.dec_deg);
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
          const bench::GridError e = bench::GridErrorOf(got, want);
          run->rms_px = e.rms_px;
          run->max_px = e.max_px;
        }
      }
      auto cell = [](const WideRun& r) {
        if (!r.ran) return std::string("- | - | -");
        std::string verdict = r.solved ? "solved" : "not";
        if (!r.note.empty() && !r.solved) verdict += " (" + r.note.substr(0, 60) + ")";
        std::string wall = Fixed(MedianOr(r.wall_ms, 0), 0);
        if (!r.in_process_ms.empty()) wall += " (" + Fixed(bench::Median(r.in_process_ms), 0) + ")";
        std::string err = r.solved && r.rms_px >= 0 ? Fixed(r.rms_px, 4) + " / " + Fixed(r.max_px, 3) : "-";
        if (r.unmapped > 0) err += " (" + std::to_string(r.unmapped) + " points unmapped)";
        return verdict + " | " + wall + " | " + err;
      };
      std::cout << "| " << scenario << " | " << k.width << "x" << k.height << " | " << mode << " | "
                << cell(ours) << " | " << cell(peer) << " | "
                << (ratios.empty() ? std::string("-") : Fixed(bench::Median(ratios), 1) + "x") << " |"
                << std::endl;
      if (commands.empty()) {
        commands.push_back(ours.command);
        if (!peer.command.empty()) commands.push_back(peer.command);
      }
    }
    std::cout.flush();
  }
  std::cout << "\nThe grid: " << args.grid << " x " << args.grid
            << " pixels, those whose true ray is in the usable frame and above " << args.min_elevation_deg
            << " deg (" << last_grid_points << " on the last frame). Wall: median of the timed process runs; in process: skyreg's JSON timings_ms.total.\n"
               "A peer that did not solve in its warm-up run is timed once. Commands (first frame):\n";
  for (const std::string& c : commands) std::cout << "  " << c << "\n";
  if (args.keep_dir.empty()) fs::remove_all(dir);
  exit_code = kExitOk;
}

}  // namespace

void AddBenchWideCommand(CLI::App& app, int& exit_code) {
  CLI::App* bench = BenchCommand(app);
  auto args = std::make_shared<BenchWideArgs>();
  CLI::App* sub = bench->add_subcommand(
      "wide", "Wide, fisheye and all-sky frames (simulated) solved hinted and blind by skyreg and solve-field: time ratio and WCS vs truth above 5 deg (issue 20)");
  sub->add_option("--scenarios", args->scenarios, "Simulation scenarios (one camera each)")
      ->delimiter(',')
      ->capture_default_str();
  sub->add_option("--pairs", args->pairs, "Alternating timed pairs per mode (after a warm-up of each)")
      ->capture_default_str();
  sub->add_option("--seed", args->seed)->capture_default_str();
  sub->add_flag("!--no-peer", args->peer, "Do not run solve-field");
  sub->add_flag("!--no-blind", args->blind, "Only the hinted mode");
  sub->add_option("--peer-tweak-order", args->peer_tweak_order, "solve-field --tweak-order (its SIP order)")
      ->capture_default_str();
  sub->add_option("--peer-radius", args->peer_radius_deg, "solve-field --radius (hinted), degrees (0 = half the field's diagonal)")
      ->capture_default_str();
  sub->add_option("--peer-cpulimit", args->peer_cpulimit_s, "solve-field --cpulimit, seconds")
      ->capture_default_str();
  sub->add_option("--min-elevation", args->min_elevation_deg, "Grid pixels below this true elevation are not scored, deg")
      ->capture_default_str();
  sub->add_option("--grid", args->grid, "Grid pixels per side over the frame")->capture_default_str();
  sub->add_option("--python", args->python, "Python with astropy")->capture_default_str();
  sub->add_option("--keep", args->keep_dir, "Keep the frames and outputs in this directory");
  sub->callback([args, &exit_code]() { RunBenchWide(*args, exit_code); });
}

}  // namespace skyreg::cli
