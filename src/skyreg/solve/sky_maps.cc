#include "skyreg/solve/sky_maps.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "skyreg/image/image_io.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/error.h"
#include "skyreg/util/threads.h"
#include "skyreg/util/units.h"

namespace skyreg {

void SkyMapsOptions::Check() const {
  SKYREG_REQUIRE(threads >= 0 && threads <= 4096,
                 "sky maps: threads must be in [0, 4096], got " << threads);
}

SkyDirection SkyDirectionOf(const SolveResult& result) {
  SKYREG_REQUIRE(result.solved, "the sky direction of a pixel needs a solved image");
  if (result.has_horizontal) {
    const SolveHints& h = result.hints;
    SKYREG_CHECK(h.site && h.time, "horizontal solution without site/time");
    return SkyDirection::Horizontal(result.cam_from_enu,
                                    ObservedFrame(*h.site, *h.time, h.weather, h.earth_orientation));
  }
  return SkyDirection::SkyFrame(result.cam_from_icrs, result.plane_correction);
}

namespace {

double Wrap360(double deg) {
  if (deg >= 0 && deg < 360.0) return deg;  // the usual case, without fmod
  double d = std::fmod(deg, 360.0);
  if (d < 0) d += 360.0;
  return d >= 360.0 ? 0.0 : d;
}

// ERFA's refraction as a table of the observed elevation (why a table: refraction depends on
// the elevation alone, and ObservedToIcrs inverts ERFA's eraAtioq by fixed-point steps that
// cost several ERFA calls per pixel). Nodes are unrefracted elevations h; their observed
// elevation is ERFA's own: the frame's IcrsToObserved of the no-refraction frame's
// ObservedToIcrs of (0, h), which share every other term. Between nodes the shift (unrefracted
// minus observed) is interpolated by the cubic through the four nearest nodes (Lagrange) in
// the observed elevation. The spacing follows the shift's fourth derivative (~24 A / h^5 for
// dz = A tan z near the horizon): 0.003 deg (h / 2 deg)^1.25 from 2 deg up (at most 0.25 deg),
// 0.003 deg from -1 to 2 deg, 0.02 deg below, so the interpolation error stays near 1e-10 rad
// (sky_maps_test measures the maps against ObservedToIcrs). ERFA freezes its zenith distance
// below sin h = 0.05 (eraAtioq's SELMIN), a kink: it is a node, and no cubic spans it. Below
// the table (lowest_deg) the maps call ERFA per pixel.
class Unrefraction {
 public:
  static constexpr double kLowestDeg = -10;

  // The table over the unrefracted elevations [lowest_deg, highest_deg] (clipped to
  // [kLowestDeg, 90]).
  Unrefraction(const ObservedFrame& frame, double lowest_deg, double highest_deg, int threads) {
    const double kink_deg = std::asin(0.05) * kRadToDeg;
    // At least a degree; a range that reaches the kink covers a few nodes on either side.
    lowest_deg = std::clamp(lowest_deg, kLowestDeg, 89.0);
    highest_deg = std::clamp(highest_deg, lowest_deg + 1.0, 90.0);
    if (lowest_deg < kink_deg + 0.1 && highest_deg > kink_deg - 0.02) {
      lowest_deg = std::max(kLowestDeg, std::min(lowest_deg, kink_deg - 0.02));
      highest_deg = std::max(highest_deg, kink_deg + 0.1);
    }
    std::vector<double> nodes_deg;
    bool kink_done = false;
    for (double h = lowest_deg;;) {
      if (!kink_done && h >= kink_deg) {
        if (h > kink_deg && kink_deg > lowest_deg) nodes_deg.push_back(kink_deg);
        kink_done = true;
      }
      nodes_deg.push_back(h);
      if (h >= highest_deg) break;
      const double step = h < -1 ? 0.02 : h < 2 ? 0.003 : std::min(0.25, 0.003 * std::pow(h / 2, 1.25));
      h = std::min(h + step, highest_deg);
    }
    Weather dry = frame.weather();
    dry.pressure_hpa = 0;
    const ObservedFrame unrefracted(frame.site(), frame.time(), dry, frame.earth_orientation());
    std::vector<double> observed(nodes_deg.size());
    ParallelFor(static_cast<long long>(nodes_deg.size()), threads, [&](long long begin, long long end, int) {
      for (long long i = begin; i < end; ++i) {
        if (nodes_deg[i] >= 90.0) {
          observed[i] = 0.5 * M_PI;  // the zenith is not refracted
          continue;
        }
        const RaDec icrs = unrefracted.ObservedToIcrs(0.0, nodes_deg[i] * kDegToRad);
        observed[i] = frame.IcrsToObserved(icrs.ra_rad, icrs.dec_rad).el_rad;
      }
    });
    // Keep the nodes from the top down while the observed elevation falls strictly (below the
    // horizon ERFA's frozen correction could fold the map, and the inverse would be ambiguous).
    size_t first = nodes_deg.size() - 1;
    while (first > 0 && observed[first - 1] < observed[first]) --first;
    for (size_t i = first; i < nodes_deg.size(); ++i) {
      observed_rad_.push_back(observed[i]);
      shift_rad_.push_back(nodes_deg[i] * kDegToRad - observed[i]);
      if (std::abs(nodes_deg[i] - kink_deg) < 1e-12) kink_ = observed_rad_.size() - 1;
    }
    if (kink_ > 0 && kink_ < 3) {  // too few nodes left below the kink for a cubic: drop them
      observed_rad_.erase(observed_rad_.begin(), observed_rad_.begin() + kink_);
      shift_rad_.erase(shift_rad_.begin(), shift_rad_.begin() + kink_);
      kink_ = 0;
    }
  }

  // The unrefracted elevation minus the observed one; false outside the table.
  bool Shift(double el_obs_rad, double* shift_rad) const {
    const size_t n = observed_rad_.size();
    if (n < 4 || !(el_obs_rad >= observed_rad_.front() && el_obs_rad <= observed_rad_.back())) return false;
    // Interval [i, i + 1]; the stencil i - 1 .. i + 2, moved to stay on one side of the kink.
    size_t i = std::upper_bound(observed_rad_.begin(), observed_rad_.end(), el_obs_rad) - observed_rad_.begin();
    i = std::min(std::max<size_t>(i, 1), n - 1) - 1;
    size_t lo = 0, hi = n - 1;  // the smooth piece holding the interval
    if (kink_ > 0 && kink_ < n - 1) (i < kink_ ? hi : lo) = kink_;
    const size_t s = std::clamp<size_t>(i == 0 ? 0 : i - 1, lo, hi - 3);
    double sum = 0;
    for (size_t a = s; a < s + 4; ++a) {
      double w = 1;
      for (size_t b = s; b < s + 4; ++b) {
        if (b != a) w *= (el_obs_rad - observed_rad_[b]) / (observed_rad_[a] - observed_rad_[b]);
      }
      sum += w * shift_rad_[a];
    }
    *shift_rad = sum;
    return true;
  }

 private:
  std::vector<double> observed_rad_;  // increasing
  std::vector<double> shift_rad_;
  size_t kink_ = 0;  // index of the kink node, 0 when the table has none inside
};

// The fast astrometric ICRS of an observed direction: the refraction undone by the table (a
// rotation by the shift in the vertical plane), then the frame's rigid ICRS <- ENU rotation
// (ObservedFrame::EnuFromIcrsRotation: Earth rotation, polar motion, precession-nutation). What
// it leaves out, aberration and light deflection (<= 20.5" + 1.75"), is a smooth field the maps
// interpolate from exact values on a grid.
class RigidSky {
 public:
  // The table covers the unrefracted elevations [lowest_deg, highest_deg].
  RigidSky(const ObservedFrame& frame, double lowest_deg, double highest_deg, int threads)
      : refraction_on_(frame.weather().RefractionOn()),
        icrs_from_enu_(frame.EnuFromIcrsRotation().transpose()) {
    if (refraction_on_) table_.emplace(frame, lowest_deg, highest_deg, threads);
  }

  // false where the table does not reach (far below the horizon). `horizontal`: the length of
  // enu's horizontal part.
  bool Icrs(const Eigen::Vector3d& enu, double el_obs_rad, double horizontal, Eigen::Vector3d* icrs) const {
    if (!refraction_on_) {
      *icrs = icrs_from_enu_ * enu;
      return true;
    }
    double shift = 0;
    if (!table_->Shift(el_obs_rad, &shift)) return false;
    if (!(horizontal > 1e-12)) {  // the zenith or nadir: no vertical plane, no refraction
      *icrs = icrs_from_enu_ * enu;
      return true;
    }
    // Rotate toward the zenith by `shift` (|shift| < 0.02 rad): d cos s + t sin s with t the
    // unit tangent toward the zenith. Taylor series to s^7 (error < s^8 / 8! < 1e-18).
    const Eigen::Vector3d toward_zenith(-enu.x() * enu.z() / horizontal, -enu.y() * enu.z() / horizontal,
                                        horizontal);
    const double s2 = shift * shift;
    const double cos_s = 1 - s2 / 2 * (1 - s2 / 12 * (1 - s2 / 30));
    const double sin_s = shift * (1 - s2 / 6 * (1 - s2 / 20 * (1 - s2 / 42)));
    *icrs = icrs_from_enu_ * (cos_s * enu + sin_s * toward_zenith);
    return true;
  }

 private:
  bool refraction_on_;
  Eigen::Matrix3d icrs_from_enu_;
  std::optional<Unrefraction> table_;
};

// The exact nodes' grid spacing, n pixels of s radians (the central pixel scale). The bilinear
// error of a field of curvature ~1e-4 rad / rad^2 (aberration's 20.5") over a cell of n s
// radians is ~(n s)^2 / 8 1e-4 rad, i.e. n^2 s 1.25e-5 pixels: n = sqrt(kDesignPx / (1.25e-5 s))
// keeps it near kDesignPx (17 px for a 1024 px all-sky camera, 28 for a 1 mrad pixel, at most
// 64 for narrow fields, at least 8); sky_maps_test measures it.
constexpr double kDesignPx = 1e-5;
// A cell is interpolated only when its centre pixel is within this of ERFA's direction.
constexpr double kCheckPx = 5e-5;

int CellPx(const Intrinsics& k) {
  const double n = std::sqrt(kDesignPx / (1.25e-5 * k.PixelScaleRad()));
  return static_cast<int>(std::clamp(std::floor(n), 8.0, 64.0));
}

// Azimuth / elevation of a unit ENU vector as AzElFromEnu gives them (to rounding), with
// sqrt instead of hypot (no overflow to guard against for a unit vector; hypot costs 5 % of
// the maps); `horizontal` receives the length of the horizontal part.
AzEl AzElOfUnit(const Eigen::Vector3d& enu, double* horizontal) {
  *horizontal = std::sqrt(enu.x() * enu.x() + enu.y() * enu.y());
  AzEl out;
  if (*horizontal > 0) {
    out.az_rad = std::atan2(enu.x(), enu.y());
    if (out.az_rad < 0) out.az_rad += 2 * M_PI;
  }
  out.el_rad = std::atan2(enu.z(), *horizontal);
  return out;
}

// RA / Dec of a unit ICRS vector (as RaDecFromIcrs; the RA is wrapped by Wrap360 later).
RaDec RaDecOfUnit(const Eigen::Vector3d& icrs) {
  const double equatorial = std::sqrt(icrs.x() * icrs.x() + icrs.y() * icrs.y());
  return RaDec{equatorial > 0 ? std::atan2(icrs.y(), icrs.x()) : 0.0, std::atan2(icrs.z(), equatorial)};
}

// One pixel's maps (AZ / EL only with az_el); NaN with neither.
void Store(SkyMaps* maps, size_t i, const AzEl* az_el, const RaDec* radec) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (maps->has_horizontal) {
    maps->az_deg[i] = az_el ? Wrap360(az_el->az_rad * kRadToDeg) : nan;
    maps->el_deg[i] = az_el ? az_el->el_rad * kRadToDeg : nan;
  }
  maps->ra_deg[i] = radec ? Wrap360(radec->ra_rad * kRadToDeg) : nan;
  maps->dec_deg[i] = radec ? radec->dec_rad * kRadToDeg : nan;
}

}  // namespace

SkyMaps ComputeSkyMaps(const SolveResult& result, const SkyMapsOptions& options) {
  options.Check();
  SKYREG_REQUIRE(result.solved, "sky maps need a solved image");
  const Intrinsics& k = result.intrinsics;
  const SkyDirection sky = SkyDirectionOf(result);
  SkyMaps maps;
  maps.width = k.width;
  maps.height = k.height;
  maps.has_horizontal = sky.horizontal();
  const size_t n = static_cast<size_t>(k.width) * k.height;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  // Huge-page buffers, not filled here: every pixel is written below, once.
  maps.ra_deg.resize(n);
  maps.dec_deg.resize(n);
  if (maps.has_horizontal) {
    maps.az_deg.resize(n);
    maps.el_deg.resize(n);
  }
  const int threads = ClampThreads(options.threads);
  std::vector<long long> defined(k.height, 0), above(k.height, 0), by_erfa(k.height, 0);

  if (!sky.horizontal()) {
    // A sky-frame solve: no ERFA per pixel, every pixel exactly.
    ParallelForEach(k.height, threads, [&](int v) {
      for (int u = 0; u < k.width; ++u) {
        const size_t i = static_cast<size_t>(v) * k.width + u;
        const Eigen::Vector2d uv(u, v);
        const Eigen::Vector3d ray = k.IsInImage(uv) ? k.CamFromImg(uv) : Eigen::Vector3d::Constant(nan);
        const RaDec radec = ray.allFinite() ? sky.IcrsOfRay(ray) : RaDec{nan, nan};
        const bool known = std::isfinite(radec.ra_rad);
        Store(&maps, i, nullptr, known ? &radec : nullptr);
        defined[v] += known;
      }
    });
  } else {
    auto exact = [&](const AzEl& az_el) {
      const RaDec radec = sky.IcrsOfObserved(az_el);
      return IcrsFromRaDec(radec.ra_rad, radec.dec_rad);
    };
    // The exact directions at the grid nodes, which need a ray but not the usable frame (a
    // node beyond a fisheye's circle still bounds the cells inside it).
    const int cell_px = CellPx(k);
    const int nu = (k.width - 1 + cell_px - 1) / cell_px + 1, nv = (k.height - 1 + cell_px - 1) / cell_px + 1;
    auto node_u = [&](int i) { return std::min(i * cell_px, k.width - 1); };
    auto node_v = [&](int j) { return std::min(j * cell_px, k.height - 1); };
    const size_t n_nodes = static_cast<size_t>(nu) * nv;
    std::vector<Eigen::Vector3d> node_enu(n_nodes, Eigen::Vector3d::Constant(nan));
    std::vector<Eigen::Vector3d> node_icrs(n_nodes, Eigen::Vector3d::Constant(nan));
    ParallelForEach(nv, threads, [&](int j) {
      for (int i = 0; i < nu; ++i) {
        const Eigen::Vector3d ray = k.CamFromImg(Eigen::Vector2d(node_u(i), node_v(j)));
        if (!ray.allFinite()) continue;
        node_enu[j * nu + i] = sky.EnuOfRay(ray);
        node_icrs[j * nu + i] = exact(AzElFromEnu(node_enu[j * nu + i]));
      }
    });
    // The refraction table over the nodes' elevations, widened by the largest angle between
    // neighbouring nodes (how far a pixel of a cell can lie from its corners) and a degree.
    double lowest_rad = M_PI, highest_rad = -M_PI, spacing_rad = 0;
    for (int j = 0; j < nv; ++j) {
      for (int i = 0; i < nu; ++i) {
        const Eigen::Vector3d& d = node_enu[j * nu + i];
        if (!d.allFinite()) continue;
        const double el = AzElFromEnu(d).el_rad;
        lowest_rad = std::min(lowest_rad, el);
        highest_rad = std::max(highest_rad, el);
        for (const Eigen::Vector3d* e : {i + 1 < nu ? &node_enu[j * nu + i + 1] : nullptr,
                                         j + 1 < nv ? &node_enu[(j + 1) * nu + i] : nullptr}) {
          if (e && e->allFinite()) spacing_rad = std::max(spacing_rad, std::atan2(d.cross(*e).norm(), d.dot(*e)));
        }
      }
    }
    const double margin_deg = spacing_rad * kRadToDeg + 1.0;
    const RigidSky rigid(*sky.frame(), lowest_rad * kRadToDeg - margin_deg, highest_rad * kRadToDeg + margin_deg,
                         threads);
    // The correction (exact minus rigid) at the nodes.
    std::vector<Eigen::Vector3d> correction(n_nodes, Eigen::Vector3d::Constant(nan));
    for (size_t i = 0; i < n_nodes; ++i) {
      if (!node_enu[i].allFinite()) continue;
      double horizontal = 0;
      const double el_rad = AzElOfUnit(node_enu[i], &horizontal).el_rad;
      Eigen::Vector3d approx;
      if (rigid.Icrs(node_enu[i], el_rad, horizontal, &approx)) correction[i] = node_icrs[i] - approx;
    }
    // Cells (nu - 1) x (nv - 1): interpolated where all four nodes are known and the cell's
    // centre pixel agrees with ERFA to kCheckPx; else ERFA per pixel.
    const int cu = std::max(1, nu - 1), cv = std::max(1, nv - 1);
    const double check_rad = kCheckPx * k.PixelScaleRad();
    std::vector<char> interpolate(static_cast<size_t>(cu) * cv, 0);
    auto interpolated = [&](int u, int v, int ci, int cj, const Eigen::Vector3d& approx) {
      const int u0 = node_u(ci), u1 = node_u(ci + 1), v0 = node_v(cj), v1 = node_v(cj + 1);
      const double fu = u1 > u0 ? double(u - u0) / (u1 - u0) : 0.0;
      const double fv = v1 > v0 ? double(v - v0) / (v1 - v0) : 0.0;
      const Eigen::Vector3d c = (1 - fv) * ((1 - fu) * correction[cj * nu + ci] + fu * correction[cj * nu + ci + 1]) +
                                fv * ((1 - fu) * correction[(cj + 1) * nu + ci] + fu * correction[(cj + 1) * nu + ci + 1]);
      return Eigen::Vector3d((approx + c).normalized());
    };
    if (nu >= 2 && nv >= 2) {
      ParallelForEach(cv, threads, [&](int cj) {
        for (int ci = 0; ci < cu; ++ci) {
          bool known = true;
          for (int dj = 0; dj < 2; ++dj)
            for (int di = 0; di < 2; ++di) known = known && correction[(cj + dj) * nu + ci + di].allFinite();
          if (!known) continue;
          const int u = (node_u(ci) + node_u(ci + 1)) / 2, v = (node_v(cj) + node_v(cj + 1)) / 2;
          const Eigen::Vector3d ray = k.CamFromImg(Eigen::Vector2d(u, v));
          if (!ray.allFinite()) continue;
          const Eigen::Vector3d enu = sky.EnuOfRay(ray);
          double horizontal = 0;
          const AzEl az_el = AzElOfUnit(enu, &horizontal);
          Eigen::Vector3d approx;
          if (!rigid.Icrs(enu, az_el.el_rad, horizontal, &approx)) continue;
          const Eigen::Vector3d e = exact(az_el), f = interpolated(u, v, ci, cj, approx);
          interpolate[cj * cu + ci] = std::atan2(e.cross(f).norm(), e.dot(f)) < check_rad;
        }
      });
    }
    ParallelForEach(k.height, threads, [&](int v) {
      const int cj = std::min(v / cell_px, cv - 1);
      for (int u = 0; u < k.width; ++u) {
        const size_t i = static_cast<size_t>(v) * k.width + u;
        const Eigen::Vector2d uv(u, v);
        const Eigen::Vector3d ray = k.IsInImage(uv) ? k.CamFromImg(uv) : Eigen::Vector3d::Constant(nan);
        if (!ray.allFinite()) {
          Store(&maps, i, nullptr, nullptr);
          continue;
        }
        const Eigen::Vector3d enu = sky.EnuOfRay(ray);
        double horizontal = 0;
        const AzEl az_el = AzElOfUnit(enu, &horizontal);
        const int ci = std::min(u / cell_px, cu - 1);
        Eigen::Vector3d icrs;
        RaDec radec;
        if (interpolate[cj * cu + ci] && rigid.Icrs(enu, az_el.el_rad, horizontal, &icrs)) {
          radec = RaDecOfUnit(interpolated(u, v, ci, cj, icrs));
        } else {
          radec = sky.IcrsOfObserved(az_el);
          ++by_erfa[v];
        }
        Store(&maps, i, &az_el, &radec);
        ++defined[v];
        if (az_el.el_rad >= 0) ++above[v];
      }
    });
  }
  for (int v = 0; v < k.height; ++v) {
    maps.n_defined += defined[v];
    maps.n_above_horizon += above[v];
    maps.n_by_erfa += by_erfa[v];
  }
  return maps;
}
void WriteSkyMaps(const std::filesystem::path& path, const SolveResult& result, const SkyMaps& maps) {
  std::vector<FitsCard> primary = {
      {"ORIGIN", "skyreg", "per-pixel sky maps of a solved camera"},
      {"PROJECT", std::string(ProjectionName(result.intrinsics.projection)), "camera projection"},
      {"IMAGEW", static_cast<long long>(maps.width), "image width, pixels"},
      {"IMAGEH", static_cast<long long>(maps.height), "image height, pixels"},
      {"COMMENT", std::string("Plane pixel (i, j) (1-based) is image pixel centre (i - 1, j - 1) "
                              "(0-based); NaN outside the usable frame."), ""},
  };
  const SolveHints& h = result.hints;
  if (h.time) {
    std::string date = FormatIsoUtc(*h.time);
    if (!date.empty() && date.back() == 'Z') date.pop_back();  // FITS dates carry no zone
    primary.push_back({"DATE-OBS", date, "UTC"});
  }
  if (h.site) {
    primary.push_back({"SITELONG", h.site->lon_rad * kRadToDeg, "site longitude, deg east"});
    primary.push_back({"SITELAT", h.site->lat_rad * kRadToDeg, "site latitude, deg"});
    primary.push_back({"SITEELEV", h.site->height_m, "site height, m"});
  }
  std::vector<FitsPlane> planes;
  auto plane = [&](const char* name, const SkyMapPlane& values, const char* what) {
    planes.push_back({name, maps.width, maps.height, std::span<const double>(values.data(), values.size()),
                      {{"BUNIT", "deg", ""}, {"COMMENT", what, ""}}});
  };
  if (maps.has_horizontal) {
    plane("AZ", maps.az_deg, "Observed azimuth, deg, from north through east, [0, 360)");
    plane("EL", maps.el_deg, "Observed elevation, deg, refraction included (< 0: below the horizon)");
  }
  plane("RA", maps.ra_deg, "Astrometric ICRS right ascension at the epoch, deg, [0, 360)");
  plane("DEC", maps.dec_deg, "Astrometric ICRS declination at the epoch, deg");
  const double pixel_arcsec = result.intrinsics.PixelScaleRad() * kRadToArcsec;
  WriteFitsPlanes(path, primary, planes, pixel_arcsec < 10.0 ? FitsPlaneType::kFloat64 : FitsPlaneType::kFloat32);
}

}  // namespace skyreg
