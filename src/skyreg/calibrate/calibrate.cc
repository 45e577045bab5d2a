// skyreg/calibrate/calibrate.cc: the robust Ceres calibration (see calibrate.h).
#include "skyreg/calibrate/calibrate.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>

#include "skyreg/calibrate/calibrate_internal.h"
#include "skyreg/calibrate/calibrate_report.h"
#include "skyreg/util/error.h"

namespace skyreg {
namespace {

using calibrate_internal::Block;
using calibrate_internal::BlockMap;
using calibrate_internal::FreeFullIndices;
using calibrate_internal::PrincipalPointPrior;
using calibrate_internal::ReprojectionCost;
using L = IntrinsicsLayout;

// Median of |r| / sigma for 2-D Gaussian residuals of unit sigma per axis is sqrt(2 ln 2).
constexpr double kRayleighMedian = 1.1774100225154747;

int NumParameters(const IntrinsicsParamSet& set) { return 3 + set.NumFree(); }

// Fixes the weakest free parameter (order in calibrate.h); returns its name, "" when only the
// attitude is left.
std::string DropWeakest(IntrinsicsParamSet* set) {
  if (set->radial_terms == 3) {
    set->radial_terms = 2;
    return "k3";
  }
  if (set->tangential) {
    set->tangential = false;
    return "p1,p2";
  }
  if (set->radial_terms == 2) {
    set->radial_terms = 1;
    return "k2";
  }
  if (set->focal == IntrinsicsParamSet::Focal::kSeparate) {
    set->focal = IntrinsicsParamSet::Focal::kSingle;
    return "fx/fy separate (single f kept)";
  }
  if (set->radial_terms == 1) {
    set->radial_terms = 0;
    return "k1";
  }
  if (set->principal_point) {
    set->principal_point = false;
    return "cx,cy";
  }
  if (set->focal == IntrinsicsParamSet::Focal::kSingle) {
    set->focal = IntrinsicsParamSet::Focal::kFixed;
    return "f";
  }
  return "";
}

// The requested set trimmed until 2 n_used >= min_redundancy * n_parameters.
IntrinsicsParamSet TrimForRedundancy(IntrinsicsParamSet set,
                                     int n_used,
                                     double min_redundancy,
                                     std::vector<FixedParameter>* fixed) {
  while (2.0 * n_used < min_redundancy * NumParameters(set)) {
    const int n_params = NumParameters(set);
    const std::string name = DropWeakest(&set);
    if (name.empty()) break;
    std::ostringstream why;
    why << "too few stars: 2 x " << n_used << " observations < " << min_redundancy << " x "
        << n_params << " parameters";
    fixed->push_back({name, why.str()});
  }
  return set;
}

struct SolveSetup {
  const CalibrationProblem* problem = nullptr;
  const CalibrateOptions* options = nullptr;
  const std::vector<double>* sigma_px = nullptr;
  const std::vector<char>* used = nullptr;
  const BlockMap* map = nullptr;
  IntrinsicsParamSet set;
  bool prior = false;
  Eigen::Vector2d prior_centre_px = Eigen::Vector2d::Zero();
  double prior_sigma_px = 0;
  RobustLoss loss = RobustLoss::kTrivial;
  double loss_scale = 1;  // in sigma units
  bool covariance = false;
};

struct SolveOutcome {
  std::string termination;
  bool usable = false;
  int iterations = 0;
  double initial_cost = 0;
  double final_cost = 0;
  bool covariance_ok = false;
  std::string covariance_message;
  // Tangent-space covariance converted to (rot_x, rot_y, rot_z, free full intrinsics).
  Eigen::MatrixXd covariance;
};

ceres::LossFunction* MakeLoss(RobustLoss loss, double scale) {
  switch (loss) {
    case RobustLoss::kTrivial:
      return nullptr;
    case RobustLoss::kHuber:
      return new ceres::HuberLoss(scale);
    case RobustLoss::kCauchy:
      return new ceres::CauchyLoss(scale);
  }
  return nullptr;
}

// One Ceres solve from (quaternion, block), updated in place.
SolveOutcome RunSolve(const SolveSetup& setup, double* quaternion, double* block) {
  ceres::Problem problem;
  problem.AddParameterBlock(quaternion, 4, new ceres::EigenQuaternionManifold);
  problem.AddParameterBlock(block, L::kNumParams);
  const std::vector<int> free = FreeFullIndices(setup.set);
  if (free.empty()) {
    problem.SetParameterBlockConstant(block);
  } else if (static_cast<int>(free.size()) < L::kNumParams) {
    std::vector<int> constant;
    for (int i = 0; i < L::kNumParams; ++i) {
      if (std::find(free.begin(), free.end(), i) == free.end()) constant.push_back(i);
    }
    problem.SetManifold(block, new ceres::SubsetManifold(L::kNumParams, constant));
  }
  ceres::LossFunction* loss = MakeLoss(setup.loss, setup.loss_scale);  // shared by all stars
  const auto& stars = setup.problem->stars;
  for (size_t i = 0; i < stars.size(); ++i) {
    if (!(*setup.used)[i]) continue;
    auto* cost =
        new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, L::kNumParams>(new ReprojectionCost{
            stars[i].dir_in_enu, stars[i].uv_px, 1.0 / (*setup.sigma_px)[i], setup.map});
    problem.AddResidualBlock(cost, loss, quaternion, block);
  }
  if (setup.prior) {
    auto* prior = new ceres::AutoDiffCostFunction<PrincipalPointPrior, 2, L::kNumParams>(
        new PrincipalPointPrior{setup.prior_centre_px, 1.0 / setup.prior_sigma_px, setup.map});
    problem.AddResidualBlock(prior, nullptr, block);
  }

  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = setup.options->max_iterations;
  solver_options.function_tolerance = 1e-12;
  solver_options.gradient_tolerance = 1e-14;
  solver_options.parameter_tolerance = 1e-12;
  solver_options.num_threads = setup.options->num_threads;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);

  SolveOutcome outcome;
  outcome.termination = ceres::TerminationTypeToString(summary.termination_type);
  outcome.usable = summary.IsSolutionUsable();
  outcome.iterations = static_cast<int>(summary.iterations.size()) - 1;
  outcome.initial_cost = summary.initial_cost;
  outcome.final_cost = summary.final_cost;
  if (!setup.covariance || !outcome.usable) return outcome;

  ceres::Covariance::Options covariance_options;
  covariance_options.algorithm_type = ceres::DENSE_SVD;
  covariance_options.num_threads = setup.options->num_threads;
  ceres::Covariance covariance(covariance_options);
  std::vector<std::pair<const double*, const double*>> pairs = {{quaternion, quaternion}};
  if (!free.empty()) {
    pairs.push_back({quaternion, block});
    pairs.push_back({block, block});
  }
  if (!covariance.Compute(pairs, &problem)) {
    outcome.covariance_message =
        "ceres::Covariance failed: the Jacobian is rank-deficient (a parameter is degenerate "
        "with the others)";
    return outcome;
  }
  const int nb = static_cast<int>(free.size());
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  RowMajor tangent(3 + nb, 3 + nb);
  RowMajor qq(3, 3);
  covariance.GetCovarianceBlockInTangentSpace(quaternion, quaternion, qq.data());
  tangent.topLeftCorner(3, 3) = qq;
  if (nb > 0) {
    RowMajor qb(3, nb), bb(nb, nb);
    covariance.GetCovarianceBlockInTangentSpace(quaternion, block, qb.data());
    covariance.GetCovarianceBlockInTangentSpace(block, block, bb.data());
    tangent.topRightCorner(3, nb) = qb;
    tangent.bottomLeftCorner(nb, 3) = qb.transpose();
    tangent.bottomRightCorner(nb, nb) = bb;
  }
  // ceres::EigenQuaternionManifold: x + delta = [sin|delta| delta/|delta|, cos|delta|] * x, a
  // rotation by 2 |delta| applied on the left (camera frame): rot = 2 delta. The block's
  // SubsetManifold tangent is the free values in index order, full = block * scale.
  Eigen::VectorXd jacobian(3 + nb);
  jacobian.head<3>().setConstant(2.0);
  for (int k = 0; k < nb; ++k) jacobian[3 + k] = setup.map->scale[free[k]];
  outcome.covariance = jacobian.asDiagonal() * Eigen::MatrixXd(tangent) * jacobian.asDiagonal();
  outcome.covariance_ok = outcome.covariance.allFinite();
  if (!outcome.covariance_ok) outcome.covariance_message = "covariance is not finite";
  return outcome;
}

// Predicted pixel of a star through the state; NaN when behind the camera.
Eigen::Vector2d Predict(const double* quaternion,
                        const BlockMap& map,
                        const double* block,
                        const Eigen::Vector3d& dir_in_enu) {
  const Eigen::Map<const Eigen::Quaterniond> cam_from_enu(quaternion);
  const Eigen::Vector3d dir_in_cam = cam_from_enu * dir_in_enu;
  if (!(dir_in_cam.z() > 0)) return Eigen::Vector2d::Constant(std::nan(""));
  double full[L::kNumParams];
  map.Expand(block, full);
  Eigen::Vector2d uv;
  ImgFromCam(full, dir_in_cam.data(), uv.data());
  return uv;
}

// Robust unit-weight scale: median(|r_i| / sigma_i) / sqrt(2 ln 2) over the used stars.
double RobustScale(const std::vector<double>& normalized, const std::vector<char>& used) {
  std::vector<double> values;
  for (size_t i = 0; i < normalized.size(); ++i) {
    if (used[i] && std::isfinite(normalized[i])) values.push_back(normalized[i]);
  }
  if (values.empty()) return 1.0;
  const auto middle = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), middle, values.end());
  return std::max(*middle / kRayleighMedian, 1e-12);
}

}  // namespace

void CalibrateOptions::Check() const {
  params.Check();
  SKYREG_REQUIRE(principal_point_prior_fraction >= 0 && principal_point_prior_fraction < 1,
                 "CalibrateOptions.principal_point_prior_fraction must be in [0, 1), got "
                     << principal_point_prior_fraction);
  SKYREG_REQUIRE(loss_scale_sigma > 0,
                 "CalibrateOptions.loss_scale_sigma must be > 0, got " << loss_scale_sigma);
  SKYREG_REQUIRE(
      outlier_threshold_sigma > 0,
      "CalibrateOptions.outlier_threshold_sigma must be > 0, got " << outlier_threshold_sigma);
  SKYREG_REQUIRE(
      min_outlier_residual_px >= 0,
      "CalibrateOptions.min_outlier_residual_px must be >= 0, got " << min_outlier_residual_px);
  SKYREG_REQUIRE(
      max_rejection_rounds >= 0,
      "CalibrateOptions.max_rejection_rounds must be >= 0, got " << max_rejection_rounds);
  SKYREG_REQUIRE(max_iterations >= 1,
                 "CalibrateOptions.max_iterations must be >= 1, got " << max_iterations);
  SKYREG_REQUIRE(min_redundancy >= 1,
                 "CalibrateOptions.min_redundancy must be >= 1, got " << min_redundancy);
  SKYREG_REQUIRE(default_sigma_px > 0,
                 "CalibrateOptions.default_sigma_px must be > 0, got " << default_sigma_px);
  SKYREG_REQUIRE(num_threads >= 1,
                 "CalibrateOptions.num_threads must be >= 1, got " << num_threads);
}

CalibrationResult Calibrate(const CalibrationProblem& problem, const CalibrateOptions& options) {
  options.Check();
  problem.intrinsics.Check();
  SKYREG_REQUIRE(problem.pixel_um >= 0 && std::isfinite(problem.pixel_um),
                 "CalibrationProblem.pixel_um must be >= 0, got " << problem.pixel_um);
  const auto& stars = problem.stars;
  const int n = static_cast<int>(stars.size());
  int n_with_sigma = 0;
  for (int i = 0; i < n; ++i) {
    const auto& star = stars[i];
    SKYREG_REQUIRE(star.uv_px.allFinite(),
                   "CalibrationProblem.stars[" << i << "].uv_px must be finite");
    SKYREG_REQUIRE(std::abs(star.dir_in_enu.norm() - 1.0) < 1e-6,
                   "CalibrationProblem.stars[" << i << "].dir_in_enu must be a unit vector, norm "
                                               << star.dir_in_enu.norm());
    SKYREG_REQUIRE(
        star.sigma_px >= 0 && std::isfinite(star.sigma_px),
        "CalibrationProblem.stars[" << i << "].sigma_px must be >= 0, got " << star.sigma_px);
    if (star.sigma_px > 0) ++n_with_sigma;
  }
  SKYREG_REQUIRE(n_with_sigma == 0 || n_with_sigma == n,
                 "CalibrationProblem.stars: sigma_px given for "
                     << n_with_sigma << " of " << n << " stars; give it for all or none");
  const bool sigmas_given = n > 0 && n_with_sigma == n;
  std::vector<double> sigma_px(n);
  for (int i = 0; i < n; ++i)
    sigma_px[i] = sigmas_given ? stars[i].sigma_px : options.default_sigma_px;

  CalibrationResult result;
  CalibrationSummary& summary = result.summary;
  summary.n_stars = n;
  result.intrinsics = problem.intrinsics;
  result.cam_from_enu = problem.cam_from_enu.normalized();

  // State: quaternion (x, y, z, w) and the scaled intrinsics block.
  double quaternion[4];
  Eigen::Map<Eigen::Quaterniond> initial_q(quaternion);
  initial_q = result.cam_from_enu;
  BlockMap map;
  map.scale = calibrate_internal::BlockScales(problem.intrinsics);
  map.fy_per_fx = problem.intrinsics.fy / problem.intrinsics.fx;
  const auto initial_params = problem.intrinsics.Params();
  Block initial_block{};
  for (int i = 0; i < L::kNumParams; ++i) initial_block[i] = initial_params[i] / map.scale[i];
  Block block = initial_block;

  // Stars behind the camera at the initial attitude cannot be used.
  std::vector<char> valid(n, 0);
  for (int i = 0; i < n; ++i) valid[i] = (result.cam_from_enu * stars[i].dir_in_enu).z() > 0;
  std::vector<char> used = valid;
  auto count_used = [&used] { return static_cast<int>(std::count(used.begin(), used.end(), 1)); };

  const int n_valid = count_used();
  summary.requested = options.auto_params
                          ? AutoParamSet(problem.intrinsics, n_valid, &summary.param_choice)
                          : options.params;
  if (!options.auto_params) summary.param_choice = "given: " + options.params.ToString();

  SolveSetup setup;
  setup.problem = &problem;
  setup.options = &options;
  setup.sigma_px = &sigma_px;
  setup.used = &used;
  setup.map = &map;
  setup.prior_centre_px = {problem.intrinsics.cx, problem.intrinsics.cy};
  setup.prior_sigma_px = options.principal_point_prior_fraction *
                         std::hypot(problem.intrinsics.width, problem.intrinsics.height);

  auto prepare = [&](const IntrinsicsParamSet& set) {
    setup.set = set;
    setup.prior = set.principal_point && setup.prior_sigma_px > 0;
    map.tie_fy = set.focal == IntrinsicsParamSet::Focal::kSingle;
    // Parameters not solved are held at their initial values.
    const std::vector<int> free = FreeFullIndices(set);
    for (int i = 0; i < L::kNumParams; ++i) {
      if (std::find(free.begin(), free.end(), i) == free.end()) block[i] = initial_block[i];
    }
  };
  std::vector<double> normalized(n, std::nan(""));  // |r| / sigma (not yet divided by s)
  std::vector<Eigen::Vector2d> predicted(n);
  auto update_residuals = [&] {
    for (int i = 0; i < n; ++i) {
      predicted[i] = Predict(quaternion, map, block.data(), stars[i].dir_in_enu);
      normalized[i] = (stars[i].uv_px - predicted[i]).norm() / sigma_px[i];
    }
  };

  if (n_valid < 2) {
    summary.message = "too few stars in front of the camera: " + std::to_string(n_valid) +
                      " (the attitude needs at least 2)";
    summary.n_outliers = n - n_valid;
    return result;
  }

  // Round 0: plain least squares from the initial guess; then robust rounds with rejection.
  std::vector<FixedParameter> fixed;
  prepare(TrimForRedundancy(summary.requested, count_used(), options.min_redundancy, &fixed));
  setup.loss = RobustLoss::kTrivial;
  SolveOutcome outcome = RunSolve(setup, quaternion, block.data());
  summary.initial_cost = outcome.initial_cost;
  summary.iterations += outcome.iterations;
  ++summary.solves;
  update_residuals();
  double scale = RobustScale(normalized, used);
  // Unknown centroid sigma: from here on the stars carry the robust estimate, so the loss, the
  // rejection and the principal-point prior are weighed against the real scatter.
  auto adopt_scale_as_sigma = [&] {
    if (sigmas_given) return;
    for (int i = 0; i < n; ++i) {
      sigma_px[i] *= scale;
      normalized[i] /= scale;
    }
    scale = 1.0;
  };
  adopt_scale_as_sigma();
  for (int round = 1; round <= options.max_rejection_rounds && outcome.usable; ++round) {
    setup.loss = options.loss;
    setup.loss_scale = options.loss_scale_sigma * scale;
    outcome = RunSolve(setup, quaternion, block.data());
    summary.iterations += outcome.iterations;
    ++summary.solves;
    summary.rejection_rounds = round;
    update_residuals();
    scale = RobustScale(normalized, used);
    std::vector<char> next(n, 0);
    for (int i = 0; i < n; ++i) {
      const double residual_px = normalized[i] * sigma_px[i];
      const bool outlier = !(normalized[i] <= options.outlier_threshold_sigma * scale) &&
                           !(residual_px <= options.min_outlier_residual_px);
      next[i] = valid[i] && !outlier;
    }
    if (next == used) break;
    used = next;
    if (count_used() < 2) break;
    fixed.clear();
    prepare(TrimForRedundancy(summary.requested, count_used(), options.min_redundancy, &fixed));
  }
  if (count_used() < 2) {
    summary.message = "outlier rejection left fewer than 2 stars";
    return result;
  }

  // Final plain least-squares solve over the inliers, with the covariance; a rank-deficient
  // covariance fixes the weakest parameter and solves again.
  scale = RobustScale(normalized, used);
  adopt_scale_as_sigma();
  fixed.clear();
  IntrinsicsParamSet final_set =
      TrimForRedundancy(summary.requested, count_used(), options.min_redundancy, &fixed);
  const int n_used = count_used();
  for (;;) {
    prepare(final_set);
    setup.loss = RobustLoss::kTrivial;
    setup.covariance = options.compute_covariance;
    outcome = RunSolve(setup, quaternion, block.data());
    summary.iterations += outcome.iterations;
    ++summary.solves;
    if (!options.compute_covariance || outcome.covariance_ok || !outcome.usable) break;
    const std::string name = DropWeakest(&final_set);
    if (name.empty()) break;
    fixed.push_back({name, "covariance rank-deficient with it free (degenerate parameter)"});
  }
  update_residuals();
  scale = RobustScale(normalized, used);
  summary.termination = outcome.termination;
  summary.final_cost = outcome.final_cost;
  summary.success = outcome.usable;
  if (!outcome.usable) summary.message = "the final Ceres solve failed: " + outcome.termination;
  summary.solved = setup.set;
  summary.fixed = fixed;
  summary.principal_point_prior = setup.prior;
  summary.principal_point_prior_sigma_px = setup.prior ? setup.prior_sigma_px : 0;
  summary.n_used = n_used;
  summary.n_outliers = n - n_used;
  summary.dof = 2 * n_used + (setup.prior ? 2 : 0) - NumParameters(setup.set);
  const double chi2 = 2.0 * outcome.final_cost;
  summary.unit_weight_sigma = summary.dof > 0 ? std::sqrt(chi2 / summary.dof) : std::nan("");

  // Refined model.
  Eigen::Map<Eigen::Quaterniond> q_map(quaternion);
  result.cam_from_enu = q_map.normalized();
  double full[L::kNumParams];
  map.Expand(block.data(), full);
  result.intrinsics.SetParams(full);

  // Residuals and outliers.
  double sum_sq = 0, max_px = 0;
  result.residuals.resize(n);
  for (int i = 0; i < n; ++i) {
    auto& residual = result.residuals[i];
    residual.star_index = i;
    residual.predicted_uv_px = predicted[i];
    residual.residual_px = stars[i].uv_px - predicted[i];
    residual.normalized = normalized[i] / scale;
    residual.used = used[i];
    const double residual_px = residual.residual_px.norm();
    if (used[i]) {
      sum_sq += residual.residual_px.squaredNorm();
      max_px = std::max(max_px, residual_px);
      continue;
    }
    std::ostringstream why;
    if (!valid[i]) {
      why << "behind the camera at the initial attitude";
    } else {
      why.precision(3);
      why << "residual " << residual_px << " px = " << residual.normalized << " sigma > "
          << options.outlier_threshold_sigma
          << " sigma (blended double star, bad centroid or misidentification)";
    }
    result.outliers.push_back({i, residual_px, why.str()});
  }
  summary.rms_residual_px = std::sqrt(sum_sq / (2.0 * n_used));
  summary.max_residual_px = max_px;

  // Covariance and the reported uncertainties.
  summary.covariance_ok = outcome.covariance_ok;
  summary.covariance_message = outcome.covariance_message;
  summary.covariance_scaled =
      options.covariance_scaling == CovarianceScaling::kAlways ||
      (options.covariance_scaling == CovarianceScaling::kAuto && !sigmas_given);
  if (outcome.covariance_ok) {
    result.covariance = outcome.covariance;
    if (summary.covariance_scaled && summary.dof > 0) {
      result.covariance *= chi2 / summary.dof;
    }
    result.covariance_names = {"rot_x_rad", "rot_y_rad", "rot_z_rad"};
    static const char* kNames[L::kNumParams] = {
        "fx_px", "fy_px", "cx_px", "cy_px", "k1", "k2", "k3", "p1", "p2"};
    for (int index : FreeFullIndices(setup.set)) result.covariance_names.push_back(kNames[index]);
  } else if (options.compute_covariance && summary.covariance_message.empty()) {
    summary.covariance_message = "no covariance: the solve failed";
  }
  calibrate_internal::FillCamFromIcrs(problem, &result);
  calibrate_internal::FillUncertainty(problem, setup.set, &result);
  return result;
}

}  // namespace skyreg
