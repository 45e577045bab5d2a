// skyreg/calibrate/calibrate_internal.cc: block scales and free-index lists.
#include "skyreg/calibrate/calibrate_internal.h"

#include <cmath>

namespace skyreg::calibrate_internal {

Block BlockScales(const Intrinsics& initial) {
  using L = IntrinsicsLayout;
  const double f0 = std::abs(initial.fx);
  // Normalised half-diagonal of the undistorted image: the largest |(xn, yn)| a star can have.
  const double r_max = 0.5 * std::hypot(initial.width, initial.height) / f0;
  Block scale{};
  scale[L::kFx] = f0;
  scale[L::kFy] = f0;
  scale[L::kCx] = f0;
  scale[L::kCy] = f0;
  // A unit change of the scaled k_n moves a star at r_max by about f0 * r_max pixels, as a unit
  // change of the scaled fx does.
  scale[L::kK1] = 1.0 / std::pow(r_max, 2);
  scale[L::kK2] = 1.0 / std::pow(r_max, 4);
  scale[L::kK3] = 1.0 / std::pow(r_max, 6);
  scale[L::kP1] = 1.0 / r_max;
  scale[L::kP2] = 1.0 / r_max;
  return scale;
}

std::vector<int> FreeFullIndices(const IntrinsicsParamSet& set) {
  using L = IntrinsicsLayout;
  std::vector<int> free;
  if (set.focal == IntrinsicsParamSet::Focal::kSingle) free.push_back(L::kFx);
  if (set.focal == IntrinsicsParamSet::Focal::kSeparate) {
    free.push_back(L::kFx);
    free.push_back(L::kFy);
  }
  if (set.principal_point) {
    free.push_back(L::kCx);
    free.push_back(L::kCy);
  }
  for (int k = 0; k < set.radial_terms; ++k) free.push_back(L::kK1 + k);
  if (set.tangential) {
    free.push_back(L::kP1);
    free.push_back(L::kP2);
  }
  return free;  // increasing index order, as ceres::SubsetManifold orders its tangent space
}

}  // namespace skyreg::calibrate_internal
