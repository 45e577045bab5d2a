// skyreg/serve/job_products.cc: see job_products.h.
#include "skyreg/serve/job_products.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <optional>

// dropin's wcslib reading of a header (ParsedWcs), the one the .rdls writer and wcsinfo use: serve
// sits above dropin and places its marks the same way every FITS reader would.
#include "skyreg/dropin/wcs_sky.h"
#include "skyreg/image/image_io.h"
#include "skyreg/image/preview.h"
#include "skyreg/sky/observed.h"
#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"

namespace skyreg {

namespace fs = std::filesystem;
using dropin_internal::ParsedWcs;
using nlohmann::json;

namespace {

constexpr double kD2r = M_PI / 180;

double RequireDouble(const FitsHeader& h, const std::string& key, const fs::path& path) {
  const std::optional<double> v = h.GetDouble(key);
  SKYREG_REQUIRE(v && std::isfinite(*v),
                 path.string() << ": keyword " << key << ": expected a number");
  return *v;
}

// SIP coefficients NAME_p_q for p + q <= order into an (order + 1)^2 matrix.
Eigen::MatrixXd SipMatrix(const FitsHeader& h, const std::string& name, int order) {
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(order + 1, order + 1);
  for (int p = 0; p <= order; ++p) {
    for (int q = 0; p + q <= order; ++q) {
      m(p, q) = h.GetDouble(name + "_" + std::to_string(p) + "_" + std::to_string(q)).value_or(0.0);
    }
  }
  return m;
}

// Angular distance (rad) between two (ra, dec) in degrees, through the sky module's unit
// vectors (atan2 of the cross and dot products: exact at small and large angles alike).
double Separation(double ra1, double dec1, double ra2, double dec2) {
  const Eigen::Vector3d a = IcrsFromRaDec(ra1 * kD2r, dec1 * kD2r), b = IcrsFromRaDec(ra2 * kD2r, dec2 * kD2r);
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// The grid step (deg) from a "round" list giving about `target` lines over `span_deg`.
double GridStep(double span_deg, int target) {
  static const double kSteps[] = {
      1.0 / 60, 2.0 / 60, 5.0 / 60, 10.0 / 60, 15.0 / 60, 0.5, 1, 2, 5, 10, 15, 30, 45};
  for (double s : kSteps) {
    if (span_deg / s <= target) return s;
  }
  return 45;
}

bool Inside(double x, double y, int w, int h, double margin) {
  return x >= 0.5 - margin && y >= 0.5 - margin && x <= w + 0.5 + margin && y <= h + 0.5 + margin;
}

// A line of the sky traced through the WCS: points (ra(t), dec(t)) for t in [0, 1], in FITS
// pixels, split where a point has no pixel, lies far outside the image, or jumps (a wrap).
std::vector<std::vector<std::pair<double, double>>> TraceLine(const ParsedWcs& sky,
                                                              int w,
                                                              int h,
                                                              double ra0,
                                                              double dec0,
                                                              double ra1,
                                                              double dec1,
                                                              bool* touches_image) {
  constexpr int kSamples = 400;
  const double margin = 0.1 * std::max(w, h), jump = 0.25 * std::max(w, h);
  std::vector<std::vector<std::pair<double, double>>> out(1);
  for (int k = 0; k <= kSamples; ++k) {
    const double t = static_cast<double>(k) / kSamples;
    double x, y;
    const bool ok = sky.ToPixel(ra0 + t * (ra1 - ra0), dec0 + t * (dec1 - dec0), &x, &y) &&
                    std::isfinite(x) && std::isfinite(y) && Inside(x, y, w, h, margin);
    if (ok && !out.back().empty()) {
      const auto& last = out.back().back();
      if (std::hypot(x - last.first, y - last.second) > jump) out.emplace_back();
    }
    if (!ok) {
      if (!out.back().empty()) out.emplace_back();
      continue;
    }
    out.back().emplace_back(x, y);
    *touches_image = *touches_image || Inside(x, y, w, h, 0);
  }
  std::vector<std::vector<std::pair<double, double>>> kept;
  for (auto& line : out) {
    if (line.size() >= 2) kept.push_back(std::move(line));
  }
  return kept;
}

}  // namespace

WcsSolution ReadWcsFile(const fs::path& path) {
  const FitsHeader h = ReadFitsHeader(path, 1);
  WcsSolution w;
  const std::string ctype1 = h.GetString("CTYPE1").value_or("");
  SKYREG_REQUIRE(
      ctype1.size() >= 8 && ctype1.rfind("RA---", 0) == 0,
      path.string() << ": keyword CTYPE1: expected 'RA---XXX[-SIP]', got '" << ctype1 << "'");
  w.projection = ctype1.substr(5, 3);
  w.width = static_cast<int>(h.GetInt("IMAGEW").value_or(0));
  w.height = static_cast<int>(h.GetInt("IMAGEH").value_or(0));
  SKYREG_REQUIRE(w.width > 0 && w.height > 0,
                 path.string() << ": keywords IMAGEW, IMAGEH: expected the image size");
  w.crpix1 = RequireDouble(h, "CRPIX1", path);
  w.crpix2 = RequireDouble(h, "CRPIX2", path);
  w.crval_ra_deg = RequireDouble(h, "CRVAL1", path);
  w.crval_dec_deg = RequireDouble(h, "CRVAL2", path);
  // WcsSolution::HeaderCards writes wcshdo's PCi_j (CDELT = 1) as CDi_j; wcshdo leaves out
  // elements at their default (PCi_i = 1, PCi_j = 0).
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) {
      w.cd_deg(i, j) = h.GetDouble("CD" + std::to_string(i + 1) + "_" + std::to_string(j + 1))
                           .value_or(i == j ? 1.0 : 0.0);
    }
  }
  for (int m = 0; m <= 20; ++m) {
    const std::optional<double> pv = h.GetDouble("PV2_" + std::to_string(m));
    if (!pv) continue;
    w.pv2.resize(m + 1, 0.0);
    w.pv2[m] = *pv;
  }
  if (ctype1.size() >= 12 && ctype1.substr(8, 4) == "-SIP") {
    w.sip_order = static_cast<int>(h.GetInt("A_ORDER").value_or(0));
    SKYREG_REQUIRE(
        w.sip_order >= 1 && w.sip_order <= 9 && h.GetInt("B_ORDER").value_or(-1) == w.sip_order,
        path.string() << ": keywords A_ORDER, B_ORDER: expected one order 1..9");
    w.sip_a = SipMatrix(h, "A", w.sip_order);
    w.sip_b = SipMatrix(h, "B", w.sip_order);
    w.sip_inverse_order = static_cast<int>(h.GetInt("AP_ORDER").value_or(0));
    if (w.sip_inverse_order > 0) {
      w.sip_ap = SipMatrix(h, "AP", w.sip_inverse_order);
      w.sip_bp = SipMatrix(h, "BP", w.sip_inverse_order);
    }
  }
  w.mjd_obs = h.GetDouble("MJD-OBS").value_or(std::nan(""));
  w.date_obs = h.GetString("DATE-OBS").value_or("");
  // The fit's own words (COMMENT cards after the first, which HeaderCards writes itself).
  bool first = true;
  for (const FitsKeyword& k : h.keywords()) {
    if (k.key != "COMMENT") continue;
    if (first) {
      first = false;
      continue;
    }
    std::string text = k.comment.empty() ? k.value : k.comment;
    while (!text.empty() && text.back() == ' ') text.pop_back();
    w.message += text;
  }
  w.meets_tolerance = true;
  return w;
}

void WriteNewFits(const fs::path& upload,
                  const std::string& kind,
                  const WcsSolution& wcs,
                  const fs::path& out) {
  if (kind == "fits") return AddWcsToFits(upload.string(), out.string(), wcs);
  // TIFF, PNG, JPEG: the image skyreg solved (float luminance, row 0 = FITS row 1, the WCS's
  // own pixels) as a FITS file with the WCS, written whole or not at all (as solve-field's -N).
  const Image image = ReadImage(upload);
  OutputFile output(out, "new FITS file");
  WriteFitsF32(output.temporary(), image);
  AddWcsToFits(output.temporary().string(), output.temporary().string(), wcs);
  output.Commit();
}

ConstellationLines LoadConstellationLines(const Catalog& catalog) {
  ConstellationLines lines;
  const fs::path path = fs::path(catalog.Info().path).parent_path() / "clines.dat";
  std::ifstream in(path);
  if (!in) return lines;
  lines.source = path;
  std::map<long, uint32_t> by_hd;  // the brightest star of each HD number
  for (uint32_t i = 0; i < catalog.size(); ++i) {
    const Star s = catalog[i];
    if (s.id.rfind("HD ", 0) != 0) continue;
    by_hd.emplace(std::strtol(s.id.c_str() + 3, nullptr, 10), i);
  }
  std::string line;
  int cultures = 0;
  std::optional<uint32_t> previous;
  bool previous_known = false;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (line[0] == 'C') {
      if (++cultures > 1) break;  // the first culture only
      continue;
    }
    if (line[0] != 'M' && line[0] != 'D') continue;
    const long hd = std::strtol(line.c_str() + 1, nullptr, 10);
    const auto it = by_hd.find(hd);
    const std::optional<uint32_t> here =
        it == by_hd.end() ? std::nullopt : std::optional<uint32_t>(it->second);
    if (line[0] == 'D' && previous_known) {
      if (previous && here) {
        lines.segments.emplace_back(*previous, *here);
      } else {
        ++lines.unmatched;
      }
    }
    previous = here;
    previous_known = true;
  }
  return lines;
}

void AnnotatedDisplayOptions::Check() const {
  SKYREG_REQUIRE(max_side_px >= 16 && max_side_px <= 1000000,
                 "annotated display: max_side_px must be 16..1000000");
  SKYREG_REQUIRE(named_count_max >= 0, "annotated display: named_count_max must be >= 0");
  SKYREG_REQUIRE(grid_lines_target >= 1 && grid_lines_target <= 100,
                 "annotated display: grid_lines_target must be 1..100");
  SKYREG_REQUIRE(deep_sky_count_max >= 0, "annotated display: deep_sky_count_max must be >= 0");
}

std::vector<std::string> DeepSkyNames(const DeepSkyObject& object) {
  std::vector<std::string> out;
  for (const std::string& n : object.names) {
    const bool designation = n.rfind("M ", 0) == 0 || n.rfind("NGC ", 0) == 0 || n.rfind("IC ", 0) == 0;
    const bool common = std::none_of(n.begin(), n.end(), [](char c) { return c >= '0' && c <= '9'; });
    if (designation || common) out.push_back(n);
  }
  if (out.empty() && !object.names.empty()) out.push_back(object.names.front());
  return out;
}

JobField::JobField(const WcsSolution& wcs)
    : sky(std::make_unique<ParsedWcs>(wcs.HeaderCards(), "job WCS")), width(wcs.width), height(wcs.height) {
  const int w = width, h = height;
  SKYREG_REQUIRE(sky->ToSky((w + 1) / 2.0, (h + 1) / 2.0, &ra0_deg, &dec0_deg),
                 "job WCS: maps the image centre nowhere");
  // The grid, RA unwrapped about the centre.
  dec_lo_deg = dec_hi_deg = dec0_deg;
  for (int j = 0; j <= 32; ++j) {
    for (int i = 0; i <= 32; ++i) {
      double ra, dec;
      if (!sky->ToSky(0.5 + w * i / 32.0, 0.5 + h * j / 32.0, &ra, &dec)) continue;
      radius_rad = std::max(radius_rad, Separation(ra, dec, ra0_deg, dec0_deg));
      const double dra = std::remainder(ra - ra0_deg, 360.0);
      ra_lo_deg = std::min(ra_lo_deg, dra);
      ra_hi_deg = std::max(ra_hi_deg, dra);
      dec_lo_deg = std::min(dec_lo_deg, dec);
      dec_hi_deg = std::max(dec_hi_deg, dec);
    }
  }
  double x, y;
  for (double pole : {90.0, -90.0}) {
    if (sky->ToPixel(0, pole, &x, &y) && Inside(x, y, w, h, 0)) {
      ra_lo_deg = -180;
      ra_hi_deg = 180;
      (pole > 0 ? dec_hi_deg : dec_lo_deg) = pole;
    }
  }
  scale_arcsec = std::sqrt(std::fabs(wcs.cd_deg.determinant())) * 3600.0;
  // The edge, its points at most a pixel apart (at most 8192 a side: the refinement does the
  // rest).
  for (int side = 0; side < 4; ++side) {
    const int length = side < 2 ? w : h;
    const int steps = std::clamp(length, 1, 8192);
    edge_step_px_[side] = static_cast<double>(length) / steps;
    for (int k = 0; k <= steps; ++k) {
      const double t = 0.5 + edge_step_px_[side] * k;
      const Eigen::Vector2d p = EdgePixel(side, t);
      double ra, dec;
      if (sky->ToSky(p.x(), p.y(), &ra, &dec)) edge_.push_back({side, t, IcrsFromRaDec(ra * kD2r, dec * kD2r)});
    }
  }
}

JobField::~JobField() = default;

Eigen::Vector2d JobField::EdgePixel(int side, double t) const {
  switch (side) {
    case 0:
      return {t, 0.5};
    case 1:
      return {t, height + 0.5};
    case 2:
      return {0.5, t};
    default:
      return {width + 0.5, t};
  }
}

double JobField::DistanceToEdgeRad(double ra_deg, double dec_deg) const {
  const Eigen::Vector3d to = IcrsFromRaDec(ra_deg * kD2r, dec_deg * kD2r);
  // Each side's nearest point (a corner is on two sides).
  const EdgePoint* nearest[4] = {nullptr, nullptr, nullptr, nullptr};
  for (const EdgePoint& e : edge_) {
    const EdgePoint*& n = nearest[e.side];
    if (!n || e.dir.dot(to) > n->dir.dot(to)) n = &e;
  }
  double best = M_PI;  // M_PI: no point of the edge is on the sky
  for (const EdgePoint* n : nearest) {
    if (!n) continue;
    best = std::min(best, std::atan2(n->dir.cross(to).norm(), n->dir.dot(to)));
    auto distance = [&](double t) {
      const Eigen::Vector2d p = EdgePixel(n->side, t);
      double ra, dec;
      return sky->ToSky(p.x(), p.y(), &ra, &dec) ? Separation(ra, dec, ra_deg, dec_deg) : M_PI;
    };
    // The side's minimum lies within a step of its nearest point (a point's distance along a
    // straight run of pixels has one minimum): golden section there.
    const double step = edge_step_px_[n->side];
    const double end = 0.5 + (n->side < 2 ? width : height);
    double a = std::max(0.5, n->t - step), b = std::min(end, n->t + step);
    const double g = (std::sqrt(5.0) - 1) / 2;
    double c = b - g * (b - a), d = a + g * (b - a);
    double fc = distance(c), fd = distance(d);
    while (b - a > 1e-6) {
      if (fc < fd) {
        b = d;
        d = c;
        fd = fc;
        c = b - g * (b - a);
        fc = distance(c);
      } else {
        a = c;
        c = d;
        fc = fd;
        d = a + g * (b - a);
        fd = distance(d);
      }
    }
    best = std::min({best, fc, fd});
  }
  return best;
}

std::vector<AnnotationPlan::DeepSky> DeepSkyInField(const JobField& field,
                                                    const std::vector<DeepSkyObject>& deep_sky,
                                                    int count_max) {
  std::vector<AnnotationPlan::DeepSky> out;
  if (deep_sky.empty() || count_max <= 0) return out;
  for (const DeepSkyObject& o : deep_sky) {
    if (static_cast<int>(out.size()) >= count_max) break;
    // Half the major axis: how far the object reaches from its centre.
    const double reach_rad =
        std::isfinite(o.major_arcmin) && o.major_arcmin > 0 ? o.major_arcmin / 120.0 * kD2r : 0;
    // Objects beyond the field's radius by more than their reach are not tried.
    const double from_centre = Separation(o.ra_deg, o.dec_deg, field.ra0_deg, field.dec0_deg);
    if (from_centre > std::min(field.radius_rad * 1.05 + 0.001 + reach_rad, M_PI / 2)) continue;
    double x, y;
    if (!field.sky->ToPixel(o.ra_deg, o.dec_deg, &x, &y)) continue;
    if (!Inside(x, y, field.width, field.height, 0) &&
        !(reach_rad > 0 && field.DistanceToEdgeRad(o.ra_deg, o.dec_deg) <= reach_rad)) {
      continue;
    }
    const double radius_px = reach_rad > 0 && field.scale_arcsec > 0 ? 30.0 * o.major_arcmin / field.scale_arcsec : 0;
    out.push_back({o.catalog, DeepSkyNames(o), o.mag, o.ra_deg, o.dec_deg, x, y, radius_px});
  }
  return out;
}

AnnotationPlan PlanAnnotations(const WcsSolution& wcs,
                               const Catalog& catalog,
                               const ConstellationLines& lines,
                               const fs::path& corr_path,
                               const AnnotatedDisplayOptions& options,
                               const std::vector<DeepSkyObject>& deep_sky) {
  options.Check();
  AnnotationPlan plan;
  const JobField field(wcs);
  const ParsedWcs& sky = *field.sky;
  const int w = wcs.width, h = wcs.height;
  plan.width = w;
  plan.height = h;
  const double ra0 = field.ra0_deg, dec0 = field.dec0_deg, radius_rad = field.radius_rad;
  const double ra_lo = field.ra_lo_deg, ra_hi = field.ra_hi_deg, dec_lo = field.dec_lo_deg,
               dec_hi = field.dec_hi_deg;
  double x, y;
  const double epoch_jyear =
      std::isfinite(wcs.mjd_obs) ? 2000.0 + (wcs.mjd_obs - 51544.5) / 365.25 : 2000.0;

  // Named stars, brightest first.
  for (uint32_t i : catalog.Cone(ra0 * kD2r,
                                 dec0 * kD2r,
                                 std::min(radius_rad * 1.05 + 0.001, M_PI),
                                 options.named_mag_max)) {
    if (static_cast<int>(plan.named.size()) >= options.named_count_max) break;
    Star star = catalog[i];
    if (star.name.empty()) continue;
    star = PropagateStar(star, epoch_jyear);
    const double ra = star.ra_rad / kD2r, dec = star.dec_rad / kD2r;
    if (!sky.ToPixel(ra, dec, &x, &y) || !Inside(x, y, w, h, 0)) continue;
    plan.named.push_back({i, star.name, star.id, star.mag, ra, dec, x, y});
  }

  plan.deep_sky = DeepSkyInField(field, deep_sky, options.deep_sky_count_max);

  // The grid: round steps giving about grid_lines_target lines over the field's extent.
  plan.dec_step_deg = GridStep(dec_hi - dec_lo, options.grid_lines_target);
  plan.ra_step_deg = GridStep(ra_hi - ra_lo, options.grid_lines_target);
  const double dec_a = std::max(-90.0, dec_lo - plan.dec_step_deg),
               dec_b = std::min(90.0, dec_hi + plan.dec_step_deg);
  const double ra_first = std::floor((ra0 + ra_lo) / plan.ra_step_deg) * plan.ra_step_deg;
  const int n_ra =
      std::min(100, static_cast<int>(std::ceil((ra_hi - ra_lo) / plan.ra_step_deg)) + 1);
  for (int k = 0; k <= n_ra; ++k) {
    const double ra = ra_first + k * plan.ra_step_deg;
    if (k > 0 && ra - ra_first >= 360 - 1e-9) break;
    bool touches = false;
    auto polylines = TraceLine(sky, w, h, ra, dec_a, ra, dec_b, &touches);
    if (!touches) continue;
    plan.grid.push_back(
        {true, std::fmod(std::fmod(ra, 360.0) + 360.0, 360.0), std::move(polylines)});
  }
  for (double dec = std::ceil(dec_a / plan.dec_step_deg) * plan.dec_step_deg; dec <= dec_b + 1e-9;
       dec += plan.dec_step_deg) {
    if (std::fabs(dec) >= 90 - 1e-9) continue;
    bool touches = false;
    // RA traced in at most 90-degree pieces (so the straight parameter stays on the short way).
    std::vector<std::vector<std::pair<double, double>>> polylines;
    const double a = ra0 + ra_lo - plan.ra_step_deg, b = ra0 + ra_hi + plan.ra_step_deg;
    const int pieces = std::max(1, static_cast<int>(std::ceil((b - a) / 90)));
    for (int p = 0; p < pieces; ++p) {
      for (auto& line : TraceLine(sky,
                                  w,
                                  h,
                                  a + (b - a) * p / pieces,
                                  dec,
                                  a + (b - a) * (p + 1) / pieces,
                                  dec,
                                  &touches)) {
        polylines.push_back(std::move(line));
      }
    }
    if (!touches) continue;
    plan.grid.push_back(
        {false, std::round(dec / plan.dec_step_deg) * plan.dec_step_deg, std::move(polylines)});
  }

  // Constellation segments with an end in the image.
  plan.constellation_source = lines.source.string();
  plan.constellation_known = lines.segments.size();
  plan.constellation_unmatched = lines.unmatched;
  for (const auto& [a, b] : lines.segments) {
    if (Separation(catalog.ra_rad(a) / kD2r, catalog.dec_rad(a) / kD2r, ra0, dec0) >
            radius_rad + 0.6 &&
        Separation(catalog.ra_rad(b) / kD2r, catalog.dec_rad(b) / kD2r, ra0, dec0) >
            radius_rad + 0.6) {
      continue;  // both ends far outside (0.6 rad: segments are shorter than ~35 deg)
    }
    const Star sa = PropagateStar(catalog[a], epoch_jyear),
               sb = PropagateStar(catalog[b], epoch_jyear);
    double xa, ya, xb, yb;
    if (!sky.ToPixel(sa.ra_rad / kD2r, sa.dec_rad / kD2r, &xa, &ya) ||
        !sky.ToPixel(sb.ra_rad / kD2r, sb.dec_rad / kD2r, &xb, &yb)) {
      continue;
    }
    // A tangent projection sends stars behind it to wrong places: both ends within 90 deg.
    if (Separation(sa.ra_rad / kD2r, sa.dec_rad / kD2r, ra0, dec0) > M_PI / 2 ||
        Separation(sb.ra_rad / kD2r, sb.dec_rad / kD2r, ra0, dec0) > M_PI / 2) {
      continue;
    }
    if (!Inside(xa, ya, w, h, 0) && !Inside(xb, yb, w, h, 0)) continue;
    plan.constellation_segments.push_back({xa, ya, xb, yb});
  }

  std::error_code ec;
  if (!corr_path.empty() && fs::exists(corr_path, ec)) {
    const std::vector<double> fx = ReadFitsColumn(corr_path, 2, "field_x", 1000000);
    const std::vector<double> fy = ReadFitsColumn(corr_path, 2, "field_y", 1000000);
    for (size_t i = 0; i < fx.size() && i < fy.size(); ++i) plan.matched.emplace_back(fx[i], fy[i]);
  }
  return plan;
}

json AnnotationsJson(const AnnotationPlan& plan) {
  json annotations = json::array();
  for (const AnnotationPlan::NamedStar& s : plan.named) {
    json names = json::array({s.name});
    if (!s.id.empty()) names.push_back(s.id);
    annotations.push_back({{"type", "bright"},
                           {"names", names},
                           {"pixelx", s.x},
                           {"pixely", s.y},
                           {"radius", 0.0},
                           {"vmag", s.mag},
                           {"ra", s.ra_deg},
                           {"dec", s.dec_deg}});
  }
  for (const AnnotationPlan::DeepSky& d : plan.deep_sky) {
    annotations.push_back({{"type", d.catalog},
                           {"names", d.names},
                           {"pixelx", d.x},
                           {"pixely", d.y},
                           {"radius", d.radius_px},
                           {"vmag", std::isfinite(d.mag) ? json(d.mag) : json(nullptr)},
                           {"ra", d.ra_deg},
                           {"dec", d.dec_deg}});
  }
  std::vector<double> ra_deg, dec_deg;
  for (const AnnotationPlan::GridLine& g : plan.grid)
    (g.constant_ra ? ra_deg : dec_deg).push_back(g.value_deg);
  return {{"annotations", annotations},
          {"grid",
           {{"ra_step_deg", plan.ra_step_deg},
            {"dec_step_deg", plan.dec_step_deg},
            {"ra_deg", ra_deg},
            {"dec_deg", dec_deg}}},
          {"constellation_lines", plan.constellation_segments},
          {"constellation_figures",
           {{"source", plan.constellation_source},
            {"segments", plan.constellation_known},
            {"unmatched", plan.constellation_unmatched}}}};
}

void WriteAnnotatedDisplay(const fs::path& upload,
                           const AnnotationPlan& plan,
                           const fs::path& out,
                           const AnnotatedDisplayOptions& options) {
  options.Check();
  const Image image = ReadImage(upload);
  SKYREG_REQUIRE(image.width == plan.width && image.height == plan.height,
                 upload.string() << ": the image is " << image.width << " x " << image.height
                                 << ", its WCS is for " << plan.width << " x " << plan.height);
  const int bin = std::max(
      1, (std::max(image.width, image.height) + options.max_side_px - 1) / options.max_side_px);
  PreviewOptions preview;
  preview.bin = bin;
  Overlay overlay(AsinhPreview(image, preview), bin);
  // Sizes in display pixels, times bin (the overlay draws in image pixels).
  const double s = bin;
  // FITS 1-based -> skyreg 0-based pixels.
  auto line = [&](double x0, double y0, double x1, double y1, OverlayColor c, double width) {
    overlay.Line(x0 - 1, y0 - 1, x1 - 1, y1 - 1, c, width * s);
  };
  constexpr OverlayColor kGrid{0.3, 0.5, 1.0};
  constexpr OverlayColor kFigure{1.0, 0.65, 0.15};
  constexpr OverlayColor kWhite{1.0, 1.0, 1.0};
  // The grid, each line labelled with its value where it first runs inside the image.
  for (const AnnotationPlan::GridLine& g : plan.grid) {
    for (const auto& p : g.pieces) {
      for (size_t i = 1; i < p.size(); ++i)
        line(p[i - 1].first, p[i - 1].second, p[i].first, p[i].second, kGrid, 1.5);
    }
  }
  for (const AnnotationPlan::GridLine& g : plan.grid) {
    const double step = g.constant_ra ? plan.ra_step_deg : plan.dec_step_deg;
    char text[48];
    std::snprintf(text,
                  sizeof text,
                  "%s %.*f",
                  g.constant_ra ? "RA" : "Dec",
                  step >= 1      ? 0
                  : step >= 0.25 ? 2
                                 : 3,
                  g.value_deg);
    // Where the label reads inside the picture: a Dec line's leftmost point, an RA line's
    // lowest, at least `inset` from the edges (text runs right and up from there).
    const double inset = 10 * s;
    std::optional<std::pair<double, double>> at;
    for (const auto& p : g.pieces) {
      for (const auto& [px, py] : p) {
        if (px > plan.width + 0.5 - 70 * s || py < 0.5 + 14 * s ||
            !Inside(px, py, plan.width, plan.height, -inset))
          continue;
        if (!at || (g.constant_ra ? py > at->second : px < at->first)) at = std::make_pair(px, py);
      }
    }
    if (at) overlay.Label(at->first - 1 + 3 * s, at->second - 1 - 3 * s, text, kGrid, 11.0 * s);
  }
  for (const auto& seg : plan.constellation_segments)
    line(seg[0], seg[1], seg[2], seg[3], kFigure, 1.5);
  for (const auto& [mx, my] : plan.matched)
    overlay.Circle(mx - 1, my - 1, 6 * s, kOverlayGreen, 1.2 * s);
  constexpr OverlayColor kDeepSky{0.95, 0.45, 0.95};
  for (const AnnotationPlan::DeepSky& d : plan.deep_sky) {
    overlay.Circle(d.x - 1, d.y - 1, std::max(d.radius_px, 8 * s), kDeepSky, 1.2 * s);
    if (!d.names.empty()) {
      overlay.Label(d.x - 1 + std::max(d.radius_px, 8 * s) * 0.7 + 2 * s, d.y - 1 - std::max(d.radius_px, 8 * s) * 0.7,
                    d.names.front(), kDeepSky, 11.0 * s);
    }
  }
  for (const AnnotationPlan::NamedStar& n : plan.named) {
    overlay.Cross(n.x - 1, n.y - 1, 5 * s, kWhite, 1.2 * s);
    overlay.Label(n.x - 1 + 7 * s, n.y - 1 + 14 * s, n.name, kWhite, 12.0 * s);
  }
  OutputFile output(out, "annotated display");
  overlay.WritePng(output.temporary());
  output.Commit();
}

}  // namespace skyreg
