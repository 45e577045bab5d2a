#include "skyreg/identify/refit.h"

#include <ceres/rotation.h>
#include <ceres/tiny_solver.h>
#include <ceres/tiny_solver_autodiff_function.h>

#include <array>
#include <cmath>
#include <vector>

#include "skyreg/identify/verify.h"
#include "skyreg/util/error.h"

namespace skyreg::identify_internal {
namespace {

struct Pair {
  Eigen::Vector3d dir0;  // cam_from_ref * reference_dir at the start
  Eigen::Vector2d observed_uv_px;
  double sqrt_weight = 1.0;  // of the current reweighting round (Cauchy), 1 when not robust
};

// The residuals of every pair: sqrt_weight * (ImgFromCam(R(delta) * dir0) - observed), the
// camera's fx, fy times exp(log_scale) and (kNumParameters == 5) k1 + dk1. Parameters:
// delta (angle-axis, 3), log_scale, [dk1].
template <int kNumParameters>
struct PairsCost {
  using L = IntrinsicsLayout;
  const std::vector<Pair>* pairs;
  std::array<double, L::kNumParams> params;

  int NumResiduals() const { return 2 * static_cast<int>(pairs->size()); }

  template <typename T>
  bool operator()(const T* x, T* residual) const {
    T k[L::kNumParams];
    for (int i = 0; i < L::kNumParams; ++i) k[i] = T(params[i]);
    const T scale = exp(x[3]);
    k[L::kFx] *= scale;
    k[L::kFy] *= scale;
    if constexpr (kNumParameters == 5) k[L::kK1] += x[4];
    for (size_t i = 0; i < pairs->size(); ++i) {
      const Pair& p = (*pairs)[i];
      const T d[3] = {T(p.dir0.x()), T(p.dir0.y()), T(p.dir0.z())};
      T q[3];
      ceres::AngleAxisRotatePoint(x, d, q);
      T uv[2];
      ImgFromCam(k, q, uv);
      residual[2 * i] = T(p.sqrt_weight) * (uv[0] - T(p.observed_uv_px.x()));
      residual[2 * i + 1] = T(p.sqrt_weight) * (uv[1] - T(p.observed_uv_px.y()));
    }
    return true;
  }
};

// Reweighting rounds of the robust fit (iteratively reweighted least squares converging to the
// minimum of Cauchy's cost; each round a Levenberg-Marquardt solve at fixed weights).
constexpr int kRobustRounds = 4;

template <int kNumParameters>
bool Solve(std::vector<Pair>& pairs, const Intrinsics& camera, const RefitOptions& options,
           Eigen::Matrix<double, kNumParameters, 1>* x) {
  using Cost = PairsCost<kNumParameters>;
  const Cost cost{&pairs, camera.Params()};
  using Function = ceres::TinySolverAutoDiffFunction<Cost, Eigen::Dynamic, kNumParameters>;
  const Function function(cost);
  ceres::TinySolver<Function> solver;
  solver.options.max_num_iterations = options.max_iterations;
  solver.options.function_tolerance = 1e-10;
  solver.options.gradient_tolerance = 1e-12;
  solver.options.parameter_tolerance = 1e-10;
  const int rounds = options.robust_px > 0 ? kRobustRounds : 1;
  Eigen::VectorXd residual(cost.NumResiduals());
  for (int round = 0; round < rounds; ++round) {
    if (options.robust_px > 0) {
      for (Pair& p : pairs) p.sqrt_weight = 1.0;
      if (!cost(x->data(), residual.data())) return false;
      const double b = options.robust_px * options.robust_px;
      for (size_t i = 0; i < pairs.size(); ++i) {
        const double e2 = residual.segment<2>(2 * i).squaredNorm();
        pairs[i].sqrt_weight = 1.0 / std::sqrt(1.0 + e2 / b);
      }
    }
    solver.Solve(function, x);
    if (!x->allFinite()) return false;
  }
  return true;
}

}  // namespace

double RefitCamera(std::span<const Eigen::Vector3d> reference_dir,
                   std::span<const Eigen::Vector2d> observed_uv_px,
                   Eigen::Matrix3d* cam_from_ref,
                   Intrinsics* camera,
                   const RefitOptions& options) {
  const size_t n = std::min(reference_dir.size(), observed_uv_px.size());
  if (n == 0) return 0.0;
  auto robust_rms = [&]() {
    std::vector<double> norms(n);
    for (size_t k = 0; k < n; ++k) {
      const Eigen::Vector2d uv = camera->ImgFromCam(*cam_from_ref * reference_dir[k]);
      norms[k] = uv.allFinite() ? (uv - observed_uv_px[k]).norm() : 1e6;
    }
    return RobustRmsFromNormsPx(std::move(norms));
  };

  std::vector<Pair> pairs;
  pairs.reserve(n);
  for (size_t k = 0; k < n; ++k) {
    const Eigen::Vector3d dir0 = *cam_from_ref * reference_dir[k];
    if (!camera->ImgFromCam(dir0).allFinite()) continue;  // behind, or outside the valid region
    pairs.push_back({dir0, observed_uv_px[k]});
  }
  if (pairs.size() < 2) return robust_rms();

  // delta (3), log focal scale, [dk1].
  Eigen::Matrix<double, 5, 1> x = Eigen::Matrix<double, 5, 1>::Zero();
  bool ok = false;
  if (options.fit_k1) {
    ok = Solve<5>(pairs, *camera, options, &x);
  } else {
    Eigen::Matrix<double, 4, 1> x4 = Eigen::Matrix<double, 4, 1>::Zero();
    ok = Solve<4>(pairs, *camera, options, &x4);
    x.head<4>() = x4;
  }
  if (ok) {
    Eigen::Matrix3d rotation;
    ceres::AngleAxisToRotationMatrix(x.data(), ceres::ColumnMajorAdapter3x3(rotation.data()));
    const double scale = std::exp(x[3]);
    if (rotation.allFinite() && std::isfinite(scale)) {
      *cam_from_ref = rotation * *cam_from_ref;
      camera->fx *= scale;
      camera->fy *= scale;
      camera->k1 += x[4];
    }
  }
  return robust_rms();
}

std::vector<double> LeaveOneOutResidualsPx(std::span<const Eigen::Vector3d> reference_dir,
                                           std::span<const Eigen::Vector2d> observed_uv_px,
                                           const Eigen::Matrix3d& cam_from_ref,
                                           const Intrinsics& camera,
                                           std::span<const int> left_out,
                                           const RefitOptions& options) {
  const size_t n = std::min(reference_dir.size(), observed_uv_px.size());
  std::vector<double> residuals;
  residuals.reserve(left_out.size());
  std::vector<Eigen::Vector3d> dirs;
  std::vector<Eigen::Vector2d> uvs;
  dirs.reserve(n);
  uvs.reserve(n);
  for (int k : left_out) {
    SKYREG_CHECK(k >= 0 && static_cast<size_t>(k) < n, "left-out pair " << k << " of " << n);
    dirs.clear();
    uvs.clear();
    for (size_t i = 0; i < n; ++i) {
      if (static_cast<int>(i) == k) continue;
      dirs.push_back(reference_dir[i]);
      uvs.push_back(observed_uv_px[i]);
    }
    Eigen::Matrix3d rot = cam_from_ref;
    Intrinsics cam = camera;
    RefitCamera(dirs, uvs, &rot, &cam, options);
    const Eigen::Vector2d uv = cam.ImgFromCam(rot * reference_dir[k]);
    residuals.push_back(uv.allFinite() ? (uv - observed_uv_px[k]).norm() : 1e6);
  }
  return residuals;
}

}  // namespace skyreg::identify_internal
