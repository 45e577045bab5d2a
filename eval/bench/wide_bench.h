// skyreg/bench/wide_bench.h: the `skyreg bench wide` run (issue 20 section 5: "skyreg bench
// grows a wide-field row against astrometry.net on the same frames"), as a library call the CLI
// only prints.
//
// The wide and fisheye scenarios (a 2048 x 2048 circular equisolid all-sky camera at the
// zenith, a 15 mm diagonal fisheye at 35 deg elevation with ground in the frame, a 1920 x 1080
// meteor camera) are simulated, then solved by skyreg and by astrometry.net's solve-field, each
// as a separate process, ALTERNATELY (even pairs skyreg first) after one untimed warm-up of each
// (warm against warm), in two modes:
//  - hinted: skyreg from the FITS header (site, time, pointing, focal length, pixel size);
//    solve-field with what its users give it: the pixel scale within 10 %, the reported
//    pointing's RA/Dec and a radius, its SIP order (--tweak-order);
//  - blind: skyreg with --blind --ignore-header; solve-field with the scale within 25 % only.
// Each WCS is read back by astropy.wcs and compared with the simulator's TRUE camera at the
// pixels of a grid that see the sky above min_elevation_deg (inside the image circle): the error
// issue 20 sets targets on (<= 0.05 px RMS, meteor <= 0.02 px). The ratio is the median over the
// pairs of solve-field's wall time over skyreg's. A peer that did not solve in its warm-up run
// is timed once, not over every pair.
#pragma once

#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace skyreg::bench {

struct WideBenchOptions {
  std::vector<std::string> scenarios = {"allsky", "fisheye-diagonal", "meteor"};  // one camera each
  int pairs = 3;  // alternating timed pairs per mode
  int seed = 1;
  bool run_peer = true;  // run solve-field (it must be installed: HaveSolveField)
  bool blind = true;     // false: the hinted mode only
  int peer_tweak_order = 4;
  double peer_radius_deg = 0;  // hinted --radius; 0: half the field's diagonal
  int peer_cpulimit_s = 60;
  double min_elevation_deg = 5.0;
  int grid = 48;  // grid x grid pixels over the frame
  std::string python = "/usr/bin/python3";
  std::filesystem::path work_dir;  // frames and outputs (created when missing)
  void Check() const;  // throws InputError naming the option
};

// One tool in one mode on one frame.
struct WideRun {
  bool ran = false, solved = false;
  std::vector<double> wall_ms;        // the timed runs (solved or not)
  std::vector<double> in_process_ms;  // skyreg: the JSON's timings_ms.total of each timed run
  double rms_px = -1, max_px = -1;    // WCS vs truth over the grid (solved only)
  int unmapped = 0;                   // grid points the WCS maps to no pixel (NaN)
  std::string command, note;
  std::filesystem::path wcs;
};

struct WideBenchRow {
  std::string scenario;
  int width = 0, height = 0;
  std::string mode;  // "hinted" or "blind"
  WideRun ours, peer;
  std::vector<double> ratios;  // per pair, solve-field / skyreg wall (both solved)
};

struct WideBenchResult {
  std::vector<WideBenchRow> rows;
  std::vector<std::string> commands;  // skyreg's and solve-field's on the first frame
  size_t last_grid_points = 0;        // scored grid pixels of the last frame
};

// Runs the benchmark. `on_row` (optional) is called with each row once it is scored.
// Throws InputError for bad options, a skyreg process that fails (exit other than 0 or 1) or a
// failing astropy check.
WideBenchResult RunWideBench(const WideBenchOptions& options,
                             const std::function<void(const WideBenchRow&)>& on_row = {});

}  // namespace skyreg::bench
