// skyreg/register/pixel_map.h: mapping pixels from one calibrated camera to another.
//
// Two cameras that see the sky at the SAME instant from the same site (one exposure of a rig)
// see every star along the same observed direction d in ENU, so a pixel of camera j maps to
// camera i through the sky without any star catalogue (paper step 8, eq. 11 and 15-16):
//   x_i ~ K_i R_i d,   x_j ~ K_j R_j d   =>   x_i ~ K_i R_i R_j^T K_j^-1 x_j
// with R = cam_from_enu (our name for the paper's R^T) and K the pinhole matrix
// [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]. The 3x3 matrix H_i_from_j = K_i R_i R_j^T K_j^-1 is
// the infinite homography (Hartley & Zisserman, Multiple View Geometry, 2nd ed., sec. 13.4);
// the paper calls it C_ij. Refraction and aberration are the same for both cameras at one
// instant, so the mapping through ENU is exact (only the lens distortion breaks the
// homography). With distortion the mapping is MapPixel: undistort in j (CamFromImg), rotate,
// distort in i (ImgFromCam).
//
// Frames and units: docs/conventions.md; pixels 0-based (centre of the first pixel at 0, 0).
// Failure: a pixel whose ray cannot be formed (undistortion fails) or that lands behind
// camera i maps to (NaN, NaN); nothing here throws on finite input.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "skyreg/camera/intrinsics.h"

namespace skyreg {

// A calibrated camera at one instant: its intrinsics and cam_from_enu.
struct CameraModel {
  Intrinsics intrinsics;
  Eigen::Quaterniond cam_from_enu = Eigen::Quaterniond::Identity();
};

// K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (distortion ignored).
Eigen::Matrix3d PinholeMatrix(const Intrinsics& intrinsics);

// H_i_from_j = K_i R_i R_j^T K_j^-1 (eq. 16), normalised so that H(2, 2) = 1 when it is not 0.
// Exact for cameras without distortion; with distortion it is the map of the undistorted
// pinhole parts only.
Eigen::Matrix3d InfiniteHomography(const CameraModel& to_i, const CameraModel& from_j);

// The camera's IMAGE frame in ENU, anchored on pixels instead of the principal point: +z is
// the ray through the image centre ((width - 1) / 2, (height - 1) / 2), +x the direction in
// which that ray moves toward increasing u, +y = z x x. Rows of the returned image_from_enu.
// Unlike cam_from_enu it does not trade against the principal point (in a narrow field a
// shifted cx and a tilted camera give nearly the same pixels), so the rotation between two
// cameras' image frames is as well determined as the pixel mapping. Distortion included.
Eigen::Quaterniond ImageFrameFromEnu(const CameraModel& camera);

// Applies a homography to a pixel (NaN when the point maps to infinity).
Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& h, const Eigen::Vector2d& uv);

// The full mapping with distortion: pixel uv_j of camera j -> pixel of camera i
// (CamFromImg in j, ENU, ImgFromCam in i). (NaN, NaN) as described at the top.
Eigen::Vector2d MapPixel(const CameraModel& to_i,
                         const CameraModel& from_j,
                         const Eigen::Vector2d& uv_j);

// A sampled mapping over the pixels of camera j: sample (a, b) is pixel
// (a * step_px, b * step_px) of camera j (the last column/row is clamped to width-1/height-1),
// and uv_i[b * columns + a] its position in camera i (NaN when not mappable). Used for dense
// maps written on request and for fast resampling (the mapping is smooth, so bilinear
// interpolation between samples 16 px apart is accurate to ~1e-4 px for the rigs we register).
struct SampledPixelMap {
  int step_px = 16;
  int columns = 0;
  int rows = 0;
  std::vector<Eigen::Vector2d> uv_i;
  double last_cell_u = 1;  // width of the last column of cells (may be < step_px)
  double last_cell_v = 1;  // height of the last row of cells

  // Bilinear interpolation between the samples at pixel uv_j (NaN near unmappable samples).
  Eigen::Vector2d Interpolate(double u_j, double v_j) const;
  // Interpolate(u, v_j) for every u in [0, width): out[u]. The same values, a row at a time
  // (the v interpolation is done once per sample column).
  void InterpolateRow(double v_j, int width, Eigen::Vector2d* out) const;
  // Sample position in camera j of column a / row b.
  double SampleU(int a, int width) const;
  double SampleV(int b, int height) const;
};

SampledPixelMap SamplePixelMap(const CameraModel& to_i, const CameraModel& from_j, int step_px);

// How much of camera j's image lands inside camera i's, and how far apart they are when not.
struct FieldOverlap {
  double fraction_j_in_i = 0;  // share of camera j's image area inside camera i's image
  double fraction_i_in_j = 0;  // and the other way round
  double gap_deg = 0;          // 0 when they overlap; else smallest angle between edges
  double boresight_separation_deg = 0;
};

// Sampled on a grid_n x grid_n grid over each image and grid_n * 8 points along each edge.
FieldOverlap ComputeFieldOverlap(const CameraModel& i, const CameraModel& j, int grid_n = 48);

}  // namespace skyreg
