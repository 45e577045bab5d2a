// skyreg/calibrate/calibrate_internal.h: the Ceres pieces of Calibrate (not a public header).
//
// The parameter state is a quaternion (Eigen storage x, y, z, w) and the 9-value intrinsics
// block in IntrinsicsLayout order, each value divided by BlockScales() (see calibrate.h).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/camera/intrinsics_params.h"

namespace skyreg::calibrate_internal {

using Block = std::array<double, IntrinsicsLayout::kNumParams>;

// How the scaled block maps to the full intrinsics array.
struct BlockMap {
  Block scale{};         // full[i] = block[i] * scale[i]
  bool tie_fy = false;   // single focal: fy = fx * fy_per_fx
  double fy_per_fx = 1;  // fy0 / fx0 of the initial intrinsics (signed: carries the parity)

  template <typename T>
  void Expand(const T* block, T* full) const {
    for (int i = 0; i < IntrinsicsLayout::kNumParams; ++i) full[i] = block[i] * T(scale[i]);
    if (tie_fy) full[IntrinsicsLayout::kFy] = full[IntrinsicsLayout::kFx] * T(fy_per_fx);
  }
};

// Scales making the Jacobian columns comparable: focal length and principal point in units of
// |fx0|, k_n times r_max^(2n), p_n times r_max (r_max: normalised half-diagonal of the image).
Block BlockScales(const Intrinsics& initial);

// Full-array indices a parameter set frees (a single focal frees kFx only; fy is tied).
std::vector<int> FreeFullIndices(const IntrinsicsParamSet& set);

// Reprojection residual of one star, in sigmas: (ImgFromCam(K, q * d) - uv_obs) / sigma.
struct ReprojectionCost {
  Eigen::Vector3d dir_in_enu;
  Eigen::Vector2d uv_obs_px;
  double inv_sigma = 1;
  const BlockMap* map = nullptr;  // outlives the Ceres problem

  template <typename T>
  bool operator()(const T* quaternion, const T* block, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> cam_from_enu(quaternion);
    const Eigen::Matrix<T, 3, 1> dir_in_cam = cam_from_enu * dir_in_enu.cast<T>();
    T full[IntrinsicsLayout::kNumParams];
    map->Expand(block, full);
    T uv[2];
    ImgFromCam(full, dir_in_cam.data(), uv);
    residual[0] = (uv[0] - T(uv_obs_px.x())) * T(inv_sigma);
    residual[1] = (uv[1] - T(uv_obs_px.y())) * T(inv_sigma);
    return true;
  }
};

// Gaussian prior on the principal point: ((cx, cy) - centre) / sigma.
struct PrincipalPointPrior {
  Eigen::Vector2d centre_px;
  double inv_sigma = 1;
  const BlockMap* map = nullptr;

  template <typename T>
  bool operator()(const T* block, T* residual) const {
    residual[0] =
        (block[IntrinsicsLayout::kCx] * T(map->scale[IntrinsicsLayout::kCx]) - T(centre_px.x())) *
        T(inv_sigma);
    residual[1] =
        (block[IntrinsicsLayout::kCy] * T(map->scale[IntrinsicsLayout::kCy]) - T(centre_px.y())) *
        T(inv_sigma);
    return true;
  }
};

}  // namespace skyreg::calibrate_internal
