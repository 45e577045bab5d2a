// skyreg/camera/opencv_model.h: the camera's intrinsics in OpenCV's terms (issue 20 section 3).
//
// What: the camera matrix K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] and the distortion vector
//   that OpenCV's projection functions take, so a calibrated skyreg camera drops into code that
//   calls cv::projectPoints / cv::undistortPoints (perspective) or cv::fisheye::projectPoints /
//   cv::fisheye::undistortPoints (fisheyes).
// Pixels: OpenCV's image coordinates are skyreg's (0-based, the centre of the first pixel at
//   (0, 0), u right, v down), so K is skyreg's fx, fy, cx, cy unchanged (a mirrored image keeps
//   its negative fx: OpenCV's formulas take any sign).
// Perspective: skyreg's Brown-Conrady model is OpenCV's pinhole model term for term
//   (camera/intrinsics.h), so dist_coeffs = (k1, k2, p1, p2, k3) in OpenCV's order, exactly.
// Fisheyes: OpenCV's fisheye model is theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6
//   + k4 theta^8) with r = theta_d (unit focal), i.e. skyreg's equidistant projection with k4 = 0:
//   exact for it. For the equisolid, stereographic and orthographic projections, OpenCV's
//   (k1..k4) are fitted by linear least squares so that theta_d_cv(theta) = g(theta_d(theta))
//   over theta in [0, valid_to]: the same radius for every off-axis angle the frame sees (the
//   frame's largest angle, HalfDiagonalFovRad, which stops at an image circle). OpenCV's fisheye
//   functions take theta = atan(|(x/z, y/z)|), so they cannot represent rays at or beyond 90 deg
//   off the axis (a 180-190 deg lens's rim): valid_to is capped at 89.5 deg and the rays beyond
//   it are not representable (said in the result). max_error_px is the largest radial
//   difference, in pixels (|fx| times the unit-focal difference), between OpenCV's model with
//   these vectors and skyreg's, over 2,000 angles in [0, valid_to] (0 for the exact cases).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "skyreg/camera/intrinsics.h"

namespace skyreg {

struct OpenCvModel {
  std::string model;                 // "pinhole" (cv::projectPoints) or "fisheye" (cv::fisheye)
  std::array<double, 9> camera_matrix{};  // row-major K
  std::vector<double> dist_coeffs;   // pinhole: k1 k2 p1 p2 k3; fisheye: k1 k2 k3 k4
  bool exact = false;                // the same model, not a fitted approximation
  double valid_to_deg = 0;           // fisheye: largest off-axis angle the vectors cover
  double frame_max_deg = 0;          // fisheye: the frame's largest off-axis angle
  double max_error_px = 0;           // largest radial difference over [0, valid_to]
  std::string message;               // what is approximate or not representable, or empty
};

// OpenCV's vectors for `intrinsics` (see the header comment). Throws InputError when the
// intrinsics fail Check().
OpenCvModel ToOpenCv(const Intrinsics& intrinsics);

}  // namespace skyreg
