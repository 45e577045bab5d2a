// skyreg/calibrate/sky_direction.cc: the solution's sky direction of a pixel (see the header).
#include "skyreg/calibrate/sky_direction.h"

#include <algorithm>
#include <cmath>

#include <cmath>

#include "skyreg/util/error.h"

namespace skyreg {

SkyDirection SkyDirection::Horizontal(const Eigen::Quaterniond& cam_from_enu, const ObservedFrame& frame) {
  SkyDirection sky;
  sky.frame_.emplace(frame);
  sky.cam_from_world_ = cam_from_enu.normalized().toRotationMatrix();
  sky.world_from_cam_ = sky.cam_from_world_.transpose();
  return sky;
}

SkyDirection SkyDirection::SkyFrame(const Eigen::Quaterniond& cam_from_icrs,
                                    const PlaneCorrection& plane_correction) {
  SkyDirection sky;
  sky.cam_from_world_ = cam_from_icrs.normalized().toRotationMatrix();
  sky.world_from_cam_ = sky.cam_from_world_.transpose();
  sky.plane_correction_ = plane_correction;
  return sky;
}

Eigen::Vector3d SkyDirection::EnuOfRay(const Eigen::Vector3d& ray_in_cam) const {
  SKYREG_CHECK(frame_, "SkyDirection::EnuOfRay needs a horizontal solution");
  return (world_from_cam_ * ray_in_cam).normalized();
}

Eigen::Vector3d SkyDirection::RayOfEnu(const Eigen::Vector3d& observed_enu) const {
  SKYREG_CHECK(frame_, "SkyDirection::RayOfEnu needs a horizontal solution");
  return cam_from_world_ * observed_enu.normalized();
}

RaDec SkyDirection::IcrsOfObserved(const AzEl& az_el) const {
  SKYREG_CHECK(frame_, "SkyDirection::IcrsOfObserved needs a horizontal solution");
  return frame_->ObservedToIcrs(az_el.az_rad, az_el.el_rad);
}

RaDec SkyDirection::IcrsOfRay(const Eigen::Vector3d& ray_in_cam, double min_elevation_rad) const {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (frame_) {
    const AzEl az_el = AzElFromEnu(world_from_cam_ * ray_in_cam);
    if (az_el.el_rad < min_elevation_rad) return RaDec{nan, nan};
    return frame_->ObservedToIcrs(az_el.az_rad, az_el.el_rad);
  }
  // The image's direction back to the sky model's (PlaneCorrection: observed plane point =
  // Apply(model plane point), in a plane that holds rays beyond 90 deg: plane_correction.h).
  if (!(ray_in_cam.squaredNorm() > 0)) return RaDec{nan, nan};
  // A correction that carries refraction knows the zenith: its horizon is the horizontal
  // solution's (the ground, and the last degrees where refraction stops being physical).
  if (plane_correction_.HasRefraction()) {
    const double sin_el = std::clamp(ray_in_cam.normalized().dot(plane_correction_.zenith), -1.0, 1.0);
    if (std::asin(sin_el) < min_elevation_rad) return RaDec{nan, nan};
  }
  return RaDecFromIcrs((world_from_cam_ * plane_correction_.InvertRay(ray_in_cam.normalized())).normalized());
}

std::optional<Eigen::Vector3d> SkyDirection::RayOfStar(const Star& star) const {
  if (frame_) {
    const Eigen::Vector3d enu = frame_->ObservedDirInEnu(star);
    if (enu.z() < 0) return std::nullopt;  // below the horizon
    return cam_from_world_ * enu;
  }
  // A sky-frame solve knows no epoch for space motion: the catalogue place.
  const Eigen::Vector3d model = cam_from_world_ * IcrsFromRaDec(star.ra_rad, star.dec_rad);
  if (plane_correction_.HasRefraction() && model.dot(plane_correction_.zenith) < 0) {
    return std::nullopt;  // below the horizon of the refraction's zenith
  }
  return plane_correction_.ApplyToRay(model.normalized());
}

}  // namespace skyreg
