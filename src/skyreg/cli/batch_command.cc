// skyreg batch (MANIFEST | GLOB...) --out DIR: many frames, unattended, resumable (batch/batch.h).
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "skyreg/batch/batch.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/cli/command.h"
#include "skyreg/cli/solve_option_flags.h"
#include "skyreg/cli/validators.h"
#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"
#include "skyreg/util/strings.h"

namespace skyreg::cli {
namespace {

namespace fs = std::filesystem;

struct BatchArgs {
  std::vector<std::string> inputs;
  std::string out;
  int jobs = 0;
  int threads = 0;
  std::string shard = "1/1";
  int chain_length = 16;
  double seed_max_move_deg = 1.0;
  double seed_tol_deg = 0.25;
  SolveOptions solve;  // the table's flags (cli/solve_option_flags.h)
  std::string catalog_path;
  std::string deep_catalog;  // empty = the installed ones when --catalog is not given; "none"
  std::string mask;          // sky mask image (detect/sky_mask.h)
  bool stars = false;
  bool blind = false;
  bool no_progress = false;
  bool quiet = false;
};

std::atomic<bool> g_stop{false};
std::atomic<int> g_signals{0};

void OnSignal(int) {
  g_stop.store(true);
  // A second Ctrl-C does not wait for the running frames: every finished line is on disk.
  if (g_signals.fetch_add(1) >= 1) _exit(130);
}

std::string Duration(double s) {
  if (!std::isfinite(s) || s < 0) return "--";
  char buf[32];
  const long t = std::lround(s);
  if (t >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  } else if (t >= 60) {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%.1fs", s);
  }
  return buf;
}

void RunBatchCommand(const BatchArgs& a, int& exit_code) {
  int shard_k = 1, shard_n = 1;
  {
    const std::vector<std::string> parts = Split(a.shard, '/');
    try {
      SKYREG_REQUIRE(parts.size() == 2, "");
      const long long k = ParseInt(parts[0], "--shard"), n = ParseInt(parts[1], "--shard");
      SKYREG_REQUIRE(k >= 1 && k <= n && n <= 1000000, "");
      shard_k = static_cast<int>(k);
      shard_n = static_cast<int>(n);
    } catch (const InputError&) {
      throw InputError("--shard: expected K/N with decimal integers 1 <= K <= N <= 1000000 (e.g. 3/10), got \"" +
                       a.shard.substr(0, 40) + "\"");
    }
  }
  BatchOptions options;
  options.solve = a.solve;
  options.chain_length = a.chain_length;
  options.seed_max_move_deg = a.seed_max_move_deg;
  options.seed_pointing_tolerance_deg = a.seed_tol_deg;
  options.stars = a.stars;
  // Narrow fields: a deeper catalogue when the given one is too shallow (solve/catalog_depth.h).
  options.deeper_catalogs = DeeperCatalogsFor(a.deep_catalog, a.catalog_path);
  if (a.blind) options.solve.mode = SolveMode::kBlind;
  if (!a.mask.empty()) options.sky_mask = std::make_shared<const SkyMask>(ReadSkyMask(a.mask));
  options.threads = a.threads;
  options.jobs = a.jobs;
  options.shard_k = shard_k;
  options.shard_n = shard_n;
  options.Check();

  // One manifest, or image paths / globs.
  std::vector<BatchFrame> frames;
  const bool manifest = a.inputs.size() == 1 && fs::is_regular_file(a.inputs[0]) &&
                        DetectImageFormat(a.inputs[0]) == ImageFormat::kUnknown;
  frames = manifest ? ReadManifest(a.inputs[0]) : FramesFromPatterns(a.inputs);
  PlanChains(frames, options.chain_length);
  const std::vector<BatchFrame> shard = SelectShard(frames, shard_k, shard_n);
  const std::string name = shard_n == 1 ? "results.jsonl"
                                        : "results-" + std::to_string(shard_k) + "of" + std::to_string(shard_n) + ".jsonl";
  // The writer first: it locks its file (a second run on this --out is refused here) and
  // removes a cut last line before the done frames are read.
  ResultsWriter writer(fs::path(a.out) / name);
  if (!writer.warning().empty()) std::fprintf(stderr, "skyreg batch: warning: %s\n", writer.warning().c_str());
  const std::map<std::string, nlohmann::json> done = ReadResumeState(a.out, shard);

  const Catalog catalog = a.catalog_path.empty() ? LoadDefaultCatalog() : LoadCatalogCached(a.catalog_path);
  const bool tty = !a.no_progress && ::isatty(STDERR_FILENO);
  if (!a.quiet) {
    std::fprintf(stderr, "skyreg batch: %zu frames (shard %d/%d of %zu), %zu already in %s; catalogue %s\n",
                 shard.size(), shard_k, shard_n, frames.size(),
                 static_cast<size_t>(std::count_if(shard.begin(), shard.end(),
                                                   [&](const BatchFrame& f) { return done.count(f.image) > 0; })),
                 writer.path().c_str(), catalog.Info().BriefReport().c_str());
  }

  struct sigaction sa{};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  struct sigaction old_int{}, old_term{};
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);

  auto progress = [&](const BatchProgress& p) {
    if (a.quiet) return;
    const double rate = p.elapsed_s > 0 ? p.done / p.elapsed_s : 0;
    const double eta = rate > 0 ? (p.total - p.done) / rate : NAN;
    if (tty) {
      const int width = 30;
      const int filled = p.total > 0 ? width * p.done / p.total : width;
      std::string bar(filled, '#');
      bar.resize(width, '.');
      std::fprintf(stderr, "\r[%s] %d/%d  %.2f frames/s  ETA %s  solved %d   ", bar.c_str(), p.done, p.total,
                   rate, Duration(eta).c_str(), p.solved);
      if (p.done == p.total) std::fprintf(stderr, "\n");
    } else if (p.line) {
      const nlohmann::json& l = *p.line;
      std::fprintf(stderr, "[%d/%d] %s: %s (%.0f ms; %.2f frames/s, ETA %s)\n", p.done, p.total,
                   l["image"].get<std::string>().c_str(),
                   l.contains("error") ? ("error: " + l["error"].get<std::string>()).c_str()
                                       : l.value("summary", std::string()).c_str(),
                   l.value("time_ms", 0.0), rate, Duration(eta).c_str());
    }
    std::fflush(stderr);
  };
  const BatchRunSummary run = RunBatch(shard, done, options, catalog, writer, g_stop, progress);
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  if (tty && run.interrupted) std::fprintf(stderr, "\n");

  // The table over every frame of this shard that has a line.
  const std::vector<nlohmann::json> lines = ReadSummaryLines(a.out, shard);
  if (!a.quiet) {
    std::printf("%s: %d frames in %.1f s (%.2f frames/s; %d jobs x %d detection threads)%s, %d already done\n",
                writer.path().c_str(), run.done, run.elapsed_s, run.elapsed_s > 0 ? run.done / run.elapsed_s : 0.0,
                run.jobs, run.detect_threads, run.interrupted ? ", INTERRUPTED (rerun to resume)" : "",
                run.skipped);
    std::printf("%s", SummaryTable(lines).c_str());
  }
  if (run.interrupted) {
    exit_code = 130;
    return;
  }
  const bool all_solved =
      lines.size() == shard.size() &&
      std::all_of(lines.begin(), lines.end(), [](const nlohmann::json& l) { return l.value("solved", false); });
  exit_code = all_solved ? kExitOk : kExitNotSolved;
}

}  // namespace

void AddBatchCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<BatchArgs>();
  CLI::App* sub = app.add_subcommand(
      "batch",
      "Solve many frames unattended: one JSON line per frame in DIR/*.jsonl, resumable (a rerun\n"
      "skips every frame already there), seeded from the previous frame of the same camera.\n"
      "Input: one manifest (a path per line, or {\"image\", \"camera\", \"hints\"} JSON lines) or\n"
      "image paths / globs. Docs: docs/batch.md. Exit 0 all solved, 1 some not, 2 error, 130\n"
      "interrupted.");
  sub->add_option("inputs", args->inputs, "MANIFEST, or image files / glob patterns")
      ->required()
      ->check(InputPath("input"));
  sub->add_option("--out", args->out, "Output folder (results*.jsonl)")->required();
  sub->add_option("--jobs", args->jobs, "Frames solved at once (0 = the thread budget)")->check(Count());
  sub->add_option("--threads", args->threads,
                  "Thread budget shared by the jobs and their detection (0 = all cores)")
      ->check(Count());
  sub->add_option("--shard", args->shard, "Take shard K of N (K/N, 1-based; whole seed chains)");
  sub->add_option("--chain-length", args->chain_length,
                  "Frames per seed chain (1 = no seeding; default 16)")
      ->check(IntIn(1, 1000000));
  sub->add_option("--seed-max-move-deg", args->seed_max_move_deg,
                  "Seed only when the reported pointing moved less than this (default 1)")
      ->check(FiniteIn(0, 180));
  sub->add_option("--seed-tol-deg", args->seed_tol_deg, "Pointing tolerance of a seeded solve (0.25)")
      ->check(FiniteIn(0, 30, true));
  // The unseeded solves' options: the same flags as `skyreg solve` (solve/solve_options_table.h).
  AddSolveOptionFlags(sub, &args->solve);
  sub->add_option("--catalog", args->catalog_path, "Star catalogue (default KStars stars.dat, cached)")
      ->check(NonEmpty())
      ->check(InputPath("--catalog"));
  AddDeepCatalogOption(sub, &args->deep_catalog);
  AddSkyMaskOption(sub, &args->mask,
                   "masked pixels are never detected nor fitted, in every image frame (a manifest line's "
                   "\"mask\" replaces it)");
  sub->add_flag("--blind",
                args->blind,
                "Solve frames blind (no pointing hint); frames seeded from the previous one are "
                "still solved hinted");
  sub->add_flag("--stars", args->stars, "Keep every identified star in the lines (large)");
  sub->add_flag("--no-progress", args->no_progress, "Plain log lines even on a terminal");
  sub->add_flag("--quiet", args->quiet, "No progress and no summary");
  sub->callback([args, &exit_code]() { RunBatchCommand(*args, exit_code); });
}

}  // namespace skyreg::cli
