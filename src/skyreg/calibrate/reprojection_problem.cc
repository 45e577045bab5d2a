// skyreg/calibrate/reprojection_problem.cc: the shared least-squares core (see the header).
#include "skyreg/calibrate/reprojection_problem.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "skyreg/util/error.h"
#include "skyreg/util/median.h"
#include "skyreg/util/threads.h"

namespace skyreg::reprojection {
namespace {

using L = IntrinsicsLayout;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Median of |r| / sigma for 2-D Gaussian residuals of unit sigma per axis is sqrt(2 ln 2).
constexpr double kRayleighMedian = 1.1774100225154747;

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

// Reduced slot of cx for a set that solves the principal point.
int CxSlot(const IntrinsicsParamSet& set) {
  switch (set.focal) {
    case IntrinsicsParamSet::Focal::kSeparate:
      return 2;
    case IntrinsicsParamSet::Focal::kSingle:
      return 1;
    case IntrinsicsParamSet::Focal::kFixed:
      return 0;
  }
  return 0;
}

bool SparseAvailable() {
  return ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ||
         ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE);
}

}  // namespace

double IntrinsicsParameterScale(const Intrinsics& initial, int full_index) {
  const double f0 = std::abs(initial.fx);
  // Normalised half-diagonal of the undistorted image: the largest |(xn, yn)| a star can have.
  // A unit change of the scaled k_n moves a star at r_max by about f0 * r_max pixels, as a unit
  // change of the scaled fx does.
  const double r_max = 0.5 * std::hypot(initial.width, initial.height) / f0;
  switch (full_index) {
    case L::kK1:
      return std::pow(r_max, -2);
    case L::kK2:
      return std::pow(r_max, -4);
    case L::kK3:
      return std::pow(r_max, -6);
    case L::kP1:
    case L::kP2:
      return 1.0 / r_max;
    default:
      return f0;  // focal lengths and principal point
  }
}

ScaledIntrinsics::ScaledIntrinsics(const Intrinsics& initial, const IntrinsicsParamSet& set)
    : initial_(initial) {
  SetParamSet(set);  // n_free_ = 0 so far: every value starts at the initial intrinsics
}

void ScaledIntrinsics::SetParamSet(const IntrinsicsParamSet& set) {
  // The current intrinsics (before the change) give the values of the slots that stay free.
  const Intrinsics current = n_free_ > 0 ? Current() : initial_;
  Intrinsics base = initial_;
  auto params = base.Params();
  const auto now = current.Params();
  for (int index : set.FullIndices()) {
    params[index] = now[index];
    if (set.focal == IntrinsicsParamSet::Focal::kSingle && index == L::kFx) {
      params[L::kFy] = now[L::kFx] / initial_.fx * initial_.fy;  // the tie, exact
    }
  }
  base.SetParams(params.data());
  set_ = set;
  const std::vector<int> full = set_.FullIndices();
  n_free_ = static_cast<int>(full.size());
  scale_.fill(1.0);
  for (int slot = 0; slot < n_free_; ++slot)
    scale_[slot] = IntrinsicsParameterScale(initial_, full[slot]);
  double reduced[kBlockSize];
  set_.Reduce(base, reduced);
  block_.fill(0.0);
  for (int k = 0; k < n_free_; ++k) block_[k] = reduced[k] / scale_[k];
  // Expand is linear in the block: column k is Expand(e_k) - Expand(0).
  expand_jacobian_.fill(0.0);
  std::array<double, kBlockSize> zero{}, unit{};
  std::array<double, L::kNumParams> full0{}, full1{};
  Expand(zero.data(), full0.data());
  for (int k = 0; k < n_free_; ++k) {
    unit.fill(0.0);
    unit[k] = 1.0;
    Expand(unit.data(), full1.data());
    for (int i = 0; i < kBlockSize; ++i) expand_jacobian_[i * kBlockSize + k] = full1[i] - full0[i];
  }
}

void ProjectWithJacobians(const double* full,
                          const Eigen::Vector3d& p,
                          Eigen::Vector2d* uv,
                          Eigen::Matrix<double, 2, 3>* d_uv_p,
                          Eigen::Matrix<double, 2, IntrinsicsLayout::kNumCoefficients>* d_uv_full) {
  // The distorted plane point (xd, yd) of p (before the focal lengths and the principal point),
  // its derivatives by p and by the distortion terms k1, k2, k3, p1, p2 (IntrinsicsLayout order).
  double xd, yd;
  Eigen::Matrix<double, 2, 3> d_plane_p;
  double dxd_dterm[5] = {0}, dyd_dterm[5] = {0};
  const Projection projection = camera_internal::ProjectionOf(full);
  if (projection == Projection::kPerspective) {
    const double xn = p.x() / p.z(), yn = p.y() / p.z();
    const double x2 = xn * xn, y2 = yn * yn, xy = xn * yn, r2 = x2 + y2;
    double radial, j00, j01, j11;
    camera_internal::DistortionJacobian(full, xn, yn, &radial, &j00, &j01, &j11);
    const double iz = 1.0 / p.z();
    Eigen::Matrix<double, 2, 3> d_norm;
    d_norm << iz, 0, -xn * iz, 0, iz, -yn * iz;
    Eigen::Matrix2d d_dist;
    d_dist << j00, j01, j01, j11;
    d_plane_p = d_dist * d_norm;
    // As DistortNormalized (camera/intrinsics.h).
    xd = xn * radial + 2.0 * full[L::kP1] * xy + full[L::kP2] * (r2 + 2.0 * x2);
    yd = yn * radial + full[L::kP1] * (r2 + 2.0 * y2) + 2.0 * full[L::kP2] * xy;
    const double r4 = r2 * r2, r6 = r4 * r2;
    const double dx[5] = {xn * r2, xn * r4, xn * r6, 2.0 * xy, r2 + 2.0 * x2};
    const double dy[5] = {yn * r2, yn * r4, yn * r6, r2 + 2.0 * y2, 2.0 * xy};
    std::copy(dx, dx + 5, dxd_dterm);
    std::copy(dy, dy + 5, dyd_dterm);
  } else {
    // A fisheye: the projection's own templated code (camera/intrinsics.h) on Jets of six
    // components, (p, k1, k2, k3); p1, p2 are not used. The Jets of 13 over the quaternion and
    // the whole block (ChainReprojectionCost) made 34 % of an all-sky blind solve's CPU (perf,
    // 2026-12-25).
    using Jet = ceres::Jet<double, 6>;
    Jet params[L::kNumParams];
    for (int i = 0; i < L::kNumParams; ++i) params[i] = Jet(full[i]);
    for (int j = 0; j < 3; ++j) params[L::kK1 + j].v[3 + j] = 1.0;
    const Jet point[3] = {Jet(p.x(), 0), Jet(p.y(), 1), Jet(p.z(), 2)};
    Jet jet_xd, jet_yd;
    FisheyeDistortedFromCam(params, projection, point, &jet_xd, &jet_yd);
    xd = jet_xd.a;
    yd = jet_yd.a;
    d_plane_p.row(0) = jet_xd.v.head<3>().transpose();
    d_plane_p.row(1) = jet_yd.v.head<3>().transpose();
    for (int j = 0; j < 3; ++j) {
      dxd_dterm[j] = jet_xd.v[3 + j];
      dyd_dterm[j] = jet_yd.v[3 + j];
    }
  }
  const double fx = full[L::kFx], fy = full[L::kFy];
  // As ImgFromCam.
  *uv = Eigen::Vector2d(fx * xd + full[L::kCx], fy * yd + full[L::kCy]);
  d_uv_p->row(0) = fx * d_plane_p.row(0);
  d_uv_p->row(1) = fy * d_plane_p.row(1);
  d_uv_full->setZero();
  (*d_uv_full)(0, L::kFx) = xd;
  (*d_uv_full)(0, L::kCx) = 1.0;
  (*d_uv_full)(1, L::kFy) = yd;
  (*d_uv_full)(1, L::kCy) = 1.0;
  for (int j = 0; j < 5; ++j) {
    (*d_uv_full)(0, L::kK1 + j) = fx * dxd_dterm[j];
    (*d_uv_full)(1, L::kK1 + j) = fy * dyd_dterm[j];
  }
}

void ScaledIntrinsics::ChainBlockJacobian(const Eigen::Matrix<double, 2, L::kNumCoefficients>& d_uv_full,
                                          double scale,
                                          double* d_uv_block) const {
  constexpr int kN = kBlockSize;
  for (int k = 0; k < kN; ++k) {
    double su = 0, sv = 0;
    for (int i = 0; i < L::kNumCoefficients; ++i) {
      const double c = expand_jacobian_[i * kN + k];
      if (c == 0) continue;
      su += d_uv_full(0, i) * c;
      sv += d_uv_full(1, i) * c;
    }
    d_uv_block[k] = su * scale;
    d_uv_block[kN + k] = sv * scale;
  }
}

bool ReprojectionCostAnalytic::Evaluate(double const* const* parameters, double* residuals,
                                        double** jacobians) const {
  const Eigen::Map<const Eigen::Quaterniond> q(parameters[0]);
  double full[L::kNumParams];
  intrinsics_->Expand(parameters[1], full);
  // p = q * d as Eigen computes it: t = 2 u x d, p = d + w t + u x t (u the vector part).
  const Eigen::Vector3d u = q.vec();
  const Eigen::Vector3d t = 2.0 * u.cross(dir_in_world_);
  const Eigen::Vector3d p = dir_in_world_ + q.w() * t + u.cross(t);
  if (jacobians == nullptr) {
    double uv[2];
    ImgFromCam(full, p.data(), uv);
    residuals[0] = (uv[0] - uv_obs_px_.x()) * inv_sigma_;
    residuals[1] = (uv[1] - uv_obs_px_.y()) * inv_sigma_;
    return true;
  }
  Eigen::Vector2d uv;
  Eigen::Matrix<double, 2, 3> d_uv_p;
  Eigen::Matrix<double, 2, L::kNumCoefficients> d_uv_full;
  ProjectWithJacobians(full, p, &uv, &d_uv_p, &d_uv_full);
  residuals[0] = (uv.x() - uv_obs_px_.x()) * inv_sigma_;
  residuals[1] = (uv.y() - uv_obs_px_.y()) * inv_sigma_;
  if (jacobians[0] != nullptr) {
    // d(u, v)/dp in sigmas, times dp/dq.
    const Eigen::Matrix<double, 2, 3> d_uv_p_sigmas = inv_sigma_ * d_uv_p;
    auto skew = [](const Eigen::Vector3d& a) {
      Eigen::Matrix3d m;
      m << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
      return m;
    };
    // dp/du = -2 w [d]x - [t]x - 2 [u]x [d]x, dp/dw = t.
    const Eigen::Matrix3d d_skew = skew(dir_in_world_);
    const Eigen::Matrix3d dp_du = -2.0 * q.w() * d_skew - skew(t) - 2.0 * skew(u) * d_skew;
    Eigen::Map<Eigen::Matrix<double, 2, 4, Eigen::RowMajor>> jq(jacobians[0]);
    jq.leftCols<3>() = d_uv_p_sigmas * dp_du;
    jq.col(3) = d_uv_p_sigmas * t;
  }
  if (jacobians[1] != nullptr) intrinsics_->ChainBlockJacobian(d_uv_full, inv_sigma_, jacobians[1]);
  return true;
}

Intrinsics ScaledIntrinsics::Current() const {
  double reduced[kBlockSize];
  for (int k = 0; k < n_free_; ++k) reduced[k] = block_[k] * scale_[k];
  return set_.Apply(reduced, initial_);
}

int ReprojectionProblem::AddRotation(const Eigen::Quaterniond& initial, bool constant) {
  const Eigen::Quaterniond q = initial.normalized();
  rotations_.push_back({q.x(), q.y(), q.z(), q.w()});
  rotation_constant_.push_back(constant);
  problem_.reset();  // the blocks may have moved
  return NumRotations() - 1;
}

int ReprojectionProblem::AddCamera(const Intrinsics& initial,
                                   const IntrinsicsParamSet& set,
                                   const Eigen::Vector2d& prior_centre_px,
                                   double prior_sigma_px) {
  cameras_.push_back({ScaledIntrinsics(initial, set), prior_centre_px, prior_sigma_px});
  problem_.reset();
  return NumCameras() - 1;
}

int ReprojectionProblem::AddObservation(const Observation& observation) {
  SKYREG_REQUIRE(observation.chain[0] >= 0 && observation.chain[0] < NumRotations() &&
                     observation.chain[1] >= -1 && observation.chain[1] < NumRotations() &&
                     observation.camera >= 0 && observation.camera < NumCameras(),
                 "reprojection observation refers to a missing rotation or camera");
  observations_.push_back(observation);
  return NumObservations() - 1;
}

Eigen::Quaterniond ReprojectionProblem::Rotation(int i) const {
  const auto& q = rotations_[i];
  return Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized();
}

bool ReprojectionProblem::HasPrior(int c) const {
  return cameras_[c].prior_sigma_px > 0 && cameras_[c].intrinsics.param_set().principal_point;
}

int ReprojectionProblem::NumUsed() const {
  int n = 0;
  for (const Observation& o : observations_) n += o.used ? 1 : 0;
  return n;
}

int ReprojectionProblem::NumFreeParameters() const {
  std::vector<char> rotation(rotations_.size(), 0), camera(cameras_.size(), 0);
  for (const Observation& o : observations_) {
    if (!o.used) continue;
    for (int r : o.chain) {
      if (r >= 0) rotation[r] = 1;
    }
    camera[o.camera] = 1;
  }
  int n = 0;
  for (size_t r = 0; r < rotations_.size(); ++r) n += rotation[r] && !rotation_constant_[r] ? 3 : 0;
  for (size_t c = 0; c < cameras_.size(); ++c) n += camera[c] ? cameras_[c].intrinsics.NumFree() : 0;
  return n;
}

int ReprojectionProblem::NumActivePriors() const {
  std::vector<char> camera(cameras_.size(), 0);
  for (const Observation& o : observations_) {
    if (o.used) camera[o.camera] = 1;
  }
  int n = 0;
  for (size_t c = 0; c < cameras_.size(); ++c) n += camera[c] && HasPrior(static_cast<int>(c));
  return n;
}

Eigen::Vector2d ReprojectionProblem::Predict(int k) const {
  const Observation& o = observations_[k];
  Eigen::Vector3d dir = o.dir_in_world;
  for (int i = 1; i >= 0; --i) {
    if (o.chain[i] >= 0) dir = Rotation(o.chain[i]) * dir;
  }
  const Intrinsics camera = cameras_[o.camera].intrinsics.Current();
  if (!CanProject(camera.projection, dir)) return Eigen::Vector2d::Constant(kNaN);
  return camera.ImgFromCam(dir);
}

std::vector<double> ReprojectionProblem::NormalizedResiduals() const {
  std::vector<double> normalized(observations_.size());
  for (size_t k = 0; k < observations_.size(); ++k) {
    const Observation& o = observations_[k];
    normalized[k] = (o.uv_px - Predict(static_cast<int>(k))).norm() / o.sigma_px;
  }
  return normalized;
}

double ReprojectionProblem::RobustScale(const std::vector<double>& normalized) const {
  std::vector<double> values;
  for (size_t k = 0; k < normalized.size(); ++k) {
    if (observations_[k].used && std::isfinite(normalized[k])) values.push_back(normalized[k]);
  }
  if (values.empty()) return 1.0;
  return std::max(UpperMedianInPlace(values) / kRayleighMedian, 1e-12);
}

SolveOutcome ReprojectionProblem::Solve(const SolveSettings& settings) {
  problem_ = std::make_unique<ceres::Problem>();
  ceres::Problem& problem = *problem_;
  std::vector<char> rotation_used(rotations_.size(), 0), camera_used(cameras_.size(), 0);
  for (const Observation& o : observations_) {
    if (!o.used) continue;
    for (int r : o.chain) {
      if (r >= 0) rotation_used[r] = 1;
    }
    camera_used[o.camera] = 1;
  }
  for (size_t r = 0; r < rotations_.size(); ++r) {
    if (!rotation_used[r]) continue;
    problem.AddParameterBlock(rotations_[r].data(), 4, new ceres::EigenQuaternionManifold);
    if (rotation_constant_[r]) problem.SetParameterBlockConstant(rotations_[r].data());
  }
  for (size_t c = 0; c < cameras_.size(); ++c) {
    if (!camera_used[c]) continue;
    ScaledIntrinsics& k = cameras_[c].intrinsics;
    problem.AddParameterBlock(k.block(), ScaledIntrinsics::kBlockSize);
    if (k.NumFree() == 0) {
      problem.SetParameterBlockConstant(k.block());
    } else if (k.NumFree() < ScaledIntrinsics::kBlockSize) {
      std::vector<int> constant;
      for (int s = k.NumFree(); s < ScaledIntrinsics::kBlockSize; ++s) constant.push_back(s);
      problem.SetManifold(k.block(),
                          new ceres::SubsetManifold(ScaledIntrinsics::kBlockSize, constant));
    }
    if (HasPrior(static_cast<int>(c))) {
      const int cx_slot = CxSlot(k.param_set());
      auto* prior = new ceres::AutoDiffCostFunction<PrincipalPointPriorCost, 2,
                                                    ScaledIntrinsics::kBlockSize>(
          new PrincipalPointPriorCost{cx_slot, k.SlotScale(cx_slot), cameras_[c].prior_centre_px,
                                      1.0 / cameras_[c].prior_sigma_px});
      problem.AddResidualBlock(prior, nullptr, k.block());
    }
  }
  // One loss object shared by every star (the Problem owns it and deletes it once).
  ceres::LossFunction* loss = MakeLoss(settings.loss, settings.loss_scale);
  for (const Observation& o : observations_) {
    if (!o.used) continue;
    ScaledIntrinsics* k = &cameras_[o.camera].intrinsics;
    if (o.chain[1] < 0) {
      auto* cost = new ReprojectionCostAnalytic(o.dir_in_world, o.uv_px, 1.0 / o.sigma_px, k);
      problem.AddResidualBlock(cost, loss, rotations_[o.chain[0]].data(), k->block());
    } else {
      using Cost = ChainReprojectionCost<2>;
      auto* cost = new ceres::AutoDiffCostFunction<Cost, 2, 4, 4, ScaledIntrinsics::kBlockSize>(
          new Cost{o.dir_in_world, o.uv_px, 1.0 / o.sigma_px, k});
      problem.AddResidualBlock(cost, loss, rotations_[o.chain[0]].data(),
                               rotations_[o.chain[1]].data(), k->block());
    }
  }

  int tangent = 0;
  for (size_t r = 0; r < rotations_.size(); ++r) tangent += rotation_used[r] ? 3 : 0;
  for (size_t c = 0; c < cameras_.size(); ++c)
    tangent += camera_used[c] ? cameras_[c].intrinsics.NumFree() : 0;
  last_dense_ = tangent <= settings.dense_max_parameters || !SparseAvailable();

  ceres::Solver::Options options;
  options.minimizer_type = ceres::TRUST_REGION;
  options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  options.linear_solver_type = last_dense_ ? ceres::DENSE_QR : ceres::SPARSE_NORMAL_CHOLESKY;
  if (!last_dense_) {
    options.sparse_linear_algebra_library_type =
        ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ? ceres::SUITE_SPARSE
                                                                              : ceres::EIGEN_SPARSE;
  }
  options.max_num_iterations = settings.max_iterations;
  options.function_tolerance = 1e-12;
  options.gradient_tolerance = 1e-14;
  options.parameter_tolerance = 1e-12;
  options.num_threads = ClampThreads(settings.num_threads);
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);

  SolveOutcome outcome;
  outcome.termination = ceres::TerminationTypeToString(summary.termination_type);
  outcome.message = summary.message;
  outcome.usable = summary.IsSolutionUsable();
  outcome.iterations = static_cast<int>(summary.iterations.size()) - 1;
  outcome.initial_cost = summary.initial_cost;
  outcome.final_cost = summary.final_cost;
  return outcome;
}

bool IsOutlier(double normalized, double residual_px, double scale, const RejectionSettings& s) {
  return !(normalized <= s.outlier_threshold_sigma * scale) &&
         !(residual_px <= s.min_outlier_residual_px);
}

RejectionOutcome ReprojectionProblem::RejectOutliers(
    const RejectionSettings& settings,
    const std::function<void(ReprojectionProblem&)>& on_set_changed) {
  RejectionOutcome out;
  auto count = [&] {
    out.solves += 1;
    out.iterations += out.last.iterations;
  };
  auto adopt = [&](std::vector<double>* normalized) {
    if (!settings.adopt_scale_as_sigma) return;
    for (size_t k = 0; k < observations_.size(); ++k) {
      observations_[k].sigma_px *= out.scale;
      (*normalized)[k] /= out.scale;
    }
    out.scale = 1.0;
  };
  // Round 0: plain least squares from the initial guess.
  SolveSettings plain = settings.solve;
  plain.loss = RobustLoss::kTrivial;
  out.last = Solve(plain);
  out.initial_cost = out.last.initial_cost;
  count();
  std::vector<double> normalized = NormalizedResiduals();
  out.scale = RobustScale(normalized);
  // From here on the stars carry the robust scale (when adopted), so the loss, the rejection
  // and the principal-point prior are weighed against the real scatter.
  adopt(&normalized);
  for (int round = 1; round <= settings.max_rounds && out.last.usable; ++round) {
    SolveSettings robust = settings.solve;
    robust.loss_scale = settings.loss_scale_sigma * out.scale;
    out.last = Solve(robust);
    count();
    out.rounds = round;
    normalized = NormalizedResiduals();
    out.scale = RobustScale(normalized);
    bool changed = false;
    std::vector<char> next(observations_.size(), 0);
    for (size_t k = 0; k < observations_.size(); ++k) {
      const Observation& o = observations_[k];
      const double residual_px = normalized[k] * o.sigma_px;
      const bool outlier = IsOutlier(normalized[k], residual_px, out.scale, settings);
      next[k] = o.eligible && !outlier;
      changed |= static_cast<bool>(next[k]) != o.used;
    }
    if (!changed) break;
    for (size_t k = 0; k < observations_.size(); ++k) observations_[k].used = next[k];
    if (NumUsed() < settings.min_used) break;
    if (on_set_changed) on_set_changed(*this);
  }
  out.scale = RobustScale(normalized);
  adopt(&normalized);
  return out;
}

const double* ReprojectionProblem::BlockPointer(const BlockRef& ref) const {
  return ref.kind == BlockRef::Kind::kRotation ? rotations_[ref.index].data()
                                               : cameras_[ref.index].intrinsics.block();
}

int ReprojectionProblem::TangentSize(const BlockRef& ref) const {
  return ref.kind == BlockRef::Kind::kRotation ? 3 : cameras_[ref.index].intrinsics.NumFree();
}

Eigen::VectorXd ReprojectionProblem::TangentToReported(const BlockRef& ref) const {
  const int n = TangentSize(ref);
  Eigen::VectorXd j(n);
  if (ref.kind == BlockRef::Kind::kRotation) {
    j.setConstant(2.0);  // EigenQuaternionManifold: rotation vector = 2 delta
  } else {
    // SubsetManifold tangent: the free slots in order; slot value = block value * scale.
    for (int k = 0; k < n; ++k) j[k] = cameras_[ref.index].intrinsics.SlotScale(k);
  }
  return j;
}

CovarianceOutcome ReprojectionProblem::Covariance(
    const std::vector<std::pair<BlockRef, BlockRef>>& pairs, int num_threads) const {
  CovarianceOutcome out;
  if (!problem_) {
    out.message = "no solve to take the covariance of";
    return out;
  }
  ceres::Covariance::Options options;
  // DENSE_SVD detects rank deficiency by the condition number; SPARSE_QR by the numerical rank
  // of the sparse factor, in time about linear in the rig's size.
  options.algorithm_type = last_dense_ ? ceres::DENSE_SVD : ceres::SPARSE_QR;
  if (!last_dense_) {
    options.sparse_linear_algebra_library_type =
        ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ? ceres::SUITE_SPARSE
                                                                              : ceres::EIGEN_SPARSE;
  }
  options.num_threads = ClampThreads(num_threads);
  ceres::Covariance covariance(options);
  std::vector<std::pair<const double*, const double*>> blocks;
  for (const auto& [a, b] : pairs) blocks.emplace_back(BlockPointer(a), BlockPointer(b));
  if (!covariance.Compute(blocks, problem_.get())) {
    out.message =
        "ceres::Covariance failed: the Jacobian is rank-deficient (a parameter is degenerate "
        "with the others)";
    return out;
  }
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  out.ok = true;
  for (const auto& [a, b] : pairs) {
    RowMajor tangent(TangentSize(a), TangentSize(b));
    covariance.GetCovarianceBlockInTangentSpace(BlockPointer(a), BlockPointer(b), tangent.data());
    Eigen::MatrixXd block =
        TangentToReported(a).asDiagonal() * Eigen::MatrixXd(tangent) * TangentToReported(b).asDiagonal();
    out.ok = out.ok && block.allFinite();
    out.blocks.push_back(std::move(block));
  }
  if (!out.ok) out.message = "covariance is not finite";
  return out;
}

}  // namespace skyreg::reprojection
