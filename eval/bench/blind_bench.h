// skyreg/bench/blind_bench.h: the `skyreg bench blind` run (issue 11 section 6), as a library
// call the CLI only prints.
//
// The same images are solved blind by skyreg (`skyreg solve IMAGE --blind --ignore-header`,
// the field range given) and by astrometry.net's solve-field (the same range as a pixel-scale
// range, --cpulimit = the timeout), each as a separate process timed from start to exit, the
// two ALTERNATELY (even images skyreg first, odd ones the peer first), after one untimed warm-up
// run of each (catalogue cache, pattern index, index files in the page cache: warm against
// warm). Images: the real images of a data directory (../shared/data/real) whose reference is
// the astrometry.net Tycho-2 solution stored there (a peer's answer, not ground truth), and
// simulated frames whose truth is the simulator's (fields log-spaced over a range, k1 over
// [-0.05, 0.05], every third mirrored, plus one 6000 x 4000 frame). Every answer is scored by
// its WCS read back with astropy (score.h: solved / not / false by the centre offset), after
// all the timing. Also measured: blind identification from star lists in process (the
// `skyreg index selftest` envelope), median and p99.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "eval/bench/score.h"

namespace skyreg::bench {

struct BlindBenchOptions {
  // Directory of real images with astrometry-net-tycho2-solutions.tsv and
  // astrometry-net-tycho2-wcs/ (empty: no real images).
  std::filesystem::path real_dir;
  // Simulated frames (besides the 24 Mpx one), fields log-spaced over [fov_min, fov_max].
  int simulated = 12;
  double sim_fov_min_deg = 2.0;
  double sim_fov_max_deg = 60.0;
  int sim_width = 1600;   // pixels of the simulated frames
  int sim_height = 1200;
  // One 6000 x 4000 (24 Mpx) frame of a 12 deg field in addition.
  bool large_frame = true;
  // Narrow fields (issue 21 section 3): frames of the same size, fields log-spaced over
  // [narrow_fov_min, narrow_fov_max], rendered from the first installed deeper catalogue
  // (solve/catalog_depth.h InstalledDeeperCatalogs: Debian's Tycho-2 index files), which the
  // default catalogue is too shallow for; none when nothing deeper is installed. skyreg gets
  // no catalogue option (its blind retry takes the installed one), solve-field its own index.
  int narrow = 3;
  double narrow_fov_min_deg = 0.5;
  double narrow_fov_max_deg = 1.5;
  uint64_t seed = 1;
  // Both tools are given the field range [field / f, field * f] (skyreg: --fov-min-deg /
  // --fov-max-deg across the longer side; solve-field: the same as arcsec per pixel);
  // 0 = no range for either (fully blind over their whole index ranges).
  double fov_range_factor = 1.25;
  // Per-process limit: solve-field --cpulimit, and a wall limit of twice it on both processes.
  double timeout_s = 60;
  bool run_peer = true;
  int peer_downsample = 0;  // solve-field --downsample (0 = not given: its default, none)
  // Star-list blind identification fields (0 = not measured).
  int star_list_fields = 500;
  VerdictOptions verdict;
  std::string python = "/usr/bin/python3";
  std::filesystem::path skyreg;     // the skyreg executable (empty: this process's)
  std::filesystem::path work_dir;   // frames and outputs (must exist)
  std::filesystem::path tools_dir;  // where real_images_blind.py is (empty: the source tree's)
  void Check() const;  // throws InputError naming the field
};

// One tool's answer on one image.
struct ToolAnswer {
  bool ran = false;
  double ms = 0;         // wall, process start to exit
  double cpu_ms = 0;     // user + system CPU of the process tree
  int status = 0;        // exit status
  bool reported = false; // the tool said it solved (a WCS was written)
  bool timed_out = false;
  BlindScore score;      // verdict against the truth / reference
  double error_rms_px = -1;  // WCS vs truth (simulated) or vs the reference (real), whole frame
  std::string note;      // why not solved, when known
};

struct BlindBenchRow {
  std::string name;
  std::string kind;  // "real" or "sim"
  std::filesystem::path image;
  int width = 0, height = 0;
  double field_deg = 0;  // truth (simulated) or reference (real), longer side
  double k1 = 0;         // simulated only
  int parity = 1;        // simulated only (-1 mirrored)
  bool scored = true;    // false: a real image without a reference solution
  ToolAnswer ours, peer;
};

struct StarListStats {
  int fields = 0, identified = 0, wrong = 0;
  double median_ms = 0, p99_ms = 0, max_ms = 0;  // over identified fields
};

struct ToolTotals {
  int solved = 0, not_solved = 0, false_solved = 0;
  double median_ms = 0, worst_ms = 0;  // wall, over every image run
  double median_cpu_ms = 0, worst_cpu_ms = 0;
};

struct BlindBenchResult {
  std::vector<BlindBenchRow> rows;
  ToolTotals ours, peer;
  int both_solved = 0;
  double median_ratio = 0;  // median over images both solved of peer_ms / ours_ms
  double median_cpu_ratio = 0;  // the same for the CPU times
  std::optional<size_t> large_row;  // index of the 24 Mpx frame
  double large_in_process_ms = 0;   // its in-process file-to-WCS time (skyreg's JSON)
  StarListStats star_list;
  std::string peer_command_example;  // the solve-field command of the first image
  std::string ours_command_example;
};

// Runs the benchmark. `on_row` (optional) is called with each row as soon as both tools ran
// (before scoring: verdicts are filled in the result only). Throws InputError for bad options,
// a missing solve-field when run_peer, or a failing astropy check.
BlindBenchResult RunBlindBench(const BlindBenchOptions& options,
                               const std::function<void(const BlindBenchRow&)>& on_row = {});

// Blind identification of simulated star lists in process: `fields` random sky fields (1600 x
// 1200 px, fov log-uniform 8-60 deg, |k1| <= 0.05 above 30 deg, both parities, 40 brightest
// stars: `skyreg index selftest`'s envelope) through the default pattern index; a field is
// right within 5 pixels of rotation and the right parity.
StarListStats RunStarListBlind(int fields, uint64_t seed);

// ../shared/data/real beside the source tree this library was built from (may not exist).
std::filesystem::path DefaultRealDir();

// Totals and the median pair ratio from scored rows (`rows` verdicts filled in).
void Summarize(BlindBenchResult& result);

}  // namespace skyreg::bench
