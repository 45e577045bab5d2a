// skyreg/camera/intrinsics.h: the camera's intrinsics (pinhole + Brown-Conrady distortion).
//
// Frames and units (docs/conventions.md, "Camera frame and projection"):
//  - Camera frame: right-handed, +z the optical axis out into the scene, +x toward increasing u,
//    +y toward increasing v.
//  - Pixels: 0-based, the CENTRE of the first pixel is (0, 0); u to the right, v downward. The
//    image covers u in [-0.5, width - 0.5] and v in [-0.5, height - 0.5].
//  - Projection of a point p = (x, y, z) with z > 0:
//      xn = x / z, yn = y / z, r2 = xn^2 + yn^2
//      radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
//      xd = xn radial + 2 p1 xn yn + p2 (r2 + 2 xn^2)
//      yd = yn radial + p1 (r2 + 2 yn^2) + 2 p2 xn yn
//      u = fx xd + cx,  v = fy yd + cy
//    (Brown 1966, "Decentering distortion of lenses"; the same ordering of p1, p2 as OpenCV.)
//  - Parity: fx < 0 is a mirrored image (a diagonal mirror, a flipped readout); fy stays > 0.
//    Parity is a solved quantity, never an assumption.
//
// The templated free functions take the parameter array laid out by IntrinsicsLayout so Ceres
// Jets pass through (ceres::Jet or any type with the arithmetic operators, std::sqrt/abs found
// by ADL, and a public scalar member `a`). The Intrinsics struct is the double convenience form.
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
  static constexpr int kNumParams = 9;
  // Each parameter's name in covariance_names, JSON and messages, by index.
  static constexpr const char* kNames[kNumParams] = {"fx_px", "fy_px", "cx_px", "cy_px", "k1",
                                                     "k2",    "k3",    "p1",    "p2"};
  // The index of the parameter called `name`, or -1.
  static constexpr int IndexOf(std::string_view name) {
    for (int i = 0; i < kNumParams; ++i) {
      if (name == kNames[i]) return i;
    }
    return -1;
  }
};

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

// Projects a point (or direction) in the camera frame to pixels. Precondition: point_in_cam[2]
// > 0 (in front of the camera); not checked here so the function stays branch-free for Ceres.
template <typename T>
void ImgFromCam(const T* params, const T* point_in_cam, T* uv) {
  using L = IntrinsicsLayout;
  const T xn = point_in_cam[0] / point_in_cam[2];
  const T yn = point_in_cam[1] / point_in_cam[2];
  T xd, yd;
  DistortNormalized(params, xn, yn, &xd, &yd);
  uv[0] = params[L::kFx] * xd + params[L::kCx];
  uv[1] = params[L::kFy] * yd + params[L::kCy];
}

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

// Pixel to ray in the camera frame: writes (xn, yn, 1) (NOT unit length). Returns false when
// the undistortion does not converge (see UndistortNormalized).
template <typename T>
bool CamFromImg(const T* params, const T* uv, T* ray_in_cam) {
  using L = IntrinsicsLayout;
  const T xd = (uv[0] - params[L::kCx]) / params[L::kFx];
  const T yd = (uv[1] - params[L::kCy]) / params[L::kFy];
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

  // Nominal intrinsics from the data sheet: fx = fy = focal_mm / pixel_um * 1000, principal
  // point at the image centre ((width - 1) / 2, (height - 1) / 2), no distortion, parity +1.
  // Throws InputError when an argument is not positive.
  static Intrinsics FromNominal(double focal_mm, double pixel_um, int width, int height);

  // The parameter array (IntrinsicsLayout) and back.
  std::array<double, IntrinsicsLayout::kNumParams> Params() const;
  void SetParams(const double* params);

  // +1 for a normal image, -1 for a mirrored one (fx < 0).
  int Parity() const { return fx < 0 ? -1 : 1; }
  bool HasDistortion() const { return k1 != 0 || k2 != 0 || k3 != 0 || p1 != 0 || p2 != 0; }

  // Throws InputError unless width, height > 0, fx != 0, fy > 0 and everything is finite.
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

  // Projects a point in the camera frame; (NaN, NaN) when point_in_cam.z() <= 0 or the point
  // lies outside the valid region of the distortion (IsDistortionValid).
  Eigen::Vector2d ImgFromCam(const Eigen::Vector3d& point_in_cam) const;
  // Unit ray in the camera frame through pixel uv; (NaN, NaN, NaN) when the undistortion does
  // not converge (uv far outside the region where the distortion is invertible).
  Eigen::Vector3d CamFromImg(const Eigen::Vector2d& uv) const;

  // True when uv lies inside the image shrunk by margin_px on every side, the image being
  // [-0.5, width - 0.5] x [-0.5, height - 0.5] (pixel edges).
  bool IsInImage(const Eigen::Vector2d& uv, double margin_px = 0.0) const;

  // Field-of-view helpers, radians, computed through CamFromImg (distortion included):
  // the largest angle between the optical axis (+z) and the rays through the four outer image
  // corners (pixel edges); the full angle between the rays through the middle of the left and
  // right edges (row cy) and of the top and bottom edges (column cx).
  double HalfDiagonalFovRad() const;
  double HorizontalFovRad() const;
  double VerticalFovRad() const;
  // Angle subtended by one pixel at the principal point, radians: atan(1 / |fx|) along u.
  double PixelScaleRad() const { return std::atan(1.0 / std::abs(fx)); }

  // "4608x3702 fx=-60446.2 fy=60446.2 cx=2303.5 cy=1850.5 k=(0,0,0) p=(0,0)".
  std::string ToString() const;

  bool operator==(const Intrinsics&) const = default;
};

}  // namespace skyreg
