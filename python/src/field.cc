// python/src/field.cc: the image centre, field size, pixel scale, orientation and parity of a
// solve (SolveResult.field), evaluated through the solve's own TAN-SIP WCS with wcslib (wcspih
// reads the SIP cards as a prior distortion), so they describe exactly the header a user gets.
#include <wcslib/wcs.h>
#include <wcslib/wcshdr.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "skyreg/util/error.h"
#include "skyreg/util/units.h"
#include "skyreg_bindings.h"

namespace py = pybind11;

namespace skyreg::python {
namespace {

// The header's WCS, parsed once; Direction() maps 0-based pixel centres to ICRS unit vectors.
class HeaderWcs {
 public:
  explicit HeaderWcs(const std::vector<std::string>& cards) {
    std::string header;
    for (const std::string& card : cards) header += (card + std::string(80, ' ')).substr(0, 80);
    int nreject = 0;
    const int status = wcspih(header.data(), static_cast<int>(cards.size()), WCSHDR_all, 0,
                              &nreject, &nwcs_, &wcs_);
    SKYREG_REQUIRE(status == 0 && nwcs_ >= 1, "solve field: wcslib cannot read the WCS cards");
    const int set_status = wcsset(wcs_);
    SKYREG_REQUIRE(set_status == 0, "solve field: wcsset: " << wcs_errmsg[set_status]);
  }
  ~HeaderWcs() { wcsvfree(&nwcs_, &wcs_); }
  HeaderWcs(const HeaderWcs&) = delete;
  HeaderWcs& operator=(const HeaderWcs&) = delete;

  Eigen::Vector3d Direction(double u_px, double v_px) {
    double pixcrd[2] = {u_px + 1, v_px + 1};  // FITS pixels are 1-based (conventions.md)
    double imgcrd[2], phi, theta, world[2];
    int stat = 0;
    SKYREG_REQUIRE(wcsp2s(wcs_, 1, 2, pixcrd, imgcrd, &phi, &theta, world, &stat) == 0,
                   "solve field: wcsp2s failed at (" << u_px << ", " << v_px << ")");
    const double ra = world[0] * kDegToRad, dec = world[1] * kDegToRad;
    return {std::cos(dec) * std::cos(ra), std::cos(dec) * std::sin(ra), std::sin(dec)};
  }

 private:
  int nwcs_ = 0;
  wcsprm* wcs_ = nullptr;
};

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg;
}

}  // namespace

py::dict FieldOfWcs(const std::vector<std::string>& cards, int width, int height) {
  HeaderWcs wcs(cards);
  const double cu = 0.5 * (width - 1), cv = 0.5 * (height - 1);
  const Eigen::Vector3d c = wcs.Direction(cu, cv);
  const double ra = std::atan2(c.y(), c.x()), dec = std::asin(std::clamp(c.z(), -1.0, 1.0));
  // Local east and north at the centre; tangent-plane (gnomonic) coordinates of a direction.
  const Eigen::Vector3d east(-std::sin(ra), std::cos(ra), 0);
  const Eigen::Vector3d north = c.cross(east);
  auto plane = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector2d(p.dot(east) / p.dot(c), p.dot(north) / p.dot(c));
  };
  // d(east, north)/d(u, v) at the centre by central differences of half a pixel.
  const double h = 0.5;
  Eigen::Matrix2d jacobian;
  jacobian.col(0) = (plane(wcs.Direction(cu + h, cv)) - plane(wcs.Direction(cu - h, cv))) / (2 * h);
  jacobian.col(1) = (plane(wcs.Direction(cu, cv + h)) - plane(wcs.Direction(cu, cv - h))) / (2 * h);
  const double det = jacobian.determinant();
  double orientation_deg = std::atan2(jacobian(0, 1), jacobian(1, 1)) * kRadToDeg;  // +v, N to E
  if (orientation_deg <= -180) orientation_deg += 360;
  py::dict d;
  d["ra_center_deg"] = std::fmod(ra * kRadToDeg + 360.0, 360.0);
  d["dec_center_deg"] = dec * kRadToDeg;
  // Across the pixel edges, through the centre: the outer edges of the first and last pixels.
  d["width_deg"] = AngleDeg(wcs.Direction(-0.5, cv), wcs.Direction(width - 0.5, cv));
  d["height_deg"] = AngleDeg(wcs.Direction(cu, -0.5), wcs.Direction(cu, height - 0.5));
  d["pixscale_arcsec"] = std::sqrt(std::abs(det)) * kRadToDeg * 3600.0;
  d["orientation_deg"] = orientation_deg;
  // The sign of det(CD): +1 the sky as a camera sees it (rows top down, conventions.md), as
  // camera.parity; -1 mirrored.
  d["parity"] = det < 0 ? -1 : 1;
  return d;
}

}  // namespace skyreg::python
