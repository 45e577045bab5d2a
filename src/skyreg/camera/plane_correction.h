// skyreg/camera/plane_correction.h: a small polynomial map of the camera's tangent plane.
//
// A sky-frame (ICRS) solve does not model refraction and aberration (predict/sky_frame.h):
// across a field they are a smooth deformation of the star pattern — to first order a
// stretch (differential refraction compresses the field along the vertical, differential
// aberration toward the apex), to second order a few arcseconds' curvature over a wide field at
// low elevation. The solve fits this map to the stars after the calibration (the isotropic
// scale, the rotation and the radial terms are the camera's own, so they are left out) and the
// WCS fit carries it: observed plane point = Apply(model plane point).
//
// A plane point of a camera-frame direction is its azimuthal equidistant position about the
// axis, theta (x, y) / |(x, y)| with theta the angle from the axis (PlanePointOfRay). Near the
// axis it is the tangent plane's (x/z, y/z) to third order in theta (at 5 deg off axis they
// differ by 0.25 %, which the fitted coefficients, ~1e-4, turn into 1e-7 of a radian); unlike
// the tangent plane it is finite and one-to-one out to 180 deg, so a fisheye's rays at and
// beyond 90 deg keep their side of the sky (as (x/z, y/z), a ray at 92 deg came back as the
// ray at 88 deg on the opposite side: a blind diagonal fisheye's WCS was 30 px RMS off).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>

namespace skyreg {

// The plane point of a camera-frame direction (any length). NaN for the two directions that
// have none: the zero vector and the axis's antipode (180 deg, where every azimuth meets).
inline Eigen::Vector2d PlanePointOfRay(const Eigen::Vector3d& ray) {
  const double rho = std::hypot(ray.x(), ray.y());
  if (!(rho > 0)) {
    if (ray.z() > 0) return Eigen::Vector2d::Zero();  // on the axis
    return Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  }
  return std::atan2(rho, ray.z()) / rho * Eigen::Vector2d(ray.x(), ray.y());
}

// The unit direction of a plane point (PlanePointOfRay's inverse for |point| < pi); NaN for a
// NaN point.
inline Eigen::Vector3d RayOfPlanePoint(const Eigen::Vector2d& point) {
  const double theta = point.norm();
  if (!std::isfinite(theta)) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  if (!(theta > 0)) return Eigen::Vector3d::UnitZ();
  const double s = std::sin(theta) / theta;
  return {s * point.x(), s * point.y(), std::cos(theta)};
}

struct PlaneCorrection {
  // Linear part (identity = none).
  Eigen::Matrix2d linear = Eigen::Matrix2d::Identity();
  // Second-order part: row r holds the coefficients of (x^2, x y, y^2) added to coordinate r.
  Eigen::Matrix<double, 2, 3> quadratic = Eigen::Matrix<double, 2, 3>::Zero();

  bool IsIdentity() const {
    return linear == Eigen::Matrix2d::Identity() && quadratic.isZero(0.0);
  }
  Eigen::Vector2d Apply(const Eigen::Vector2d& p) const {
    return linear * p + quadratic * Eigen::Vector3d(p.x() * p.x(), p.x() * p.y(), p.y() * p.y());
  }
  // Inverse by fixed-point iteration (the correction is ~1e-4 of the field; 4 steps reach
  // double precision far inside any image).
  Eigen::Vector2d Invert(const Eigen::Vector2d& observed) const {
    const Eigen::Matrix2d inverse_linear = linear.inverse();
    Eigen::Vector2d p = inverse_linear * observed;
    for (int i = 0; i < 4; ++i) {
      p = inverse_linear *
          (observed - quadratic * Eigen::Vector3d(p.x() * p.x(), p.x() * p.y(), p.y() * p.y()));
    }
    return p;
  }
  // The same on camera-frame directions: the model's direction to the observed one, and back
  // (unit directions; a direction is returned as given when the correction is the identity).
  Eigen::Vector3d ApplyToRay(const Eigen::Vector3d& model_ray) const {
    if (IsIdentity()) return model_ray;
    return RayOfPlanePoint(Apply(PlanePointOfRay(model_ray)));
  }
  Eigen::Vector3d InvertRay(const Eigen::Vector3d& observed_ray) const {
    if (IsIdentity()) return observed_ray;
    return RayOfPlanePoint(Invert(PlanePointOfRay(observed_ray)));
  }
};

}  // namespace skyreg
