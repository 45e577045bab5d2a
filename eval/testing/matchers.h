// eval/testing/matchers.h: GoogleTest matchers for rotations, cameras and vectors (test
// support, skyreg_testing; include only from tests). Each failure message says by how much:
//   EXPECT_THAT(result.cam_from_icrs, RotationNear(truth, 1 * kArcsecToRad));
//   EXPECT_THAT(solved_intrinsics, IntrinsicsNear(truth, 0.05, 0.5));
//   EXPECT_THAT(uv_px, VectorNear(expected_uv_px, 1e-9));
#pragma once

#include <gmock/gmock.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "eval/testing/test_util.h"
#include "skyreg/camera/intrinsics.h"

namespace skyreg::testing {

// A rotation (Eigen::Quaterniond or Eigen::Matrix3d) within tolerance_rad of `expected`
// (RotationAngleRad).
MATCHER_P2(RotationNear, expected, tolerance_rad, "") {
  const double angle_rad = RotationAngleRad(arg, expected);
  *result_listener << "is " << angle_rad << " rad (" << angle_rad * 206264.80624709636
                   << " arcsec) away";
  return angle_rad <= tolerance_rad;
}

// An Eigen vector of the same size as `expected`, each component within `tolerance`.
MATCHER_P2(VectorNear, expected, tolerance, "") {
  if (arg.size() != expected.size()) {
    *result_listener << "has size " << arg.size() << ", expected " << expected.size();
    return false;
  }
  const double worst = (arg - expected).cwiseAbs().maxCoeff();
  *result_listener << "differs by up to " << worst << " (" << arg.transpose() << ")";
  return worst <= tolerance;
}

// Intrinsics of the same size whose fx, fy are within focal_tolerance_px and cx, cy within
// principal_tolerance_px of `expected` (distortion is compared by the tests that fit it, in
// pixels of its effect, which no single tolerance on coefficients expresses).
MATCHER_P3(IntrinsicsNear, expected, focal_tolerance_px, principal_tolerance_px, "") {
  const Intrinsics& a = arg;
  const Intrinsics& e = expected;
  if (a.width != e.width || a.height != e.height) {
    *result_listener << "is " << a.width << " x " << a.height << " px, expected " << e.width
                     << " x " << e.height;
    return false;
  }
  const double focal_px = std::max(std::abs(a.fx - e.fx), std::abs(a.fy - e.fy));
  const double principal_px = std::max(std::abs(a.cx - e.cx), std::abs(a.cy - e.cy));
  *result_listener << "focal off by " << focal_px << " px, principal point by " << principal_px
                   << " px";
  return focal_px <= focal_tolerance_px && principal_px <= principal_tolerance_px;
}

}  // namespace skyreg::testing
