#include "skyreg/predict/predicted_map.h"

#include <cmath>

#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

// Projects one star; returns false when it is outside the widened field.
bool ProjectStar(const Star& star,
                 uint32_t index,
                 const SkyFrame& world,
                 const Intrinsics& intrinsics,
                 const Eigen::Matrix3d& cam_from_world,
                 double margin_px,
                 PredictedStar* out) {
  const Eigen::Vector3d dir_in_world = world.StarDir(star);
  const Eigen::Vector3d dir_in_cam = cam_from_world * dir_in_world;
  // A fisheye sees beyond 90 deg off the axis; ImgFromCam gives NaN outside its valid region.
  if (!IsFisheye(intrinsics.projection) && !(dir_in_cam.z() > 0)) return false;
  const Eigen::Vector2d uv = intrinsics.ImgFromCam(dir_in_cam);
  if (!std::isfinite(uv.x()) || !intrinsics.IsInImage(uv, -margin_px)) return false;
  out->catalog_index = index;
  out->id = star.id;
  out->name = star.name;
  out->mag = star.mag;
  if (world.horizontal()) {
    const AzEl az_el = AzElFromEnu(dir_in_world);
    out->az_rad = az_el.az_rad;
    out->el_rad = az_el.el_rad;
  } else {
    out->az_rad = out->el_rad = 0;
  }
  out->dir_in_world = dir_in_world.normalized();
  out->dir_in_cam = dir_in_cam.normalized();
  out->uv_px = uv;
  out->in_image = intrinsics.IsInImage(uv, 0.0);
  return true;
}

double MarginPx(const Intrinsics& intrinsics, const PredictedMapOptions& options) {
  return std::tan(options.margin_deg * kDegToRad) * std::abs(intrinsics.fx);
}

void Finish(PredictedMap& map, const PredictedMapOptions& options) {
  if (options.max_stars > 0 && map.stars.size() > options.max_stars) {
    map.stars.resize(options.max_stars);
  }
  map.summary.kept = map.stars.size();
  map.summary.in_image = 0;
  for (const PredictedStar& s : map.stars) map.summary.in_image += s.in_image;
}

}  // namespace

void PredictedMapOptions::Check() const {
  SKYREG_REQUIRE(std::isfinite(margin_deg) && margin_deg >= 0 && margin_deg < 90,
                 "predicted map: margin_deg must be in [0, 90), got " << margin_deg);
  SKYREG_REQUIRE(!std::isnan(mag_max), "predicted map: mag_max must not be NaN");
  SKYREG_REQUIRE(std::isfinite(cone_slack_deg) && cone_slack_deg >= 0 && cone_slack_deg < 30,
                 "predicted map: cone_slack_deg must be in [0, 30), got " << cone_slack_deg);
}

PredictedMap PredictStarMap(const Catalog& catalog,
                            const SkyFrame& world,
                            const Intrinsics& intrinsics,
                            const Eigen::Quaterniond& cam_from_world,
                            const PredictedMapOptions& options) {
  options.Check();
  intrinsics.Check();
  PredictedMap map;
  const Eigen::Matrix3d rotation = cam_from_world.normalized().toRotationMatrix();
  const Eigen::Vector3d boresight_in_world = rotation.transpose() * Eigen::Vector3d::UnitZ();
  const RaDec boresight_icrs = world.ToIcrs(boresight_in_world);
  map.summary.boresight_ra_rad = boresight_icrs.ra_rad;
  map.summary.boresight_dec_rad = boresight_icrs.dec_rad;
  map.summary.cone_radius_rad =
      intrinsics.HalfDiagonalFovRad() + (options.margin_deg + options.cone_slack_deg) * kDegToRad;
  map.summary.margin_px = MarginPx(intrinsics, options);
  const std::vector<uint32_t> candidates =
      catalog.Cone(boresight_icrs.ra_rad, boresight_icrs.dec_rad,
                   std::min(map.summary.cone_radius_rad, kPi), options.mag_max);
  map.summary.candidates = candidates.size();
  map.stars.reserve(candidates.size());
  PredictedStar predicted;
  for (uint32_t index : candidates) {
    if (ProjectStar(catalog[index], index, world, intrinsics, rotation, map.summary.margin_px,
                    &predicted)) {
      map.stars.push_back(std::move(predicted));
      if (options.max_stars > 0 && map.stars.size() >= options.max_stars) break;
    }
  }
  Finish(map, options);
  return map;
}

PredictedMap PredictStarMap(const Catalog& catalog,
                            const ObservedFrame& frame,
                            const Intrinsics& intrinsics,
                            const Eigen::Quaterniond& cam_from_enu,
                            const PredictedMapOptions& options) {
  return PredictStarMap(catalog, SkyFrame(frame), intrinsics, cam_from_enu, options);
}

PredictedMap PredictStars(std::span<const Star> stars,
                          const ObservedFrame& frame,
                          const Intrinsics& intrinsics,
                          const Eigen::Quaterniond& cam_from_enu,
                          const PredictedMapOptions& options) {
  options.Check();
  intrinsics.Check();
  PredictedMap map;
  const SkyFrame world(frame);
  const Eigen::Matrix3d rotation = cam_from_enu.normalized().toRotationMatrix();
  map.summary.margin_px = MarginPx(intrinsics, options);
  map.summary.candidates = stars.size();
  PredictedStar predicted;
  for (size_t i = 0; i < stars.size(); ++i) {
    if (stars[i].mag > options.mag_max) continue;
    if (ProjectStar(stars[i], static_cast<uint32_t>(i), world, intrinsics, rotation,
                    map.summary.margin_px, &predicted)) {
      map.stars.push_back(std::move(predicted));
    }
  }
  Finish(map, options);
  return map;
}

}  // namespace skyreg
