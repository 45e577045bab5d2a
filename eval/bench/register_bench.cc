#include "eval/bench/register_bench.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <utility>

#include "eval/bench/score.h"
#include "eval/bench/wcs_check.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/image/image.h"
#include "skyreg/register/register.h"
#include "skyreg/register/register_io.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/solve/hints.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg::bench {

namespace fs = std::filesystem;

RegisterBenchResult RunRegisterBench(const RegisterBenchOptions& options,
                                     const std::function<void(int images)>& on_simulated) {
  const SimulatedScenario scenario = SimulateScenario(options, "bench register");
  const fs::path& dir = options.work_dir;
  const Catalog& catalog = scenario.catalog;
  const simulate::SimulationResult& sim = scenario.simulation;
  const fs::path rig_path = dir / "rig.json";
  RegisterBenchResult report;
  report.images = static_cast<int>(sim.images.size());
  if (on_simulated) on_simulated(report.images);

  // skyreg from the files (the first run warms the page cache), and from images in memory.
  std::vector<double> total_ms, read_ms, solve_ms, joint_ms, pairs_ms, memory_ms;
  RegistrationResult result;
  Rig rig;
  for (int rep = 0; rep <= options.reps; ++rep) {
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
  for (int rep = 0; rep < options.reps; ++rep) {
    Stopwatch clock;
    const RegistrationResult r = RegisterImages(sim.user_rig, images, catalog);
    memory_ms.push_back(clock.ElapsedMs());
  }
  images.clear();
  report.runs = static_cast<int>(total_ms.size());
  report.read_ms = Median(read_ms);
  report.solve_ms = Median(solve_ms);
  report.joint_ms = Median(joint_ms);
  report.pairs_ms = Median(pairs_ms);
  report.total_ms = Median(total_ms);
  report.memory_ms = Median(memory_ms);
  report.brief_report = result.summary.BriefReport();
  const fs::path out = dir / "registration";
  WriteRegistration(result, rig, out);
  std::map<std::string, fs::path> our_wcs, peer_wcs;
  for (const RegisteredView& view : result.views) {
    our_wcs[ViewStem(rig, view)] = out / (ViewStem(rig, view) + ".wcs");
  }

  // solve-field on every frame, one after the other as a script would, and skyreg's whole
  // registration from the files, timed ALTERNATELY in rounds (even rounds skyreg first) after
  // one untimed solve-field run on the first frame (its index files into the page cache); the
  // ratio is the median over the rounds of (solve-field's round total / skyreg's run).
  bool peer_all = options.run_peer;
  std::vector<PeerRun>& peer_runs = report.peer_runs;  // the last round's
  std::vector<double> round_ratios, peer_round_ms;
  auto solve_field_on = [&](size_t k) {
    const simulate::SimulatedImage& image = sim.images[k];
    const RigCamera& camera = rig.cameras[result.views[k].camera_index];
    const SolveHints hints = HintsFromRig(rig, camera, rig.exposures[result.views[k].exposure_index]);
    const RaDec hint = ReportedRaDecOf(image.truth, FrameOfHints(hints));
    const double scale_arcsec = kRadToArcsec / std::abs(camera.NominalIntrinsics().fx);
    const fs::path wcs = dir / (image.stem + ".astrometry.wcs");
    PeerRun run = RunSolveField(dir / (image.stem + ".fits"), wcs, dir,
                                HintedSolveFieldOptions(scale_arcsec, hint, options.peer_radius_deg,
                                                        options.peer_downsample, options.peer_cpulimit_s));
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
    const int rounds = std::max(1, (options.reps + 1) / 2);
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
    report.peer_total_ms = Median(peer_round_ms);
  }
  report.peer_all = peer_all;
  report.peer_rounds = static_cast<int>(peer_round_ms.size());
  report.ratio_rounds = static_cast<int>(round_ratios.size());
  if (peer_all) report.ratio = Median(round_ratios);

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
  struct PairPixels {
    std::vector<Eigen::Vector2d> from, to;
  };
  std::vector<PairPixels> pixels;
  for (const CameraPair& pair : result.pairs) {
    RegisterBenchPair p;
    p.i = ViewStem(rig, result.views[pair.view_i]);
    p.j = ViewStem(rig, result.views[pair.view_j]);
    const auto in_i = true_pixels(*by_stem.at(p.i)), in_j = true_pixels(*by_stem.at(p.j));
    PairPixels t;
    for (const auto& [id, uv] : in_j) {
      auto it = in_i.find(id);
      if (it == in_i.end()) continue;
      t.from.push_back(uv);
      t.to.push_back(it->second);
    }
    p.stars = t.to.size();
    report.pairs.push_back(std::move(p));
    pixels.push_back(std::move(t));
  }
  auto pair_errors = [&](const std::map<std::string, fs::path>& wcs, const std::string& tag) {
    std::vector<PairTask> tasks;
    for (size_t p = 0; p < report.pairs.size(); ++p) {
      tasks.push_back({wcs.at(report.pairs[p].i), wcs.at(report.pairs[p].j), pixels[p].from});
    }
    const std::vector<std::vector<Eigen::Vector2d>> mapped = MapThroughPairs(options.python, dir, tag, tasks);
    std::vector<std::pair<double, double>> rms_max;
    for (size_t p = 0; p < pixels.size(); ++p) {
      double sum = 0, max = 0;
      for (size_t k = 0; k < pixels[p].to.size(); ++k) {
        const double du = mapped[p][k].x() - pixels[p].to[k].x();
        const double dv = mapped[p][k].y() - pixels[p].to[k].y();
        sum += 0.5 * (du * du + dv * dv);
        max = std::max(max, std::hypot(du, dv));
      }
      rms_max.emplace_back(std::sqrt(sum / std::max<size_t>(1, pixels[p].to.size())), max);
    }
    return rms_max;
  };
  const auto ours = pair_errors(our_wcs, "skyreg");
  for (size_t p = 0; p < report.pairs.size(); ++p) {
    report.pairs[p].rms_px = ours[p].first;
    report.pairs[p].max_px = ours[p].second;
  }
  if (peer_all) {
    const auto theirs = pair_errors(peer_wcs, "astrometry");
    for (size_t p = 0; p < report.pairs.size(); ++p) {
      report.pairs[p].peer_rms_px = theirs[p].first;
      report.pairs[p].peer_max_px = theirs[p].second;
    }
  }
  return report;
}

}  // namespace skyreg::bench
