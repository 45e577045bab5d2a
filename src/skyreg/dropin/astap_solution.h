// skyreg/dropin/astap_solution.h: a solution in the words ASTAP writes (its .ini file).
//
// ASTAP (astap_cli, Han Kleijn, www.hnsky.org) reports a LINEAR solution about the image centre:
//   CRPIX1/2 = the centre pixel in FITS's 1-based pixels, ((width + 1) / 2, (height + 1) / 2);
//   CRVAL1/2 = the sky position (deg) of that pixel;
//   CDELT1 = parity * |row 1 of CD|, CDELT2 = |row 2 of CD| (deg/px): parity -1 for an image
//     whose CD matrix has a negative determinant (east left when north is up, the usual sky
//     view through a refractor) and +1 for a mirrored one, so the sign of CDELT1 carries it;
//   CROTA2 = -(position angle, east of north, of the step of one pixel in +y from the centre);
//   CROTA1 = 90 deg - (position angle of the step of `parity` pixels in +x), in (-180, 180];
//   CD from those as ASTAP recomputes it: CD1_1 = CDELT1 cos CROTA1, CD1_2 = -CDELT1 sin CROTA1
//     * parity, CD2_1 = CDELT2 sin CROTA2 * parity, CD2_2 = CDELT2 cos CROTA2.
// (Facts of ASTAP's solver as published in its source, unit_command_line_solving.pas, 2023
// method; no code of it is used.) From skyreg's TAN-SIP WCS: CRVAL is the full WCS (SIP
// included) at the centre pixel, and the linear part is the least-squares CD of the full WCS's
// positions on a grid over the image, projected (TAN) about CRVAL, so the .ini's plain TAN
// places stars as well as a linear model can over the whole frame.
// The .ini text: FormatAstapIni (key order, number format and line order of ASTAP's write_ini).
// Failure: a WCS that wcslib refuses, or whose grid maps nowhere, throws InputError.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "skyreg/calibrate/wcs.h"

namespace skyreg {

struct AstapSolution {
  double crpix1 = 0, crpix2 = 0;                 // FITS 1-based centre pixel
  double crval1_deg = 0, crval2_deg = 0;         // RA, Dec of the centre (ICRS)
  double cdelt1_deg = 0, cdelt2_deg = 0;         // deg/px; sign of cdelt1 = parity
  double crota1_deg = 0, crota2_deg = 0;
  Eigen::Matrix2d cd_deg = Eigen::Matrix2d::Zero();  // as ASTAP recomputes it
  int parity = -1;                               // -1 normal (det CD < 0), +1 mirrored
  double max_linear_error_px = 0;                // the linear model vs the full WCS, over the grid
};

// The ASTAP view of a solved WCS (see the header comment).
AstapSolution AstapSolutionFromWcs(const WcsSolution& wcs);

// Pascal's str() of a double, as ASTAP's floattostrE writes every .ini number: a sign place
// (' ' or '-'), 17 significant digits, "E", a signed three-digit exponent
// (" 5.4050000000000000E+002", "-6.6388888888888886E-004").
std::string PascalDouble(double x);

// What goes into the .ini besides the solution (ASTAP writes CMDLINE, then ERROR= when its
// exit code is 2, 16, 32 or 33, then WARNING= when there is a warning).
struct AstapIniExtras {
  std::string command_line;  // the program and its arguments joined by spaces
  int exit_code = 0;
  std::string warning;       // empty: no WARNING line
};

// The .ini file's text. solution == nullptr: the unsolved form (an empty line, PLTSOLVD=F).
// Lines end in "\n" (ASTAP on Linux).
std::string FormatAstapIni(const AstapSolution* solution, const AstapIniExtras& extras);

// ASTAP's ERROR= text for an exit code ("" for 0 and 1).
std::string AstapErrorText(int exit_code);

}  // namespace skyreg
