// skyreg/bench/peer.h: running peer tools (and skyreg itself) as separate processes, timed.
//
// The benchmarks (`skyreg bench detect|solve|register|blind|wide`: eval/cli/bench_*_command.cc,
// the runs in solve_bench.h, register_bench.h, blind_bench.h, wide_bench.h) compare skyreg with
// a peer measured in the same run: astrometry.net's solve-field (Debian packages
// astrometry.net and astrometry-data-tycho2, offline) and SEP (python3-sep). This header holds
// the runners: the exact command line, a wall clock around the process, and what the peer
// wrote (.wcs file, SEP's JSON). Library code: nothing is printed; a missing peer is reported
// by HaveSolveField() so the caller can say how to install it.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/sky/observed.h"

namespace skyreg::bench {

// Runs `shell_command` through /bin/sh (std::system); returns the wall time in ms and the
// command's exit status in `status` (the shell's decoded exit code, 0 = success). `cpu_ms`,
// when given, receives the user + system CPU time of the whole process tree (RUSAGE_CHILDREN
// before and after: every descendant that was waited for), which a loaded machine inflates
// far less than the wall time.
double RunTimedMs(const std::string& shell_command, int& status, double* cpu_ms = nullptr);

// Quotes a path or argument for /bin/sh (single quotes).
std::string ShellQuote(const std::string& s);

// The 1, 5 and 15 minute load averages (/proc/loadavg) as "a b c" with two decimals, which a
// benchmark prints beside its times.
std::string LoadAverageText();

// The skyreg program next to the running executable (skyreg-eval; /proc/self/exe): benchmarks
// run `skyreg ...` as a process.
std::filesystem::path SelfExecutable();

// True when `solve-field` is on PATH and at least one index file is in the directories it
// reads by default (/usr/share/astrometry).
bool HaveSolveField();

// How to install the peer (the text the benchmarks print before exiting 2).
std::string SolveFieldInstallHint();

// One solve-field invocation. Only the options set are passed; their order on the command line
// is fixed (the `bench solve` command line printed by earlier runs is unchanged).
struct SolveFieldOptions {
  // Pixel-scale range in arcsec per pixel (--scale-units arcsecperpix --scale-low/--scale-high);
  // 0 = not given.
  double scale_low_arcsec = 0;
  double scale_high_arcsec = 0;
  // Position hint (--ra, --dec, --radius in degrees); empty = none.
  std::optional<RaDec> position;
  double radius_deg = 0;
  // --downsample N (0 = not given: solve-field's default, no downsampling).
  int downsample = 0;
  // --cpulimit in seconds (0 = not given).
  int cpulimit_s = 0;
  // Wall-clock limit through coreutils `timeout` (0 = none): a peer that overruns its
  // cpulimit (image2xy on a big frame is outside it) is killed and counted not solved.
  double timeout_s = 0;
  // Pass --no-remove-lines and --uniformize 0 (faster source extraction; off by default, as a
  // user would run it).
  bool fast_extraction = false;
  // --tweak-order N, the SIP order solve-field fits (0 = not given: its default, 2).
  int tweak_order = 0;
  void Check() const;  // throws InputError naming the field
};

struct PeerRun {
  std::string command;  // the full shell command (with the log redirection)
  double ms = 0;        // wall, process start to exit
  double cpu_ms = 0;    // user + system CPU of the process tree
  int status = 0;       // exit status of the shell command
  bool solved = false;  // status 0 and the .wcs file written
  bool timed_out = false;
  std::filesystem::path wcs;  // the .wcs file solve-field wrote (when solved)
  std::filesystem::path log;  // its stdout and stderr
};

// solve-field on `image` with outputs in `dir` (`<stem>.astrometry.*`), the WCS to `wcs_out`.
// Everything solve-field would write besides the WCS and its .solved marker is turned off
// (--new-fits none --rdls none --corr none --match none --index-xyls none, --no-plots).
PeerRun RunSolveField(const std::filesystem::path& image, const std::filesystem::path& wcs_out,
                      const std::filesystem::path& dir, const SolveFieldOptions& options);

// SEP (sep.Background + sep.extract with a matched Gaussian filter + sep.winpos) on a FITS
// frame, in one `python` process, best of `reps` runs. Returns SEP's JSON: extract_ms,
// winpos_ms, sep_version, x, y (winpos, 0-based), x_iso, y_iso. Throws InputError naming the
// command when the script fails (no numpy/astropy/sep).
nlohmann::json RunSep(const std::string& python, const std::filesystem::path& dir,
                      const std::filesystem::path& frame, double psf_sigma_px,
                      double threshold_sigma, int reps);

}  // namespace skyreg::bench
