#include "skyreg/solve/sky_maps.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <thread>

#include "skyreg/image/image_io.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {

void SkyMapsOptions::Check() const {
  SKYREG_REQUIRE(threads >= 0 && threads <= 4096,
                 "sky maps: threads must be in [0, 4096], got " << threads);
}

namespace {

double Wrap360(double deg) {
  double d = std::fmod(deg, 360.0);
  if (d < 0) d += 360.0;
  return d >= 360.0 ? 0.0 : d;
}

}  // namespace

SkyMaps ComputeSkyMaps(const SolveResult& result, const SkyMapsOptions& options) {
  options.Check();
  SKYREG_REQUIRE(result.solved, "sky maps need a solved image");
  const Intrinsics& k = result.intrinsics;
  SkyMaps maps;
  maps.width = k.width;
  maps.height = k.height;
  maps.has_horizontal = result.has_horizontal;
  const size_t n = static_cast<size_t>(k.width) * k.height;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  maps.ra_deg.assign(n, nan);
  maps.dec_deg.assign(n, nan);
  std::optional<ObservedFrame> frame;
  if (result.has_horizontal) {
    const SolveHints& h = result.hints;
    SKYREG_CHECK(h.site && h.time, "sky maps: horizontal solution without site/time");
    frame.emplace(*h.site, *h.time, h.weather, h.earth_orientation);
    maps.az_deg.assign(n, nan);
    maps.el_deg.assign(n, nan);
  }
  const Eigen::Quaterniond enu_from_cam = result.cam_from_enu.normalized().conjugate();
  const Eigen::Quaterniond icrs_from_cam = result.cam_from_icrs.normalized().conjugate();
  std::atomic<int> next_row{0};
  std::atomic<long long> defined{0}, above{0};
  auto work = [&]() {
    long long my_defined = 0, my_above = 0;
    for (int v = next_row++; v < k.height; v = next_row++) {
      for (int u = 0; u < k.width; ++u) {
        const Eigen::Vector2d uv(u, v);
        if (!k.IsInImage(uv)) continue;
        const Eigen::Vector3d ray = k.CamFromImg(uv);
        if (!ray.allFinite()) continue;
        const size_t i = static_cast<size_t>(v) * k.width + u;
        RaDec radec;
        if (frame) {
          const AzEl az_el = AzElFromEnu(enu_from_cam * ray);
          maps.az_deg[i] = Wrap360(az_el.az_rad * kRadToDeg);
          maps.el_deg[i] = az_el.el_rad * kRadToDeg;
          if (az_el.el_rad >= 0) ++my_above;
          radec = frame->ObservedToIcrs(az_el.az_rad, az_el.el_rad);
        } else {
          // A sky-frame solve: the camera's tangent plane maps to the image's through the plane
          // correction (as FitTanSipIcrs does); a ray at or behind the camera plane has none.
          if (!(ray.z() > 0)) continue;
          const Eigen::Vector2d xy =
              result.plane_correction.Invert(Eigen::Vector2d(ray.x() / ray.z(), ray.y() / ray.z()));
          radec = RaDecFromIcrs((icrs_from_cam * Eigen::Vector3d(xy.x(), xy.y(), 1.0)).normalized());
        }
        maps.ra_deg[i] = Wrap360(radec.ra_rad * kRadToDeg);
        maps.dec_deg[i] = radec.dec_rad * kRadToDeg;
        ++my_defined;
      }
    }
    defined += my_defined;
    above += my_above;
  };
  const int threads = std::clamp(options.threads > 0 ? options.threads
                                                     : static_cast<int>(std::thread::hardware_concurrency()),
                                 1, std::max(1, k.height));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  maps.n_defined = defined;
  maps.n_above_horizon = above;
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
  auto plane = [&](const char* name, const std::vector<double>& values, const char* what) {
    planes.push_back({name, maps.width, maps.height, values, {{"BUNIT", "deg", ""}, {"COMMENT", what, ""}}});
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
