// eval/testing/register_synthetic.h: synthetic solved rigs with known truth, for the joint
// honesty test and the registration scaling benchmark (test support: no image rendering, no
// detection, no identification; header-only, not part of the library).
//
// N cameras on one alt-az mount in a grid of boresights `spacing_deg` apart, one exposure. Each
// camera's TRUE cam_from_mount is its nominal mounting offset times a random rotation of about
// mount_offset_error_deg; its true intrinsics have the principal point drawn from the same
// Gaussian the registration's prior states (1 % of the diagonal) and a random k1. Star
// directions are made per camera: pixels drawn uniformly, the true ray taken to ICRS through
// the exposure's ObservedFrame (ObservedToIcrs) and stored as a catalogue star; the observed
// centroid is the TRUE projection of that star's observed direction (ObservedDirInEnu, exactly
// as RegisterSolved computes it) plus Gaussian noise of sigma_px. Each view is handed over as
// a solved SolveResult whose own solution is the truth perturbed (attitude error, nominal
// focal, centred principal point), as single-camera solves hand it to RegisterSolved.
// The same seed gives the same rig.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/register/register.h"
#include "skyreg/rig/rig.h"
#include "skyreg/sky/observed.h"
#include "skyreg/util/units.h"

namespace skyreg::register_synthetic {

struct SyntheticRigSpec {
  int n_cameras = 3;
  int stars_per_camera = 60;
  double sigma_px = 0.1;  // centroid noise per axis (the views carry no sigma: unit weights)
  int width = 1280, height = 960;
  double focal_mm = 50, pixel_um = 5;  // 1280 x 960 px of 5 um at 50 mm: 7.3 x 5.5 deg
  double spacing_deg = 5;              // boresight grid step (fields overlap by ~2 deg)
  double mount_offset_error_deg = 0.05;
  double k1_sigma = 0.05;
  double attitude_error_deg = 0.01;    // error of each view's own solution
  std::string params = "f,pp,k1";      // what each view's own calibration solved
  uint64_t seed = 1;
};

struct SyntheticRig {
  Rig rig;
  Catalog catalog;
  std::vector<RegisteredView> views;       // one per camera (single exposure)
  std::vector<Intrinsics> true_intrinsics; // per camera
  std::vector<Eigen::Quaterniond> true_cam_from_enu;  // per camera
  // True cam_from_mount in the registration's gauge (the mount frame is camera 0's NOMINAL
  // frame: mount = nominal_0^-1 * true cam_0_from_enu).
  std::vector<Eigen::Quaterniond> true_cam_from_mount;
};

inline Eigen::Quaterniond RandomSmallRotation(std::mt19937_64& rng, double angle_rad) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  const Eigen::Vector3d v(gauss(rng), gauss(rng), gauss(rng));
  const Eigen::Vector3d rot = v * (angle_rad / std::sqrt(3.0));
  const double angle = rot.norm();
  if (angle == 0) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, rot / angle));
}

inline SyntheticRig MakeSyntheticRig(const SyntheticRigSpec& spec) {
  std::mt19937_64 rng(spec.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const int cols = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(spec.n_cameras))));
  nlohmann::json cameras = nlohmann::json::array();
  for (int c = 0; c < spec.n_cameras; ++c) {
    const double pan = (c % cols - 0.5 * (cols - 1)) * spec.spacing_deg;
    const double tilt = (c / cols - 0.5 * (cols - 1)) * spec.spacing_deg;
    cameras.push_back({{"name", "cam" + std::to_string(c)},
                       {"width", spec.width},
                       {"height", spec.height},
                       {"focal_mm", spec.focal_mm},
                       {"pixel_um", spec.pixel_um},
                       {"mount_offset_deg", {pan, tilt, 0.0}}});
  }
  // The grid is centred 20 deg above the horizon's + half its height so no camera looks low.
  const double half_height_deg = 0.5 * (cols - 1) * spec.spacing_deg;
  const nlohmann::json doc = {
      {"site", {{"lon_deg", 116.4075}, {"lat_deg", 39.904}, {"height_m", 50.0}}},
      {"time", "2016-12-20T14:15:00Z"},
      {"mount",
       {{"az_deg", 146.0}, {"el_deg", std::min(89.0, 30.0 + half_height_deg)}, {"roll_deg", 0.0}}},
      {"cameras", cameras}};
  SyntheticRig out;
  out.rig = ParseRig(doc, "synthetic-rig");
  const Rig& rig = out.rig;
  const ObservedFrame frame(SiteOf(rig), UtcOf(rig.exposures[0]), WeatherOf(rig),
                            EarthOrientationOf(rig));
  const Eigen::Quaterniond mount_from_enu =
      CamFromEnuFromMount(rig.exposures[0].mount->ToMount());
  const IntrinsicsParamSet params = IntrinsicsParamSet::Parse(spec.params);
  std::vector<Star> stars;
  std::vector<std::vector<Eigen::Vector2d>> noisy(spec.n_cameras);
  for (int c = 0; c < spec.n_cameras; ++c) {
    const RigCamera& camera = rig.cameras[c];
    const Intrinsics nominal = camera.NominalIntrinsics();
    Intrinsics truth = nominal;
    const double prior_sigma_px = 0.01 * std::hypot(spec.width, spec.height);
    truth.cx += prior_sigma_px * gauss(rng);
    truth.cy += prior_sigma_px * gauss(rng);
    if (params.radial_terms >= 1) truth.k1 = spec.k1_sigma * gauss(rng);
    truth.fx *= 1 + 0.002 * gauss(rng);
    truth.fy = truth.fx * nominal.fy / nominal.fx;
    const Eigen::Quaterniond cam_from_mount =
        (RandomSmallRotation(rng, spec.mount_offset_error_deg * kDegToRad) * camera.CamFromMount())
            .normalized();
    const Eigen::Quaterniond cam_from_enu = (cam_from_mount * mount_from_enu).normalized();
    out.true_intrinsics.push_back(truth);
    out.true_cam_from_enu.push_back(cam_from_enu);

    RegisteredView view;
    view.camera = camera.name;
    view.camera_index = c;
    view.exposure_index = 0;
    view.exposure = rig.exposures[0].name;
    SolveResult& solve = view.solve;
    solve.solved = true;
    solve.summary.solved = true;
    solve.summary.reason = "solved (synthetic)";
    solve.calibrated = true;
    solve.calibration.summary.success = true;
    solve.calibration.summary.solved = params;
    solve.intrinsics = nominal;
    solve.cam_from_enu =
        (RandomSmallRotation(rng, spec.attitude_error_deg * kDegToRad) * cam_from_enu).normalized();
    solve.cam_from_icrs = Eigen::Quaterniond::Identity();  // unused by RegisterSolved
    for (int s = 0; s < spec.stars_per_camera; ++s) {
      const Eigen::Vector2d uv(2 + u01(rng) * (spec.width - 5), 2 + u01(rng) * (spec.height - 5));
      const Eigen::Vector3d ray_in_enu = cam_from_enu.conjugate() * truth.CamFromImg(uv);
      const AzEl az_el = AzElFromEnu(ray_in_enu.normalized());
      const RaDec ra_dec = frame.ObservedToIcrs(az_el.az_rad, az_el.el_rad);
      Star star;
      star.source = "synthetic";
      star.id = "S" + std::to_string(stars.size());
      star.ra_rad = ra_dec.ra_rad;
      star.dec_rad = ra_dec.dec_rad;
      star.mag = 5;
      SolvedStar solved;
      solved.catalog_index = static_cast<uint32_t>(stars.size());  // fixed after sorting below
      solved.id = star.id;
      // The observed direction RegisterSolved will compute, through the TRUE camera.
      const Eigen::Vector3d dir = frame.ObservedDirInEnu(star);
      const Eigen::Vector2d exact = truth.ImgFromCam(cam_from_enu * dir);
      solved.measured_uv_px = exact + spec.sigma_px * Eigen::Vector2d(gauss(rng), gauss(rng));
      solve.stars.push_back(solved);
      stars.push_back(star);
    }
    solve.summary.identified = static_cast<int>(solve.stars.size());
    out.views.push_back(std::move(view));
  }
  // All magnitudes are equal, and the catalogue sorts stably by magnitude: indices are kept.
  CatalogInfo info;
  info.source = "synthetic";
  out.catalog = Catalog(std::move(stars), info);
  const Eigen::Quaterniond mount_eff =
      (rig.cameras[0].CamFromMount().conjugate() * out.true_cam_from_enu[0]).normalized();
  for (int c = 0; c < spec.n_cameras; ++c) {
    out.true_cam_from_mount.push_back((out.true_cam_from_enu[c] * mount_eff.conjugate()).normalized());
  }
  return out;
}

}  // namespace skyreg::register_synthetic
