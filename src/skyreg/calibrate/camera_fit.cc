#include "skyreg/calibrate/camera_fit.h"

#include "skyreg/calibrate/calibrate_report.h"
#include "skyreg/calibrate/reprojection_problem.h"
#include "skyreg/sky/observed.h"
#include "skyreg/util/error.h"
#include "skyreg/util/threads.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

namespace skyreg {
namespace {

// The stars `fit` used, as a problem of their own (raw_dirs, when given, gets their
// uncorrected world directions from `all_raw_dirs`).
CalibrationProblem InliersOf(const CalibrationProblem& problem,
                             const CalibrationResult& fit,
                             const std::vector<Eigen::Vector3d>* all_raw_dirs = nullptr,
                             std::vector<Eigen::Vector3d>* raw_dirs = nullptr) {
  CalibrationProblem inliers = problem;
  inliers.stars.clear();
  if (raw_dirs != nullptr) raw_dirs->clear();
  for (const CalibrationStarResidual& r : fit.residuals) {
    if (!r.used) continue;
    inliers.stars.push_back(problem.stars[r.star_index]);
    if (raw_dirs != nullptr) raw_dirs->push_back((*all_raw_dirs)[r.star_index]);
  }
  return inliers;
}

// Starts `problem` from `fit`'s attitude and intrinsics, except the principal point, which
// stays the problem's (it is the centre of the principal-point prior).
void WarmStart(const CalibrationResult& fit, CalibrationProblem* problem) {
  const double cx = problem->intrinsics.cx, cy = problem->intrinsics.cy;
  problem->intrinsics = fit.intrinsics;
  problem->intrinsics.cx = cx;
  problem->intrinsics.cy = cy;
  problem->cam_from_enu = fit.cam_from_enu;
}

// Options for a fit to a held inlier set with the parameter set `params`: one plain solve, no
// rejection, no covariance (the intermediate fits of the model choice and of the plane
// correction; the result a caller reports always comes from a full Calibrate).
CalibrateOptions HeldFitOptions(const CalibrateOptions& options, const IntrinsicsParamSet& params) {
  CalibrateOptions o = options;
  o.auto_params = false;
  o.params = params;
  o.max_rejection_rounds = 0;
  o.max_rejection_stars = 0;
  o.compute_covariance = false;
  return o;
}

// The value of a distortion term of `k` by its covariance name (NaN for any other name).
double DistortionTerm(const Intrinsics& k, const std::string& name) {
  using L = IntrinsicsLayout;
  const int index = L::IndexOf(name);
  if (index < L::kK1) return std::numeric_limits<double>::quiet_NaN();
  return k.Params()[index];
}

// The sigmas of `narrow`'s parameters (its uncertainty block) with the bias that dropping terms
// may have caused (CameraFit::calibration). In the linearised nested model, the narrow estimate
// is the fullest one plus A d, d the dropped terms' fullest estimates (covariance S) and
// A = -C_rd S^-1 (C_rd: the fullest covariance between kept and dropped parameters), so
// dropping terms whose true values are t biases the kept parameters by A t. t t^T is estimated
// without bias by d d^T - S (clipped to its non-negative part): the sigmas come from
// C_n + A (d d^T - S)_+ A^T. For terms that are truly zero the added part is about zero (the
// narrow sigmas are honest then); for a term dropped at 2 sigma it adds about 3 S worth.
// `narrow`'s covariance matrix stays its own.
void AddDroppedTermBias(const CalibrationProblem& problem,
                        const CalibrationResult& fullest,
                        CalibrationResult* narrow) {
  if (!fullest.summary.covariance_ok || !narrow->summary.covariance_ok) return;
  const std::vector<std::string>& names = narrow->covariance_names;
  const std::vector<std::string>& all = fullest.covariance_names;
  std::vector<int> kept, dropped;
  for (const std::string& name : names) {
    const auto it = std::find(all.begin(), all.end(), name);
    if (it == all.end()) return;  // a parameter the fullest fit did not solve
    kept.push_back(static_cast<int>(it - all.begin()));
  }
  for (size_t j = 0; j < all.size(); ++j) {
    if (std::find(names.begin(), names.end(), all[j]) == names.end()) {
      if (!std::isfinite(DistortionTerm(fullest.intrinsics, all[j]))) return;
      dropped.push_back(static_cast<int>(j));
    }
  }
  if (dropped.empty()) return;
  const int nk = static_cast<int>(kept.size()), nd = static_cast<int>(dropped.size());
  Eigen::MatrixXd c_kd(nk, nd), s(nd, nd);
  Eigen::VectorXd d(nd);
  for (int a = 0; a < nd; ++a) {
    d(a) = DistortionTerm(fullest.intrinsics, all[dropped[a]]);
    for (int b = 0; b < nd; ++b) s(a, b) = fullest.covariance(dropped[a], dropped[b]);
    for (int i = 0; i < nk; ++i) c_kd(i, a) = fullest.covariance(kept[i], dropped[a]);
  }
  const Eigen::LDLT<Eigen::MatrixXd> s_ldlt(s);
  if (s_ldlt.info() != Eigen::Success || !s_ldlt.isPositive()) return;
  const Eigen::MatrixXd a_map = -s_ldlt.solve(c_kd.transpose()).transpose();  // nk x nd
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(d * d.transpose() - s);
  const Eigen::MatrixXd bias2 = eig.eigenvectors() *
                                eig.eigenvalues().cwiseMax(0.0).asDiagonal() *
                                eig.eigenvectors().transpose();
  if (!(bias2.trace() > 0)) return;  // no sign that a dropped term is not zero
  const Eigen::MatrixXd own = narrow->covariance;
  narrow->covariance = own + a_map * bias2 * a_map.transpose();
  calibrate_internal::FillUncertainty(problem, narrow->summary.solved, narrow);
  narrow->covariance = own;
  std::ostringstream note;
  note.precision(3);
  note << "parameter sigmas include the bias the dropped terms may cause (estimated size "
       << std::sqrt(std::max(0.0, bias2.trace() / std::max(1e-300, s.trace()))) << " of their sigma)";
  narrow->summary.covariance_message +=
      std::string(narrow->summary.covariance_message.empty() ? "" : "; ") + note.str();
}

}  // namespace

void ApplyPlaneCorrection(const PlaneCorrection& correction,
                          const Eigen::Quaterniond& cam_from_world,
                          const std::vector<Eigen::Vector3d>& raw_dirs,
                          CalibrationProblem* problem) {
  const Eigen::Quaterniond world_from_cam = cam_from_world.conjugate();
  for (size_t i = 0; i < raw_dirs.size(); ++i) {
    const Eigen::Vector3d d = cam_from_world * raw_dirs[i];
    problem->stars[i].dir_in_enu = (world_from_cam * correction.ApplyToRay(d)).normalized();
  }
}

namespace {

// One joint step of the plane correction with the camera (UpdatePlaneCorrection; a Ceres
// Levenberg-Marquardt solve of the linearised problem),
// from the correction `start`, linearised on the raw directions. `refraction`: the step fits
// the zenith (two angles) and the refraction's scale in place of the linear stretch.
struct PlaneStep {
  bool ok = false;
  PlaneCorrection next;
  double rss_after = 0;  // the linearised sum of squared residuals after the step (priors in)
  double change = 0;     // largest move of a star, plane units (radians)
};

// The correction a joint plane step fits as a function of its unknowns e, on any scalar type
// (ceres::Jet for the residuals' derivatives, double for the step's result): the one map from
// e to the correction. e holds, in this order, the linear stretch's two traceless symmetric
// terms (`linear`), the quadratic part's four trace-free terms (`second_order`), and the
// zenith's two angles and the refraction's relative scale (`refraction`).
struct PlaneStepModel {
  static constexpr int kMaxUnknowns = 6;  // the polynomial with its second order: 2 + 4
  PlaneCorrection start;
  bool linear = false;
  bool second_order = false;
  bool refraction = false;
  // Two unit vectors across the start's zenith, for its two angles.
  Eigen::Vector3d across1 = Eigen::Vector3d::UnitX(), across2 = Eigen::Vector3d::UnitY();

  int NumUnknowns() const { return (linear ? 2 : 0) + (second_order ? 4 : 0) + (refraction ? 3 : 0); }
  // The index in e of the first refraction unknown (the zenith's angles, then the scale).
  int RefractionIndex() const { return (linear ? 2 : 0) + (second_order ? 4 : 0); }
  // Which parts of the correction act: by the unknowns and the start, never by the values (a
  // Jet at the identity polynomial carries its derivatives).
  bool AppliesRefraction() const { return refraction || start.HasRefraction(); }
  bool AppliesPolynomial() const { return linear || second_order || !start.PolynomialIsIdentity(); }

  // The correction's parts for e, which every star of an evaluation shares.
  template <typename T>
  struct Parts {
    Eigen::Matrix<T, 2, 2> linear;
    Eigen::Matrix<T, 2, 3> quadratic;
    Eigen::Matrix<T, 3, 1> zenith;
    T a, b;
  };
  template <typename T>
  Parts<T> PartsOf(const T* e) const {
    Parts<T> p{start.linear.cast<T>(), start.quadratic.cast<T>(), start.zenith.cast<T>(),
               T(start.refraction_a), T(start.refraction_b)};
    int j = 0;
    if (linear) {
      Eigen::Matrix<T, 2, 2> step;
      step << T(1.0) + e[0], e[1], e[1], T(1.0) - e[0];
      p.linear = step * start.linear.cast<T>();
      j = 2;
    }
    if (second_order) {
      // Rows: the x and y displacements; columns: x^2, x y, y^2.
      Eigen::Matrix<T, 2, 3> q;
      q << e[j], e[j + 1], e[j + 2], e[j + 3], -e[j], -e[j + 1];
      p.quadratic += q;
      j += 4;
    }
    if (refraction) {
      p.zenith = (start.zenith.cast<T>() + e[j] * across1.cast<T>() + e[j + 1] * across2.cast<T>()).normalized();
      p.a = T(start.refraction_a) * (T(1.0) + e[j + 2]);
      p.b = T(start.refraction_b) * (T(1.0) + e[j + 2]);
    }
    return p;
  }
  // The observed camera-frame ray of the model ray `ray` under the correction of `parts`.
  template <typename T>
  Eigen::Matrix<T, 3, 1> ApplyToRay(const Parts<T>& p, const Eigen::Matrix<T, 3, 1>& ray) const {
    return CorrectRay<T>(ray, AppliesRefraction(), p.zenith, p.a, p.b, AppliesPolynomial(), p.linear, p.quadratic);
  }
  PlaneCorrection Corrected(const double* e) const {
    const Parts<double> p = PartsOf(e);
    PlaneCorrection k = start;
    k.linear = p.linear;
    k.quadratic = p.quadratic;
    k.zenith = p.zenith;
    k.refraction_a = p.a;
    k.refraction_b = p.b;
    return k;
  }
};

// One star of a plane step: measured - predicted pixel of its raw camera-frame direction `ray`
// turned by the rotation, corrected (PlaneStepModel) and projected by the intrinsics of the
// (scaled) block. False where the double projection has no value (Intrinsics::ImgFromCam:
// behind the camera, outside the distortion's or the fisheye's valid region), so that a trial
// step there fails as it does for the calibration. The Jacobians come in two stages, chained:
// the corrected ray of (e, the rotation vector) by automatic derivatives on Jets of kOwn + 3,
// then the pixel of (the ray, the intrinsics block) by the projection's own derivatives
// (reprojection_problem.h ProjectWithJacobians; one AutoDiffCostFunction's Jets over all
// kOwn + 12 unknowns carried the intrinsics' zero derivatives through the whole ray path: a
// Jacobian cost 1.9x the forward differences'; the pixel's stage was on Jets of 3 + 9 until
// 2026-12-25).
template <int kOwn>
class PlaneStepStarCost {
 public:
  static constexpr int kBlock = reprojection::ScaledIntrinsics::kBlockSize;
  PlaneStepStarCost(const PlaneStepModel* model,
                    const reprojection::ScaledIntrinsics* intrinsics,
                    const Eigen::Vector3d& ray,
                    const Eigen::Vector2d& uv_px)
      : model_(model), intrinsics_(intrinsics), ray_(ray), uv_px_(uv_px) {}

  using RayJet = ceres::Jet<double, kOwn + 3>;  // over (e, the rotation vector)
  // The star's residuals given the evaluation's rotation matrix and correction.
  bool Residuals(const Eigen::Matrix3d& rotation,
                 const PlaneStepModel::Parts<double>& parts,
                 const double* block,
                 double* residuals) const {
    const Eigen::Vector3d corrected = model_->ApplyToRay(parts, Eigen::Vector3d(rotation * ray_));
    double uv[2];
    if (!Project(corrected, block, uv)) return false;
    residuals[0] = uv_px_.x() - uv[0];
    residuals[1] = uv_px_.y() - uv[1];
    return true;
  }
  // The same with the Jacobians (each 2 x its block's size, row-major; any may be null) from
  // the rotation matrix and correction as Jets over (e, the rotation vector).
  bool Evaluate(const Eigen::Matrix<RayJet, 3, 3>& rotation,
                const PlaneStepModel::Parts<RayJet>& parts,
                const double* block_values,
                double* residuals,
                double** jacobians) const {
    // Stage 1: the corrected ray.
    const Eigen::Matrix<RayJet, 3, 1> corrected =
        model_->ApplyToRay(parts, Eigen::Matrix<RayJet, 3, 1>(rotation * ray_.cast<RayJet>()));
    // Stage 2: its pixel, with the projection's derivatives (reprojection_problem.h).
    const Eigen::Vector3d corrected_value(corrected.x().a, corrected.y().a, corrected.z().a);
    double full[IntrinsicsLayout::kNumParams];
    if (!ValidFull(corrected_value, block_values, full)) return false;
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> d_uv_ray;
    Eigen::Matrix<double, 2, IntrinsicsLayout::kNumCoefficients> d_uv_full;
    reprojection::ProjectWithJacobians(full, corrected_value, &uv, &d_uv_ray, &d_uv_full);
    if (!uv.allFinite()) return false;
    residuals[0] = uv_px_.x() - uv.x();
    residuals[1] = uv_px_.y() - uv.y();
    // d residual / d ray (2 x 3) times d ray / d (e, rotation) (3 x (kOwn + 3)).
    Eigen::Matrix<double, 3, kOwn + 3> ray_d;
    for (int i = 0; i < 3; ++i) ray_d.row(i) = corrected(i).v.transpose();
    const Eigen::Matrix<double, 2, kOwn + 3> chained = -d_uv_ray * ray_d;
    if (jacobians[0] != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 2, kOwn, Eigen::RowMajor>> d_e(jacobians[0]);
      d_e = chained.template leftCols<kOwn>();
    }
    if (jacobians[1] != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>> d_rotation(jacobians[1]);
      d_rotation = chained.template rightCols<3>();
    }
    if (jacobians[2] != nullptr) intrinsics_->ChainBlockJacobian(d_uv_full, -1.0, jacobians[2]);
    return true;
  }

 private:
  // The full parameter array of `block` in *full; false where the double projection of `ray`
  // by it has no value (Intrinsics::ImgFromCam's validity region).
  bool ValidFull(const Eigen::Vector3d& ray, const double* block, double* full) const {
    intrinsics_->Expand(block, full);
    Intrinsics k = intrinsics_->initial();
    k.SetParams(full);
    return k.ImgFromCam(ray).allFinite();
  }
  // The pixel of `ray` by the intrinsics of `block`; false where the double projection has
  // none.
  bool Project(const Eigen::Vector3d& ray, const double* block, double* uv) const {
    double full[IntrinsicsLayout::kNumParams];
    intrinsics_->Expand(block, full);
    Intrinsics k = intrinsics_->initial();
    k.SetParams(full);
    const Eigen::Vector2d uv_value = k.ImgFromCam(ray);
    uv[0] = uv_value.x();
    uv[1] = uv_value.y();
    return uv_value.allFinite();
  }

  const PlaneStepModel* model_;                      // outlives the Ceres problem
  const reprojection::ScaledIntrinsics* intrinsics_;  // outlives the Ceres problem
  Eigen::Vector3d ray_;
  Eigen::Vector2d uv_px_;
};

// The stars of a plane step as one residual block of two rows a star (PlaneStepStarCost
// each), so that the rotation matrix and the correction's parts (PlaneStepModel::Parts) are
// made once an evaluation, as Jets over (e, the rotation vector), for all the stars. As 254
// blocks of their own, Ceres' bookkeeping of the blocks was 64 M of the step's 452 M
// instructions and each star turned and normalised the zenith again (callgrind, 135 mm at
// 25 deg, no hint: 452 M per star, 388 M one block, 312 M with the shared parts; forward
// differences 335 M).
template <int kOwn>
class PlaneStepStarsCost final : public ceres::CostFunction {
 public:
  static constexpr int kBlock = reprojection::ScaledIntrinsics::kBlockSize;
  PlaneStepStarsCost(const PlaneStepModel* model, std::vector<PlaneStepStarCost<kOwn>> stars)
      : model_(model), stars_(std::move(stars)) {
    set_num_residuals(2 * static_cast<int>(stars_.size()));
    *mutable_parameter_block_sizes() = {kOwn, 3, kBlock};
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    if (jacobians == nullptr) {
      Eigen::Matrix3d rotation;
      ceres::AngleAxisToRotationMatrix(parameters[1], rotation.data());  // column-major, as Eigen's
      const PlaneStepModel::Parts<double> parts = model_->PartsOf(parameters[0]);
      for (size_t i = 0; i < stars_.size(); ++i) {
        if (!stars_[i].Residuals(rotation, parts, parameters[2], residuals + 2 * i)) return false;
      }
      return true;
    }
    using RayJet = typename PlaneStepStarCost<kOwn>::RayJet;
    RayJet e[PlaneStepModel::kMaxUnknowns], angle_axis[3];  // (e's slots past kOwn are not read)
    for (int k = 0; k < kOwn; ++k) e[k] = RayJet(parameters[0][k], k);
    for (int k = 0; k < 3; ++k) angle_axis[k] = RayJet(parameters[1][k], kOwn + k);
    Eigen::Matrix<RayJet, 3, 3> rotation;
    ceres::AngleAxisToRotationMatrix(angle_axis, rotation.data());
    const PlaneStepModel::Parts<RayJet> parts = model_->PartsOf(e);
    constexpr int kSizes[3] = {kOwn, 3, kBlock};
    double* star_jacobians[3];
    for (size_t i = 0; i < stars_.size(); ++i) {
      for (int b = 0; b < 3; ++b) {
        star_jacobians[b] = jacobians[b] == nullptr ? nullptr : jacobians[b] + 2 * i * kSizes[b];
      }
      if (!stars_[i].Evaluate(rotation, parts, parameters[2], residuals + 2 * i, star_jacobians)) return false;
    }
    return true;
  }

 private:
  const PlaneStepModel* model_;  // outlives the Ceres problem
  std::vector<PlaneStepStarCost<kOwn>> stars_;
};

// The refraction step's priors on e, in units of the residuals' sigma: the scale
// N(1, scale_prior_sigma) (a site's height and weather unknown), each zenith angle's move
// N(0, 0.5 rad) (a damping that decides only where the stars do not: near the zenith a move of
// the zenith changes nothing).
struct PlaneStepRefractionPriorCost {
  int index = 0;  // PlaneStepModel::RefractionIndex
  double start_scale = 1;
  double sigma_px = 1;
  double scale_prior_sigma = 0.25;
  template <typename T>
  bool operator()(const T* e, T* r) const {
    const T scale = T(start_scale) * (T(1.0) + e[index + 2]);
    r[0] = T(sigma_px) * (scale - T(1.0)) / T(scale_prior_sigma);
    r[1] = T(sigma_px) * e[index] / T(0.5);
    r[2] = T(sigma_px) * e[index + 1] / T(0.5);
    return true;
  }
};

PlaneStep JointPlaneStep(const CalibrationProblem& problem,
                         const std::vector<Eigen::Vector3d>& raw_dirs,
                         const CalibrationResult& c,
                         const PlaneCorrection& start,
                         bool refraction,
                         bool free_principal_point,
                         const PlaneFitOptions& options,
                         int max_iterations = 50) {
  PlaneStep out;
  std::vector<int> stars;  // the used stars (a fisheye's beyond 90 deg too: plane_correction.h)
  std::vector<Eigen::Vector3d> rays;  // their raw directions in the camera frame of `c`
  double rss_before = 0;
  for (const CalibrationStarResidual& r : c.residuals) {
    if (!r.used) continue;
    const Eigen::Vector3d q = c.cam_from_enu * raw_dirs[r.star_index];
    if (!q.allFinite()) continue;
    stars.push_back(r.star_index);
    rays.push_back(q.normalized());
    rss_before += r.residual_px.squaredNorm();
  }
  const int n = static_cast<int>(stars.size());
  if (n < 10) return out;
  IntrinsicsParamSet free_set = c.summary.solved;
  // The principal point: held (with its prior, by the calibration) for the polynomial, whose
  // quadratic terms trade with it through the distortion's gradient (the turns diverged when it
  // was free). Free, with the calibration's prior (PlaneFitOptions), with refraction: the
  // calibration before the first turn has bent the principal point to take up what
  // refraction's second order did, and held there it sent the zenith to the wrong side (135 mm
  // at 25 deg elevation: 0.18 px rms against the truth; free, 0.013); held in the later turns,
  // the turns converged by only 5x each (pp moving in the calibration between them).
  if (!free_principal_point) free_set.principal_point = false;
  PlaneStepModel model;
  model.start = start;
  model.linear = !refraction;
  model.second_order = !refraction && n >= 60 && !free_set.tangential;
  model.refraction = refraction;
  if (refraction) {
    model.across1 = start.zenith.unitOrthogonal();
    model.across2 = start.zenith.cross(model.across1);
  }
  const int own = model.NumUnknowns();
  const int unknowns = own + 3 + free_set.NumFree();
  const double start_scale = refraction ? start.refraction_a / options.refraction_a0 : 1.0;
  // The residuals of the stars (measured - predicted, pixels) and of the priors for the
  // unknowns (the correction's e, the attitude's turn as a rotation vector, the free
  // intrinsics as calibrate's scaled block), with exact derivatives (PlaneStepStarCost: automatic
  // differentiation and the projection's own; forward differences of one residual function over all the unknowns cost
  // unknowns + 1 evaluations a Jacobian and were ~1e-8 accurate): a least-squares problem for
  // Ceres (Levenberg-Marquardt; the zenith is far from linear, and one Gauss-Newton step from a
  // rough zenith overshoots and oscillates with the calibration between turns: a 135 mm frame
  // at 25 deg elevation swung between 30 and 42 deg).
  const bool pp_prior = refraction && free_set.principal_point && options.principal_point_prior_sigma_px > 0;
  const double sigma_px = std::max(std::sqrt(rss_before / std::max(1, 2 * n - unknowns)), 1e-3);
  std::array<double, PlaneStepModel::kMaxUnknowns> e{};
  std::array<double, 3> rotation{};
  reprojection::ScaledIntrinsics intrinsics(c.intrinsics, free_set);
  constexpr int kBlock = reprojection::ScaledIntrinsics::kBlockSize;
  ceres::Problem least_squares;
  least_squares.AddParameterBlock(e.data(), own);
  least_squares.AddParameterBlock(rotation.data(), 3);
  least_squares.AddParameterBlock(intrinsics.block(), kBlock);
  if (intrinsics.NumFree() == 0) {
    least_squares.SetParameterBlockConstant(intrinsics.block());
  } else if (intrinsics.NumFree() < kBlock) {
    std::vector<int> held;
    for (int s = intrinsics.NumFree(); s < kBlock; ++s) held.push_back(s);
    least_squares.SetManifold(intrinsics.block(), new ceres::SubsetManifold(kBlock, held));
  }
  // The e block at its own size (the Jets carry no derivative for an unused slot).
  auto stars_cost = [&]<int kOwn>() -> ceres::CostFunction* {
    std::vector<PlaneStepStarCost<kOwn>> costs;
    costs.reserve(n);
    for (int i = 0; i < n; ++i) costs.emplace_back(&model, &intrinsics, rays[i], problem.stars[stars[i]].uv_px);
    return new PlaneStepStarsCost<kOwn>(&model, std::move(costs));
  };
  ceres::CostFunction* cost = own == 2   ? stars_cost.template operator()<2>()
                              : own == 3 ? stars_cost.template operator()<3>()
                                         : stars_cost.template operator()<6>();
  least_squares.AddResidualBlock(cost, nullptr, e.data(), rotation.data(), intrinsics.block());
  if (refraction) {
    using Cost = PlaneStepRefractionPriorCost;
    least_squares.AddResidualBlock(
        new ceres::AutoDiffCostFunction<Cost, 3, 3>(new Cost{
            model.RefractionIndex(), start_scale, sigma_px, options.refraction_scale_prior_sigma}),
        nullptr, e.data());
  }
  if (pp_prior) {
    // The calibration's prior on the principal point, in the same units.
    const std::vector<int> full = free_set.FullIndices();
    const int cx_slot = static_cast<int>(std::find(full.begin(), full.end(), IntrinsicsLayout::kCx) - full.begin());
    using Cost = reprojection::PrincipalPointPriorCost;
    least_squares.AddResidualBlock(
        new ceres::AutoDiffCostFunction<Cost, 2, kBlock>(new Cost{
            cx_slot, intrinsics.SlotScale(cx_slot),
            Eigen::Vector2d(options.principal_point_prior_cx, options.principal_point_prior_cy),
            sigma_px / options.principal_point_prior_sigma_px}),
        nullptr, intrinsics.block());
  }
  ceres::Solver::Options solver;
  // Normal equations of <= 18 unknowns (Ceres scales the columns): the step 286 M instructions
  // where DENSE_QR took 312 M, the same scale to 1e-8 and the same WCS against the truth
  // (callgrind and tools/refraction_check.py, 135 mm at 25 deg).
  solver.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  solver.max_num_iterations = max_iterations;
  solver.function_tolerance = 1e-9;  // of the cost: far below the 2e-3 px the turns stop at
  solver.parameter_tolerance = 1e-10;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &least_squares, &summary);
  if (!summary.IsSolutionUsable()) return out;
  out.rss_after = 2 * summary.final_cost;
  // The scale's 1-sigma from the solution's Jacobian (the priors in); without refraction the
  // start's stands.
  double scale_sigma = refraction ? 0.0 : start.refraction_scale_sigma;
  if (refraction) {
    // Columns: e's free slots, the rotation, the free intrinsics (tangent spaces).
    ceres::Problem::EvaluateOptions evaluate;
    evaluate.parameter_blocks = {e.data(), rotation.data()};
    if (intrinsics.NumFree() > 0) evaluate.parameter_blocks.push_back(intrinsics.block());
    ceres::CRSMatrix jacobian;
    double final_cost = 0;
    least_squares.Evaluate(evaluate, &final_cost, nullptr, nullptr, &jacobian);
    Eigen::MatrixXd jac = Eigen::MatrixXd::Zero(jacobian.num_rows, jacobian.num_cols);
    for (int row = 0; row < jacobian.num_rows; ++row) {
      for (int k = jacobian.rows[row]; k < jacobian.rows[row + 1]; ++k) jac(row, jacobian.cols[k]) = jacobian.values[k];
    }
    SKYREG_REQUIRE(jacobian.num_cols == unknowns,
                   "JointPlaneStep: a Jacobian of " << jacobian.num_cols << " columns for " << unknowns
                                                    << " unknowns");
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(jac.transpose() * jac);
    if (ldlt.info() == Eigen::Success) {
      const int scale_column = model.RefractionIndex() + 2;
      Eigen::VectorXd unit = Eigen::VectorXd::Zero(unknowns);
      unit(scale_column) = 1;
      const double variance = ldlt.solve(unit)(scale_column);
      const double rms = std::sqrt(2 * final_cost / std::max(1, 2 * n - unknowns));
      if (variance > 0) scale_sigma = start_scale * rms * std::sqrt(variance);
    }
  }
  out.next = model.Corrected(e.data());
  out.next.refraction_scale_sigma = scale_sigma;
  double worst = 0;
  for (const Eigen::Vector3d& q : rays) {
    worst = std::max(worst, (PlanePointOfRay(out.next.ApplyToRay(q)) - PlanePointOfRay(start.ApplyToRay(q))).norm());
  }
  out.change = worst;
  out.ok = std::isfinite(worst);
  return out;
}

}  // namespace

PlaneFitOptions PlaneFitOptions::StandardAtmosphereAtSeaLevel() {
  PlaneFitOptions options;
  RefractionConstants(StandardAtmosphere(0.0), &options.refraction_a0, &options.refraction_b0);
  return options;
}

bool UpdatePlaneCorrection(const CalibrationProblem& problem,
                           const std::vector<Eigen::Vector3d>& raw_dirs,
                           const CalibrationResult& c,
                           const PlaneFitOptions& options,
                           PlaneCorrection* correction,
                           double* change) {
  SKYREG_REQUIRE(raw_dirs.size() == problem.stars.size(),
                 "UpdatePlaneCorrection: " << raw_dirs.size() << " directions for " << problem.stars.size()
                                           << " stars");
  const bool refraction = options.refraction && options.refraction_a0 > 0;
  PlaneStep step;
  if (refraction && !correction->HasRefraction()) {
    // The zenith's first guesses: the camera's axis (an all-sky camera looking up), and the two
    // directions the stars' stretch points to. Refraction compresses the field along the
    // vertical by A tan^2 z more than across it (z the axis's zenith distance), which is the
    // traceless stretch's eigenvalue difference 2 m along its compressed axis v; the zenith is
    // at z = atan(sqrt(2 m / A)) from the axis along +v or -v (the second order tells which).
    // Each starts one joint step and the lowest sum of squares wins.
    const PlaneStep polynomial = JointPlaneStep(problem, raw_dirs, c, *correction, false, false, options);
    std::vector<Eigen::Vector3d> zeniths = {Eigen::Vector3d::UnitZ()};
    if (polynomial.ok) {
      const Eigen::Matrix2d& l = polynomial.next.linear;
      const double e0 = (l(0, 0) - l(1, 1)) / 2, e1 = (l(0, 1) + l(1, 0)) / 2;
      const double m = std::hypot(e0, e1);
      const double angle = std::atan2(e1, e0) / 2 + M_PI / 2;  // the compressed axis
      const double z = std::min(std::atan(std::sqrt(2 * m / options.refraction_a0)), 85.0 * M_PI / 180);
      for (double sign : {1.0, -1.0}) {
        zeniths.emplace_back(sign * std::sin(z) * std::cos(angle), sign * std::sin(z) * std::sin(angle), std::cos(z));
      }
    }
    for (const Eigen::Vector3d& zenith : zeniths) {
      PlaneCorrection candidate = *correction;
      candidate.linear = Eigen::Matrix2d::Identity();
      candidate.quadratic.setZero();  // refraction carries the second order itself
      candidate.zenith = zenith.normalized();
      candidate.refraction_a = options.refraction_a0;
      candidate.refraction_b = options.refraction_b0;
      // A first guess needs only to show its basin: a few iterations each, the turns refine the
      // winner.
      const PlaneStep s = JointPlaneStep(problem, raw_dirs, c, candidate, true, true, options, 8);
      if (s.ok && (!step.ok || s.rss_after < step.rss_after)) step = s;
    }
    if (step.ok) {
      // The move is counted from the correction as it was.
      double worst = 0;
      for (const CalibrationStarResidual& r : c.residuals) {
        if (!r.used) continue;
        const Eigen::Vector3d q = (c.cam_from_enu * raw_dirs[r.star_index]).normalized();
        if (!q.allFinite()) continue;
        worst = std::max(worst, (PlanePointOfRay(step.next.ApplyToRay(q)) - PlanePointOfRay(correction->ApplyToRay(q))).norm());
      }
      step.change = worst;
    }
  } else {
    const bool with_refraction = refraction && correction->HasRefraction();
    step = JointPlaneStep(problem, raw_dirs, c, *correction, with_refraction, with_refraction, options);
  }
  if (!step.ok) return false;
  *correction = step.next;
  *change = step.change;
  return true;
}

bool ChooseSupportedDistortion(const CalibrationProblem& problem,
                               const CalibrateOptions& options,
                               const CalibrationResult& calibration,
                               IntrinsicsParamSet* chosen,
                               std::string* explanation,
                               CalibrationResult* chosen_fit) {
  const IntrinsicsParamSet full = calibration.summary.solved;
  if (full.radial_terms == 0 && !full.tangential) return false;
  // Every candidate is fitted to the fullest fit's inliers, held (no rejection of its own), so
  // the sets are compared on the same stars.
  const CalibrationProblem inliers = InliersOf(problem, calibration);
  const int n_obs = 2 * static_cast<int>(inliers.stars.size());
  const int dof = calibration.summary.dof;
  if (dof <= 0 || inliers.stars.size() < 10) return false;
  double full_rss = 0;
  for (const CalibrationStarResidual& r : calibration.residuals) {
    if (r.used) full_rss += r.residual_px.squaredNorm();
  }
  const double variance = full_rss / dof;
  if (!(variance > 0)) return false;
  auto bic = [&](double rss, const IntrinsicsParamSet& set) {
    return rss / variance + set.NumFree() * std::log(static_cast<double>(n_obs));
  };
  std::ostringstream why;
  why.setf(std::ios::fixed);
  why.precision(1);
  // A set whose fit is not a lens's (ImplausibleDistortion, calibrate.h: it folds or cannot
  // be inverted somewhere in the frame, typically in corners without stars) cannot win: a
  // meteor lens (k1 -0.2, k2 0.02) fitted with k3 folded in its empty corners, and the solve
  // refused the frame although k1, k2 alone fit it to the noise.
  auto plausible = [](const CalibrationResult& c) { return ImplausibleDistortion(c.intrinsics).empty(); };
  const bool full_plausible = plausible(calibration);
  double best_bic = full_plausible ? bic(full_rss, full) : std::numeric_limits<double>::infinity();
  why << "distortion by BIC: " << full.ToString() << " ";
  if (full_plausible) {
    why << best_bic;
  } else {
    why << "implausible";
  }
  IntrinsicsParamSet candidate = full;
  bool changed = false;
  while (candidate.radial_terms > 0 || candidate.tangential) {
    if (candidate.radial_terms == 3) {
      candidate.radial_terms = 2;
    } else if (candidate.tangential) {
      candidate.tangential = false;
    } else {
      --candidate.radial_terms;
    }
    CalibrationProblem reduced = inliers;
    WarmStart(calibration, &reduced);
    if (candidate.radial_terms < 3) reduced.intrinsics.k3 = 0;
    if (candidate.radial_terms < 2) reduced.intrinsics.k2 = 0;
    if (candidate.radial_terms < 1) reduced.intrinsics.k1 = 0;
    if (!candidate.tangential) reduced.intrinsics.p1 = reduced.intrinsics.p2 = 0;
    CalibrationResult c = Calibrate(reduced, HeldFitOptions(options, candidate));
    if (!c.summary.success || c.summary.n_used != static_cast<int>(reduced.stars.size())) break;
    double rss = 0;
    for (const CalibrationStarResidual& r : c.residuals) rss += r.residual_px.squaredNorm();
    const double b = bic(rss, c.summary.solved);
    why << ", " << candidate.ToString() << " " << b;
    if (!plausible(c)) {
      why << " implausible";
      continue;
    }
    if (b < best_bic) {
      best_bic = b;
      *chosen = candidate;
      *chosen_fit = std::move(c);
      changed = true;
    }
  }
  if (!changed) {
    why << ": kept " << full.ToString();
    *explanation = why.str();
    return false;
  }
  why << ": chose " << chosen->ToString();
  *explanation = why.str();
  return true;
}

CameraFit FitCamera(const CalibrationProblem& given,
                    const PlaneCorrection& start,
                    const CameraFitOptions& options) {
  CameraFit out;
  out.plane_correction = start;
  const bool sky_frame = given.directions_in_icrs;
  CalibrationProblem problem = given;
  std::vector<Eigen::Vector3d> raw_dirs;
  raw_dirs.reserve(problem.stars.size());
  for (const CalibrationStar& cs : problem.stars) raw_dirs.push_back(cs.dir_in_enu);
  if (sky_frame) ApplyPlaneCorrection(out.plane_correction, problem.cam_from_enu, raw_dirs, &problem);
  CalibrateOptions calibrate_options = options.calibration;
  CalibrationResult calibration = Calibrate(problem, calibrate_options);
  // A narrower distortion model chosen here is fitted held below and reported by the last
  // full calibration.
  bool refit = false;
  CalibrationResult chosen_fit;
  if (calibration.summary.success && calibrate_options.auto_params && options.choose_distortion) {
    out.distortion_tested = true;
    IntrinsicsParamSet chosen;
    if (ChooseSupportedDistortion(problem, calibrate_options, calibration, &chosen,
                                  &out.model_choice, &chosen_fit)) {
      calibrate_options.auto_params = false;
      calibrate_options.params = chosen;
      out.distortion_narrowed = true;
      out.chosen_params = chosen;
      out.fullest = calibration;
      refit = true;
    }
  }
  // A sky-frame world leaves differential refraction and aberration to the model: the plane
  // correction is fitted in turns with the camera until it stops changing (a stretch of 1e-4
  // moves a 2000 px corner 0.2 px). The turns fit the first full calibration's inliers, held;
  // when the model moved, a last full calibration (rejection, covariance) follows with it.
  if (calibration.summary.success && (refit || sky_frame)) {
    std::vector<Eigen::Vector3d> held_raw;
    CalibrationProblem held = InliersOf(problem, calibration, &raw_dirs, &held_raw);
    CalibrationResult fit;
    const CalibrationProblem* fitted_problem = &problem;
    const CalibrationResult* last = &calibration;
    if (refit) {
      fit = std::move(chosen_fit);
      fitted_problem = &held;
      last = &fit;
    }
    // The turns from a correction, with or without the refraction model, on a copy of the
    // held problem; the result's fit is the last turn's (or the start's when none ran).
    struct Turns {
      PlaneCorrection correction;
      CalibrationResult fit;
      bool refit = false;
      double rss = 0;  // of the held stars under `fit`
      int unknowns = 0;
      int below_horizon = 0;  // held stars below the horizon of the refraction's zenith
    };
    const bool start_is_held = fitted_problem == &held;
    auto run_turns = [&](bool model_refraction, const PlaneCorrection& start_correction) {
      Turns t;
      t.correction = start_correction;
      CalibrationProblem h = held;
      CalibrationResult f;
      const CalibrationProblem* fp = start_is_held ? &h : &problem;
      const CalibrationResult* l = last;
      t.refit = refit;
      PlaneFitOptions plane = options.plane;
      plane.refraction = model_refraction;
      if (l->summary.principal_point_prior) {
        plane.principal_point_prior_cx = given.intrinsics.cx;
        plane.principal_point_prior_cy = given.intrinsics.cy;
        plane.principal_point_prior_sigma_px = l->summary.principal_point_prior_sigma_px;
      }
      const int turns = !sky_frame ? 0 : model_refraction ? options.max_refraction_turns : options.max_plane_turns;
      for (int turn = 0; turn < turns; ++turn) {
        double change = 0;
        const std::vector<Eigen::Vector3d>& fitted_raw = fp == &problem ? raw_dirs : held_raw;
        if (!UpdatePlaneCorrection(*fp, fitted_raw, *l, plane, &t.correction, &change)) break;
        if (change * std::abs(l->intrinsics.fx) < options.plane_change_px) break;
        WarmStart(*l, &h);
        const IntrinsicsParamSet solved = l->summary.solved;
        ApplyPlaneCorrection(t.correction, h.cam_from_enu, held_raw, &h);
        f = Calibrate(h, HeldFitOptions(calibrate_options, solved));
        t.refit = true;
        if (!f.summary.success) break;
        fp = &h;
        l = &f;
      }
      t.fit = *l;
      for (const CalibrationStarResidual& r : t.fit.residuals) {
        if (r.used) t.rss += r.residual_px.squaredNorm();
      }
      const bool second_order =
          !model_refraction && t.fit.summary.n_used >= 60 && !t.fit.summary.solved.tangential;
      t.unknowns = model_refraction ? 3 : 2 + (second_order ? 4 : 0);
      if (t.correction.HasRefraction()) {
        for (const Eigen::Vector3d& d : held_raw) {
          t.below_horizon += (t.fit.cam_from_enu * d).dot(t.correction.zenith) < 0 ? 1 : 0;
        }
      }
      return t;
    };
    // With the refraction model on and no correction yet, both models run and the Bayesian
    // information criterion (as the distortion choice's: RSS / s^2 + m ln N) keeps one: a
    // field whose stretch is not refraction's (a resampled JPEG, a lens's own) keeps the
    // polynomial, which follows any stretch (orion_trees.jpg: rms 0.13 px polynomial, 0.15 with
    // refraction, whose fit then bent the principal point by 25 px); a field refraction shaped
    // keeps refraction (the 135 mm frame at 25 deg: 0.012 px against the truth, polynomial 0.11).
    const bool refraction_on = sky_frame && options.plane.refraction && options.plane.refraction_a0 > 0;
    // An ENU world has no turns: only the model choice's refit, in `fit` already.
    if (sky_frame) {
      Turns chosen;
      if (out.plane_correction.HasRefraction()) {
        chosen =
            run_turns(refraction_on, out.plane_correction);  // an earlier round chose refraction
      } else if (!refraction_on) {
        chosen = run_turns(false, out.plane_correction);
      } else {
        // Refraction from no correction (its turns start from the zeniths the stretch points to);
        // the polynomial from where it was. A later round, with the stars its re-match added,
        // tries refraction again: an all-sky camera at the zenith has its refraction radial about
        // the axis, which the lens's radial terms take up until the stars below 15 deg come in.
        PlaneCorrection fresh;
        fresh.linear = out.plane_correction.linear;  // the stretch the first guesses read
        // The two runs are independent: on two threads when the options allow.
        Turns with, without;
        ParallelForEach(2, options.threads, [&](int i) {
          if (i == 0) with = run_turns(true, fresh);
          if (i == 1) without = run_turns(false, out.plane_correction);
        });
        const int n_obs = 2 * std::max(1, with.fit.summary.n_used);
        const double variance =
            std::max(std::min(with.rss, without.rss) / std::max(1, with.fit.summary.dof), 1e-12);
        const double bic_with =
            with.rss / variance + with.unknowns * std::log(static_cast<double>(n_obs));
        const double bic_without =
            without.rss / variance + without.unknowns * std::log(static_cast<double>(n_obs));
        // (A refraction run whose first turn could not start has no model of its own to offer, and
        // a zenith that puts stars below its horizon is no atmosphere's: the real indi-allsky
        // frame, whose residual pattern is not refraction's, fitted a zenith 94 deg from its axis.)
        const bool physical = with.below_horizon <= static_cast<int>(0.01 * held_raw.size());
        const bool keep_refraction = with.correction.HasRefraction() && with.refit &&
                                     with.fit.summary.success && physical &&
                                     (bic_with <= bic_without || !without.fit.summary.success);
        std::ostringstream why;
        why.setf(std::ios::fixed);
        why.precision(1);
        why << "sky-frame correction by BIC: refraction " << bic_with << ", polynomial "
            << bic_without << ": " << (keep_refraction ? "refraction" : "polynomial");
        if (!physical)
          why << " (refraction's zenith has " << with.below_horizon << " stars below its horizon)";
        out.plane_model_choice = why.str();
        chosen = keep_refraction ? std::move(with) : std::move(without);
      }
      out.plane_correction = chosen.correction;
      refit = chosen.refit;
      if (refit) {
        fit = std::move(chosen.fit);
        last = &fit;
      }
    }
    if (refit) {
      WarmStart(*last, &problem);
      if (sky_frame)
        ApplyPlaneCorrection(out.plane_correction, problem.cam_from_enu, raw_dirs, &problem);
      calibration = Calibrate(problem, calibrate_options);
    }
  }
  if (calibration.summary.success) {
    // The refraction scale's uncertainty first (it stays in the covariance matrix), then the
    // dropped terms' bias (in the sigmas only).
    if (options.refraction_rates != nullptr) {
      AddRefractionScaleUncertainty(problem, *options.refraction_rates, options.refraction_scale_sigma,
                                    calibrate_options, &calibration);
    }
    const CalibrationResult* fullest = out.distortion_narrowed ? &out.fullest : options.earlier_fullest;
    if (fullest != nullptr) AddDroppedTermBias(problem, *fullest, &calibration);
  }
  if (calibration.summary.success && !out.model_choice.empty()) {
    calibration.summary.param_choice += "; " + out.model_choice;
  }
  if (calibration.summary.success && !out.plane_model_choice.empty()) {
    calibration.summary.param_choice += "; " + out.plane_model_choice;
  }
  out.calibration = std::move(calibration);
  return out;
}

void ApplyRefractionScale(double scale, const std::vector<Eigen::Vector3d>& rates,
                          CalibrationProblem* problem) {
  SKYREG_REQUIRE(rates.size() == problem->stars.size(),
                 "ApplyRefractionScale: " << rates.size() << " rates for " << problem->stars.size()
                                          << " stars");
  for (size_t i = 0; i < rates.size(); ++i) {
    CalibrationStar& star = problem->stars[i];
    star.dir_in_enu = (star.dir_in_enu + (scale - 1.0) * rates[i]).normalized();
  }
}

RefractionScaleFit FitRefractionScale(const CalibrationProblem& problem,
                                      const std::vector<Eigen::Vector3d>& rates,
                                      const CalibrationResult& calibration,
                                      const CalibrateOptions& options,
                                      double prior_sigma) {
  RefractionScaleFit out;
  out.sigma = prior_sigma;
  if (!calibration.summary.success) {
    out.message = "the calibration failed";
    return out;
  }
  SKYREG_REQUIRE(rates.size() == problem.stars.size(),
                 "FitRefractionScale: " << rates.size() << " rates for " << problem.stars.size()
                                        << " stars");
  std::vector<Eigen::Vector3d> held_rates;
  for (const CalibrationStarResidual& r : calibration.residuals) {
    if (r.used) held_rates.push_back(rates[r.star_index]);
  }
  CalibrationProblem held = InliersOf(problem, calibration);
  if (held.stars.size() < 10) {
    out.message = "fewer than 10 inliers";
    return out;
  }
  WarmStart(calibration, &held);
  const IntrinsicsParamSet solved = calibration.summary.solved;
  const CalibrateOptions held_options = HeldFitOptions(options, solved);
  constexpr double kStep = 0.1;
  CalibrationResult fits[3];
  double rss[3];
  for (int k = 0; k < 3; ++k) {
    CalibrationProblem moved = held;
    ApplyRefractionScale(1.0 + (k - 1) * kStep, held_rates, &moved);
    fits[k] = Calibrate(moved, held_options);
    if (!fits[k].summary.success || fits[k].summary.n_used != static_cast<int>(moved.stars.size()) ||
        !(fits[k].summary.solved == solved)) {
      out.message = "a held fit failed";
      return out;
    }
    rss[k] = 0;
    for (const CalibrationStarResidual& r : fits[k].residuals) rss[k] += r.residual_px.squaredNorm();
  }
  const int dof = fits[1].summary.dof;
  const double variance = dof > 0 ? rss[1] / dof : 0.0;
  if (!(variance > 0)) {
    out.message = "no degrees of freedom";
    return out;
  }
  out.measured = true;
  // chi^2(s) / variance = (s - s_data)^2 / data_sigma^2 + const through the three points.
  const double second = (rss[2] - 2.0 * rss[1] + rss[0]) / variance;  // = 2 h^2 / data_sigma^2
  double w_data = 0;
  if (second > 0) {
    out.data_scale = 1.0 - kStep * (rss[2] - rss[0]) / variance / (2.0 * second);
    out.data_sigma = kStep * std::sqrt(2.0 / second);
    w_data = 1.0 / (out.data_sigma * out.data_sigma);
  }
  const double w_prior = prior_sigma > 0 ? 1.0 / (prior_sigma * prior_sigma) : 0.0;
  if (w_data + w_prior > 0) {
    out.scale = std::clamp((w_data * out.data_scale + w_prior * 1.0) / (w_data + w_prior), 0.0, 2.0);
    out.sigma = 1.0 / std::sqrt(w_data + w_prior);
  }
  return out;
}

bool AddRefractionScaleUncertainty(const CalibrationProblem& problem,
                                   const std::vector<Eigen::Vector3d>& rates,
                                   double sigma,
                                   const CalibrateOptions& options,
                                   CalibrationResult* calibration) {
  if (!calibration->summary.success || !calibration->summary.covariance_ok ||
      calibration->covariance.rows() == 0 || !(sigma > 0) || rates.size() != problem.stars.size()) {
    return false;
  }
  std::vector<Eigen::Vector3d> held_rates;
  for (const CalibrationStarResidual& r : calibration->residuals) {
    if (r.used) held_rates.push_back(rates[r.star_index]);
  }
  CalibrationProblem held = InliersOf(problem, *calibration);
  WarmStart(*calibration, &held);
  const IntrinsicsParamSet solved = calibration->summary.solved;
  constexpr double kStep = 0.1;
  CalibrationResult fits[2];
  for (int k = 0; k < 2; ++k) {
    CalibrationProblem moved = held;
    ApplyRefractionScale(1.0 + (2 * k - 1) * kStep, held_rates, &moved);
    fits[k] = Calibrate(moved, HeldFitOptions(options, solved));
    if (!fits[k].summary.success || !(fits[k].summary.solved == solved)) return false;
  }
  const std::vector<std::string>& names = calibration->covariance_names;
  Eigen::VectorXd gradient = Eigen::VectorXd::Zero(static_cast<int>(names.size()));
  const Eigen::AngleAxisd turn(fits[1].cam_from_enu * fits[0].cam_from_enu.conjugate());
  const Eigen::Vector3d rot = turn.angle() * turn.axis();
  const auto plus = fits[1].intrinsics.Params(), minus = fits[0].intrinsics.Params();
  for (size_t j = 0; j < names.size(); ++j) {
    double diff = 0;
    if (names[j] == "rot_x_rad") {
      diff = rot.x();
    } else if (names[j] == "rot_y_rad") {
      diff = rot.y();
    } else if (names[j] == "rot_z_rad") {
      diff = rot.z();
    } else if (const int index = IntrinsicsLayout::IndexOf(names[j]); index >= 0) {
      diff = plus[index] - minus[index];
    }
    gradient(static_cast<int>(j)) = diff / (2.0 * kStep);
  }
  if (gradient.size() != calibration->covariance.rows() || !gradient.allFinite()) return false;
  calibration->covariance += gradient * gradient.transpose() * (sigma * sigma);
  calibrate_internal::FillUncertainty(problem, solved, calibration);
  std::ostringstream note;
  note.precision(3);
  note << "covariance includes the refraction scale's uncertainty (sigma " << sigma << ")";
  calibration->summary.covariance_message +=
      std::string(calibration->summary.covariance_message.empty() ? "" : "; ") + note.str();
  return true;
}

}  // namespace skyreg
