// skyreg/camera/intrinsics.h: the camera's intrinsics: a projection (perspective with
// Brown-Conrady distortion, or one of four fisheye projections with a Kannala-Brandt radial
// polynomial), the principal point, fx/fy and parity.
//
// Frames and units (docs/conventions.md, "Camera frame and projection"):
//  - Camera frame: right-handed, +z the optical axis out into the scene, +x toward increasing u,
//    +y toward increasing v.
//  - Pixels: 0-based, the CENTRE of the first pixel is (0, 0); u to the right, v downward. The
//    image covers u in [-0.5, width - 0.5] and v in [-0.5, height - 0.5].
//  - Perspective projection (Projection::kPerspective, the default) of p = (x, y, z), z > 0:
//      xn = x / z, yn = y / z, r2 = xn^2 + yn^2
//      radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
//      xd = xn radial + 2 p1 xn yn + p2 (r2 + 2 xn^2)
//      yd = yn radial + p1 (r2 + 2 yn^2) + 2 p2 xn yn
//      u = fx xd + cx,  v = fy yd + cy
//    (Brown 1966, "Decentering distortion of lenses"; the same ordering of p1, p2 as OpenCV.)
//  - Fisheye projections of the off-axis angle theta = atan2(sqrt(x^2 + y^2), z), in [0, pi]
//    (rays behind the camera plane, theta > 90 deg, are valid: 190 deg lenses):
//      theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6)   (Kannala-Brandt radial
//                polynomial in theta, radians; OpenCV's fisheye model without k4)
//      r = g(theta_d), with g by projection (unit focal length):
//        equidistant   g(t) = t               (wcslib ARC)
//        equisolid     g(t) = 2 sin(t / 2)    (wcslib ZEA)
//        stereographic g(t) = 2 tan(t / 2)    (wcslib STG)
//        orthographic  g(t) = sin(t)          (wcslib SIN)
//      xd = r x / sqrt(x^2 + y^2), yd = r y / sqrt(x^2 + y^2)   (on the axis: xd = yd = 0)
//      u = fx xd + cx,  v = fy yd + cy
//    p1 and p2 are not used by the fisheye projections and must be zero (Check()).
//  - Parity: fx < 0 is a mirrored image (a diagonal mirror, a flipped readout); fy stays > 0.
//    Parity is a solved quantity, never an assumption.
//  - Image circle (image_circle_px > 0): the usable frame is the disc of that radius about the
//    principal point (a circular fisheye); IsInImage tests it too.
//
// The templated free functions take the parameter array laid out by IntrinsicsLayout so Ceres
// Jets pass through (ceres::Jet or any type with the arithmetic operators, std::sqrt/abs/atan2/
// sin/cos/tan/asin/atan found by ADL, and a public scalar member `a`). The array's last value is
// the projection's code (Projection as a number, never a free parameter); the Intrinsics struct
// is the double convenience form and writes it in Params().
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <string_view>

namespace skyreg {

// Index of each intrinsic parameter in the parameter array (a Ceres parameter block).
struct IntrinsicsLayout {
  static constexpr int kFx = 0;  // focal length along u, pixels; negative = mirrored image
  static constexpr int kFy = 1;  // focal length along v, pixels; > 0
  static constexpr int kCx = 2;  // principal point u, pixels
  static constexpr int kCy = 3;  // principal point v, pixels
  static constexpr int kK1 = 4;  // radial r^2 coefficient
  static constexpr int kK2 = 5;  // radial r^4 coefficient
  static constexpr int kK3 = 6;  // radial r^6 coefficient
  static constexpr int kP1 = 7;  // tangential (decentering) p1
  static constexpr int kP2 = 8;  // tangential (decentering) p2
  // The numeric coefficients above: the values a fit may free (a Ceres block's size).
  static constexpr int kNumCoefficients = 9;
  // The projection's code (static_cast<double>(Projection)); fixed, never fitted.
  static constexpr int kProjection = 9;
  // Length of the whole parameter array ImgFromCam<T> / CamFromImg<T> read.
  static constexpr int kNumParams = 10;
  // Each parameter's name in covariance_names, JSON and messages, by index.
  static constexpr const char* kNames[kNumParams] = {
      "fx_px", "fy_px", "cx_px", "cy_px", "k1", "k2", "k3", "p1", "p2", "projection"};
  // The index of the parameter called `name`, or -1.
  static constexpr int IndexOf(std::string_view name) {
    for (int i = 0; i < kNumParams; ++i) {
      if (name == kNames[i]) return i;
    }
    return -1;
  }
};

// The projection of the camera model (see the header comment for the formulas).
enum class Projection {
  kPerspective = 0,    // pinhole + Brown-Conrady (the default; every file without a name)
  kEquidistant = 1,    // r = f theta_d
  kEquisolid = 2,      // r = 2 f sin(theta_d / 2)
  kStereographic = 3,  // r = 2 f tan(theta_d / 2)
  kOrthographic = 4,   // r = f sin(theta_d)
};
inline constexpr int kNumProjections = 5;
// "perspective", "equidistant", "equisolid", "stereographic", "orthographic".
std::string_view ProjectionName(Projection projection);
// The projection called `name` (one of the above); throws InputError naming `what` otherwise.
Projection ParseProjection(std::string_view name, std::string_view what = "projection");
inline bool IsFisheye(Projection projection) { return projection != Projection::kPerspective; }
// Whether a direction in the camera frame can be projected at all (before the validity region
// of the terms): perspective, in front of the camera (z > 0); fisheye, anything but the -z axis.
inline bool CanProject(Projection projection, const Eigen::Vector3d& dir_in_cam) {
  if (!IsFisheye(projection)) return dir_in_cam.z() > 0;
  return dir_in_cam.z() > 0 || dir_in_cam.head<2>().squaredNorm() > 0;
}

namespace camera_internal {
inline double ScalarPart(double x) { return x; }
template <typename T>
double ScalarPart(const T& jet) {
  return ScalarPart(jet.a);  // ceres::Jet; recursion allows nested Jets
}
}  // namespace camera_internal

// Applies the Brown-Conrady distortion to normalised coordinates (xn, yn) = (x/z, y/z).
template <typename T>
void DistortNormalized(const T* params, const T& xn, const T& yn, T* xd, T* yd) {
  using L = IntrinsicsLayout;
  const T x2 = xn * xn;
  const T y2 = yn * yn;
  const T xy = xn * yn;
  const T r2 = x2 + y2;
  const T radial = T(1.0) + r2 * (params[L::kK1] + r2 * (params[L::kK2] + r2 * params[L::kK3]));
  *xd = xn * radial + T(2.0) * params[L::kP1] * xy + params[L::kP2] * (r2 + T(2.0) * x2);
  *yd = yn * radial + params[L::kP1] * (r2 + T(2.0) * y2) + T(2.0) * params[L::kP2] * xy;
}

namespace camera_internal {
// The projection encoded in a parameter array (IntrinsicsLayout::kProjection).
template <typename T>
Projection ProjectionOf(const T* params) {
  const long code = std::lround(ScalarPart(params[IntrinsicsLayout::kProjection]));
  return code >= 0 && code < kNumProjections ? static_cast<Projection>(code)
                                             : Projection::kPerspective;
}
// theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6).
template <typename T>
T FisheyeThetaDistorted(const T* params, const T& theta) {
  using L = IntrinsicsLayout;
  const T s = theta * theta;
  return theta * (T(1.0) + s * (params[L::kK1] + s * (params[L::kK2] + s * params[L::kK3])));
}
// d theta_d / d theta = 1 + 3 k1 theta^2 + 5 k2 theta^4 + 7 k3 theta^6.
template <typename T>
T FisheyeThetaSlope(const T* params, const T& theta) {
  using L = IntrinsicsLayout;
  const T s = theta * theta;
  return T(1.0) + s * (T(3.0) * params[L::kK1] +
                       s * (T(5.0) * params[L::kK2] + s * (T(7.0) * params[L::kK3])));
}
// r = g(theta_d) at unit focal length.
template <typename T>
T FisheyeRadius(Projection projection, const T& theta_d) {
  using std::sin;
  using std::tan;
  switch (projection) {
    case Projection::kEquisolid: return T(2.0) * sin(theta_d * T(0.5));
    case Projection::kStereographic: return T(2.0) * tan(theta_d * T(0.5));
    case Projection::kOrthographic: return sin(theta_d);
    default: return theta_d;  // equidistant
  }
}
// The largest theta_d where g is increasing (the projection's own domain), radians.
inline double FisheyeMaxThetaDistorted(Projection projection) {
  return projection == Projection::kOrthographic ? M_PI / 2 : M_PI;
}
}  // namespace camera_internal

// Fisheye projection (header comment) of a point to the distorted plane (xd, yd), before the
// focal lengths and the principal point. No validity test (see IsFisheyeThetaValid).
template <typename T>
void FisheyeDistortedFromCam(const T* params, Projection projection, const T* point_in_cam,
                             T* xd, T* yd) {
  using std::atan2;
  using std::sqrt;
  const T rho2 = point_in_cam[0] * point_in_cam[0] + point_in_cam[1] * point_in_cam[1];
  if (!(camera_internal::ScalarPart(rho2) > 0)) {
    // On the axis: r = theta to first order (g'(0) = 1, d theta_d / d theta = 1 at 0), so
    // xd = x / z keeps the derivatives right where sqrt(rho2) has none.
    *xd = point_in_cam[0] / point_in_cam[2];
    *yd = point_in_cam[1] / point_in_cam[2];
    return;
  }
  const T rho = sqrt(rho2);
  const T theta = atan2(rho, point_in_cam[2]);
  const T r = camera_internal::FisheyeRadius(
      projection, camera_internal::FisheyeThetaDistorted(params, theta));
  *xd = r * point_in_cam[0] / rho;
  *yd = r * point_in_cam[1] / rho;
}

// Projects a point (or direction) in the camera frame to pixels by the array's projection.
// Precondition, perspective: point_in_cam[2] > 0 (in front of the camera); fisheye: the point
// is not on the -z axis. Not checked here so the function stays branch-free for Ceres (the
// projection's branch is taken on a constant).
template <typename T>
void ImgFromCam(const T* params, const T* point_in_cam, T* uv) {
  using L = IntrinsicsLayout;
  const Projection projection = camera_internal::ProjectionOf(params);
  T xd, yd;
  if (projection == Projection::kPerspective) {
    const T xn = point_in_cam[0] / point_in_cam[2];
    const T yn = point_in_cam[1] / point_in_cam[2];
    DistortNormalized(params, xn, yn, &xd, &yd);
  } else {
    FisheyeDistortedFromCam(params, projection, point_in_cam, &xd, &yd);
  }
  uv[0] = params[L::kFx] * xd + params[L::kCx];
  uv[1] = params[L::kFy] * yd + params[L::kCy];
}

// Valid region of a fisheye projection: the off-axis angles theta in [0, theta_max) where the
// image radius r(theta) = g(theta_d(theta)) increases strictly from the axis, i.e. theta < pi,
// d theta_d / d theta > 0 on the whole of [0, theta] (tested exactly: the slope is a cubic in
// theta^2, its minimum over the interval is at an end or at a root of its derivative), and
// theta_d(theta) below the projection's own limit (pi / 2 for orthographic, pi otherwise).
// Outside it a star could fold back into the image. Takes a double parameter array.
bool IsFisheyeThetaValid(const double* params, double theta_rad);

// Valid region of the distortion: the points (xn, yn) where the radial factor is positive and
// the Jacobian of the distortion map has a positive determinant, i.e. the sheet of the map that
// contains the identity at the centre. Outside it (beyond the radius where barrel distortion
// folds back) a polynomial model is meaningless: a star there could fold into the image.
// IsDistortionValid tests a normalised point; the double Intrinsics methods apply it.
//
// Undistortion: finds (xn, yn) with Distort(xn, yn) = (xd, yd) by Newton's method on the 2x2
// system, started at (xd, yd). Convergence criterion: the Newton step's largest component is
// <= kUndistortStepTol * (1 + |(xn, yn)|_inf). Newton converges quadratically near the root, so
// the accepted point is within about the rounding of double arithmetic of the true inverse
// (~1e-16 in normalised units, i.e. ~1e-11 px at fx = 60000 px). Returns false when the step
// limit is reached, the Jacobian is singular, or the root found lies outside the valid region
// (a pixel that no point of the valid region maps to). With Jets the final iteration is taken
// at the converged point, so the derivative part equals the implicit-function derivative.
inline constexpr double kUndistortStepTol = 1e-14;
inline constexpr int kUndistortMaxIterations = 50;

namespace camera_internal {
// Radial factor and Jacobian [[j00, j01], [j01, j11]] of the distortion map at (x, y).
template <typename T>
void DistortionJacobian(
    const T* params, const T& x, const T& y, T* radial, T* j00, T* j01, T* j11) {
  using L = IntrinsicsLayout;
  const T x2 = x * x;
  const T y2 = y * y;
  const T xy = x * y;
  const T r2 = x2 + y2;
  const T& k1 = params[L::kK1];
  const T& k2 = params[L::kK2];
  const T& k3 = params[L::kK3];
  const T& p1 = params[L::kP1];
  const T& p2 = params[L::kP2];
  *radial = T(1.0) + r2 * (k1 + r2 * (k2 + r2 * k3));
  const T g = k1 + r2 * (T(2.0) * k2 + T(3.0) * k3 * r2);  // d radial / d r2
  *j00 = *radial + T(2.0) * x2 * g + T(2.0) * p1 * y + T(6.0) * p2 * x;
  *j01 = T(2.0) * xy * g + T(2.0) * p1 * x + T(2.0) * p2 * y;  // = j10
  *j11 = *radial + T(2.0) * y2 * g + T(6.0) * p1 * y + T(2.0) * p2 * x;
}
}  // namespace camera_internal

// True when the normalised point (xn, yn) lies in the valid region (see above).
inline bool IsDistortionValid(const double* params, double xn, double yn) {
  double radial, j00, j01, j11;
  camera_internal::DistortionJacobian(params, xn, yn, &radial, &j00, &j01, &j11);
  return radial > 0 && j00 * j11 - j01 * j01 > 0;
}

template <typename T>
bool UndistortNormalized(const T* params, const T& xd, const T& yd, T* xn, T* yn) {
  using camera_internal::ScalarPart;
  using std::abs;
  T x = xd;
  T y = yd;
  for (int iteration = 0; iteration < kUndistortMaxIterations; ++iteration) {
    T fx_val, fy_val;
    DistortNormalized(params, x, y, &fx_val, &fy_val);
    const T rx = fx_val - xd;
    const T ry = fy_val - yd;
    T radial, j00, j01, j11;
    camera_internal::DistortionJacobian(params, x, y, &radial, &j00, &j01, &j11);
    const T det = j00 * j11 - j01 * j01;
    if (!(abs(ScalarPart(det)) > 1e-300)) return false;
    const T step_x = (j11 * rx - j01 * ry) / det;
    const T step_y = (j00 * ry - j01 * rx) / det;
    x -= step_x;
    y -= step_y;
    const double step = std::max(abs(ScalarPart(step_x)), abs(ScalarPart(step_y)));
    const double size = std::max(abs(ScalarPart(x)), abs(ScalarPart(y)));
    if (!std::isfinite(step)) return false;
    if (step <= kUndistortStepTol * (1.0 + size)) {
      if (!(ScalarPart(radial) > 0 && ScalarPart(det) > 0)) return false;  // another sheet
      *xn = x;
      *yn = y;
      return true;
    }
  }
  return false;
}

// Fisheye inverse: theta_d from r by g's closed-form inverse, then theta from theta_d by
// Newton's method on theta (1 + k1 theta^2 + ...) = theta_d started at theta_d; accepted when
// the step is <= kUndistortStepTol * (1 + theta), i.e. theta to ~1e-14 rad (1e-11 px at
// f = 1000 px). Writes the unit ray. Returns false when r lies outside g's range, Newton does
// not converge, or the root is outside the valid region (IsFisheyeThetaValid). With Jets the
// last iteration runs at the converged point, so the derivative is the implicit one.
template <typename T>
bool FisheyeCamFromDistorted(const T* params, Projection projection, const T& xd, const T& yd,
                             T* ray_in_cam) {
  using camera_internal::ScalarPart;
  using std::abs;
  using std::asin;
  using std::atan;
  using std::cos;
  using std::sin;
  using std::sqrt;
  const T r2 = xd * xd + yd * yd;
  if (!(ScalarPart(r2) > 0)) {  // the axis; (xd, yd, 1) carries the first-order derivatives
    ray_in_cam[0] = xd;
    ray_in_cam[1] = yd;
    ray_in_cam[2] = T(1.0);
    return true;
  }
  const T r = sqrt(r2);
  const double r_value = ScalarPart(r);
  T theta_d;
  switch (projection) {
    case Projection::kEquisolid:
      if (!(r_value < 2.0)) return false;
      theta_d = T(2.0) * asin(r * T(0.5));
      break;
    case Projection::kStereographic: theta_d = T(2.0) * atan(r * T(0.5)); break;
    case Projection::kOrthographic:
      if (!(r_value < 1.0)) return false;
      theta_d = asin(r);
      break;
    default: theta_d = r; break;
  }
  T theta = theta_d;
  bool converged = false;
  for (int iteration = 0; iteration < kUndistortMaxIterations; ++iteration) {
    const T slope = camera_internal::FisheyeThetaSlope(params, theta);
    if (!(abs(ScalarPart(slope)) > 1e-300)) return false;
    const T step = (camera_internal::FisheyeThetaDistorted(params, theta) - theta_d) / slope;
    theta -= step;
    const double step_value = abs(ScalarPart(step));
    if (!std::isfinite(step_value)) return false;
    if (step_value <= kUndistortStepTol * (1.0 + abs(ScalarPart(theta)))) {
      converged = true;
      break;
    }
  }
  if (!converged) return false;
  double scalar_params[IntrinsicsLayout::kNumParams];
  for (int i = 0; i < IntrinsicsLayout::kNumParams; ++i) scalar_params[i] = ScalarPart(params[i]);
  if (!IsFisheyeThetaValid(scalar_params, ScalarPart(theta))) return false;
  const T sin_theta = sin(theta);
  ray_in_cam[0] = sin_theta * xd / r;
  ray_in_cam[1] = sin_theta * yd / r;
  ray_in_cam[2] = cos(theta);
  return true;
}

// Pixel to ray in the camera frame. Perspective: writes (xn, yn, 1) (NOT unit length); false
// when the undistortion does not converge (see UndistortNormalized). Fisheye: writes the unit
// ray (z <= 0 beyond 90 deg off the axis); false as FisheyeCamFromDistorted says. Callers that
// need a direction normalise.
template <typename T>
bool CamFromImg(const T* params, const T* uv, T* ray_in_cam) {
  using L = IntrinsicsLayout;
  const T xd = (uv[0] - params[L::kCx]) / params[L::kFx];
  const T yd = (uv[1] - params[L::kCy]) / params[L::kFy];
  const Projection projection = camera_internal::ProjectionOf(params);
  if (projection != Projection::kPerspective) {
    return FisheyeCamFromDistorted(params, projection, xd, yd, ray_in_cam);
  }
  if (!UndistortNormalized(params, xd, yd, &ray_in_cam[0], &ray_in_cam[1])) return false;
  ray_in_cam[2] = T(1.0);
  return true;
}

// The intrinsics of one camera, in pixels.
struct Intrinsics {
  int width = 0;   // image width, pixels (number of columns)
  int height = 0;  // image height, pixels (number of rows)
  double fx = 0;   // focal length along u, pixels; negative means a mirrored image
  double fy = 0;   // focal length along v, pixels; > 0
  double cx = 0;   // principal point u, pixels (0-based, pixel centres at integers)
  double cy = 0;   // principal point v, pixels
  double k1 = 0;   // radial distortion coefficients (see the header comment)
  double k2 = 0;
  double k3 = 0;
  double p1 = 0;  // tangential distortion coefficients
  double p2 = 0;
  Projection projection = Projection::kPerspective;  // k1..k3 are theta's terms for a fisheye
  double image_circle_px = 0;  // radius of the usable disc about (cx, cy), pixels; 0: none

  // Nominal intrinsics from the data sheet: fx = fy = focal_mm / pixel_um * 1000, principal
  // point at the image centre ((width - 1) / 2, (height - 1) / 2), no distortion, parity +1.
  // Throws InputError when an argument is not positive.
  static Intrinsics FromNominal(double focal_mm, double pixel_um, int width, int height);

  // The parameter array (IntrinsicsLayout) and back.
  std::array<double, IntrinsicsLayout::kNumParams> Params() const;
  void SetParams(const double* params);

  // +1 for a normal image, -1 for a mirrored one (fx < 0).
  int Parity() const { return fx < 0 ? -1 : 1; }
  // True unless the model is a pure pinhole (perspective without distortion): a fisheye
  // always has it (its projection is not x / z).
  bool HasDistortion() const {
    return IsFisheye(projection) || k1 != 0 || k2 != 0 || k3 != 0 || p1 != 0 || p2 != 0;
  }

  // Throws InputError unless width, height > 0, fx != 0, fy > 0, everything is finite,
  // image_circle_px >= 0, and p1 = p2 = 0 for a fisheye projection.
  void Check() const;
  // Check() and the ranges a real camera lies in, for values a user gives (a rig file) and for
  // the start of a fit (Ceres aborted on a principal point of 1e9 px): width and height at
  // most kMaxIntrinsicsSide, |fx| and fy in [kMinFocalPx, kMaxFocalPx], the principal point
  // at most one image size outside the image (cx in [-width, 2 width], cy likewise), each
  // distortion coefficient within +-kMaxDistortion. InputError names `what` and the value.
  void CheckPlausible(const std::string& what) const;
  static constexpr int kMaxIntrinsicsSide = 1 << 20;
  static constexpr double kMinFocalPx = 1e-3;
  static constexpr double kMaxFocalPx = 1e9;  // 10 m focal length on 10 nm pixels
  static constexpr double kMaxDistortion = 1e3;

  // Projects a point in the camera frame; (NaN, NaN) when the point lies outside the model's
  // valid region: perspective, z <= 0 or outside IsDistortionValid; fisheye, outside
  // IsFisheyeThetaValid (theta > 90 deg is valid). Not limited to the image or its circle.
  Eigen::Vector2d ImgFromCam(const Eigen::Vector3d& point_in_cam) const;
  // Unit ray in the camera frame through pixel uv; (NaN, NaN, NaN) when the inverse does not
  // converge or leaves the valid region (uv far outside the region the model maps to).
  Eigen::Vector3d CamFromImg(const Eigen::Vector2d& uv) const;

  // True when uv lies inside the image shrunk by margin_px on every side, the image being
  // [-0.5, width - 0.5] x [-0.5, height - 0.5] (pixel edges), and, with an image circle,
  // within image_circle_px - margin_px of the principal point.
  bool IsInImage(const Eigen::Vector2d& uv, double margin_px = 0.0) const;

  // Field-of-view helpers, radians, computed through CamFromImg (distortion included):
  // the largest angle between the optical axis (+z) and the rays through the four outer image
  // corners (pixel edges); the full angle between the rays through the middle of the left and
  // right edges (row cy) and of the top and bottom edges (column cx). A corner outside the
  // image circle or the distortion's valid region (where the radial map folds) is replaced by
  // the last usable point on the line from the principal point to it (so a circular fisheye's
  // half diagonal is its circle's edge, and a barrel lens's the fold's).
  double HalfDiagonalFovRad() const;
  double HorizontalFovRad() const;
  double VerticalFovRad() const;
  // Angle subtended by one pixel at the principal point, radians: atan(1 / |fx|) along u.
  double PixelScaleRad() const { return std::atan(1.0 / std::abs(fx)); }

  // "4608x3702 fx=-60446.2 fy=60446.2 cx=2303.5 cy=1850.5 k=(0,0,0) p=(0,0)"; a fisheye
  // adds " projection=equisolid", an image circle " circle=1020".
  std::string ToString() const;

  bool operator==(const Intrinsics&) const = default;
};

}  // namespace skyreg
