#include "skyreg/camera/opencv_model.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>

namespace skyreg {

OpenCvModel ToOpenCv(const Intrinsics& intrinsics) {
  intrinsics.Check();
  const Intrinsics& k = intrinsics;
  OpenCvModel out;
  out.camera_matrix = {k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0};
  if (!IsFisheye(k.projection)) {
    out.model = "pinhole";
    out.dist_coeffs = {k.k1, k.k2, k.p1, k.p2, k.k3};
    out.exact = true;
    return out;
  }
  out.model = "fisheye";
  const auto params = k.Params();
  const double frame_max_rad = k.HalfDiagonalFovRad();
  out.frame_max_deg = frame_max_rad * 180.0 / M_PI;
  // OpenCV's fisheye takes theta = atan(r) of the ray's x/z, y/z: below 90 deg only.
  constexpr double kOpenCvMaxThetaRad = 89.5 * M_PI / 180.0;
  const double valid_to_rad = std::min(frame_max_rad, kOpenCvMaxThetaRad);
  out.valid_to_deg = valid_to_rad * 180.0 / M_PI;
  // skyreg's unit-focal radius at off-axis angle theta.
  auto radius = [&](double theta) {
    return camera_internal::FisheyeRadius(k.projection,
                                          camera_internal::FisheyeThetaDistorted(params.data(), theta));
  };
  if (k.projection == Projection::kEquidistant) {
    out.dist_coeffs = {k.k1, k.k2, k.k3, 0.0};
    out.exact = true;
  } else {
    // theta (k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8) = radius(theta) - theta, linear
    // in (k1..k4): a least squares fit over evenly spaced angles (Eigen's QR; four unknowns).
    constexpr int kFitSamples = 1000;
    Eigen::MatrixXd a(kFitSamples, 4);
    Eigen::VectorXd b(kFitSamples);
    for (int i = 0; i < kFitSamples; ++i) {
      const double theta = valid_to_rad * (i + 1) / kFitSamples;
      double power = theta * theta * theta;
      for (int j = 0; j < 4; ++j, power *= theta * theta) a(i, j) = power;
      b(i) = radius(theta) - theta;
    }
    const Eigen::Vector4d c = a.colPivHouseholderQr().solve(b);
    out.dist_coeffs = {c(0), c(1), c(2), c(3)};
  }
  // The check: OpenCV's radius against skyreg's on angles between the fitted ones.
  constexpr int kCheckSamples = 2000;
  for (int i = 0; i <= kCheckSamples; ++i) {
    const double theta = valid_to_rad * (i + 0.5) / (kCheckSamples + 1);
    const double s = theta * theta;
    const std::vector<double>& d = out.dist_coeffs;
    const double opencv = theta * (1 + s * (d[0] + s * (d[1] + s * (d[2] + s * d[3]))));
    out.max_error_px = std::max(out.max_error_px, std::abs(k.fx) * std::abs(opencv - radius(theta)));
  }
  char text[256] = "";
  if (!out.exact) {
    std::snprintf(text, sizeof text,
                  "OpenCV's fisheye model has no %s projection: k1..k4 fitted, within %.3g px "
                  "up to %.1f deg off the axis",
                  std::string(ProjectionName(k.projection)).c_str(), out.max_error_px,
                  out.valid_to_deg);
    out.message = text;
  }
  if (frame_max_rad > kOpenCvMaxThetaRad) {
    std::snprintf(text, sizeof text,
                  "%s%sthe frame reaches %.1f deg off the axis; OpenCV's fisheye functions "
                  "(theta = atan(r)) cannot represent rays beyond 90 deg",
                  out.message.c_str(), out.message.empty() ? "" : "; ", out.frame_max_deg);
    out.message = text;
  }
  return out;
}

}  // namespace skyreg
