// Pixel mapping between cameras: hand-worked cases.
#include "skyreg/register/pixel_map.h"

#include <gtest/gtest.h>

#include <cmath>

#include "skyreg/util/units.h"

namespace skyreg {
namespace {

Intrinsics Pinhole(double f_px, int width = 1000, int height = 800) {
  Intrinsics k;
  k.width = width;
  k.height = height;
  k.fx = f_px;
  k.fy = f_px;
  k.cx = (width - 1) / 2.0;
  k.cy = (height - 1) / 2.0;
  return k;
}

TEST(InfiniteHomography, RollOf90DegreesMapsByHand) {
  // Camera j is camera i turned by +90 deg about the common boresight: cam_i_from_cam_j =
  // Rz(+90 deg) takes the camera-j x axis to camera-i y. Pixel (cx + 100, cy) of j is the ray
  // (100/f, 0, 1) in j, (0, 100/f, 1) in i: pixel (cx, cy + 100) of camera i.
  CameraModel i{Pinhole(1000), Eigen::Quaterniond::Identity()};
  CameraModel j{Pinhole(1000),
                Eigen::Quaterniond(Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitZ()))};
  const Eigen::Matrix3d h = InfiniteHomography(i, j);
  const Eigen::Vector2d uv = ApplyHomography(h, Eigen::Vector2d(599.5, 399.5));
  // Exact up to rounding of the rotation matrix (1e-9 px).
  EXPECT_NEAR(uv.x(), 499.5, 1e-9);
  EXPECT_NEAR(uv.y(), 499.5, 1e-9);
  const Eigen::Vector2d full = MapPixel(i, j, Eigen::Vector2d(599.5, 399.5));
  EXPECT_NEAR(full.x(), 499.5, 1e-9);
  EXPECT_NEAR(full.y(), 499.5, 1e-9);
}

TEST(InfiniteHomography, FocalRatioScalesAboutThePrincipalPoint) {
  // Same attitude, f_i = 2 f_j: H = K_i K_j^-1 doubles offsets from the principal point.
  CameraModel i{Pinhole(2000), Eigen::Quaterniond::Identity()};
  CameraModel j{Pinhole(1000), Eigen::Quaterniond::Identity()};
  const Eigen::Vector2d uv =
      ApplyHomography(InfiniteHomography(i, j), Eigen::Vector2d(519.5, 389.5));
  EXPECT_NEAR(uv.x(), 499.5 + 40.0, 1e-9);  // +20 px from cx in j -> +40 px in i
  EXPECT_NEAR(uv.y(), 399.5 - 20.0, 1e-9);  // -10 px from cy in j -> -20 px in i
}

TEST(MapPixel, DistortionIsUndoneAndRedone) {
  // Camera j has barrel distortion k1; camera i is its undistorted twin at the same attitude.
  // A pixel of j at distorted normalised radius xd = 0.2 comes from xn with
  // xn (1 + k1 xn^2) = xd; with k1 = -0.05: xn = 0.2 / (1 - 0.05 xn^2), by hand
  // 0.2 -> 0.2004008 -> 0.2004024 -> 0.2004024.
  Intrinsics kj = Pinhole(1000);
  kj.k1 = -0.05;
  CameraModel j{kj, Eigen::Quaterniond::Identity()};
  CameraModel i{Pinhole(1000), Eigen::Quaterniond::Identity()};
  const Eigen::Vector2d uv = MapPixel(i, j, Eigen::Vector2d(499.5 + 200.0, 399.5));
  double xn = 0.2;
  for (int k = 0; k < 20; ++k) xn -= (xn * (1 - 0.05 * xn * xn) - 0.2) / (1 - 0.15 * xn * xn);
  EXPECT_NEAR(xn, 0.2004024, 1e-7);
  EXPECT_NEAR(uv.x(), 499.5 + 1000 * xn, 1e-6);
  EXPECT_NEAR(uv.y(), 399.5, 1e-9);
  // The sampled map interpolates the same mapping: the map is smooth, 16 px cells.
  const SampledPixelMap sampled = SamplePixelMap(i, j, 16);
  const Eigen::Vector2d interp = sampled.Interpolate(499.5 + 200.0, 399.5);
  // Bilinear error of a smooth map: ~ (cell^2 / 8) * second derivative, ~1e-3 px here.
  EXPECT_NEAR(interp.x(), uv.x(), 2e-3);
  EXPECT_NEAR(interp.y(), uv.y(), 2e-3);
  // The last, shorter cell ends at the last pixel.
  const Eigen::Vector2d corner = sampled.Interpolate(999, 799);
  const Eigen::Vector2d corner_exact = MapPixel(i, j, Eigen::Vector2d(999, 799));
  EXPECT_NEAR((corner - corner_exact).norm(), 0.0, 1e-9);
  // A row at a time gives the same values (rows inside a cell, on a node row, the last row).
  for (int v : {0, 7, 16, 399, 799}) {
    std::vector<Eigen::Vector2d> row(1000);
    sampled.InterpolateRow(v, 1000, row.data());
    for (int u = 0; u < 1000; u += 37) {
      EXPECT_NEAR((row[u] - sampled.Interpolate(u, v)).norm(), 0.0, 1e-9) << u << "," << v;
    }
    EXPECT_NEAR((row[999] - sampled.Interpolate(999, v)).norm(), 0.0, 1e-9);
  }
}

TEST(FieldOverlap, SideBySideFieldsHaveTheirGap) {
  // Each field is +-5 deg wide along u (half-width 500 px = f tan 5 deg, pixel edges at -0.5
  // and 999.5). Camera j is turned 12 deg about the image y axis: the facing edges are at
  // 5 deg and 12 - 5 = 7 deg along the image's middle row, 2 deg apart. Both edges are great
  // circles through the image y axis, so they converge away from the middle row; the images
  // are only 8 px tall (+-4 px = +-0.04 deg) so the gap is 2 deg to (0.04 deg)^2-order terms,
  // ~1e-6 deg.
  const double f = 500.0 / std::tan(5 * kDegToRad);
  CameraModel i{Pinhole(f, 1000, 8), Eigen::Quaterniond::Identity()};
  CameraModel j{Pinhole(f, 1000, 8),
                Eigen::Quaterniond(Eigen::AngleAxisd(-12 * kDegToRad, Eigen::Vector3d::UnitY()))};
  const FieldOverlap o = ComputeFieldOverlap(i, j, 48);
  EXPECT_EQ(o.fraction_i_in_j, 0.0);
  EXPECT_EQ(o.fraction_j_in_i, 0.0);
  EXPECT_NEAR(o.boresight_separation_deg, 12.0, 1e-9);
  // The middle row is sampled exactly (even sample count per side).
  EXPECT_NEAR(o.gap_deg, 2.0, 1e-5);
  // Turned by 5 deg instead: the fields overlap by half (j's left half lies in i: 10 - 5 deg
  // of a 10 deg wide field, taken along u through the tangent plane: not exactly 0.5).
  CameraModel half{Pinhole(f, 1000, 8),
                   Eigen::Quaterniond(Eigen::AngleAxisd(-5 * kDegToRad, Eigen::Vector3d::UnitY()))};
  const FieldOverlap h = ComputeFieldOverlap(i, half, 48);
  EXPECT_GT(h.fraction_j_in_i, 0.45);
  EXPECT_LT(h.fraction_j_in_i, 0.55);
  EXPECT_EQ(h.gap_deg, 0.0);
}

}  // namespace
}  // namespace skyreg
