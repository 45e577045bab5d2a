#include "eval/bench/blind_bench.h"

#include "eval/bench/blind_selftest.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "eval/bench/peer.h"
#include "eval/bench/wcs_check.h"
#include "eval/testing/blind_synthetic.h"
#include "skyreg/blind/blind.h"
#include "skyreg/blind/pattern_index.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/image/image_io.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/solve/catalog_depth.h"
#include "skyreg/solve/hints.h"
#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

namespace skyreg::bench {

namespace fs = std::filesystem;
using nlohmann::json;

void BlindBenchOptions::Check() const {
  SKYREG_REQUIRE(simulated >= 0 && simulated <= 1000, "bench blind: --simulated " << simulated << " outside [0, 1000]");
  SKYREG_REQUIRE(narrow >= 0 && narrow <= 1000, "bench blind: --narrow " << narrow << " outside [0, 1000]");
  SKYREG_REQUIRE(narrow_fov_min_deg > 0 && narrow_fov_max_deg >= narrow_fov_min_deg && narrow_fov_max_deg <= 10,
                 "bench blind: narrow field range [" << narrow_fov_min_deg << ", " << narrow_fov_max_deg
                                                     << "] deg must satisfy 0 < min <= max <= 10");
  SKYREG_REQUIRE(sim_fov_min_deg > 0 && sim_fov_max_deg >= sim_fov_min_deg && sim_fov_max_deg <= 90,
                 "bench blind: simulated field range [" << sim_fov_min_deg << ", " << sim_fov_max_deg
                                                        << "] deg must be within (0, 90]");
  SKYREG_REQUIRE(sim_width >= 64 && sim_height >= 64 && sim_width <= 20000 && sim_height <= 20000,
                 "bench blind: simulated frame size " << sim_width << " x " << sim_height << " outside [64, 20000]");
  SKYREG_REQUIRE(fov_range_factor == 0 || (fov_range_factor >= 1 && fov_range_factor <= 10),
                 "bench blind: --fov-range " << fov_range_factor << " must be 0 or in [1, 10]");
  SKYREG_REQUIRE(timeout_s > 0 && timeout_s <= 3600, "bench blind: --timeout-s " << timeout_s << " outside (0, 3600]");
  SKYREG_REQUIRE(peer_downsample >= 0 && peer_downsample <= 16, "bench blind: --peer-downsample " << peer_downsample << " outside [0, 16]");
  SKYREG_REQUIRE(star_list_fields >= 0 && star_list_fields <= 100000,
                 "bench blind: --star-list-fields " << star_list_fields << " outside [0, 100000]");
  verdict.Check();
  SKYREG_REQUIRE(!work_dir.empty() && fs::is_directory(work_dir), "bench blind: work directory " << work_dir << " does not exist");
  SKYREG_REQUIRE(real_dir.empty() || fs::exists(real_dir / "astrometry-net-tycho2-solutions.tsv"),
                 "bench blind: --real " << real_dir.string()
                                        << " has no astrometry-net-tycho2-solutions.tsv (the reference solutions)");
}

namespace {

// The truth of one image, kept until the scoring after every timed run.
struct Truth {
  // Simulated: the true camera; real: the reference WCS.
  bool simulated = false;
  Intrinsics true_k;
  Eigen::Quaterniond true_cam_from_enu = Eigen::Quaterniond::Identity();
  std::optional<ObservedFrame> frame;
  fs::path reference_wcs;
};

struct Job {
  BlindBenchRow row;
  Truth truth;
  fs::path our_wcs, our_json, peer_wcs;
};

std::vector<std::map<std::string, std::string>> ReadTsv(const fs::path& path) {
  std::istringstream in(ReadFileToString(path));
  std::string line;
  std::getline(in, line);
  auto split = [](const std::string& s) {
    std::vector<std::string> out;
    std::string cell;
    std::istringstream cells(s);
    while (std::getline(cells, cell, '\t')) out.push_back(cell);
    return out;
  };
  const std::vector<std::string> header = split(line);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const std::vector<std::string> cells = split(line);
    std::map<std::string, std::string> r;
    for (size_t i = 0; i < header.size() && i < cells.size(); ++i) r[header[i]] = cells[i];
    SKYREG_REQUIRE(r.count("image") && r.count("solved"), path.string() << ": a row without image/solved columns");
    rows.push_back(std::move(r));
  }
  return rows;
}

std::vector<Job> RealJobs(const BlindBenchOptions& o) {
  std::vector<Job> jobs;
  if (o.real_dir.empty()) return jobs;
  for (const auto& r : ReadTsv(o.real_dir / "astrometry-net-tycho2-solutions.tsv")) {
    Job job;
    const fs::path image = o.real_dir / r.at("image");
    job.row.name = image.stem().string();
    job.row.kind = "real";
    job.row.image = image;
    const Image pixels = ReadImage(image);
    job.row.width = pixels.width;
    job.row.height = pixels.height;
    const fs::path ref = o.real_dir / "astrometry-net-tycho2-wcs" / image.parent_path().filename() /
                         (job.row.name + ".wcs");
    if (r.at("solved") == "yes" && fs::exists(ref) && r.count("pixscale_arcsec")) {
      job.truth.reference_wcs = ref;
      job.row.field_deg = std::stod(r.at("pixscale_arcsec")) * std::max(pixels.width, pixels.height) / 3600.0;
    } else {
      job.row.scored = false;
    }
    jobs.push_back(std::move(job));
  }
  return jobs;
}

// A one-camera rig seen from a random site, looking at a random part of the sky above 35 deg.
json SimulatedRig(const std::string& name, int width, int height, double pixel_um, double fov_deg,
                  double k1, int parity, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const double focal_mm = 0.5 * width * pixel_um * 1e-3 / std::tan(0.5 * fov_deg * kDegToRad);
  const double lat = -60 + 120 * uni(rng), lon = -180 + 360 * uni(rng);
  const double az = 360 * uni(rng), el = 35 + 50 * uni(rng), roll = -180 + 360 * uni(rng);
  const int day = 1 + static_cast<int>(uni(rng) * 27), month = 1 + static_cast<int>(uni(rng) * 12);
  char time[64];
  std::snprintf(time, sizeof(time), "2024-%02d-%02dT%02d:%02d:00Z", month, day,
                static_cast<int>(uni(rng) * 24), static_cast<int>(uni(rng) * 60));
  json truth_camera{{"focal_mm", focal_mm}, {"distortion", {{"k1", k1}}}};
  if (parity < 0) truth_camera["parity"] = -1;
  return json{
      {"skyreg_rig_version", 1},
      {"description", "bench blind: " + name},
      {"site", {{"lon_deg", lon}, {"lat_deg", lat}, {"height_m", 200.0}}},
      {"weather", {{"pressure_hpa", 1000.0}, {"temperature_c", 5.0}, {"relative_humidity", 0.5}, {"wavelength_um", 0.55}}},
      {"time", time},
      {"mount", {{"az_deg", az}, {"el_deg", el}, {"roll_deg", roll}}},
      {"cameras", json::array({{{"name", name}, {"width", width}, {"height", height},
                                {"focal_mm", focal_mm}, {"pixel_um", pixel_um}}})},
      {"simulation",
       {{"mount_error", {{"sigma_deg", {0.0, 0.0, 0.0}}}},
        {"image",
         {{"psf", "gaussian"}, {"fwhm_px", 2.2}, {"zero_point_mag", 16.5}, {"exposure_s", 2.0},
          {"sky_e_per_px_s", 20.0}, {"read_noise_e", 4.0}, {"gain_e_per_adu", 1.0},
          {"bias_adu", 1000.0}, {"full_well_e", 50000.0}, {"hot_pixel_fraction", 2e-5},
          {"vignetting_corner_loss", 0.2}}},
        {"cameras", {{name, truth_camera}}}}}};
}

std::vector<Job> SimulatedJobs(const BlindBenchOptions& o, const Catalog& catalog) {
  std::vector<Job> jobs;
  std::mt19937_64 rng(o.seed);
  struct Spec {
    std::string name;
    int width, height;
    double pixel_um, fov_deg, k1;
    int parity;
    const Catalog* sky = nullptr;  // rendered from (nullptr: `catalog`)
  };
  std::vector<Spec> specs;
  for (int i = 0; i < o.simulated; ++i) {
    const double t = o.simulated == 1 ? 0.5 : double(i) / (o.simulated - 1);
    const double fov = o.sim_fov_min_deg * std::pow(o.sim_fov_max_deg / o.sim_fov_min_deg, t);
    // k1 spread over [-0.05, 0.05] by a golden-ratio sequence (not monotonic in the field).
    const double k1 = -0.05 + 0.1 * std::fmod(0.5 + 0.6180339887 * i, 1.0);
    char name[32];
    std::snprintf(name, sizeof(name), "sim%02d", i);
    specs.push_back({name, o.sim_width, o.sim_height, 5.0, fov, k1, i % 3 == 2 ? -1 : 1});
  }
  if (o.large_frame) specs.push_back({"sim24mpx", 6000, 4000, 3.9, 12.0, -0.02, 1});
  const std::vector<fs::path> deeper = o.narrow > 0 ? InstalledDeeperCatalogs() : std::vector<fs::path>{};
  if (o.narrow > 0 && deeper.empty()) {
    std::fprintf(stderr, "bench blind: no deeper catalogue installed (apt-get install astrometry-data-tycho2): "
                         "the %d narrow rows left out\n", o.narrow);
  }
  for (int i = 0; i < o.narrow && !deeper.empty(); ++i) {
    const double t = o.narrow == 1 ? 0.5 : double(i) / (o.narrow - 1);
    const double fov = o.narrow_fov_min_deg * std::pow(o.narrow_fov_max_deg / o.narrow_fov_min_deg, t);
    char name[32];
    std::snprintf(name, sizeof(name), "narrow%02d", i);
    // A long-focus camera: no distortion to speak of, unmirrored.
    specs.push_back({name, o.sim_width, o.sim_height, 5.0, fov, 0.0, 1, &LoadDeeperCatalog(deeper.front())});
  }
  for (const Spec& s : specs) {
    const json doc = SimulatedRig(s.name, s.width, s.height, s.pixel_um, s.fov_deg, s.k1, s.parity, rng);
    const Rig rig = ParseRig(doc, "bench blind " + s.name);
    simulate::SimulateOptions sim_options;
    sim_options.seed = o.seed * 1000 + jobs.size();
    const simulate::SimulationResult sim = simulate::SimulateRig(rig, s.sky ? *s.sky : catalog, sim_options);
    const fs::path dir = o.work_dir / "frames" / s.name;
    simulate::WriteSimulation(sim, dir);
    const simulate::SimulatedImage& image = sim.images.at(0);
    Job job;
    job.row.name = s.name;
    job.row.kind = "sim";
    job.row.image = dir / (image.stem + ".fits");
    job.row.width = s.width;
    job.row.height = s.height;
    job.row.k1 = s.k1;
    job.row.parity = s.parity;
    job.truth.simulated = true;
    job.truth.true_k = image.true_intrinsics;
    job.truth.true_cam_from_enu = image.true_cam_from_enu;
    const SolveHints hints = HintsFromFitsHeader(ReadFitsHeader(job.row.image), job.row.image.string());
    job.truth.frame.emplace(*hints.site, *hints.time, hints.weather, hints.earth_orientation);
    // The true field across the longer side, through the true (distorted) camera.
    const Intrinsics& k = image.true_intrinsics;
    const RaDec a = TruthSkyAt(k, image.true_cam_from_enu, *job.truth.frame, {0, 0.5 * (k.height - 1)});
    const RaDec b = TruthSkyAt(k, image.true_cam_from_enu, *job.truth.frame, {k.width - 1.0, 0.5 * (k.height - 1)});
    job.row.field_deg = SeparationDeg(a, b);
    jobs.push_back(std::move(job));
  }
  return jobs;
}


// The field range both tools are given for an image of `field_deg`.
std::pair<double, double> FieldRange(const BlindBenchOptions& o, double field_deg) {
  if (o.fov_range_factor == 0 || field_deg <= 0) return {0, 0};
  return {field_deg / o.fov_range_factor, std::min(179.0, field_deg * o.fov_range_factor)};
}

std::string SkyregCommand(const BlindBenchOptions& o, const fs::path& skyreg, const Job& job) {
  std::ostringstream cmd;
  cmd << std::setprecision(6) << "timeout -k 5 " << 2 * o.timeout_s << " " << ShellQuote(skyreg.string())
      << " solve " << ShellQuote(job.row.image.string()) << " --blind --ignore-header";
  const auto [lo, hi] = FieldRange(o, job.row.field_deg);
  if (hi > 0) cmd << " --fov-min-deg " << lo << " --fov-max-deg " << hi;
  cmd << " --wcs " << ShellQuote(job.our_wcs.string()) << " --json " << ShellQuote(job.our_json.string())
      << " --quiet > /dev/null 2>&1";
  return cmd.str();
}

SolveFieldOptions PeerOptions(const BlindBenchOptions& o, const Job& job) {
  SolveFieldOptions p;
  const auto [lo, hi] = FieldRange(o, job.row.field_deg);
  if (hi > 0) {
    const double side = std::max(job.row.width, job.row.height);
    p.scale_low_arcsec = lo * 3600.0 / side;
    p.scale_high_arcsec = hi * 3600.0 / side;
  }
  p.downsample = o.peer_downsample;
  p.cpulimit_s = static_cast<int>(std::ceil(o.timeout_s));
  p.timeout_s = 2 * o.timeout_s;
  return p;
}

// Reads the image through once (into the page cache), so that each tool's timed run starts
// warm, whatever the other tool's run before it evicted: warm against warm. A cold read of the
// 48 MB 24 Mpx FITS from this machine's disk alone takes ~340 ms, which would otherwise land on
// whichever tool happens to run after the other's long solve.
void WarmImage(const fs::path& image) {
  std::ifstream in(image, std::ios::binary);
  std::vector<char> chunk(1 << 20);
  while (in.read(chunk.data(), static_cast<std::streamsize>(chunk.size())) || in.gcount() > 0) {
  }
}

void RunOurs(const BlindBenchOptions& o, const fs::path& skyreg, Job& job, bool timed) {
  if (timed) WarmImage(job.row.image);
  fs::remove(job.our_wcs);
  fs::remove(job.our_json);
  ToolAnswer& a = job.row.ours;
  int status = 0;
  double cpu_ms = 0;
  const double ms = RunTimedMs(SkyregCommand(o, skyreg, job), status, &cpu_ms);
  if (!timed) return;
  a.ran = true;
  a.ms = ms;
  a.cpu_ms = cpu_ms;
  a.status = status;
  a.timed_out = status == 124 || status == 137;
  a.reported = status == 0 && fs::exists(job.our_wcs);
  if (!a.reported) {
    if (a.timed_out) {
      a.note = "timed out";
    } else if (fs::exists(job.our_json)) {
      try {
        const json doc = ParseJson(ReadFileToString(job.our_json), job.our_json.string());
        a.note = doc.value("reason", std::string());
      } catch (const std::exception&) {
        a.note = "unreadable JSON";
      }
    } else {
      a.note = "exit " + std::to_string(status);
    }
  }
}

std::string RunPeer(const BlindBenchOptions& o, const fs::path& dir, Job& job, bool timed) {
  if (timed) WarmImage(job.row.image);
  const PeerRun run = RunSolveField(job.row.image, job.peer_wcs, dir, PeerOptions(o, job));
  if (!timed) return run.command;
  ToolAnswer& a = job.row.peer;
  a.ran = true;
  a.ms = run.ms;
  a.cpu_ms = run.cpu_ms;
  a.status = run.status;
  a.timed_out = run.timed_out;
  a.reported = run.solved;
  if (!a.reported) a.note = run.timed_out ? "timed out" : "exit " + std::to_string(run.status);
  return run.command;
}

// Verdicts and WCS errors of every answer, by astropy, after all the timing.
void Score(const BlindBenchOptions& o, std::vector<Job>& jobs) {
  const fs::path dir = o.work_dir;
  std::vector<PixelTask> centre_tasks;
  struct Ref { size_t job; int which; };  // which: 0 ours, 1 peer, 2 reference
  std::vector<Ref> refs;
  for (size_t j = 0; j < jobs.size(); ++j) {
    const Eigen::Vector2d centre(0.5 * (jobs[j].row.width - 1), 0.5 * (jobs[j].row.height - 1));
    if (jobs[j].row.ours.reported) {
      centre_tasks.push_back({jobs[j].our_wcs, {centre}});
      refs.push_back({j, 0});
    }
    if (jobs[j].row.peer.reported) {
      centre_tasks.push_back({jobs[j].peer_wcs, {centre}});
      refs.push_back({j, 1});
    }
    if (!jobs[j].truth.simulated && jobs[j].row.scored) {
      centre_tasks.push_back({jobs[j].truth.reference_wcs, {centre}});
      refs.push_back({j, 2});
    }
  }
  const std::vector<std::vector<RaDec>> centres = PixelsToWorld(o.python, dir, centre_tasks);
  std::vector<std::optional<RaDec>> ours(jobs.size()), peer(jobs.size()), truth(jobs.size());
  for (size_t k = 0; k < refs.size(); ++k) {
    (refs[k].which == 0 ? ours : refs[k].which == 1 ? peer : truth)[refs[k].job] = centres[k].at(0);
  }
  std::vector<ReferenceTask> compare_tasks;
  std::vector<std::pair<size_t, int>> compare_refs;
  for (size_t j = 0; j < jobs.size(); ++j) {
    Job& job = jobs[j];
    if (job.truth.simulated) {
      truth[j] = TruthSkyAt(job.truth.true_k, job.truth.true_cam_from_enu, *job.truth.frame,
                            {0.5 * (job.row.width - 1), 0.5 * (job.row.height - 1)});
    }
    if (!job.row.scored || !truth[j]) continue;
    job.row.ours.score = ScoreBlind(ours[j], *truth[j], job.row.field_deg, o.verdict);
    job.row.peer.score = ScoreBlind(peer[j], *truth[j], job.row.field_deg, o.verdict);
    // Whole-frame error of the answers: vs the true camera, or vs the reference WCS.
    std::map<std::string, fs::path> wcs;
    if (job.row.ours.reported) wcs["ours"] = job.our_wcs;
    if (job.row.peer.reported) wcs["peer"] = job.peer_wcs;
    if (wcs.empty()) continue;
    if (job.truth.simulated) {
      const TruthGrid grid = TruthGridOf(job.truth.true_k, job.truth.true_cam_from_enu, *job.truth.frame);
      const auto mapped = WorldToPixels(o.python, dir, wcs, grid.ra_deg, grid.dec_deg);
      if (mapped.count("ours")) job.row.ours.error_rms_px = GridErrorOf(mapped.at("ours"), grid.uv).rms_px;
      if (mapped.count("peer")) job.row.peer.error_rms_px = GridErrorOf(mapped.at("peer"), grid.uv).rms_px;
    } else {
      for (const auto& [name, path] : wcs) {
        compare_tasks.push_back({job.truth.reference_wcs, path, job.row.width, job.row.height});
        compare_refs.push_back({j, name == "ours" ? 0 : 1});
      }
    }
  }
  const fs::path tools = o.tools_dir.empty() ? DefaultToolsDir() : o.tools_dir;
  const std::vector<ReferenceComparison> cmp = CompareWithReference(o.python, dir, tools, compare_tasks);
  for (size_t k = 0; k < cmp.size(); ++k) {
    BlindBenchRow& row = jobs[compare_refs[k].first].row;
    (compare_refs[k].second == 0 ? row.ours : row.peer).error_rms_px = cmp[k].rms_px;
  }
}

}  // namespace

fs::path DefaultRealDir() { return DefaultToolsDir().parent_path().parent_path() / "shared" / "data" / "real"; }

StarListStats RunStarListBlind(int fields, uint64_t seed) {
  StarListStats stats;
  if (fields <= 0) return stats;
  const Catalog catalog = LoadDefaultCatalog();
  const PatternIndex index = OpenOrBuildDefaultIndex(catalog);
  BlindSelftestOptions options;  // the selftest's envelope
  options.fields = fields;
  options.random_fields = 0;
  options.seed = seed;
  const BlindSelftestResult r = RunBlindSelftest(catalog, index, options);
  stats.fields = r.sky_fields;
  stats.identified = r.identified;
  stats.wrong = r.wrong;
  stats.median_ms = Median(r.ms_identified);
  stats.p99_ms = Percentile(r.ms_identified, 0.99);
  stats.max_ms = Percentile(r.ms_identified, 1.0);
  return stats;
}

void Summarize(BlindBenchResult& result) {
  result.ours = {};
  result.peer = {};
  std::vector<double> ours_ms, peer_ms, ratios, ours_cpu, peer_cpu, cpu_ratios;
  auto count = [](ToolTotals& t, const ToolAnswer& a) {
    if (a.score.verdict == Verdict::kSolved) ++t.solved;
    if (a.score.verdict == Verdict::kNotSolved) ++t.not_solved;
    if (a.score.verdict == Verdict::kFalse) ++t.false_solved;
  };
  result.both_solved = 0;
  for (const BlindBenchRow& row : result.rows) {
    if (row.ours.ran) ours_ms.push_back(row.ours.ms);
    if (row.peer.ran) peer_ms.push_back(row.peer.ms);
    if (row.ours.ran) ours_cpu.push_back(row.ours.cpu_ms);
    if (row.peer.ran) peer_cpu.push_back(row.peer.cpu_ms);
    if (!row.scored) continue;
    if (row.ours.ran) count(result.ours, row.ours);
    if (row.peer.ran) count(result.peer, row.peer);
    if (row.ours.score.verdict == Verdict::kSolved && row.peer.score.verdict == Verdict::kSolved) {
      ++result.both_solved;
      ratios.push_back(row.peer.ms / row.ours.ms);
      cpu_ratios.push_back(row.peer.cpu_ms / std::max(1e-3, row.ours.cpu_ms));
    }
  }
  result.ours.median_ms = Median(ours_ms);
  result.ours.worst_ms = Percentile(ours_ms, 1.0);
  result.peer.median_ms = Median(peer_ms);
  result.peer.worst_ms = Percentile(peer_ms, 1.0);
  result.median_ratio = Median(ratios);
  result.ours.median_cpu_ms = Median(ours_cpu);
  result.ours.worst_cpu_ms = Percentile(ours_cpu, 1.0);
  result.peer.median_cpu_ms = Median(peer_cpu);
  result.peer.worst_cpu_ms = Percentile(peer_cpu, 1.0);
  result.median_cpu_ratio = Median(cpu_ratios);
}

BlindBenchResult RunBlindBench(const BlindBenchOptions& o,
                               const std::function<void(const BlindBenchRow&)>& on_row) {
  o.Check();
  if (o.run_peer) SKYREG_REQUIRE(HaveSolveField(), SolveFieldInstallHint());
  const fs::path skyreg = o.skyreg.empty() ? SelfExecutable() : o.skyreg;
  const fs::path out = o.work_dir / "outputs";
  fs::create_directories(out);
  std::vector<Job> jobs = RealJobs(o);
  {
    const Catalog catalog = LoadDefaultCatalog();
    std::vector<Job> sim = SimulatedJobs(o, catalog);
    for (Job& j : sim) jobs.push_back(std::move(j));
  }
  for (Job& job : jobs) {
    job.our_wcs = out / (job.row.name + ".skyreg.wcs");
    job.our_json = out / (job.row.name + ".skyreg.json");
    job.peer_wcs = out / (job.row.name + ".astrometry.wcs");
  }
  BlindBenchResult result;
  if (!jobs.empty()) {
    // Warm-up, untimed: skyreg's catalogue cache and pattern index, solve-field's index files.
    RunOurs(o, skyreg, jobs[0], false);
    if (o.run_peer) result.peer_command_example = RunPeer(o, out, jobs[0], false);
    result.ours_command_example = SkyregCommand(o, skyreg, jobs[0]);
  }
  for (size_t j = 0; j < jobs.size(); ++j) {
    const bool ours_first = j % 2 == 0;
    if (ours_first) RunOurs(o, skyreg, jobs[j], true);
    if (o.run_peer) RunPeer(o, out, jobs[j], true);
    if (!ours_first) RunOurs(o, skyreg, jobs[j], true);
    if (on_row) on_row(jobs[j].row);
  }
  Score(o, jobs);
  for (size_t j = 0; j < jobs.size(); ++j) {
    if (jobs[j].row.name == "sim24mpx") {
      result.large_row = j;
      if (jobs[j].row.ours.reported) {
        const json doc = ParseJson(ReadFileToString(jobs[j].our_json), jobs[j].our_json.string());
        if (doc.contains("timings_ms")) result.large_in_process_ms = doc["timings_ms"].value("file_total", 0.0);
      }
    }
    result.rows.push_back(jobs[j].row);
  }
  Summarize(result);
  result.star_list = RunStarListBlind(o.star_list_fields, o.seed);
  return result;
}

}  // namespace skyreg::bench
