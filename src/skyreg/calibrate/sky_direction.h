// skyreg/calibrate/sky_direction.h: the solution's sky direction of a pixel, the one home of
// camera ray -> observed az/el (refraction) -> astrometric ICRS, and of its inverse for a
// catalogue star (issue 23: the WCS fit, the sky maps and the overlay all go through it).
//
// Two worlds (docs/conventions.md):
//  - horizontal (site and time known): a camera ray r maps to the OBSERVED ENU direction
//    enu_from_cam * r (cam_from_enu^-1), i.e. observed azimuth / elevation with refraction as
//    the camera sees it, and from there to astrometric ICRS at the epoch through the frame's
//    sky model (ObservedFrame::ObservedToIcrs: refraction removed, then ERFA eraAtoiq and
//    eraAticq, i.e. Earth rotation, polar motion, precession-nutation, aberration, light
//    deflection). A catalogue star maps back through ObservedFrame::ObservedDirInEnu.
//  - sky frame (an ICRS solve, predict/sky_frame.h): a camera ray is the image's direction;
//    PlaneCorrection::InvertRay takes it to the sky model's (in the azimuthal equidistant
//    plane about the axis, which holds rays beyond 90 deg: camera/plane_correction.h), and
//    icrs_from_cam (cam_from_icrs^-1) to astrometric ICRS. Only the ray opposite the axis has
//    no plane point: NaN. A catalogue star goes the other way (its catalogue place,
//    PlaneCorrection::ApplyToRay).
// Cost: a horizontal IcrsOfRay is one ObservedToIcrs (about 3 us: ERFA, with refraction the
//   fixed-point inverse of eraAtioq); the dense maps (solve/sky_maps.h) interpolate its smooth
//   part instead of calling it per pixel.
// Thread safety: immutable after construction; const methods may run on several threads.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <optional>

#include "skyreg/camera/plane_correction.h"
#include "skyreg/catalog/star.h"
#include "skyreg/sky/observed.h"

namespace skyreg {

class SkyDirection {
 public:
  // A horizontal solution: the camera's attitude against observed ENU and the frame's sky model.
  static SkyDirection Horizontal(const Eigen::Quaterniond& cam_from_enu, const ObservedFrame& frame);
  // A sky-frame solution: the attitude against astrometric ICRS and the plane correction
  // (identity: none).
  static SkyDirection SkyFrame(const Eigen::Quaterniond& cam_from_icrs,
                               const PlaneCorrection& plane_correction = {});

  bool horizontal() const { return frame_.has_value(); }
  // The horizontal solution's sky model; nullptr for a sky-frame solution.
  const ObservedFrame* frame() const { return frame_ ? &*frame_ : nullptr; }
  // enu_from_cam (horizontal) or icrs_from_cam (sky frame) as a rotation matrix.
  const Eigen::Matrix3d& world_from_cam() const { return world_from_cam_; }

  // Observed ENU direction (unit) of a camera ray; horizontal solutions only.
  Eigen::Vector3d EnuOfRay(const Eigen::Vector3d& ray_in_cam) const;
  // The camera ray (unit) of an observed ENU direction (az / el as the camera sees them,
  // refraction included: the horizon, altitude circles); horizontal solutions only.
  Eigen::Vector3d RayOfEnu(const Eigen::Vector3d& observed_enu) const;
  // Observed azimuth / elevation (refraction included) of a camera ray; horizontal only.
  AzEl ObservedOfRay(const Eigen::Vector3d& ray_in_cam) const { return AzElFromEnu(EnuOfRay(ray_in_cam)); }

  // Astrometric ICRS RA / Dec of a camera ray, exactly (ERFA per call). NaN (both) for a
  // horizontal ray whose observed elevation is below min_elevation_rad, for a sky-frame ray
  // below it when the plane correction carries refraction (whose zenith defines the elevation),
  // and for a sky-frame ray the plane correction cannot map (the antipode of the axis).
  RaDec IcrsOfRay(const Eigen::Vector3d& ray_in_cam,
                  double min_elevation_rad = -std::numeric_limits<double>::infinity()) const;
  // Astrometric ICRS of an observed az / el (horizontal only): the frame's ObservedToIcrs.
  RaDec IcrsOfObserved(const AzEl& az_el) const;

  // The camera-frame unit direction in which the solution sees a catalogue star (space motion
  // to the epoch, then the observed place; or, in the sky frame, its catalogue place through
  // the plane correction). nullopt below the horizon (observed elevation < 0) of a horizontal
  // solution, or of a sky-frame one whose plane correction carries refraction (its zenith); a
  // sky-frame one without has a ray for every star (whether the camera images it is the
  // caller's ImgFromCam / IsInImage).
  std::optional<Eigen::Vector3d> RayOfStar(const Star& star) const;

 private:
  SkyDirection() = default;
  std::optional<ObservedFrame> frame_;
  Eigen::Matrix3d world_from_cam_ = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d cam_from_world_ = Eigen::Matrix3d::Identity();
  PlaneCorrection plane_correction_;
};

}  // namespace skyreg
