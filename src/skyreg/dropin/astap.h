// skyreg/dropin/astap.h: ASTAP's command line (astap_cli) on skyreg's solver.
//
// Programs that plate-solve through ASTAP (N.I.N.A., StellarSolver/KStars in its ASTAP mode,
// APT, CCDciel, SGP) run `astap_cli -f IMAGE [-r DEG] [-fov DEG] [-ra HOURS] [-spd DEG] [-z N]
// [-s N] [-o BASE] [-wcs] [-sip] [-speed auto|slow] [-log] [-update] [-d PATH]` and read
// BASE.ini (and BASE.wcs). RunAstap does what they expect of it with SolveFile's pieces:
//   - Options are "-name value" or "-name"; unknown ones are ignored, as ASTAP ignores them.
//     A value that is not a number drops that hint (a warning), never the solve.
//   - Hints: ASTAP's are a position (-ra, -spd = Dec + 90, -r) and a field height (-fov, 0 =
//     auto). skyreg identifies blind (pattern index over the whole sky), so the position hint
//     cannot stop a solve and is not needed; the field height narrows the index search to
//     0.8..1.25 x the hinted width, and when that fails the whole range is searched again
//     (ASTAP users pass poor hints). The FITS header's site, time and weather are used as
//     `skyreg solve` uses them.
//   - Outputs: BASE.ini always (astap_solution.h FormatAstapIni; BASE = -o, else the image
//     path; its extension is replaced, as ASTAP's ChangeFileExt does: "-o x.ini" writes x.ini
//     and x.wcs); BASE.wcs when solved (-wcs: a FITS header file as astrometry.net writes it;
//     without: the header's cards as text lines, ASTAP's "text style"), with skyreg's TAN-SIP
//     WCS; -update writes the WCS into the FITS file itself (atomically; a non-FITS image is
//     left alone, with a message); -log writes BASE.log.
//   - Exit codes, as ASTAP's: 0 solved, 1 no solution, 2 not enough stars (fewer than
//     kAstapMinStars usable detections), 16 the image cannot be read, 32 no star database
//     (-d names nothing, or the default catalogue is not installed), 33 the database cannot
//     be read.
// -z, -sip, -speed, -t, -m are accepted and have no effect (skyreg detects at full resolution,
// always fits SIP when the lens needs it, and has one search).
// Failure: nothing throws for the user's input; every outcome is an exit code and an .ini.
// An output that cannot be written throws InputError (the main reports it).
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace skyreg {

inline constexpr int kAstapMinStars = 6;

struct AstapArgs {
  std::string image;                      // -f
  std::optional<double> radius_deg;       // -r
  std::optional<double> fov_height_deg;   // -fov (0 = auto)
  std::optional<double> ra_hours;         // -ra
  std::optional<double> spd_deg;          // -spd (south pole distance = Dec + 90)
  std::optional<int> downsample;          // -z
  std::optional<int> max_stars;           // -s
  std::string output_base;                // -o
  std::string database;                   // -d
  bool wcs_fits = false;                  // -wcs
  bool sip = false, log = false, update = false, help = false;
  std::string speed;                      // -speed
  std::vector<std::string> ignored;       // options not understood
  std::vector<std::string> warnings;      // values that could not be read
  std::string command_line;               // argv joined by spaces (the .ini's CMDLINE)
};

// Parses argv (argv[0] = the program).
AstapArgs ParseAstapArgs(const std::vector<std::string>& argv);

// ASTAP's usage text, with what skyreg does with each option.
std::string AstapHelp();

struct AstapRunResult {
  int exit_code = 1;
  bool solved = false;
  std::string ini_path, wcs_path, log_path;
  std::vector<std::string> messages;  // what happened, for stdout and the .log
};

// Solves and writes the files (see the header comment).
AstapRunResult RunAstap(const AstapArgs& args);

}  // namespace skyreg
