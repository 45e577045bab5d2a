// skyreg/calibrate/reprojection_problem.h: the one least-squares core of calibrate/ and
// register/ (internal to those two modules; not part of the public API).
//
// A reprojection problem is a set of rotation blocks, a set of cameras (one scaled intrinsics
// block each, optionally with a Gaussian principal-point prior) and observations: star k seen
// by camera c through a CHAIN of one or two rotations,
//     uv_k = ImgFromCam(K_c, R_chain[0] * R_chain[1] * d_k)            (camera/intrinsics.h)
// with d_k a unit direction in the caller's world frame (ENU for a horizontal solve, ICRS for a
// sky-frame solve: nothing here depends on which). Calibrate uses the chain (cam_from_world);
// the rig fit uses (cam_from_mount, mount_from_world).
//
// The pieces, used in this order by both callers:
//   build    AddRotation / AddCamera / AddObservation (the state lives in this object);
//   reject   RejectOutliers: round 0 plain least squares, then robust rounds with the outlier
//            rule (below) until the inlier set does not change;
//   solve    Solve with RobustLoss::kTrivial over the final inliers;
//   covariance  Covariance of only the blocks asked for (sparse: no dense n x n matrix).
//
// Parameterisation (shared so that both fits scale, tie and convert the same way):
//   - rotations: unit quaternions (Eigen storage x, y, z, w) on ceres::EigenQuaternionManifold,
//     x + delta = [sin|delta| delta/|delta|, cos|delta|] * x: a rotation by 2 |delta| applied on
//     the LEFT, so the reported rotation vector is rot = 2 delta in the target (camera) frame,
//     R_true = exp(rot) * R_estimate;
//   - intrinsics: the reduced slots of an IntrinsicsParamSet (camera/intrinsics_params.h; a
//     single focal keeps parity and aspect), each divided by IntrinsicsParameterScale (focal
//     length and principal point in units of the initial |fx|, k_n times r_max^2n, p_n times
//     r_max, r_max the normalised half-diagonal) so the Jacobian columns are comparable for the
//     solver and for ceres::Covariance; a 9-value block whose unused tail is held by a
//     ceres::SubsetManifold.
// Outlier rule (one rule for both): with s the robust unit-weight scale of the residuals
//   (median(|r_k| / sigma_k) / sqrt(2 ln 2), the Rayleigh median of 2-D unit Gaussian
//   residuals), star k is an outlier when |r_k| / sigma_k > outlier_threshold_sigma * s AND
//   |r_k| > min_outlier_residual_px (noise-free data are not thinned); a non-finite residual is
//   an outlier. Every eligible star is re-tested each round, so rejected stars can come back.
// Linear solver: DENSE_QR for small problems (<= dense_max_parameters tangent parameters),
//   otherwise SPARSE_NORMAL_CHOLESKY: the rig's normal equations are block-arrowhead (each
//   camera touches only its own blocks and the exposures it sees), so the sparse factorisation
//   costs O(cameras) where a dense QR costs O(cameras^3).
// Covariance: ceres::Covariance, DENSE_SVD for small problems, SPARSE_QR otherwise, of only the
//   requested (block, block) pairs, converted to rotation vectors (rad) and slot units (px,
//   dimensionless). Unscaled: the caller multiplies by chi2 / dof when it wants to.
#pragma once

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "skyreg/calibrate/calibrate.h"
#include "skyreg/camera/intrinsics.h"
#include "skyreg/camera/intrinsics_params.h"

namespace skyreg::reprojection {

// Scale of one full-array intrinsics value (IntrinsicsLayout index) in the scaled block.
double IntrinsicsParameterScale(const Intrinsics& initial, int full_index);

// One camera's intrinsics as a scaled Ceres block over the reduced slots of a parameter set.
class ScaledIntrinsics {
 public:
  static constexpr int kBlockSize = IntrinsicsLayout::kNumCoefficients;

  ScaledIntrinsics() = default;
  ScaledIntrinsics(const Intrinsics& initial, const IntrinsicsParamSet& set);

  // Changes the solved set: every value not free in `set` returns to the initial intrinsics,
  // the free ones keep their current values.
  void SetParamSet(const IntrinsicsParamSet& set);
  const IntrinsicsParamSet& param_set() const { return set_; }
  const Intrinsics& initial() const { return initial_; }
  int NumFree() const { return n_free_; }
  double SlotScale(int slot) const { return scale_[slot]; }
  double* block() { return block_.data(); }
  const double* block() const { return block_.data(); }
  // The intrinsics of the current block.
  Intrinsics Current() const;

  // Full IntrinsicsLayout array from a (scaled) block, for a cost functor.
  template <typename T>
  void Expand(const T* block, T* full) const {
    T reduced[kBlockSize];
    for (int k = 0; k < n_free_; ++k) reduced[k] = block[k] * T(scale_[k]);
    set_.Expand(reduced, initial_, full);
  }
  // d full[i] / d block[k] at row-major [i * kBlockSize + k], i < kNumCoefficients (Expand is
  // linear in the block; zero for the slots past NumFree(); the projection code has none).
  const std::array<double, kBlockSize * kBlockSize>& ExpandJacobian() const { return expand_jacobian_; }
  // d_uv_full (a pixel's derivatives by the full coefficients, ProjectWithJacobians) chained
  // through ExpandJacobian to the block, times `scale`: d_uv_block is 2 x kBlockSize, row-major.
  void ChainBlockJacobian(const Eigen::Matrix<double, 2, IntrinsicsLayout::kNumCoefficients>& d_uv_full,
                          double scale,
                          double* d_uv_block) const;

 private:
  Intrinsics initial_;
  IntrinsicsParamSet set_;
  int n_free_ = 0;
  std::array<double, kBlockSize> scale_{};
  std::array<double, kBlockSize> block_{};
  std::array<double, kBlockSize * kBlockSize> expand_jacobian_{};
};

// The pixel *uv of the camera-frame point p by the parameter array `full` (IntrinsicsLayout),
// the value ImgFromCam gives (camera/intrinsics.h), with its exact derivatives by p (*d_uv_p)
// and by the coefficients full[0 .. kNumCoefficients) (*d_uv_full): perspective in closed form
// (Brown-Conrady's), a fisheye through the projection's own templated code on Jets of six
// components (p and k1..k3). No validity test (as ImgFromCam). The one derivative of the
// projection the star costs chain: ReprojectionCostAnalytic here, the plane step's
// (camera_fit.cc).
void ProjectWithJacobians(const double* full,
                          const Eigen::Vector3d& p,
                          Eigen::Vector2d* uv,
                          Eigen::Matrix<double, 2, 3>* d_uv_p,
                          Eigen::Matrix<double, 2, IntrinsicsLayout::kNumCoefficients>* d_uv_full);

// Reprojection residual in sigmas of one star through a chain of kChain rotations (outermost
// first): (ImgFromCam(K, R_0 * ... * R_{kChain-1} * d) - uv_obs) / sigma.
template <int kChain>
struct ChainReprojectionCost {
  static_assert(kChain == 1 || kChain == 2, "chains of one or two rotations");
  Eigen::Vector3d dir_in_world;
  Eigen::Vector2d uv_obs_px;
  double inv_sigma = 1;
  const ScaledIntrinsics* intrinsics = nullptr;  // outlives the Ceres problem

  template <typename T>
  bool operator()(const T* q0, const T* block, T* residual) const
    requires(kChain == 1)
  {
    const Eigen::Map<const Eigen::Quaternion<T>> cam_from_world(q0);
    return Project(Eigen::Matrix<T, 3, 1>(cam_from_world * dir_in_world.cast<T>()), block,
                   residual);
  }
  template <typename T>
  bool operator()(const T* q0, const T* q1, const T* block, T* residual) const
    requires(kChain == 2)
  {
    const Eigen::Map<const Eigen::Quaternion<T>> outer(q0);
    const Eigen::Map<const Eigen::Quaternion<T>> inner(q1);
    return Project(Eigen::Matrix<T, 3, 1>(outer * (inner * dir_in_world.cast<T>())), block,
                   residual);
  }

 private:
  template <typename T>
  bool Project(const Eigen::Matrix<T, 3, 1>& dir_in_cam, const T* block, T* residual) const {
    T full[IntrinsicsLayout::kNumParams];
    intrinsics->Expand(block, full);
    T uv[2];
    ImgFromCam(full, dir_in_cam.data(), uv);
    residual[0] = (uv[0] - T(uv_obs_px.x())) * T(inv_sigma);
    residual[1] = (uv[1] - T(uv_obs_px.y())) * T(inv_sigma);
    return true;
  }
};

// ChainReprojectionCost<1> with its Jacobians written out (the star solve's hot loop: Ceres'
// Jets of 13 components made 40-50 % of a blind solve's CPU, 34 % of an all-sky fisheye's).
// Same residual, computed by the same double code; Jacobians with respect to the quaternion's
// four stored coefficients (x, y, z, w: the ambient space EigenQuaternionManifold expects, as
// automatic differentiation of Eigen's q * v gives them) and to the scaled intrinsics block,
// chained in doubles from the projection's derivatives (ProjectWithJacobians). Checked against
// AutoDiffCostFunction<ChainReprojectionCost<1>> for every projection in calibrate_test.
class ReprojectionCostAnalytic final : public ceres::SizedCostFunction<2, 4, ScaledIntrinsics::kBlockSize> {
 public:
  ReprojectionCostAnalytic(const Eigen::Vector3d& dir_in_world, const Eigen::Vector2d& uv_obs_px,
                           double inv_sigma, const ScaledIntrinsics* intrinsics)
      : dir_in_world_(dir_in_world), uv_obs_px_(uv_obs_px), inv_sigma_(inv_sigma),
        intrinsics_(intrinsics) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  Eigen::Vector3d dir_in_world_;
  Eigen::Vector2d uv_obs_px_;
  double inv_sigma_;
  const ScaledIntrinsics* intrinsics_;  // outlives the Ceres problem
};

// Gaussian prior on a camera's principal point: ((cx, cy) - centre) / sigma, in pixels.
struct PrincipalPointPriorCost {
  int cx_slot = 0;  // reduced slot of cx (cy follows)
  double scale = 1;
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();
  double inv_sigma = 1;
  template <typename T>
  bool operator()(const T* block, T* residual) const {
    residual[0] = (block[cx_slot] * T(scale) - T(centre_px.x())) * T(inv_sigma);
    residual[1] = (block[cx_slot + 1] * T(scale) - T(centre_px.y())) * T(inv_sigma);
    return true;
  }
};

struct Observation {
  std::array<int, 2> chain{-1, -1};  // rotation indices, outermost first; chain[1] = -1: one
  int camera = -1;                   // index of the camera (AddCamera)
  Eigen::Vector3d dir_in_world = Eigen::Vector3d::UnitZ();  // unit direction, caller's frame
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();          // measured centroid
  double sigma_px = 1;  // 1-sigma per axis (RejectOutliers may rescale it)
  bool eligible = true;  // may be used at all (false: e.g. behind the camera at the start)
  bool used = true;      // in the current fit
};

// A parameter block named for the covariance.
struct BlockRef {
  enum class Kind { kRotation, kCamera };
  Kind kind = Kind::kRotation;
  int index = -1;
  static BlockRef Rotation(int i) { return {Kind::kRotation, i}; }
  static BlockRef Camera(int c) { return {Kind::kCamera, c}; }
};

struct SolveSettings {
  RobustLoss loss = RobustLoss::kTrivial;
  double loss_scale = 1;  // in sigma units
  int max_iterations = 100;
  int num_threads = 1;
  // Above this many tangent parameters the sparse solver (and SPARSE_QR covariance) is used.
  int dense_max_parameters = 100;
};

struct SolveOutcome {
  bool usable = false;
  std::string termination;  // Ceres termination type
  std::string message;      // Ceres' message
  int iterations = 0;
  double initial_cost = 0;  // 0.5 sum r^2 (sigma units, prior included)
  double final_cost = 0;
};

struct RejectionSettings;
// The outlier rule above for one star: normalized = |r| / sigma, residual_px = |r|, scale the
// robust unit-weight scale. A non-finite residual is an outlier.
bool IsOutlier(double normalized, double residual_px, double scale, const RejectionSettings& s);

struct RejectionSettings {
  SolveSettings solve;  // loss and loss_scale are those of the robust rounds
  double loss_scale_sigma = 3.0;  // robust loss scale in unit-weight sigmas
  double outlier_threshold_sigma = 5.0;
  double min_outlier_residual_px = 0.05;
  int max_rounds = 6;  // robust rounds after round 0 (0 = no rejection)
  // Multiply every sigma by the robust scale after round 0 and after the rounds (the sigmas
  // are relative weights or unknown); false: the given sigmas are absolute and kept.
  bool adopt_scale_as_sigma = true;
  int min_used = 2;  // stop rejecting when fewer remain
};

struct RejectionOutcome {
  SolveOutcome last;       // the last solve
  double initial_cost = 0; // of round 0
  int rounds = 0;          // robust rounds run
  int solves = 0;
  int iterations = 0;
  double scale = 1;        // robust unit-weight scale at the end (1 once adopted)
};

struct CovarianceOutcome {
  bool ok = false;
  std::string message;
  // One matrix per requested pair, in the order asked: rows of block a, columns of block b;
  // a rotation is 3 rotation-vector components (rad), a camera its NumFree() slots (px or
  // dimensionless). Unscaled (the inverse of J^T J in these units).
  std::vector<Eigen::MatrixXd> blocks;
};

class ReprojectionProblem {
 public:
  // --- build ---
  int AddRotation(const Eigen::Quaterniond& initial, bool constant = false);
  // prior_sigma_px > 0 adds the principal-point prior whenever the set solves cx, cy.
  int AddCamera(const Intrinsics& initial,
                const IntrinsicsParamSet& set,
                const Eigen::Vector2d& prior_centre_px = Eigen::Vector2d::Zero(),
                double prior_sigma_px = 0);
  int AddObservation(const Observation& observation);

  // --- state ---
  int NumRotations() const { return static_cast<int>(rotations_.size()); }
  int NumCameras() const { return static_cast<int>(cameras_.size()); }
  int NumObservations() const { return static_cast<int>(observations_.size()); }
  Eigen::Quaterniond Rotation(int i) const;
  bool RotationConstant(int i) const { return rotation_constant_[i]; }
  ScaledIntrinsics& Camera(int c) { return cameras_[c].intrinsics; }
  const ScaledIntrinsics& Camera(int c) const { return cameras_[c].intrinsics; }
  // Whether the camera's principal-point prior is active with its current set.
  bool HasPrior(int c) const;
  double PriorSigmaPx(int c) const { return cameras_[c].prior_sigma_px; }
  Observation& At(int k) { return observations_[k]; }
  const Observation& At(int k) const { return observations_[k]; }
  int NumUsed() const;
  // Free tangent parameters and prior residual pairs of the blocks the used stars touch.
  int NumFreeParameters() const;
  int NumActivePriors() const;
  // Predicted pixel of observation k through the current state; NaN when behind the camera.
  Eigen::Vector2d Predict(int k) const;
  // |measured - predicted| / sigma_px of every observation (NaN when not predictable).
  std::vector<double> NormalizedResiduals() const;
  // Robust unit-weight scale of the used observations (see the header comment).
  double RobustScale(const std::vector<double>& normalized) const;

  // --- solve ---
  // One Ceres solve over the used observations from the current state (updated in place). The
  // Ceres problem is kept for Covariance().
  SolveOutcome Solve(const SolveSettings& settings);

  // --- reject ---
  // Rounds as described at the top; on_set_changed is called after the used set changed and
  // before the next solve (calibrate trims its parameter set there). Ends with the final used
  // set and (adopt_scale_as_sigma) the sigmas rescaled; the caller runs the final Solve.
  RejectionOutcome RejectOutliers(const RejectionSettings& settings,
                                  const std::function<void(ReprojectionProblem&)>& on_set_changed =
                                      {});

  // --- covariance ---
  // Of the last Solve's problem; requires every requested block to be free in it.
  CovarianceOutcome Covariance(const std::vector<std::pair<BlockRef, BlockRef>>& pairs,
                               int num_threads = 1) const;

 private:
  struct CameraEntry {
    ScaledIntrinsics intrinsics;
    Eigen::Vector2d prior_centre_px = Eigen::Vector2d::Zero();
    double prior_sigma_px = 0;
  };
  const double* BlockPointer(const BlockRef& ref) const;
  int TangentSize(const BlockRef& ref) const;
  // Jacobian of the reported units with respect to the block's tangent (diagonal).
  Eigen::VectorXd TangentToReported(const BlockRef& ref) const;

  std::vector<std::array<double, 4>> rotations_;  // x, y, z, w
  std::vector<char> rotation_constant_;
  std::vector<CameraEntry> cameras_;
  std::vector<Observation> observations_;
  std::unique_ptr<ceres::Problem> problem_;
  bool last_dense_ = true;
};

}  // namespace skyreg::reprojection
