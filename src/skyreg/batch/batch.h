// skyreg/batch/batch.h: many frames, unattended: manifests, seed chains, resumable JSON lines.
//
// MODULE CONTRACT (batch/)
// What: the library behind `skyreg batch` and skyreg.batch.run (Python, Dask). A run is a list
//   of frames (a manifest or globs), split into SEED CHAINS, each frame solved once (solve/),
//   each result one JSON line appended to a .jsonl file in the output folder.
// Manifest: a text file, one frame per line; blank lines and lines starting with '#' are
//   skipped. A line is either an image path, or a JSON object {"image": PATH, "camera": KEY,
//   "hints": {...}} where hints has the keys of skyreg.solve(hints=...) (docs/batch.md) and wins
//   over the FITS header, or {"rig": PATH}: a rig file whose cameras and exposures are
//   registered together (register/register.h; its own chain, never seeded; its line has
//   "image": the rig path, "solved": the registration's success and "registration": the
//   registration.json document), or {"night": PATH, "attitude": "tied"|"free"}: a rig file of
//   one camera over several exposures calibrated as one model (night/night.h; its own chain;
//   its line has "night": the night.json document). Relative paths resolve against the manifest's folder.
// Camera key (which frames seed each other): the manifest's "camera", else the FITS INSTRUME
//   keyword, else the image's folder.
// Seed chains: frames of one camera, in manifest order, cut every chain_length frames. The
//   first frame of a chain is solved from its own hints; every later one from the previous
//   frame's solution when that one solved and the reported pointing moved less than
//   seed_max_move_deg between them: the previous frame's pointing error (solved attitude times
//   the inverse of its reported one) is applied to this frame's reported pointing, the
//   previous solved focal length replaces the nominal one, and the tolerances shrink to
//   seed_pointing_tolerance_deg / seed_focal_tolerance. A seeded solve that fails is solved
//   again from the frame's own hints. The plan depends only on the manifest and
//   chain_length, never on --jobs, the shard, the machine or what was already done, and a
//   frame's seed is read from the previous frame's JSON LINE (exact round trip of doubles),
//   so an interrupted and resumed run, a sharded run and a Dask run give the same lines
//   (timings aside).
// Shards: --shard K/N takes the chains whose number c (0-based, in order of their first
//   frame) has c % N == K - 1, so chains are never split between shards.
// Output: DIR/<name>.jsonl, one JSON object per line, written whole or not at all on an
//   O_APPEND descriptor under a process-wide mutex (lines never interleave), by one process at
//   a time (an exclusive flock; a second run on the same file is refused); a file whose last
//   line was cut by a kill or a full disk is truncated back to its last complete line, with a
//   warning, when it is opened again.
//   Line: {"image": absolute path, "solved": bool, "reason", "summary", "camera", "index"
//   (position in the manifest), "chain", "seed": {...}, "identified", "rms_residual_px",
//   "time_ms" (this frame's wall time), "result": the solve document (solve/solve_json.h,
//   without its per-star list unless BatchOptions::stars)}; an image that cannot be read is
//   a line with solved false, reason "error" and "error": the message (an InternalError met
//   on a frame likewise, with reason "internal error": one bad frame never stops the run).
// Resume: every *.jsonl in DIR is streamed first (ReadResumeState), keeping the key of each
//   done frame of the run and the line (without its star lists) only of a done frame whose
//   next frame in its chain is still to do: the seeds; a frame whose absolute image path has
//   a line is not solved again (its line still seeds the next frame of its chain). The table
//   at the end streams the files again keeping five numbers a frame (ReadSummaryLines).
// Threads: one budget of `threads` (0 = hardware threads) split between `jobs` concurrent
//   chains (0 = as many as the budget, at most the number of chains) and each solve's detection
//   threads (threads / jobs, at least 1): never more runnable threads than the budget.
// Failure: a malformed manifest throws InputError naming the file and line; a frame's own
//   problems (unreadable image, missing hints) are lines with "error", never exceptions.
// Sky masks: a manifest line's "mask" is read once per run however many lines name it
//   (SkyMaskCache, one per RunBatch), and its SkyMask shared by their solves.
// Thread safety: SolveFrame is pure given its inputs; ResultsWriter::Append and
//   SkyMaskCache::Get are thread-safe.
#pragma once

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/detect/sky_mask.h"
#include "skyreg/solve/solve.h"

namespace skyreg {

struct BatchFrame {
  std::string image;     // absolute, lexically normal path
  std::string camera;    // seed-chain key (see the contract)
  nlohmann::json hints;  // per-frame hints (object; may be empty)
  std::string mask;      // the line's sky mask image ("mask"; absolute), empty = the run's
  int index = 0;         // position in the manifest (0-based)
  int chain = -1;        // seed chain number (PlanChains)
  int seed_from = -1;    // manifest index of the frame it may be seeded from (-1: none)
  bool rig = false;      // `image` is a rig file to register (RegisterRig), not an image
  // With rig: "tied" or "free" makes it a night of one fixed camera (night/night.h
  // CalibrateNight) instead of a registration; empty = a registration.
  std::string night_attitude;
};

struct BatchOptions {
  // Options of every solve; detection.num_threads is set from the thread budget.
  SolveOptions solve;
  // Frames per seed chain (>= 1; 1 = no seeding).
  int chain_length = 16;
  // Largest change of the reported pointing between two frames for seeding, degrees.
  double seed_max_move_deg = 1.0;
  // Pointing and focal tolerances of a seeded solve.
  double seed_pointing_tolerance_deg = 0.25;
  double seed_focal_tolerance = 0.02;
  // Keep the per-star list of each solve in its line (large: ~150 bytes a star).
  bool stars = false;
  // Deeper catalogues for narrow hinted frames (SolveFileOptions::deeper_catalogs).
  std::vector<std::filesystem::path> deeper_catalogs;
  // The sky mask of every image frame (SolveFileOptions::sky_mask; a frame of another size is
  // an error line); null = none.
  std::shared_ptr<const SkyMask> sky_mask;
  // Thread budget (0 = hardware threads) and concurrent chains (0 = the budget).
  int threads = 0;
  int jobs = 0;
  // Shard k of n (1-based k), see the contract.
  int shard_k = 1;
  int shard_n = 1;
  void Check() const;  // throws InputError naming the field
};

// Frames from a manifest file (see the contract) or from glob patterns / plain paths (each
// pattern's matches sorted by name; a pattern matching nothing throws InputError). Fills
// image, hints and index; camera is filled by PlanChains.
std::vector<BatchFrame> ReadManifest(const std::filesystem::path& path);
std::vector<BatchFrame> FramesFromPatterns(const std::vector<std::string>& patterns);

// Fills camera (reading FITS INSTRUME where needed), chain and seed_from for every frame.
void PlanChains(std::vector<BatchFrame>& frames, int chain_length);

// The frames of shard k of n (1-based k), whole chains, in manifest order.
std::vector<BatchFrame> SelectShard(const std::vector<BatchFrame>& frames, int k, int n);

// The sky masks of manifest lines (BatchFrame::mask) by absolute path, each read once
// (ReadSkyMask) on its first Get and shared from then on; a mask that cannot be read is read
// once too, and every Get of it throws that InputError again. Thread-safe: two threads asking
// for one path wait for one read; different paths are read concurrently.
class SkyMaskCache {
 public:
  std::shared_ptr<const SkyMask> Get(const std::string& path);

 private:
  std::mutex mutex_;  // guards masks_ (not the reads)
  std::map<std::string, std::shared_future<std::shared_ptr<const SkyMask>>> masks_;
};

// Solves one frame, seeded from `previous` (the JSON line of frame.seed_from, or null), and
// returns its JSON line. Never throws for the frame's own problems (see the contract). The
// line's own mask (frame.mask) is taken from `masks` (RunBatch passes the run's), or read for
// this call when `masks` is null.
nlohmann::json SolveFrame(const BatchFrame& frame,
                          const nlohmann::json& previous,
                          const BatchOptions& options,
                          const Catalog& catalog,
                          SkyMaskCache* masks = nullptr);

// Every complete line of every *.jsonl in `dir`, by "image" (a later line for the same image
// replaces an earlier one; lines that do not parse and a cut last line are skipped; a line
// with "image_bytes_hex" is keyed by those exact bytes). Missing dir: empty. Streams the files
// but keeps every whole line: for a resume use ReadResumeState.
std::map<std::string, nlohmann::json> ReadResults(const std::filesystem::path& dir);
// What RunBatch takes as `done` for `frames` (planned: chain and seed_from filled), streaming
// the files twice: every frame of `frames` that has a line is a key; its value is null unless
// the next frame of its chain (the frame whose seed_from it is) has no line, and then the line
// without its registration document and without the per-star lists or any other array of more
// than 32 entries in its solve document (what seeds the next frame stays). So the memory is a
// key per done frame plus a line per chain to resume, not a line per frame.
std::map<std::string, nlohmann::json> ReadResumeState(const std::filesystem::path& dir,
                                                      const std::vector<BatchFrame>& frames);
// The lines of `frames` that have one, in the order of `frames`, each reduced to what
// SummaryTable reads (solved, reason, rms_residual_px, time_ms, seed.seeded).
std::vector<nlohmann::json> ReadSummaryLines(const std::filesystem::path& dir,
                                             const std::vector<BatchFrame>& frames);

// Appends JSON lines to one file (created with its folder). One writer per file: the
// constructor takes an exclusive lock (flock) on it and throws InputError when another process
// holds it (a second run on the same output). A cut last line (no newline) is removed first and
// said in warning(). Each line is written whole or not at all (a failed write is cut off again
// and throws). An "image" that is not UTF-8 is written with U+FFFD for the invalid bytes and
// the exact bytes in "image_bytes_hex".
class ResultsWriter {
 public:
  explicit ResultsWriter(const std::filesystem::path& path);
  ~ResultsWriter();
  ResultsWriter(const ResultsWriter&) = delete;
  ResultsWriter& operator=(const ResultsWriter&) = delete;
  void Append(const nlohmann::json& line);  // one write(); throws InputError on failure
  const std::filesystem::path& path() const { return path_; }
  // Non-empty when the constructor removed a cut last line (for the user to see).
  const std::string& warning() const { return warning_; }

 private:
  std::filesystem::path path_;
  std::string warning_;
  int fd_ = -1;
  std::mutex mutex_;
};

// Progress of a run, reported after every frame (from the job's thread, serialised).
struct BatchProgress {
  int done = 0;        // frames finished in this run
  int total = 0;       // frames to do in this run (not already in DIR)
  int solved = 0;      // of `done`
  int skipped = 0;     // frames already in DIR
  double elapsed_s = 0;
  const nlohmann::json* line = nullptr;  // the frame just finished
};

struct BatchRunSummary {
  int frames = 0;       // in the shard
  int skipped = 0;      // already done before this run
  int done = 0;         // solved or not in this run
  bool interrupted = false;
  double elapsed_s = 0;
  int jobs = 1;
  int detect_threads = 1;
};

// Runs the frames (already planned and sharded) into `writer`, skipping those in `done`.
// `stop` is polled between frames (set it from a signal handler); frames already running
// finish and are written. `progress` may be empty.
BatchRunSummary RunBatch(const std::vector<BatchFrame>& frames,
                         const std::map<std::string, nlohmann::json>& done,
                         const BatchOptions& options,
                         const Catalog& catalog,
                         ResultsWriter& writer,
                         const std::atomic<bool>& stop,
                         const std::function<void(const BatchProgress&)>& progress = {});
// The same run with each finished line handed to `append` instead of a file (Python's
// skyreg.batch.run: a Dask task runs one chain and returns its lines to the driver, which
// writes them). `append` is called from the job threads, concurrently: it must be thread-safe;
// an exception from it ends that job and is rethrown by RunBatch.
using BatchLineSink = std::function<void(const nlohmann::json& line)>;
BatchRunSummary RunBatch(const std::vector<BatchFrame>& frames,
                         const std::map<std::string, nlohmann::json>& done,
                         const BatchOptions& options,
                         const Catalog& catalog,
                         const BatchLineSink& append,
                         const std::atomic<bool>& stop,
                         const std::function<void(const BatchProgress&)>& progress = {});

// The table printed at the end of a run: frames, solved, not solved by reason, median rms
// residual, time per frame (median of time_ms) over `lines`.
std::string SummaryTable(const std::vector<nlohmann::json>& lines);

}  // namespace skyreg
