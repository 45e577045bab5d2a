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
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "eval/bench/peer.h"
#include "eval/bench/score.h"
#include "eval/bench/wcs_check.h"
#include "eval/cli/eval_command.h"
#include "skyreg/calibrate/wcs.h"
#include "skyreg/image/image_io.h"
#include "skyreg/register/register.h"
#include "skyreg/register/register_io.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/solve/solve.h"
#include "skyreg/solve/solve_file.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg::cli {
namespace {

namespace fs = std::filesystem;

// Options both benchmarks take.
struct BenchPeerArgs {
  std::string scenario = "paper-orion";
  int reps = 5;
  int seed = 1;
  bool peer = true;
  int peer_downsample = 2;
  double peer_radius_deg = 2.0;
  int peer_cpulimit_s = 300;
  std::string python = "/usr/bin/python3";
  std::string keep_dir;
};

struct BenchSolveArgs : BenchPeerArgs {
  int camera = 0;  // index of the simulated image
  int threads = 0;
};

using BenchRegisterArgs = BenchPeerArgs;

void AddPeerOptions(CLI::App* sub, BenchPeerArgs& args, const std::string& reps_help) {
  sub->add_option("--scenario", args.scenario, "Simulation scenario")->capture_default_str();
  sub->add_option("--reps", args.reps, reps_help)->capture_default_str();
  sub->add_option("--seed", args.seed)->capture_default_str();
  sub->add_option("--peer-downsample", args.peer_downsample, "solve-field --downsample")
      ->capture_default_str();
  sub->add_option("--peer-radius", args.peer_radius_deg, "solve-field --radius, degrees")
      ->capture_default_str();
  sub->add_option("--peer-cpulimit", args.peer_cpulimit_s, "solve-field --cpulimit, seconds")
      ->capture_default_str();
  sub->add_flag("!--no-peer", args.peer, "Do not run solve-field");
  sub->add_option("--python", args.python, "Python with astropy")->capture_default_str();
  sub->add_option("--keep", args.keep_dir, "Keep the frames and outputs in this directory");
}

using bench::Median;
using bench::PeerRun;

ObservedFrame FrameOf(const SolveHints& hints) {
  return ObservedFrame(*hints.site, *hints.time, hints.weather, hints.earth_orientation);
}

// One solve from the file through the library's file flow, as `skyreg solve FILE --wcs OUT`
// does it (solve/solve_file.h SolveFile: header hints, read, solve, TAN-SIP fit, WCS file).
SolveFileResult SolveFrame(const fs::path& fits, const fs::path& wcs_out, const Catalog& catalog, int threads) {
  SolveFileOptions options;
  options.solve.detection.num_threads = threads;
  options.wcs_path = wcs_out;
  return SolveFile(fits, {}, catalog, options);
}

// solve-field on one frame with the hints its users give it (scale within 10 %, RA/Dec and a
// radius, downsampling).
PeerRun RunSolveField(const fs::path& fits, const fs::path& wcs_out, const fs::path& dir,
                      double scale_arcsec, const RaDec& hint, double radius_deg, int downsample,
                      int cpulimit_s) {
  bench::SolveFieldOptions options;
  options.scale_low_arcsec = scale_arcsec * 0.9;
  options.scale_high_arcsec = scale_arcsec * 1.1;
  options.position = hint;
  options.radius_deg = radius_deg;
  options.downsample = downsample;
  options.cpulimit_s = cpulimit_s;
  return bench::RunSolveField(fits, wcs_out, dir, options);
}

void RunBenchSolve(const BenchSolveArgs& args, int& exit_code) {
  const fs::path dir = args.keep_dir.empty()
                           ? fs::temp_directory_path() / ("skyreg_bench_solve_" + std::to_string(getpid()))
                           : fs::path(args.keep_dir);
  fs::create_directories(dir);
  const Catalog catalog = LoadDefaultCatalog();
  const Rig rig = ParseRig(simulate::ScenarioRig(args.scenario), "scenario " + args.scenario);
  simulate::SimulateOptions sim_options;
  sim_options.seed = static_cast<uint64_t>(args.seed);
  const simulate::SimulationResult sim = simulate::SimulateRig(rig, catalog, sim_options);
  SKYREG_REQUIRE(args.camera >= 0 && args.camera < static_cast<int>(sim.images.size()),
                 "bench solve: --camera " << args.camera << " out of range (the scenario has "
                                          << sim.images.size() << " images)");
  simulate::WriteSimulation(sim, dir);
  const simulate::SimulatedImage& simulated = sim.images[args.camera];
  const fs::path fits = dir / (simulated.stem + ".fits");
  const Intrinsics& true_k = simulated.true_intrinsics;
  std::cout << "skyreg bench solve: scenario " << args.scenario << ", " << simulated.stem << ".fits ("
            << true_k.width << " x " << true_k.height << "), seed " << args.seed
            << "; frames in " << dir.string() << std::endl;

  // skyreg in this process: the first run warms the page cache and the catalogue cache.
  const fs::path our_wcs = dir / (simulated.stem + ".skyreg.wcs");
  std::vector<SolveFileResult> runs;
  for (int rep = 0; rep <= args.reps; ++rep) {
    SolveFileResult f = SolveFrame(fits, our_wcs, catalog, args.threads);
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
  const double t_total = median_of([](const F& f) { return f.timings.total_ms; });
  const double t_read = median_of([](const F& f) { return f.timings.read_ms; });
  const double t_wcs = median_of([](const F& f) { return f.timings.wcs_ms + f.timings.write_ms; });
  const double t_detect = median_of([](const F& f) { return f.result.timings.detect_ms; });
  const double t_predict = median_of([](const F& f) { return f.result.timings.predict_ms; });
  const double t_identify = median_of([](const F& f) { return f.result.timings.identify_ms; });
  const double t_calibrate = median_of([](const F& f) { return f.result.timings.calibrate_ms; });
  const double t_pipeline = median_of([](const F& f) { return f.result.timings.total_ms; });

  // skyreg and solve-field as separate processes, timed ALTERNATELY (even runs skyreg first),
  // after one untimed warm-up of each (skyreg's catalogue cache and index, solve-field's index
  // files in the page cache): warm against warm; the ratio is the median of the per-run pairs.
  const std::string self = bench::SelfExecutable().string();
  int status = 0;
  const ObservedFrame frame = FrameOf(ours.hints);
  const fs::path peer_wcs = dir / (simulated.stem + ".astrometry.wcs");
  const bool run_peer = args.peer && bench::HaveSolveField();
  if (args.peer && !run_peer) {
    std::cout << "peer: solve-field not installed (tools/install_deps.sh --peers); skipped\n";
  }
  auto run_ours = [&] {
    const double ms = bench::RunTimedMs(self + " solve " + fits.string() + " --wcs " +
                                            (dir / "process.wcs").string() + " --quiet",
                                        status);
    SKYREG_REQUIRE(status == 0, "bench solve: `skyreg solve` as a process failed");
    return ms;
  };
  auto run_peer_once = [&] {
    return RunSolveField(fits, peer_wcs, dir, kRadToArcsec / std::abs(ours.nominal_intrinsics.fx),
                         bench::ReportedRaDecOf(simulated.truth, frame), args.peer_radius_deg, args.peer_downsample,
                         args.peer_cpulimit_s);
  };
  run_ours();  // warm-up, untimed
  PeerRun peer;
  if (run_peer) peer = run_peer_once();  // warm-up, untimed
  std::vector<double> process_ms, peer_ms, pair_ratios;
  const int pairs = std::max(1, (args.reps + 1) / 2);
  for (int rep = 0; rep < pairs; ++rep) {
    double ours_ms = 0;
    if (rep % 2 == 0) ours_ms = run_ours();
    if (run_peer) {
      peer = run_peer_once();
      if (peer.solved) peer_ms.push_back(peer.ms);
    }
    if (rep % 2 == 1) ours_ms = run_ours();
    process_ms.push_back(ours_ms);
    if (run_peer && peer.solved) pair_ratios.push_back(peer.ms / ours_ms);
  }
  const double t_process = Median(process_ms);

  // Accuracy of both WCS files against the truth, read back by astropy: a 17 x 13 grid of
  // pixels through the TRUE camera to astrometric ICRS, then through each WCS to pixels.
  const bench::TruthGrid grid =
      bench::TruthGridOf(true_k, simulated.true_cam_from_enu, frame);
  std::map<std::string, fs::path> wcs_files{{"skyreg", our_wcs}};
  if (peer.solved) wcs_files["astrometry.net"] = peer_wcs;
  const auto mapped = bench::WorldToPixels(args.python, dir, wcs_files, grid.ra_deg, grid.dec_deg);
  auto wcs_error = [&](const std::string& name, double& rms, double& max) {
    const bench::GridError e = bench::GridErrorOf(mapped.at(name), grid.uv);
    rms = e.rms_px;
    max = e.max_px;
  };

  std::cout << std::fixed << std::setprecision(1);
  std::cout << "\nskyreg (" << ours.detection.summary.threads << " threads), median of " << runs.size()
            << " in-process runs, FITS file to WCS file:\n"
            << "  read " << t_read << "  detect " << t_detect << "  predict " << t_predict
            << "  identify " << t_identify << "  calibrate " << t_calibrate << "  (pipeline "
            << t_pipeline << ")  wcs " << t_wcs << "  total " << t_total << " ms\n"
            << "  as a separate process (`skyreg solve FILE --wcs OUT --quiet`, median of " << pairs << ", warm): "
            << t_process << " ms wall\n"
            << "  " << ours.summary.BriefReport() << "\n";
  double our_rms = 0, our_max = 0;
  wcs_error("skyreg", our_rms, our_max);
  std::cout << std::setprecision(4) << "  WCS vs truth over the frame (astropy.wcs): RMS "
            << our_rms << " px, max " << our_max << " px; focal "
            << ours.intrinsics.fx * 1e-3 * ours.hints.pixel_um.value_or(0) << " mm (truth "
            << true_k.fx * 1e-3 * ours.hints.pixel_um.value_or(0) << ")\n";
  std::cout << std::setprecision(1) << "  target (issue 6): pipeline < 300 ms on 2 cores: "
            << (t_pipeline < 300 ? "met" : "NOT met") << "\n";
  if (run_peer && !peer.command.empty()) {
    std::cout << "\nastrometry.net solve-field (" << pairs << " timed runs after a warm-up, wall, image2xy + index search):\n  "
              << peer.command << "\n  " << (peer.solved ? "solved" : "NOT solved");
    if (!peer_ms.empty()) std::cout << ", median " << Median(peer_ms) << " ms";
    std::cout << "\n";
    if (peer.solved) {
      double peer_rms = 0, peer_max = 0;
      wcs_error("astrometry.net", peer_rms, peer_max);
      std::cout << std::setprecision(4) << "  WCS vs truth over the frame (astropy.wcs): RMS "
                << peer_rms << " px, max " << peer_max << " px\n";
    }
    if (!pair_ratios.empty()) {
      std::cout << std::setprecision(1) << "\nspeed ratio solve-field / skyreg: "
                << Median(pair_ratios) << "x (median of " << pair_ratios.size()
                << " alternating pairs of processes, file to WCS, warm against warm), "
                << Median(peer_ms) / t_total << "x against skyreg in-process\n";
    }
  }
  if (args.keep_dir.empty()) fs::remove_all(dir);
  exit_code = kExitOk;
}


void RunBenchRegister(const BenchRegisterArgs& args, int& exit_code) {
  const fs::path dir = args.keep_dir.empty()
                           ? fs::temp_directory_path() / ("skyreg_bench_register_" + std::to_string(getpid()))
                           : fs::path(args.keep_dir);
  fs::create_directories(dir);
  const Catalog catalog = LoadDefaultCatalog();
  const Rig input = ParseRig(simulate::ScenarioRig(args.scenario), "scenario " + args.scenario);
  simulate::SimulateOptions sim_options;
  sim_options.seed = static_cast<uint64_t>(args.seed);
  const simulate::SimulationResult sim = simulate::SimulateRig(input, catalog, sim_options);
  simulate::WriteSimulation(sim, dir);
  const fs::path rig_path = dir / "rig.json";
  std::cout << "skyreg bench register: scenario " << args.scenario << ", " << sim.images.size()
            << " images, seed " << args.seed << "; frames in " << dir.string() << std::endl;

  // skyreg from the files (the first run warms the page cache), and from images in memory.
  std::vector<double> total_ms, read_ms, solve_ms, joint_ms, pairs_ms, memory_ms;
  RegistrationResult result;
  Rig rig;
  for (int rep = 0; rep <= args.reps; ++rep) {
    Stopwatch clock;
    rig = ReadRigFile(rig_path);
    result = RegisterRig(rig, catalog);
    if (rep == 0) continue;
    total_ms.push_back(clock.ElapsedMs());
    read_ms.push_back(result.timings.read_ms);
    solve_ms.push_back(result.timings.solve_ms);
    joint_ms.push_back(result.timings.joint_ms);
    pairs_ms.push_back(result.timings.pairs_ms);
  }
  SKYREG_REQUIRE(result.summary.success, "bench register: skyreg failed: " << result.summary.message);
  std::vector<Image> images;
  for (const simulate::SimulatedImage& image : sim.images) images.push_back(image.render.image);
  for (int rep = 0; rep < args.reps; ++rep) {
    Stopwatch clock;
    const RegistrationResult r = RegisterImages(sim.user_rig, images, catalog);
    memory_ms.push_back(clock.ElapsedMs());
  }
  images.clear();
  const fs::path out = dir / "registration";
  WriteRegistration(result, rig, out);
  std::map<std::string, fs::path> our_wcs, peer_wcs;
  for (const RegisteredView& view : result.views) {
    our_wcs[ViewStem(rig, view)] = out / (ViewStem(rig, view) + ".wcs");
  }

  // The peer: solve-field on every frame, one after the other, as a script would.
  double peer_total_ms = 0;
  bool peer_all = args.peer && bench::HaveSolveField();
  if (args.peer && !peer_all) {
    std::cout << "peer: solve-field not installed (tools/install_deps.sh --peers); skipped\n";
  }
  // solve-field on every frame, one after the other as a script would, and skyreg's whole
  // registration from the files, timed ALTERNATELY in rounds (even rounds skyreg first) after
  // one untimed solve-field run on the first frame (its index files into the page cache); the
  // ratio is the median over the rounds of (solve-field's round total / skyreg's run).
  std::vector<PeerRun> peer_runs;  // the last round's
  std::vector<double> round_ratios, peer_round_ms;
  auto solve_field_on = [&](size_t k) {
    const simulate::SimulatedImage& image = sim.images[k];
    const RigCamera& camera = rig.cameras[result.views[k].camera_index];
    const SolveHints hints = HintsFromRig(rig, camera, rig.exposures[result.views[k].exposure_index]);
    const RaDec hint = bench::ReportedRaDecOf(image.truth, FrameOf(hints));
    const double scale_arcsec = kRadToArcsec / std::abs(camera.NominalIntrinsics().fx);
    const fs::path wcs = dir / (image.stem + ".astrometry.wcs");
    PeerRun run = RunSolveField(dir / (image.stem + ".fits"), wcs, dir, scale_arcsec, hint,
                                args.peer_radius_deg, args.peer_downsample, args.peer_cpulimit_s);
    if (run.solved) peer_wcs[image.stem] = wcs;
    return run;
  };
  auto ours_from_files = [&] {
    Stopwatch clock;
    const RegistrationResult r = RegisterRig(ReadRigFile(rig_path), catalog);
    SKYREG_REQUIRE(r.summary.success, "bench register: skyreg failed: " << r.summary.message);
    return clock.ElapsedMs();
  };
  if (peer_all && !sim.images.empty()) {
    solve_field_on(0);  // warm-up, untimed
    const int rounds = std::max(1, (args.reps + 1) / 2);
    for (int round = 0; round < rounds && peer_all; ++round) {
      double ours_ms = round % 2 == 0 ? ours_from_files() : 0;
      peer_runs.clear();
      double total = 0;
      for (size_t k = 0; k < sim.images.size(); ++k) {
        peer_runs.push_back(solve_field_on(k));
        total += peer_runs.back().ms;
        if (!peer_runs.back().solved) peer_all = false;
      }
      if (round % 2 == 1) ours_ms = ours_from_files();
      peer_round_ms.push_back(total);
      round_ratios.push_back(total / ours_ms);
    }
    peer_total_ms = Median(peer_round_ms);
  }

  // Inter-camera error on the TRUE pixels of stars rendered in both images, through each
  // tool's WCS files: j -> sky -> i against the true pixel in i.
  std::map<std::string, const simulate::SimulatedImage*> by_stem;
  for (const simulate::SimulatedImage& image : sim.images) by_stem[image.stem] = &image;
  auto true_pixels = [](const simulate::SimulatedImage& image) {
    std::map<std::string, Eigen::Vector2d> uv;
    for (const nlohmann::json& s : image.truth.at("stars")) {
      if (!s.at("in_image").get<bool>() || s.at("companion").get<bool>()) continue;
      uv[s.at("id").get<std::string>()] = {s.at("u_px").get<double>(), s.at("v_px").get<double>()};
    }
    return uv;
  };
  struct PairTask {
    std::string i, j;
    std::vector<Eigen::Vector2d> from, to;
  };
  std::vector<PairTask> pairs;
  for (const CameraPair& pair : result.pairs) {
    PairTask t;
    t.i = ViewStem(rig, result.views[pair.view_i]);
    t.j = ViewStem(rig, result.views[pair.view_j]);
    const auto in_i = true_pixels(*by_stem.at(t.i)), in_j = true_pixels(*by_stem.at(t.j));
    for (const auto& [id, uv] : in_j) {
      auto it = in_i.find(id);
      if (it == in_i.end()) continue;
      t.from.push_back(uv);
      t.to.push_back(it->second);
    }
    pairs.push_back(std::move(t));
  }
  auto pair_errors = [&](const std::map<std::string, fs::path>& wcs, const std::string& tag) {
    std::vector<bench::PairTask> tasks;
    for (const PairTask& t : pairs) tasks.push_back({wcs.at(t.i), wcs.at(t.j), t.from});
    const std::vector<std::vector<Eigen::Vector2d>> mapped =
        bench::MapThroughPairs(args.python, dir, tag, tasks);
    std::vector<std::pair<double, double>> rms_max;
    for (size_t p = 0; p < pairs.size(); ++p) {
      double sum = 0, max = 0;
      for (size_t k = 0; k < pairs[p].to.size(); ++k) {
        const double du = mapped[p][k].x() - pairs[p].to[k].x();
        const double dv = mapped[p][k].y() - pairs[p].to[k].y();
        sum += 0.5 * (du * du + dv * dv);
        max = std::max(max, std::hypot(du, dv));
      }
      rms_max.emplace_back(std::sqrt(sum / std::max<size_t>(1, pairs[p].to.size())), max);
    }
    return rms_max;
  };
  const auto ours = pair_errors(our_wcs, "skyreg");
  std::vector<std::pair<double, double>> theirs;
  if (peer_all) theirs = pair_errors(peer_wcs, "astrometry");

  std::cout << std::fixed << std::setprecision(1);
  std::cout << "\nskyreg register (median of " << total_ms.size()
            << " in-process runs, rig file and FITS files to the registration):\n"
            << "  read " << Median(read_ms) << "  solves " << Median(solve_ms) << "  joint "
            << Median(joint_ms) << "  pairs " << Median(pairs_ms) << "  total " << Median(total_ms)
            << " ms; from images in memory " << Median(memory_ms) << " ms\n"
            << "  " << result.summary.BriefReport() << "\n"
            << "  target (issue 7): < 1 s wall on 2 cores: "
            << (Median(total_ms) < 1000 ? "met" : "NOT met") << " (from files)\n";
  if (peer_all || !peer_runs.empty()) {
    std::cout << "\nastrometry.net solve-field on each frame (wall, one after the other; last of "
              << peer_round_ms.size() << " rounds):\n";
    for (const PeerRun& r : peer_runs) {
      std::cout << "  " << (r.solved ? "solved" : "NOT solved") << " in " << r.ms << " ms\n";
    }
    std::cout << "  total " << peer_total_ms << " ms (median over the rounds)\n";
  }
  std::cout << "\ninter-camera error on the true pixels of common stars, through the WCS files "
               "(astropy.wcs), per-axis RMS / max |r| in px:\n";
  for (size_t p = 0; p < pairs.size(); ++p) {
    std::cout << std::setprecision(4) << "  " << pairs[p].i << " <- " << pairs[p].j << " ("
              << pairs[p].to.size() << " stars): skyreg " << ours[p].first << " / " << ours[p].second;
    if (!theirs.empty()) {
      std::cout << "   astrometry.net " << theirs[p].first << " / " << theirs[p].second;
    }
    std::cout << "\n";
  }
  if (peer_all) {
    std::cout << std::setprecision(1) << "\nspeed ratio astrometry.net (" << sim.images.size()
              << " x solve-field) / skyreg register from files: " << Median(round_ratios)
              << "x (median of " << round_ratios.size() << " alternating rounds)\n";
  }
  if (args.keep_dir.empty()) fs::remove_all(dir);
  exit_code = kExitOk;
}

}  // namespace

void AddBenchSolveCommand(CLI::App& app, int& exit_code) {
  CLI::App* bench = BenchCommand(app);
  auto args = std::make_shared<BenchSolveArgs>();
  CLI::App* sub = bench->add_subcommand(
      "solve", "Full solve (FITS to WCS) of a simulated frame vs astrometry.net solve-field");
  AddPeerOptions(sub, *args, "Timed in-process solves (median reported); (N+1)/2 alternating process pairs with solve-field give the ratio");
  sub->add_option("--camera", args->camera, "Index of the scenario's image")->capture_default_str();
  sub->add_option("--threads", args->threads, "Detection threads (0 = all cores)")
      ->capture_default_str();
  sub->callback([args, &exit_code]() { RunBenchSolve(*args, exit_code); });

  auto rargs = std::make_shared<BenchRegisterArgs>();
  rargs->reps = 3;
  CLI::App* reg = bench->add_subcommand(
      "register", "Rig registration from FITS files vs astrometry.net solve-field on every camera");
  AddPeerOptions(reg, *rargs, "Timed in-process registrations (median reported); (N+1)/2 alternating rounds with solve-field give the ratio");
  reg->callback([rargs, &exit_code]() { RunBenchRegister(*rargs, exit_code); });
}

}  // namespace skyreg::cli
