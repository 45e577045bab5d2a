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
// Refraction without a site (issue 21 section 1): a polynomial holds refraction to second order
// only, and at low elevations or across wide fields the third order is tenths of a pixel (135 mm
// at 25 deg elevation: 0.2 px at the edge) and near the horizon of an all-sky camera arcminutes.
// So the correction can also carry refraction itself, about a zenith it knows only as a
// direction in the camera frame: a model ray is first lifted toward `zenith` by
// dz = refraction_a tan z + refraction_b tan^3 z (z its angle from the zenith), as ERFA's
// eraAtioq lifts an unrefracted direction (the same A tan z + B tan^3 z model with its
// Newton-Raphson step, and its precautions below 2.9 deg elevation), then the polynomial acts.
// Written here rather than called from ERFA because eraAtioq takes a whole CIRS astrometry
// context and a site's latitude, which a sky-frame solve does not have, and this layer does not
// link ERFA; calibrate/camera_fit_test.cc checks it against eraAtioq (through sky/observed.h) to
// micro-arcseconds. Observed ray = Polynomial(Refract(model ray)).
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
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <type_traits>

#include "skyreg/camera/intrinsics.h"

namespace skyreg {

// The ray path below is templated on the scalar type T (double, or a ceres::Jet: the sky-frame
// plane step differentiates it automatically, calibrate/camera_fit.cc); the double overloads are
// the same code. Where the double version takes a branch on a value (the axis, the clamps), the
// Jet version takes it on the value's scalar part and keeps first-order derivatives there.

// The plane point of a camera-frame direction (any length). NaN for the two directions that
// have none: the zero vector and the axis's antipode (180 deg, where every azimuth meets).
// On the axis the point is (x/z, y/z) to first order, which is what a Jet carries there
// (atan2(rho, z) / rho has no derivative at rho = 0).
template <typename T>
Eigen::Matrix<T, 2, 1> PlanePointOfRay(const Eigen::Matrix<T, 3, 1>& ray) {
  using camera_internal::ScalarPart;
  using std::atan2;
  using std::hypot;
  const T rho = hypot(ray.x(), ray.y());
  if (!(ScalarPart(rho) > 0)) {
    if (ScalarPart(ray.z()) > 0) {  // on the axis
      if constexpr (std::is_same_v<T, double>) {
        return Eigen::Vector2d::Zero();
      } else {
        return Eigen::Matrix<T, 2, 1>(ray.x() / ray.z(), ray.y() / ray.z());
      }
    }
    return Eigen::Matrix<T, 2, 1>::Constant(T(std::numeric_limits<double>::quiet_NaN()));
  }
  return Eigen::Matrix<T, 2, 1>(ray.x(), ray.y()) * (atan2(rho, ray.z()) / rho);
}
inline Eigen::Vector2d PlanePointOfRay(const Eigen::Vector3d& ray) { return PlanePointOfRay<double>(ray); }

// The unit direction of a plane point (PlanePointOfRay's inverse for |point| < pi); NaN for a
// NaN point. At the axis, (x, y, 1) to first order (the Jet's derivatives there).
template <typename T>
Eigen::Matrix<T, 3, 1> RayOfPlanePoint(const Eigen::Matrix<T, 2, 1>& point) {
  using camera_internal::ScalarPart;
  using std::cos;
  using std::sin;
  const T theta = point.norm();
  if (!std::isfinite(ScalarPart(theta))) {
    return Eigen::Matrix<T, 3, 1>::Constant(T(std::numeric_limits<double>::quiet_NaN()));
  }
  if (!(ScalarPart(theta) > 0)) {
    if constexpr (std::is_same_v<T, double>) {
      return Eigen::Vector3d::UnitZ();
    } else {
      return Eigen::Matrix<T, 3, 1>(point.x(), point.y(), T(1.0));
    }
  }
  const T s = sin(theta) / theta;
  return Eigen::Matrix<T, 3, 1>(s * point.x(), s * point.y(), cos(theta));
}
inline Eigen::Vector3d RayOfPlanePoint(const Eigen::Vector2d& point) { return RayOfPlanePoint<double>(point); }

// The ray `ray` (unit) lifted toward the unit direction `zenith` by the refraction
// dz = a tan z + b tan^3 z (radians), with eraAtioq's Newton-Raphson step (the constants are
// for the observed zenith distance, the ray is the unrefracted one) and its precautions: the
// sine of the angle from the zenith is held at >= 1e-6 and its cosine at >= 0.05 (about 2.9 deg
// above the horizon; below, the lift is continuous but not physical; a held value has no
// derivative). Unit result.
template <typename T>
Eigen::Matrix<T, 3, 1> RefractTowardZenith(const Eigen::Matrix<T, 3, 1>& ray,
                                           const Eigen::Matrix<T, 3, 1>& zenith,
                                           const T& a,
                                           const T& b) {
  using camera_internal::ScalarPart;
  const T cos_z = ray.dot(zenith);
  const Eigen::Matrix<T, 3, 1> horizontal = ray - cos_z * zenith;
  const T sin_z_true = horizontal.norm();
  if (!(ScalarPart(sin_z_true) > 0)) return ray;  // at the zenith: no lift, and no direction to lift along
  // std::max(value, floor) as branches on the scalar part (the floor when value < floor).
  const T r = ScalarPart(sin_z_true) < 1e-6 ? T(1e-6) : sin_z_true;
  const T z = ScalarPart(cos_z) < 0.05 ? T(0.05) : cos_z;
  const T tz = r / z;
  const T w = b * tz * tz;
  const T del = (a + w) * tz / (1.0 + (a + 3.0 * w) / (z * z));
  const T cos_del = 1.0 - del * del / 2.0;
  const T f = cos_del - del * z / r;
  return (f * horizontal + (cos_del * cos_z + del * r) * zenith).normalized();
}
inline Eigen::Vector3d RefractTowardZenith(const Eigen::Vector3d& ray, const Eigen::Vector3d& zenith,
                                           double a, double b) {
  return RefractTowardZenith<double>(ray, zenith, a, b);
}

// The polynomial of PlaneCorrection (linear p + quadratic (x^2, x y, y^2)) on any scalar type.
template <typename T>
Eigen::Matrix<T, 2, 1> ApplyPlanePolynomial(const Eigen::Matrix<T, 2, 2>& linear,
                                            const Eigen::Matrix<T, 2, 3>& quadratic,
                                            const Eigen::Matrix<T, 2, 1>& p) {
  return linear * p + quadratic * Eigen::Matrix<T, 3, 1>(p.x() * p.x(), p.x() * p.y(), p.y() * p.y());
}

// PlaneCorrection::ApplyToRay's path with its parts given: the refraction (when `refraction`)
// lifts the normalised ray toward `zenith` by (a, b), then the polynomial (when `polynomial`)
// acts on its plane point. Which parts act is the caller's choice, not read from the values, so
// a Jet at the identity polynomial still carries the polynomial's derivatives.
template <typename T>
Eigen::Matrix<T, 3, 1> CorrectRay(const Eigen::Matrix<T, 3, 1>& model_ray,
                                  bool refraction,
                                  const Eigen::Matrix<T, 3, 1>& zenith,
                                  const T& a,
                                  const T& b,
                                  bool polynomial,
                                  const Eigen::Matrix<T, 2, 2>& linear,
                                  const Eigen::Matrix<T, 2, 3>& quadratic) {
  const Eigen::Matrix<T, 3, 1> refracted =
      refraction ? RefractTowardZenith<T>(model_ray.normalized(), zenith, a, b) : model_ray;
  if (!polynomial) return refracted;
  return RayOfPlanePoint<T>(ApplyPlanePolynomial<T>(linear, quadratic, PlanePointOfRay<T>(refracted)));
}

// RefractTowardZenith's inverse: the unrefracted ray whose lift is `observed` (fixed-point
// iteration; the lift's gradient differs from 1 by ~A sec^2 z, so each step gains that factor:
// 8 steps reach 1e-15 rad at 80 deg).
inline Eigen::Vector3d UnrefractFromZenith(const Eigen::Vector3d& observed, const Eigen::Vector3d& zenith,
                                           double a, double b) {
  Eigen::Vector3d ray = observed;
  for (int i = 0; i < 8; ++i) {
    ray = (ray + observed - RefractTowardZenith(ray, zenith, a, b)).normalized();
  }
  return ray;
}

struct PlaneCorrection {
  // Linear part (identity = none).
  Eigen::Matrix2d linear = Eigen::Matrix2d::Identity();
  // Second-order part: row r holds the coefficients of (x^2, x y, y^2) added to coordinate r.
  Eigen::Matrix<double, 2, 3> quadratic = Eigen::Matrix<double, 2, 3>::Zero();
  // Refraction (see the top): the zenith as a camera-frame unit vector (zero: none) and the
  // constants A, B of dz = A tan z + B tan^3 z, radians. refraction_scale_sigma is the fit's
  // 1-sigma of the refraction's scale (A / the standard atmosphere's A), reported, not applied.
  Eigen::Vector3d zenith = Eigen::Vector3d::Zero();
  double refraction_a = 0;
  double refraction_b = 0;
  double refraction_scale_sigma = 0;

  bool HasRefraction() const { return zenith.squaredNorm() > 0 && (refraction_a != 0 || refraction_b != 0); }
  bool PolynomialIsIdentity() const {
    return linear == Eigen::Matrix2d::Identity() && quadratic.isZero(0.0);
  }
  bool IsIdentity() const { return PolynomialIsIdentity() && !HasRefraction(); }
  Eigen::Vector2d Apply(const Eigen::Vector2d& p) const { return ApplyPlanePolynomial<double>(linear, quadratic, p); }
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
  // With refraction, the polynomial acts on the refracted ray.
  Eigen::Vector3d ApplyToRay(const Eigen::Vector3d& model_ray) const {
    return CorrectRay<double>(model_ray, HasRefraction(), zenith, refraction_a, refraction_b,
                              !PolynomialIsIdentity(), linear, quadratic);
  }
  Eigen::Vector3d InvertRay(const Eigen::Vector3d& observed_ray) const {
    const Eigen::Vector3d refracted =
        PolynomialIsIdentity() ? observed_ray : RayOfPlanePoint(Invert(PlanePointOfRay(observed_ray)));
    if (!HasRefraction() || !refracted.allFinite()) return refracted;
    return UnrefractFromZenith(refracted.normalized(), zenith, refraction_a, refraction_b);
  }
};

}  // namespace skyreg
