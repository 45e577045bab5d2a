// skyreg/dropin/wcs_info.cc: see wcs_info.h.
#include "skyreg/dropin/wcs_info.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "skyreg/dropin/wcs_sky.h"
#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using dropin_internal::ParsedWcs;
constexpr double kRad = M_PI / 180.0;

double ArcsecBetween(double ra1, double dec1, double ra2, double dec2) {
  // Haversine: accurate at the small separations of neighbouring pixels.
  const double s = std::sin((dec2 - dec1) * kRad / 2), t = std::sin((ra2 - ra1) * kRad / 2);
  const double h = s * s + std::cos(dec1 * kRad) * std::cos(dec2 * kRad) * t * t;
  return 2 * std::asin(std::min(1.0, std::sqrt(h))) / kRad * 3600;
}

std::string Format(const char* format, double x) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, format, x);
  return buffer;
}

// The sexagesimal parts of a non-negative angle in units (hours or degrees), seconds rounded to
// 3 decimals with the carry done (no "60.000").
void Sexagesimal(double value, int* whole, int* minutes, double* seconds) {
  double total_ms = std::round(value * 3600.0 * 1000.0);
  *whole = static_cast<int>(total_ms / 3600000.0);
  total_ms -= *whole * 3600000.0;
  *minutes = static_cast<int>(total_ms / 60000.0);
  total_ms -= *minutes * 60000.0;
  *seconds = total_ms / 1000.0;
}

}  // namespace

std::string RaHmsString(double ra_deg) {
  ra_deg = std::fmod(std::fmod(ra_deg, 360.0) + 360.0, 360.0);
  int h, m;
  double s;
  Sexagesimal(ra_deg / 15.0, &h, &m, &s);
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%02d:%02d:%06.3f", h % 24, m, s);
  return buffer;
}

std::string DecDmsString(double dec_deg) {
  int d, m;
  double s;
  Sexagesimal(std::abs(dec_deg), &d, &m, &s);
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%c%02d:%02d:%06.3f", dec_deg < 0 ? '-' : '+', d, m, s);
  return buffer;
}

FieldInfo FieldInfoFromCards(const std::vector<std::string>& cards, const std::string& what) {
  const ParsedWcs wcs(cards, what);
  FieldInfo f;
  for (int i = 0; i < 2; ++i) {
    f.crpix[i] = wcs.crpix(i);
    f.crval[i] = wcs.crval(i);
    for (int j = 0; j < 2; ++j) f.cd(i, j) = wcs.cd(i, j);
  }
  // IMAGEW/IMAGEH (astrometry.net's), else NAXIS1/NAXIS2.
  auto card_value = [&cards](const std::string& key) {
    for (const std::string& c : cards) {
      if (c.size() > 10 && c.compare(0, key.size(), key) == 0 && c[key.size()] == ' ' && c[8] == '=') {
        try {
          return std::stod(c.substr(10));
        } catch (const std::exception&) {
          return 0.0;
        }
      }
    }
    return 0.0;
  };
  f.imagew = card_value("IMAGEW");
  f.imageh = card_value("IMAGEH");
  if (f.imagew <= 0) f.imagew = card_value("NAXIS1");
  if (f.imageh <= 0) f.imageh = card_value("NAXIS2");
  SKYREG_REQUIRE(f.imagew > 0 && f.imageh > 0, what << ": no IMAGEW/IMAGEH (or NAXIS1/NAXIS2) in the header");
  f.det = f.cd.determinant();
  f.parity = f.det >= 0 ? 1 : -1;
  f.pixscale_arcsec = 3600 * std::sqrt(std::abs(f.det));
  const double p = f.parity;
  f.orientation_deg = -std::atan2(p * f.cd(1, 0) - f.cd(0, 1), p * f.cd(0, 0) + f.cd(1, 1)) / kRad;
  SKYREG_REQUIRE(wcs.ToSky((f.imagew + 1) / 2, (f.imageh + 1) / 2, &f.ra_center_deg, &f.dec_center_deg),
                 what << ": the WCS maps the image centre nowhere");
  f.orientation_center_deg =
      f.orientation_deg + std::atan(std::tan((f.ra_center_deg - f.crval[0]) * kRad) * std::sin(f.crval[1] * kRad)) / kRad;
  f.fieldarea_deg2 = (f.imagew * f.pixscale_arcsec / 3600) * (f.imageh * f.pixscale_arcsec / 3600);
  // Field size through the middle, edge to edge.
  const double minx = 0.5, maxx = f.imagew + 0.5, midx = (minx + maxx) / 2;
  const double miny = 0.5, maxy = f.imageh + 0.5, midy = (miny + maxy) / 2;
  auto through = [&wcs, &what](double x1, double y1, double x2, double y2, double x3, double y3) {
    double r1, d1, r2, d2, r3, d3;
    SKYREG_REQUIRE(wcs.ToSky(x1, y1, &r1, &d1) && wcs.ToSky(x2, y2, &r2, &d2) && wcs.ToSky(x3, y3, &r3, &d3),
                   what << ": the WCS maps the image's edges nowhere");
    return ArcsecBetween(r1, d1, r2, d2) + ArcsecBetween(r2, d2, r3, d3);
  };
  const double w = through(minx, midy, midx, midy, maxx, midy);
  const double h = through(midx, miny, midx, midy, midx, maxy);
  const double scale = std::min(w, h) < 60 ? 1 : std::min(w, h) < 3600 ? 60 : 3600;
  f.fieldunits = scale == 1 ? "arcseconds" : scale == 60 ? "arcminutes" : "degrees";
  f.fieldw = w / scale;
  f.fieldh = h / scale;
  // RA/Dec bounds along the border (RA unwrapped about the centre).
  f.ramin = f.ramax = f.ra_center_deg;
  f.decmin = f.decmax = f.dec_center_deg;
  auto take = [&](double x, double y) {
    double ra, dec;
    if (!wcs.ToSky(x, y, &ra, &dec)) return;
    ra = f.ra_center_deg + std::remainder(ra - f.ra_center_deg, 360.0);
    f.ramin = std::min(f.ramin, ra);
    f.ramax = std::max(f.ramax, ra);
    f.decmin = std::min(f.decmin, dec);
    f.decmax = std::max(f.decmax, dec);
  };
  for (double x = 0.5; x <= f.imagew + 0.5; x += 10) {
    take(x, 0.5);
    take(x, f.imageh + 0.5);
  }
  for (double y = 0.5; y <= f.imageh + 0.5; y += 10) {
    take(0.5, y);
    take(f.imagew + 0.5, y);
  }
  for (const double pole : {90.0, -90.0}) {
    double x, y;
    if (wcs.ToPixel(0, pole, &x, &y) && x >= 0.5 && x <= f.imagew + 0.5 && y >= 0.5 && y <= f.imageh + 0.5) {
      f.ramin = 0;
      f.ramax = 360;
      (pole > 0 ? f.decmax : f.decmin) = pole;
    }
  }
  if (f.ramax - f.ramin < 360) {
    if (f.ramin < 0) { f.ramin += 360; f.ramax += 360; }
    if (f.ramin >= 360) { f.ramin -= 360; f.ramax -= 360; }
  }
  return f;
}

FieldInfo FieldInfoFromFile(const std::string& path) {
  const FitsHeader header = ReadFitsHeader(path, 1);
  std::vector<std::string> cards;
  for (const FitsKeyword& k : header.keywords()) {
    if (k.key.empty() || k.key == "COMMENT" || k.key == "HISTORY" || k.key == "END") continue;
    std::string card = k.key;
    card.resize(8, ' ');
    std::string value = k.value;
    if (k.is_string) {
      std::string quoted = "'";
      for (char c : value) quoted += (c == '\'' ? std::string("''") : std::string(1, c));
      value = quoted + "'";
    }
    card += "= " + value;
    cards.push_back(card.substr(0, 80));
  }
  return FieldInfoFromCards(cards, path);
}

std::vector<std::string> WcsinfoLines(const FieldInfo& f) {
  std::vector<std::string> out;
  auto add = [&out](const std::string& key, const std::string& value) { out.push_back(key + " " + value); };
  const char* g12 = "%.12g";
  add("crpix0", Format(g12, f.crpix[0]));
  add("crpix1", Format(g12, f.crpix[1]));
  add("crval0", Format(g12, f.crval[0]));
  add("crval1", Format(g12, f.crval[1]));
  add("ra_tangent", Format(g12, f.crval[0]));
  add("dec_tangent", Format(g12, f.crval[1]));
  add("pixx_tangent", Format(g12, f.crpix[0]));
  add("pixy_tangent", Format(g12, f.crpix[1]));
  add("imagew", Format(g12, f.imagew));
  add("imageh", Format(g12, f.imageh));
  add("cd11", Format(g12, f.cd(0, 0)));
  add("cd12", Format(g12, f.cd(0, 1)));
  add("cd21", Format(g12, f.cd(1, 0)));
  add("cd22", Format(g12, f.cd(1, 1)));
  add("det", Format(g12, f.det));
  add("parity", std::to_string(f.parity));
  add("pixscale", Format(g12, f.pixscale_arcsec));
  add("orientation", Format("%.8g", f.orientation_deg));
  add("ra_center", Format(g12, f.ra_center_deg));
  add("dec_center", Format(g12, f.dec_center_deg));
  add("orientation_center", Format("%.8g", f.orientation_center_deg));
  int h, m, d, dm;
  double s, ds;
  const double ra = std::fmod(std::fmod(f.ra_center_deg, 360.0) + 360.0, 360.0);
  Sexagesimal(ra / 15, &h, &m, &s);
  Sexagesimal(std::abs(f.dec_center_deg), &d, &dm, &ds);
  add("ra_center_h", std::to_string(h));
  add("ra_center_m", std::to_string(m));
  add("ra_center_s", Format(g12, s));
  add("dec_center_sign", std::to_string(f.dec_center_deg < 0 ? -1 : 1));
  add("dec_center_d", std::to_string(d));
  add("dec_center_m", std::to_string(dm));
  add("dec_center_s", Format(g12, ds));
  add("ra_center_hms", RaHmsString(f.ra_center_deg));
  add("dec_center_dms", DecDmsString(f.dec_center_deg));
  // The Mercator lines (web map tiles): x = RA / 360, y = 1/2 + asinh(tan Dec) / (2 pi), as
  // astrometry.net's wcsinfo prints them (checked against it, dropin/solve_field_test.py).
  auto merc_x = [](double ra_deg) { return ra_deg / 360.0; };
  auto merc_y = [](double dec_deg) { return 0.5 + std::asinh(std::tan(dec_deg * kDegToRad)) / (2.0 * kPi); };
  add("ra_center_merc", Format("%.8f", merc_x(ra)));
  add("dec_center_merc", Format("%.8f", merc_y(f.dec_center_deg)));
  add("fieldarea", Format("%g", f.fieldarea_deg2));
  add("fieldw", Format("%.4g", f.fieldw));
  add("fieldh", Format("%.4g", f.fieldh));
  add("fieldunits", f.fieldunits);
  add("decmin", Format("%g", f.decmin));
  add("decmax", Format("%g", f.decmax));
  add("ramin", Format("%g", f.ramin));
  add("ramax", Format("%g", f.ramax));
  // astrometry.net's names: ra_min_merc is the largest RA's x (x grows westward on the map's
  // left-to-right), dec_min_merc the largest Dec's y.
  const double ra_min_merc = merc_x(f.ramax), ra_max_merc = merc_x(f.ramin);
  const double dec_min_merc = merc_y(f.decmax), dec_max_merc = merc_y(f.decmin);
  add("ra_min_merc", Format("%g", ra_min_merc));
  add("ra_max_merc", Format("%g", ra_max_merc));
  add("dec_min_merc", Format("%g", dec_min_merc));
  add("dec_max_merc", Format("%g", dec_max_merc));
  const double merc_diff = std::max(std::abs(ra_max_merc - ra_min_merc), std::abs(dec_max_merc - dec_min_merc));
  add("merc_diff", Format("%g", merc_diff));
  add("merczoom", std::to_string(merc_diff > 0 ? -static_cast<int>(std::floor(std::log2(merc_diff))) : 0));
  return out;
}

std::vector<std::string> SolveFieldReportLines(const FieldInfo& f) {
  char buffer[256];
  std::vector<std::string> out;
  std::snprintf(buffer, sizeof buffer, "Field center: (RA,Dec) = (%.6f, %.6f) deg.", f.ra_center_deg, f.dec_center_deg);
  out.push_back(buffer);
  out.push_back("Field center: (RA H:M:S, Dec D:M:S) = (" + RaHmsString(f.ra_center_deg) + ", " +
                DecDmsString(f.dec_center_deg) + ").");
  std::snprintf(buffer, sizeof buffer, "Field size: %g x %g %s", f.fieldw, f.fieldh, f.fieldunits.c_str());
  out.push_back(buffer);
  std::snprintf(buffer, sizeof buffer, "Field rotation angle: up is %g degrees E of N", f.orientation_deg);
  out.push_back(buffer);
  out.push_back(std::string("Field parity: ") + (f.det < 0 ? "pos" : "neg"));
  return out;
}

}  // namespace skyreg
