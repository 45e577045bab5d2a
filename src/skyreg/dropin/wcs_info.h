// skyreg/dropin/wcs_info.h: a solved field in astrometry.net's words.
//
// The figures `wcsinfo F.wcs` prints and the "Field ..." lines `solve-field` prints, computed
// as astrometry.net defines them (its util/wcsinfo.c and sip-utils.c, facts only):
//   centre = the WCS (SIP included) at pixel ((W + 1) / 2, (H + 1) / 2);
//   pixscale = 3600 sqrt|det CD| arcsec/px; parity = +1 when det CD >= 0, else -1 (and
//     solve-field's "Field parity: pos" for det CD < 0, "neg" otherwise);
//   orientation = -atan2(p CD21 - CD12, p CD11 + CD22) (deg, p = parity), "up is ... degrees E
//     of N"; orientation_center = orientation + atan(tan(ra_center - crval0) sin(crval1));
//   field size through the middle of the image, from pixel edge to edge (0.5 .. W + 0.5),
//     in arcseconds below 1', arcminutes below 1 deg, else degrees;
//   fieldarea = (W pixscale) (H pixscale) in square degrees; RA/Dec bounds along the border
//     every 10 px (the whole RA range, and Dec to the pole, when a pole is in the image).
// Failure: an unreadable file, or a header without a WCS and IMAGEW/IMAGEH (or NAXISn), throws
// InputError naming the file.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "skyreg/calibrate/wcs.h"

namespace skyreg {

struct FieldInfo {
  double crpix[2] = {0, 0};
  double crval[2] = {0, 0};
  Eigen::Matrix2d cd = Eigen::Matrix2d::Zero();
  double imagew = 0, imageh = 0;
  double det = 0;
  int parity = 0;
  double pixscale_arcsec = 0;
  double orientation_deg = 0;
  double ra_center_deg = 0, dec_center_deg = 0;
  double orientation_center_deg = 0;
  double fieldarea_deg2 = 0;
  double fieldw = 0, fieldh = 0;  // in fieldunits
  std::string fieldunits;
  double ramin = 0, ramax = 0, decmin = 0, decmax = 0;
};

// From header cards (80 characters, no END), e.g. WcsSolution::HeaderCards().
FieldInfo FieldInfoFromCards(const std::vector<std::string>& cards, const std::string& what);
// From a .wcs (or any FITS) file's primary header.
FieldInfo FieldInfoFromFile(const std::string& path);

// "HH:MM:SS.sss" and "+DD:MM:SS.sss" (astrometry.net's ra2hmsstring / dec2dmsstring).
std::string RaHmsString(double ra_deg);
std::string DecDmsString(double dec_deg);

// wcsinfo's "key value" lines, in its order, the Mercator lines included.
std::vector<std::string> WcsinfoLines(const FieldInfo& info);

// solve-field's lines after a solve: "Field center: (RA,Dec) = (...) deg.", the H:M:S line,
// "Field size: ...", "Field rotation angle: up is ... degrees E of N", "Field parity: ...".
std::vector<std::string> SolveFieldReportLines(const FieldInfo& info);

}  // namespace skyreg
