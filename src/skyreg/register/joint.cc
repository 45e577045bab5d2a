// skyreg/register/joint.cc: the joint rig problem (one mount attitude per exposure, one
// mounting rotation and one intrinsics block per camera) solved with Ceres.
#include "skyreg/register/joint.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>

#include "skyreg/util/error.h"

namespace skyreg::register_internal {
namespace {

using L = IntrinsicsLayout;
constexpr int kBlock = L::kNumParams;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Reduced slots -> scaled block values: slot value = block value * scale.
struct SlotScales {
  IntrinsicsParamSet params;
  Intrinsics base;
  std::array<double, kBlock> scale{};
  int n = 0;
};

SlotScales MakeScales(const JointCamera& camera) {
  SlotScales s;
  s.params = camera.params;
  s.base = camera.initial;
  const double f0 = std::abs(camera.initial.fx);
  const double r_max = 0.5 * std::hypot(camera.initial.width, camera.initial.height) / f0;
  const std::vector<int> full = camera.params.FullIndices();
  s.n = static_cast<int>(full.size());
  s.scale.fill(1.0);
  for (int slot = 0; slot < s.n; ++slot) {
    switch (full[slot]) {
      case L::kK1:
        s.scale[slot] = std::pow(r_max, -2);
        break;
      case L::kK2:
        s.scale[slot] = std::pow(r_max, -4);
        break;
      case L::kK3:
        s.scale[slot] = std::pow(r_max, -6);
        break;
      case L::kP1:
      case L::kP2:
        s.scale[slot] = 1.0 / r_max;
        break;
      default:
        s.scale[slot] = f0;
        break;  // focal lengths and principal point
    }
  }
  return s;
}

// (ImgFromCam(K, cam_from_mount * mount_from_enu * d) - uv_obs) / sigma.
struct RigReprojectionCost {
  Eigen::Vector3d dir_in_enu;
  Eigen::Vector2d uv_obs_px;
  const SlotScales* scales = nullptr;
  double inv_sigma = 1;

  template <typename T>
  bool operator()(const T* mount_q, const T* cam_q, const T* block, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> mount_from_enu(mount_q);
    const Eigen::Map<const Eigen::Quaternion<T>> cam_from_mount(cam_q);
    const Eigen::Matrix<T, 3, 1> dir_in_cam =
        cam_from_mount * (mount_from_enu * dir_in_enu.cast<T>());
    T reduced[kBlock];
    for (int k = 0; k < scales->n; ++k) reduced[k] = block[k] * T(scales->scale[k]);
    T full[kBlock];
    scales->params.Expand(reduced, scales->base, full);
    T uv[2];
    ImgFromCam(full, dir_in_cam.data(), uv);
    residual[0] = (uv[0] - T(uv_obs_px.x())) * T(inv_sigma);
    residual[1] = (uv[1] - T(uv_obs_px.y())) * T(inv_sigma);
    return true;
  }
};

// ((cx, cy) - centre) / sigma on the principal-point slots of the block.
struct PrincipalPointPriorCost {
  int cx_slot = 0;
  double scale = 1;
  Eigen::Vector2d centre_px;
  double inv_sigma = 1;
  template <typename T>
  bool operator()(const T* block, T* residual) const {
    residual[0] = (block[cx_slot] * T(scale) - T(centre_px.x())) * T(inv_sigma);
    residual[1] = (block[cx_slot + 1] * T(scale) - T(centre_px.y())) * T(inv_sigma);
    return true;
  }
};

struct State {
  std::vector<Eigen::Quaterniond> mount;
  std::vector<Eigen::Quaterniond> cam;
  std::vector<std::array<double, kBlock>> block;
};

Intrinsics IntrinsicsOf(const SlotScales& s, const std::array<double, kBlock>& block) {
  double reduced[kBlock];
  for (int k = 0; k < s.n; ++k) reduced[k] = block[k] * s.scale[k];
  return s.params.Apply(reduced, s.base);
}

// Robust unit-weight scale of 2-D residuals: median |r| / sqrt(2 ln 2) (Rayleigh median).
double RobustScale(const std::vector<double>& norms) {
  if (norms.empty()) return 0;
  std::vector<double> v = norms;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2] / std::sqrt(2.0 * std::log(2.0));
}

}  // namespace

JointSolution SolveJoint(const JointProblem& jp) {
  JointSolution out;
  const int n_cam = static_cast<int>(jp.cameras.size());
  const int n_exp = static_cast<int>(jp.mount_from_enu.size());
  std::vector<SlotScales> scales(n_cam);
  State state;
  state.mount = jp.mount_from_enu;
  state.cam.resize(n_cam);
  state.block.resize(n_cam);
  for (int c = 0; c < n_cam; ++c) {
    scales[c] = MakeScales(jp.cameras[c]);
    state.cam[c] = jp.cameras[c].cam_from_mount.normalized();
    state.block[c].fill(0.0);
    double reduced[kBlock];
    jp.cameras[c].params.Reduce(jp.cameras[c].initial, reduced);
    for (int k = 0; k < scales[c].n; ++k) state.block[c][k] = reduced[k] / scales[c].scale[k];
  }
  for (auto& q : state.mount) q.normalize();

  const size_t n_stars = jp.stars.size();
  out.inlier.assign(n_stars, 1);
  out.residual_px.assign(n_stars, Eigen::Vector2d::Zero());
  if (n_stars < 4) {
    out.message = "fewer than 4 stars in the joint problem";
    return out;
  }

  // Star k's sigma is star_scale * sigma_px[k]: sigma_px carries the relative weights (from
  // the detection), star_scale is 1 in round 0 and then the robust unit-weight scale of the
  // previous round's normalised residuals. Then the principal-point prior (in pixels) has
  // its intended weight against the stars, and chi2 / dof is ~1.
  double star_scale = 1.0;
  auto build = [&](ceres::Problem& problem) {
    for (int e = 0; e < n_exp; ++e) {
      if (!jp.exposure_present[e]) continue;
      problem.AddParameterBlock(
          state.mount[e].coeffs().data(), 4, new ceres::EigenQuaternionManifold);
    }
    for (int c = 0; c < n_cam; ++c) {
      if (!jp.cameras[c].present) continue;
      problem.AddParameterBlock(
          state.cam[c].coeffs().data(), 4, new ceres::EigenQuaternionManifold);
      if (jp.cameras[c].gauge) problem.SetParameterBlockConstant(state.cam[c].coeffs().data());
      double* block = state.block[c].data();
      problem.AddParameterBlock(block, kBlock);
      if (scales[c].n == 0) {
        problem.SetParameterBlockConstant(block);
      } else if (scales[c].n < kBlock) {
        std::vector<int> constant;
        for (int k = scales[c].n; k < kBlock; ++k) constant.push_back(k);
        problem.SetManifold(block, new ceres::SubsetManifold(kBlock, constant));
      }
      if (jp.cameras[c].params.principal_point && jp.cameras[c].prior_sigma_px > 0) {
        const int cx_slot = jp.cameras[c].params.focal == IntrinsicsParamSet::Focal::kSeparate ? 2
                            : jp.cameras[c].params.focal == IntrinsicsParamSet::Focal::kSingle ? 1
                                                                                               : 0;
        auto* prior = new ceres::AutoDiffCostFunction<PrincipalPointPriorCost, 2, kBlock>(
            new PrincipalPointPriorCost{cx_slot,
                                        scales[c].scale[cx_slot],
                                        jp.cameras[c].prior_centre_px,
                                        1.0 / jp.cameras[c].prior_sigma_px});
        problem.AddResidualBlock(prior, nullptr, block);
      }
    }
    for (size_t k = 0; k < n_stars; ++k) {
      if (!out.inlier[k]) continue;
      const JointStar& s = jp.stars[k];
      auto* cost = new ceres::AutoDiffCostFunction<RigReprojectionCost, 2, 4, 4, kBlock>(
          new RigReprojectionCost{
              s.dir_in_enu, s.uv_px, &scales[s.camera], 1.0 / (star_scale * s.sigma_px)});
      problem.AddResidualBlock(cost,
                               nullptr,
                               state.mount[s.exposure].coeffs().data(),
                               state.cam[s.camera].coeffs().data(),
                               state.block[s.camera].data());
    }
  };

  ceres::Solver::Options solver_options;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = jp.max_iterations;
  solver_options.function_tolerance = 1e-12;
  solver_options.gradient_tolerance = 1e-14;
  solver_options.parameter_tolerance = 1e-12;
  solver_options.logging_type = ceres::SILENT;

  std::unique_ptr<ceres::Problem> problem;
  ceres::Solver::Summary summary;
  auto compute_residuals = [&]() {
    std::vector<Intrinsics> k(n_cam);
    for (int c = 0; c < n_cam; ++c) k[c] = IntrinsicsOf(scales[c], state.block[c]);
    for (size_t i = 0; i < n_stars; ++i) {
      const JointStar& s = jp.stars[i];
      const Eigen::Vector3d dir_in_cam =
          state.cam[s.camera] * (state.mount[s.exposure] * s.dir_in_enu);
      const Eigen::Vector2d uv = k[s.camera].ImgFromCam(dir_in_cam);
      out.residual_px[i] = uv - s.uv_px;
      if (!out.residual_px[i].allFinite()) out.residual_px[i].setConstant(1e9);
    }
  };
  for (int round = 0; round <= jp.max_rejection_rounds; ++round) {
    problem = std::make_unique<ceres::Problem>();
    build(*problem);
    ceres::Solve(solver_options, problem.get(), &summary);
    if (!summary.IsSolutionUsable()) {
      out.message = "joint solve failed: " + summary.message;
      out.termination = ceres::TerminationTypeToString(summary.termination_type);
      return out;
    }
    compute_residuals();
    std::vector<double> norms;
    for (size_t i = 0; i < n_stars; ++i) {
      if (out.inlier[i]) norms.push_back(out.residual_px[i].norm() / jp.stars[i].sigma_px);
    }
    const double s = RobustScale(norms);
    const double previous_scale = star_scale;
    star_scale = std::max(s, 1e-6);
    bool changed = round == 0 && std::abs(star_scale / previous_scale - 1) > 0.05;
    for (size_t i = 0; i < n_stars; ++i) {
      const double r = out.residual_px[i].norm();
      const char keep = !(r > jp.outlier_threshold_sigma * s * jp.stars[i].sigma_px &&
                          r > jp.min_outlier_residual_px);
      if (keep != out.inlier[i]) changed = true;
      out.inlier[i] = keep;
    }
    if (!changed || round == jp.max_rejection_rounds) {
      if (changed) {  // the last round changed the set: solve once more over the final set
        problem = std::make_unique<ceres::Problem>();
        build(*problem);
        ceres::Solve(solver_options, problem.get(), &summary);
        compute_residuals();
      }
      break;
    }
  }
  out.termination = ceres::TerminationTypeToString(summary.termination_type);

  // Statistics over the inliers.
  double sum_sq = 0;
  int n_free = 0;
  for (size_t i = 0; i < n_stars; ++i) {
    if (!out.inlier[i]) continue;
    sum_sq += out.residual_px[i].squaredNorm();
    ++out.n_inliers;
  }
  for (int e = 0; e < n_exp; ++e) n_free += jp.exposure_present[e] ? 3 : 0;
  int n_priors = 0;
  for (int c = 0; c < n_cam; ++c) {
    if (!jp.cameras[c].present) continue;
    n_free += (jp.cameras[c].gauge ? 0 : 3) + scales[c].n;
    if (jp.cameras[c].params.principal_point && jp.cameras[c].prior_sigma_px > 0) ++n_priors;
  }
  out.dof = 2 * out.n_inliers + 2 * n_priors - n_free;
  out.rms_px = out.n_inliers > 0 ? std::sqrt(sum_sq / (2.0 * out.n_inliers)) : 0;
  const double chi2 = 2.0 * summary.final_cost;
  out.unit_weight_sigma = out.dof > 0 ? std::sqrt(chi2 / out.dof) : kNaN;

  out.intrinsics.resize(n_cam);
  out.cam_from_mount = state.cam;
  out.mount_from_enu = state.mount;
  for (int c = 0; c < n_cam; ++c) out.intrinsics[c] = IntrinsicsOf(scales[c], state.block[c]);
  out.success = true;

  // Covariance (tangent space; EigenQuaternionManifold: x + delta = exp-quaternion(delta) * x,
  // a rotation by 2 |delta| on the left, so rotation vector = 2 delta).
  out.camera_rotation_covariance = Eigen::MatrixXd::Zero(3 * n_cam, 3 * n_cam);
  out.mount_covariance.assign(n_exp, Eigen::Matrix3d::Constant(kNaN));
  out.slot_names.resize(n_cam);
  out.slot_covariance.resize(n_cam);
  for (int c = 0; c < n_cam; ++c) {
    out.slot_names[c] = jp.cameras[c].params.SlotNames();
    out.slot_covariance[c] = Eigen::MatrixXd::Constant(scales[c].n, scales[c].n, kNaN);
  }
  if (!(out.dof > 0)) {
    out.covariance_message = "no degrees of freedom for a covariance";
    out.camera_rotation_covariance.setConstant(kNaN);
    return out;
  }
  ceres::Covariance::Options covariance_options;
  covariance_options.algorithm_type = ceres::DENSE_SVD;
  ceres::Covariance covariance(covariance_options);
  std::vector<std::pair<const double*, const double*>> pairs;
  std::vector<int> free_cams;
  for (int c = 0; c < n_cam; ++c) {
    if (jp.cameras[c].present && !jp.cameras[c].gauge) free_cams.push_back(c);
  }
  for (size_t a = 0; a < free_cams.size(); ++a) {
    for (size_t b = a; b < free_cams.size(); ++b) {
      pairs.push_back(
          {state.cam[free_cams[a]].coeffs().data(), state.cam[free_cams[b]].coeffs().data()});
    }
  }
  for (int e = 0; e < n_exp; ++e) {
    if (jp.exposure_present[e])
      pairs.push_back({state.mount[e].coeffs().data(), state.mount[e].coeffs().data()});
  }
  for (int c = 0; c < n_cam; ++c) {
    if (jp.cameras[c].present && scales[c].n > 0) {
      pairs.push_back({state.block[c].data(), state.block[c].data()});
    }
  }
  if (!covariance.Compute(pairs, problem.get())) {
    out.covariance_message = "ceres::Covariance failed: the joint Jacobian is rank-deficient";
    out.camera_rotation_covariance.setConstant(kNaN);
    return out;
  }
  const double variance_factor = chi2 / out.dof;
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  for (size_t a = 0; a < free_cams.size(); ++a) {
    for (size_t b = a; b < free_cams.size(); ++b) {
      RowMajor block(3, 3);
      covariance.GetCovarianceBlockInTangentSpace(state.cam[free_cams[a]].coeffs().data(),
                                                  state.cam[free_cams[b]].coeffs().data(),
                                                  block.data());
      const Eigen::Matrix3d rot = 4.0 * variance_factor * Eigen::Matrix3d(block);
      out.camera_rotation_covariance.block<3, 3>(3 * free_cams[a], 3 * free_cams[b]) = rot;
      out.camera_rotation_covariance.block<3, 3>(3 * free_cams[b], 3 * free_cams[a]) =
          rot.transpose();
    }
  }
  for (int e = 0; e < n_exp; ++e) {
    if (!jp.exposure_present[e]) continue;
    RowMajor block(3, 3);
    covariance.GetCovarianceBlockInTangentSpace(
        state.mount[e].coeffs().data(), state.mount[e].coeffs().data(), block.data());
    out.mount_covariance[e] = 4.0 * variance_factor * Eigen::Matrix3d(block);
  }
  for (int c = 0; c < n_cam; ++c) {
    if (!jp.cameras[c].present || scales[c].n == 0) continue;
    const int n = scales[c].n;
    RowMajor block(n, n);
    covariance.GetCovarianceBlockInTangentSpace(
        state.block[c].data(), state.block[c].data(), block.data());
    Eigen::VectorXd s(n);
    for (int k = 0; k < n; ++k) s[k] = scales[c].scale[k];
    out.slot_covariance[c] =
        variance_factor * s.asDiagonal() * Eigen::MatrixXd(block) * s.asDiagonal();
  }
  out.covariance_ok = out.camera_rotation_covariance.allFinite();
  if (!out.covariance_ok) out.covariance_message = "covariance is not finite";
  return out;
}

}  // namespace skyreg::register_internal
