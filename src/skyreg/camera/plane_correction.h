// skyreg/camera/plane_correction.h: a small polynomial map of the camera's tangent plane.
//
// A sky-frame (ICRS) solve does not model refraction and aberration (predict/sky_frame.h):
// across a field they are a smooth deformation of the star pattern — to first order a
// stretch (differential refraction compresses the field along the vertical, differential
// aberration toward the apex), to second order a few arcseconds' curvature over a wide field at
// low elevation. The solve fits this map to the stars after the calibration (the isotropic
// scale, the rotation and the radial terms are the camera's own, so they are left out) and the
// WCS fit carries it: observed plane point = Apply(model plane point), where a plane point is
// (x/z, y/z) of a camera-frame direction.
#pragma once

#include <Eigen/Core>

namespace skyreg {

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
};

}  // namespace skyreg
