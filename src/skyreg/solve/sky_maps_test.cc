// The fast sky maps (solve/sky_maps.h: a refraction table, a rigid rotation and an interpolated
// aberration field) against ERFA per pixel (calibrate/sky_direction.h IcrsOfRay, i.e.
// ObservedFrame::ObservedToIcrs, itself checked against astropy in sky/sky_astropy_test.cc),
// at random pixels and at the zenith, the celestial pole and the horizon; and the one sky
// direction's inverse (RayOfStar) against its forward map.
#include "skyreg/solve/sky_maps.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "skyreg/util/units.h"

namespace skyreg {
namespace {

// The attitude of a camera whose optical axis points at (az, el), image up toward the zenith.
Eigen::Quaterniond CamLooking(double az_deg, double el_deg) {
  const double a = az_deg * kDegToRad;
  const Eigen::Vector3d z = EnuFromAzEl(a, el_deg * kDegToRad);
  const Eigen::Vector3d x(std::cos(a), -std::sin(a), 0.0);  // image right: toward larger azimuth
  Eigen::Matrix3d cam_from_enu;
  cam_from_enu.row(0) = x;
  cam_from_enu.row(1) = z.cross(x);
  cam_from_enu.row(2) = z;
  return Eigen::Quaterniond(cam_from_enu);
}

SolveResult Solved(const Intrinsics& k, const Eigen::Quaterniond& cam_from_enu, double lat_deg,
                   double lon_deg, const char* time, double pressure_hpa) {
  SolveResult r;
  r.solved = true;
  r.has_horizontal = true;
  r.intrinsics = k;
  r.cam_from_enu = cam_from_enu;
  r.hints.site = Site{lon_deg * kDegToRad, lat_deg * kDegToRad, 500.0};
  r.hints.time = ParseIsoUtc(time);
  r.hints.weather.pressure_hpa = pressure_hpa;
  r.hints.weather.temperature_c = -5;
  return r;
}

Intrinsics Camera(int width, int height, double f_px, Projection projection, double k1 = 0,
                  double circle_px = 0) {
  Intrinsics k;
  k.width = width;
  k.height = height;
  k.fx = k.fy = f_px;
  k.cx = 0.5 * (width - 1);
  k.cy = 0.5 * (height - 1);
  k.k1 = k1;
  k.projection = projection;
  k.image_circle_px = circle_px;
  return k;
}

double AngleRad(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// Compares the maps with ERFA per pixel at `pixels` (rounded to pixel centres); returns the
// largest error above the horizon in pixels (at the central pixel scale).
double CheckMaps(const char* name, const SolveResult& r, std::vector<Eigen::Vector2d> pixels,
                 double max_above_px) {
  const Intrinsics& k = r.intrinsics;
  const SkyMaps maps = ComputeSkyMaps(r, SkyMapsOptions{2});
  const SkyDirection sky = SkyDirectionOf(r);
  std::mt19937 random(20261224);
  std::uniform_real_distribution<double> uu(0, k.width - 1), vv(0, k.height - 1);
  for (int i = 0; i < 20000; ++i) pixels.push_back({uu(random), vv(random)});
  double worst_above = 0, worst_below = 0, worst_azel_deg = 0;
  int n_above = 0, n_below = 0;
  for (const Eigen::Vector2d& p : pixels) {
    const int u = static_cast<int>(std::lround(p.x())), v = static_cast<int>(std::lround(p.y()));
    if (u < 0 || v < 0 || u >= k.width || v >= k.height) continue;
    const size_t i = static_cast<size_t>(v) * k.width + u;
    const Eigen::Vector2d uv(u, v);
    const Eigen::Vector3d ray = k.CamFromImg(uv);
    const bool usable = k.IsInImage(uv) && ray.allFinite();
    EXPECT_EQ(std::isfinite(maps.ra_deg[i]), usable) << name << " pixel " << u << ", " << v;
    if (!usable || !std::isfinite(maps.ra_deg[i])) continue;
    const RaDec exact = sky.IcrsOfRay(ray);
    const double error_px = AngleRad(IcrsFromRaDec(exact.ra_rad, exact.dec_rad),
                                     IcrsFromRaDec(maps.ra_deg[i] * kDegToRad, maps.dec_deg[i] * kDegToRad)) /
                            k.PixelScaleRad();
    const AzEl az_el = sky.ObservedOfRay(ray);
    worst_azel_deg = std::max({worst_azel_deg, std::abs(maps.el_deg[i] - az_el.el_rad * kRadToDeg),
                               std::abs(std::remainder(maps.az_deg[i] - az_el.az_rad * kRadToDeg, 360.0)) *
                                   std::cos(az_el.el_rad)});
    if (az_el.el_rad >= 0) {
      worst_above = std::max(worst_above, error_px);
      ++n_above;
    } else {
      worst_below = std::max(worst_below, error_px);
      ++n_below;
    }
  }
  std::printf("%s: %d pixels above the horizon, max %.2g px vs ERFA; %d below, max %.2g px; "
              "%lld of %lld pixels by ERFA per pixel\n",
              name, n_above, worst_above, n_below, worst_below, maps.n_by_erfa, maps.n_defined);
  EXPECT_GT(n_above, 1000) << name;
  EXPECT_LT(worst_above, max_above_px) << name;
  EXPECT_LT(worst_below, 1e-3) << name;  // below the horizon: ERFA's frozen refraction, no target
  EXPECT_LT(worst_azel_deg, 1e-12) << name << ": AZ / EL are exact per pixel";
  EXPECT_LT(maps.n_by_erfa, maps.n_defined / 10) << name << ": the interpolation is used";
  return worst_above;
}

// The pixels around a sky direction seen through the solution (a 9 x 9 block), and a ring of
// pixels along a circle of observed elevation.
void AddBlock(const Intrinsics& k, const std::optional<Eigen::Vector3d>& ray, std::vector<Eigen::Vector2d>* out) {
  ASSERT_TRUE(ray.has_value());
  const Eigen::Vector2d c = k.ImgFromCam(*ray);
  ASSERT_TRUE(k.IsInImage(c)) << c.transpose();
  for (int dv = -4; dv <= 4; ++dv)
    for (int du = -4; du <= 4; ++du) out->push_back(c + Eigen::Vector2d(du, dv));
}

void AddElevationCircle(const Intrinsics& k, const Eigen::Quaterniond& cam_from_enu, double el_deg,
                        std::vector<Eigen::Vector2d>* out) {
  for (int i = 0; i < 3600; ++i) {
    const Eigen::Vector3d d = cam_from_enu * EnuFromAzEl(2 * M_PI * i / 3600, el_deg * kDegToRad);
    if (!CanProject(k.projection, d)) continue;
    const Eigen::Vector2d uv = k.ImgFromCam(d);
    if (uv.allFinite()) out->push_back(uv);
  }
}

Star Pole() {
  Star s;
  s.dec_rad = 0.5 * M_PI;
  return s;
}

// An equisolid all-sky camera at the zenith from Svalbard (the celestial pole 78 deg high, the
// zenith and the horizon all in the disc), refraction on.
TEST(SkyMaps, AllSkyMatchesErfaAtTheZenithThePoleAndTheHorizon) {
  const Intrinsics k = Camera(1024, 1024, 353.6, Projection::kEquisolid, 0.0, 505.0);
  const SolveResult r = Solved(k, Eigen::Quaterniond::Identity(), 78.15, 16.0, "2020-12-11T18:00:00Z", 990);
  const SkyDirection sky = SkyDirectionOf(r);
  std::vector<Eigen::Vector2d> pixels;
  AddBlock(k, Eigen::Vector3d(Eigen::Vector3d::UnitZ()), &pixels);  // the zenith
  AddBlock(k, sky.RayOfStar(Pole()), &pixels);
  for (double el : {0.05, 0.5, 1.0, 2.0, 2.87, 3.0, 5.0, 10.0}) AddElevationCircle(k, r.cam_from_enu, el, &pixels);
  CheckMaps("all-sky", r, pixels, 2e-4);
}

// A wide perspective camera looking north at 25 deg from 40 deg north: the pole in the frame,
// the bottom edge near the horizon.
TEST(SkyMaps, MeteorCameraMatchesErfa) {
  const Intrinsics k = Camera(1920, 1080, 994.0, Projection::kPerspective, -0.05);
  const SolveResult r = Solved(k, CamLooking(0, 25), 40.0, -105.0, "2026-08-12T08:00:00Z", 840);
  std::vector<Eigen::Vector2d> pixels;
  AddBlock(k, SkyDirectionOf(r).RayOfStar(Pole()), &pixels);
  for (double el : {0.2, 1.0, 3.0, 10.0}) AddElevationCircle(k, r.cam_from_enu, el, &pixels);
  CheckMaps("meteor", r, pixels, 2e-4);
}

// Narrow fields, where a pixel is a few arcseconds: at the celestial pole, and low in the east
// across ERFA's refraction kink (sin h = 0.05, 2.87 deg).
TEST(SkyMaps, NarrowFieldsAtThePoleAndNearTheHorizonMatchErfa) {
  {
    const Intrinsics k = Camera(1024, 1024, 58933.0, Projection::kPerspective);  // 3.5"/px
    SolveResult r = Solved(k, Eigen::Quaterniond::Identity(), 50.0, 10.0, "2026-12-24T20:00:00Z", 1013);
    const ObservedFrame frame(*r.hints.site, *r.hints.time, r.hints.weather);
    const AzEl pole = frame.IcrsToObserved(0.0, 0.5 * M_PI);
    r.cam_from_enu = CamLooking(pole.az_rad * kRadToDeg, pole.el_rad * kRadToDeg + 0.2);
    std::vector<Eigen::Vector2d> pixels;
    AddBlock(k, SkyDirectionOf(r).RayOfStar(Pole()), &pixels);
    CheckMaps("pole, 3.5 arcsec pixels", r, pixels, 2e-4);
  }
  {
    const Intrinsics k = Camera(1000, 1000, 10313.0, Projection::kPerspective);  // 20"/px
    const SolveResult r = Solved(k, CamLooking(90, 3.0), 35.0, 0.0, "2026-12-24T20:00:00Z", 1013);
    std::vector<Eigen::Vector2d> pixels;
    AddElevationCircle(k, r.cam_from_enu, 2.87, &pixels);
    CheckMaps("east at 3 deg, 20 arcsec pixels", r, pixels, 2e-4);
  }
}

// The one sky direction's inverse: a star placed at a pixel's ICRS direction is seen along that
// pixel's ray, in the horizontal world (ERFA both ways) and in the sky frame (plane correction).
TEST(SkyDirection, RayOfStarInvertsIcrsOfRay) {
  const Intrinsics k = Camera(1920, 1080, 994.0, Projection::kPerspective, -0.05);
  const SolveResult horizontal = Solved(k, CamLooking(120, 40), -30.0, 70.0, "2026-03-01T01:00:00Z", 900);
  SolveResult sky_frame = horizontal;
  sky_frame.has_horizontal = false;
  sky_frame.cam_from_icrs = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  sky_frame.plane_correction.linear << 1.0001, 2e-5, -1e-5, 0.9998;
  sky_frame.plane_correction.quadratic << 1e-5, 0, -2e-5, 0, 3e-5, 1e-5;
  for (const SolveResult* r : std::vector<const SolveResult*>{&horizontal, &sky_frame}) {
    const SkyDirection sky = SkyDirectionOf(*r);
    EXPECT_EQ(sky.horizontal(), r == &horizontal);
    double worst = 0;
    for (int j = 0; j <= 10; ++j) {
      for (int i = 0; i <= 10; ++i) {
        const Eigen::Vector3d ray = k.CamFromImg(Eigen::Vector2d(191.9 * i, 107.9 * j)).normalized();
        const RaDec radec = sky.IcrsOfRay(ray);
        Star star;
        star.ra_rad = radec.ra_rad;
        star.dec_rad = radec.dec_rad;
        const std::optional<Eigen::Vector3d> back = sky.RayOfStar(star);
        ASSERT_TRUE(back.has_value());
        worst = std::max(worst, AngleRad(*back, ray));
      }
    }
    EXPECT_LT(worst * kRadToArcsec, 1e-5) << (r == &horizontal ? "horizontal" : "sky frame");
  }
  // Below the horizon, or a sky-frame solution's axis antipode (the one direction its plane
  // correction has no point for, camera/plane_correction.h): none.
  const SkyDirection sky = SkyDirectionOf(horizontal);
  EXPECT_TRUE(std::isnan(sky.IcrsOfRay(Eigen::Vector3d::UnitZ(), 45 * kDegToRad).ra_rad));
  EXPECT_TRUE(std::isnan(SkyDirectionOf(sky_frame).IcrsOfRay(-Eigen::Vector3d::UnitZ()).ra_rad));
}

}  // namespace
}  // namespace skyreg
