// skyreg/dropin/astap_solution.cc: see astap_solution.h.
#include "skyreg/dropin/astap_solution.h"

#include <wcslib/wcs.h>
#include <wcslib/wcshdr.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "skyreg/dropin/wcs_sky.h"
#include "skyreg/util/error.h"

namespace skyreg {
namespace {

using dropin_internal::ParsedWcs;

constexpr double kDeg = 180.0 / M_PI;

// The gnomonic projection about a sky point, through wcslib's TAN: intermediate world
// coordinates (deg; x toward east, y toward north at the tangent point).
class TangentPlane {
 public:
  TangentPlane(double ra0_deg, double dec0_deg) {
    wcs_.flag = -1;
    wcsini(1, 2, &wcs_);
    std::snprintf(wcs_.ctype[0], 72, "RA---TAN");
    std::snprintf(wcs_.ctype[1], 72, "DEC--TAN");
    wcs_.crval[0] = ra0_deg;
    wcs_.crval[1] = dec0_deg;
    wcs_.crpix[0] = wcs_.crpix[1] = 0;
    wcs_.cdelt[0] = wcs_.cdelt[1] = 1;
    if (wcsset(&wcs_) != 0) throw InputError("ASTAP solution: wcslib refused the tangent plane");
  }
  ~TangentPlane() { wcsfree(&wcs_); }
  TangentPlane(const TangentPlane&) = delete;
  TangentPlane& operator=(const TangentPlane&) = delete;

  bool Project(double ra_deg, double dec_deg, Eigen::Vector2d* xy_deg) {
    double world[2] = {ra_deg, dec_deg}, phi, theta, img[2], pix[2];
    int stat = 0;
    if (wcss2p(&wcs_, 1, 2, world, &phi, &theta, img, pix, &stat) != 0 || stat != 0) return false;
    *xy_deg = Eigen::Vector2d(img[0], img[1]);
    return true;
  }

 private:
  wcsprm wcs_{};
};

}  // namespace

AstapSolution AstapSolutionFromWcs(const WcsSolution& wcs) {
  if (wcs.width < 2 || wcs.height < 2) throw InputError("ASTAP solution: the WCS has no image size");
  const ParsedWcs full(wcs.HeaderCards());
  AstapSolution s;
  s.crpix1 = (wcs.width + 1) / 2.0;
  s.crpix2 = (wcs.height + 1) / 2.0;
  if (!full.ToSky(s.crpix1, s.crpix2, &s.crval1_deg, &s.crval2_deg)) {
    throw InputError("ASTAP solution: the WCS maps the image centre nowhere");
  }
  // The linear part: least squares over a grid of pixels (edges included) of the full WCS's
  // positions in the tangent plane at the centre, x = CD (p - crpix), no offset (CRVAL stays
  // the centre's own position).
  TangentPlane plane(s.crval1_deg, s.crval2_deg);
  constexpr int kGrid = 21;
  std::vector<Eigen::Vector2d> offsets, planes;
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const double p1 = 0.5 + wcs.width * i / (kGrid - 1.0);
      const double p2 = 0.5 + wcs.height * j / (kGrid - 1.0);
      double ra, dec;
      Eigen::Vector2d xy;
      if (!full.ToSky(p1, p2, &ra, &dec) || !plane.Project(ra, dec, &xy)) continue;
      offsets.emplace_back(p1 - s.crpix1, p2 - s.crpix2);
      planes.push_back(xy);
    }
  }
  if (offsets.size() < 10) throw InputError("ASTAP solution: the WCS maps too little of the image");
  Eigen::MatrixXd d(offsets.size(), 2), x(offsets.size(), 2);
  for (size_t k = 0; k < offsets.size(); ++k) {
    d.row(k) = offsets[k].transpose();
    x.row(k) = planes[k].transpose();
  }
  const Eigen::Matrix2d cd = d.colPivHouseholderQr().solve(x).transpose();  // x_k = cd * d_k
  if (!cd.allFinite() || std::abs(cd.determinant()) < 1e-30) {
    throw InputError("ASTAP solution: the WCS's linear part is singular");
  }
  // ASTAP's quantities from the linear solution (astap_solution.h).
  const int parity = cd.determinant() < 0 ? -1 : 1;
  s.parity = parity;
  s.cdelt1_deg = parity * std::hypot(cd(0, 0), cd(0, 1));
  s.cdelt2_deg = std::hypot(cd(1, 0), cd(1, 1));
  // Position angle (east of north) of a one-pixel step: the step's tangent-plane (x, y).
  const double pa_y = std::atan2(cd(0, 1), cd(1, 1));
  const double pa_x = std::atan2(parity * cd(0, 0), parity * cd(1, 0));
  double crota2 = -pa_y;
  double crota1 = M_PI / 2 - pa_x;
  if (crota1 > M_PI) crota1 -= 2 * M_PI;
  s.cd_deg(0, 0) = s.cdelt1_deg * std::cos(crota1);
  s.cd_deg(0, 1) = -s.cdelt1_deg * std::sin(crota1) * parity;
  s.cd_deg(1, 0) = s.cdelt2_deg * std::sin(crota2) * parity;
  s.cd_deg(1, 1) = s.cdelt2_deg * std::cos(crota2);
  s.crota1_deg = crota1 * kDeg;
  s.crota2_deg = crota2 * kDeg;
  const Eigen::Matrix2d cd_inverse = s.cd_deg.inverse();
  for (size_t k = 0; k < offsets.size(); ++k) {
    const double error_px = (cd_inverse * planes[k] - offsets[k]).norm();
    s.max_linear_error_px = std::max(s.max_linear_error_px, error_px);
  }
  return s;
}

std::string PascalDouble(double x) {
  if (!std::isfinite(x)) return std::isnan(x) ? "Nan" : (x > 0 ? "+Inf" : "-Inf");
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "% .16E", x);  // " 5.4050000000000000E+02"
  std::string text = buffer;
  const size_t e = text.find('E');
  // Pascal writes three exponent digits; C at least two.
  std::string digits = text.substr(e + 2);
  while (digits.size() < 3) digits.insert(digits.begin(), '0');
  return text.substr(0, e + 2) + digits;
}

std::string AstapErrorText(int exit_code) {
  switch (exit_code) {
    case 2: return "Not enough stars.";
    case 16: return "Error reading image file.";
    case 32: return "No star database found.";
    case 33: return "Error reading star database.";
    default: return "";
  }
}

std::string FormatAstapIni(const AstapSolution* solution, const AstapIniExtras& extras) {
  std::string out;
  auto line = [&out](const std::string& key, const std::string& value) {
    out += key + "=" + value + "\n";
  };
  if (solution != nullptr) {
    const AstapSolution& s = *solution;
    line("PLTSOLVD", "T");
    line("CRPIX1", PascalDouble(s.crpix1));
    line("CRPIX2", PascalDouble(s.crpix2));
    line("CRVAL1", PascalDouble(s.crval1_deg));
    line("CRVAL2", PascalDouble(s.crval2_deg));
    line("CDELT1", PascalDouble(s.cdelt1_deg));
    line("CDELT2", PascalDouble(s.cdelt2_deg));
    line("CROTA1", PascalDouble(s.crota1_deg));
    line("CROTA2", PascalDouble(s.crota2_deg));
    line("CD1_1", PascalDouble(s.cd_deg(0, 0)));
    line("CD1_2", PascalDouble(s.cd_deg(0, 1)));
    line("CD2_1", PascalDouble(s.cd_deg(1, 0)));
    line("CD2_2", PascalDouble(s.cd_deg(1, 1)));
  } else {
    out += "\n";
    line("PLTSOLVD", "F");
  }
  line("CMDLINE", extras.command_line);
  const std::string error = AstapErrorText(extras.exit_code);
  if (!error.empty()) line("ERROR", error);
  if (!extras.warning.empty()) line("WARNING", extras.warning);
  return out;
}

}  // namespace skyreg
