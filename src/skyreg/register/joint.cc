// skyreg/register/joint.cc: the joint rig problem (one mount attitude per exposure, one
// mounting rotation and one intrinsics block per camera) on the shared reprojection core.
#include "skyreg/register/joint.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "skyreg/calibrate/reprojection_problem.h"

namespace skyreg::register_internal {
namespace {

using reprojection::BlockRef;
using reprojection::ReprojectionProblem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Where each rig unknown lives in the reprojection problem (-1: not in it).
struct Layout {
  std::vector<int> mount_rotation;   // per exposure
  std::vector<int> camera_rotation;  // per camera
  std::vector<int> camera;           // per camera: intrinsics index
};

// Build: one rotation per present exposure and camera, one intrinsics block per present camera,
// one observation per star with the chain (cam_from_mount, mount_from_world).
Layout MakeReprojection(const JointProblem& jp, ReprojectionProblem* rp) {
  const int n_cam = static_cast<int>(jp.cameras.size());
  const int n_exp = static_cast<int>(jp.mount_from_enu.size());
  Layout layout;
  layout.mount_rotation.assign(n_exp, -1);
  layout.camera_rotation.assign(n_cam, -1);
  layout.camera.assign(n_cam, -1);
  for (int e = 0; e < n_exp; ++e) {
    if (jp.exposure_present[e]) layout.mount_rotation[e] = rp->AddRotation(jp.mount_from_enu[e]);
  }
  for (int c = 0; c < n_cam; ++c) {
    const JointCamera& camera = jp.cameras[c];
    if (!camera.present) continue;
    layout.camera_rotation[c] = rp->AddRotation(camera.cam_from_mount, camera.gauge);
    layout.camera[c] =
        rp->AddCamera(camera.initial, camera.params, camera.prior_centre_px, camera.prior_sigma_px);
  }
  for (const JointStar& s : jp.stars) {
    reprojection::Observation o;
    o.chain = {layout.camera_rotation[s.camera], layout.mount_rotation[s.exposure]};
    o.camera = layout.camera[s.camera];
    o.dir_in_world = s.dir_in_enu;
    o.uv_px = s.uv_px;
    o.sigma_px = s.sigma_px;
    rp->AddObservation(o);
  }
  return layout;
}

}  // namespace

JointSolution SolveJoint(const JointProblem& jp) {
  JointSolution out;
  const int n_cam = static_cast<int>(jp.cameras.size());
  const int n_exp = static_cast<int>(jp.mount_from_enu.size());
  const size_t n_stars = jp.stars.size();
  out.inlier.assign(n_stars, 1);
  out.residual_px.assign(n_stars, Eigen::Vector2d::Zero());
  if (n_stars < 4) {
    out.message = "fewer than 4 stars in the joint problem";
    return out;
  }
  ReprojectionProblem rp;
  const Layout layout = MakeReprojection(jp, &rp);

  // Reject: the stars' sigma_px are relative weights; they adopt the robust unit-weight scale,
  // so the principal-point prior (in pixels) has its intended weight and chi2 / dof is ~1.
  reprojection::RejectionSettings rejection;
  rejection.solve.loss = RobustLoss::kTrivial;
  rejection.solve.max_iterations = jp.max_iterations;
  rejection.solve.num_threads = jp.num_threads;
  rejection.solve.dense_max_parameters = jp.dense_max_parameters;
  rejection.outlier_threshold_sigma = jp.outlier_threshold_sigma;
  rejection.min_outlier_residual_px = jp.min_outlier_residual_px;
  rejection.max_rounds = jp.max_rejection_rounds;
  rejection.adopt_scale_as_sigma = true;
  rejection.min_used = 4;
  const reprojection::RejectionOutcome rejected = rp.RejectOutliers(rejection);
  if (!rejected.last.usable) {
    out.message = "joint solve failed: " + rejected.last.message;
    out.termination = rejected.last.termination;
    return out;
  }
  // Final solve over the inliers.
  reprojection::SolveSettings plain = rejection.solve;
  const reprojection::SolveOutcome final_solve = rp.Solve(plain);
  out.termination = final_solve.termination;
  if (!final_solve.usable) {
    out.message = "joint solve failed: " + final_solve.message;
    return out;
  }

  // Residuals (predicted - measured) and statistics over the inliers.
  double sum_sq = 0;
  for (size_t i = 0; i < n_stars; ++i) {
    out.inlier[i] = rp.At(static_cast<int>(i)).used;
    out.residual_px[i] = rp.Predict(static_cast<int>(i)) - jp.stars[i].uv_px;
    if (!out.residual_px[i].allFinite()) out.residual_px[i].setConstant(1e9);
    if (!out.inlier[i]) continue;
    sum_sq += out.residual_px[i].squaredNorm();
    ++out.n_inliers;
  }
  out.dof = 2 * out.n_inliers + 2 * rp.NumActivePriors() - rp.NumFreeParameters();
  out.rms_px = out.n_inliers > 0 ? std::sqrt(sum_sq / (2.0 * out.n_inliers)) : 0;
  const double chi2 = 2.0 * final_solve.final_cost;
  out.unit_weight_sigma = out.dof > 0 ? std::sqrt(chi2 / out.dof) : kNaN;

  out.intrinsics.resize(n_cam);
  out.cam_from_mount.resize(n_cam);
  out.mount_from_enu = jp.mount_from_enu;
  for (int c = 0; c < n_cam; ++c) {
    if (layout.camera[c] < 0) {
      out.intrinsics[c] = jp.cameras[c].initial;
      out.cam_from_mount[c] = jp.cameras[c].cam_from_mount;
      continue;
    }
    out.intrinsics[c] = rp.Camera(layout.camera[c]).Current();
    out.cam_from_mount[c] = rp.Rotation(layout.camera_rotation[c]);
  }
  for (int e = 0; e < n_exp; ++e) {
    if (layout.mount_rotation[e] >= 0) out.mount_from_enu[e] = rp.Rotation(layout.mount_rotation[e]);
  }
  out.success = true;

  // Covariance of only the blocks reported: each free camera rotation, each exposure, each
  // camera's intrinsics, and the camera pairs asked for.
  out.camera_rotation_covariance.assign(n_cam, Eigen::Matrix3d::Zero());
  out.pair_rotation_covariance.assign(jp.covariance_pairs.size(), Eigen::Matrix3d::Zero());
  out.mount_covariance.assign(n_exp, Eigen::Matrix3d::Constant(kNaN));
  out.slot_names.resize(n_cam);
  out.slot_covariance.resize(n_cam);
  for (int c = 0; c < n_cam; ++c) {
    out.slot_names[c] = jp.cameras[c].params.SlotNames();
    const int n = jp.cameras[c].params.NumFree();
    out.slot_covariance[c] = Eigen::MatrixXd::Constant(n, n, kNaN);
  }
  auto fail_covariance = [&](const std::string& message) {
    out.covariance_message = message;
    for (auto& m : out.camera_rotation_covariance) m.setConstant(kNaN);
    for (auto& m : out.pair_rotation_covariance) m.setConstant(kNaN);
  };
  if (!(out.dof > 0)) {
    fail_covariance("no degrees of freedom for a covariance");
    return out;
  }
  auto free_camera = [&](int c) {
    return c >= 0 && c < n_cam && layout.camera_rotation[c] >= 0 && !jp.cameras[c].gauge;
  };
  std::vector<std::pair<BlockRef, BlockRef>> requests;
  enum class What { kCamera, kPair, kMount, kSlots };
  std::vector<std::pair<What, int>> targets;
  for (int c = 0; c < n_cam; ++c) {
    if (!free_camera(c)) continue;
    const BlockRef r = BlockRef::Rotation(layout.camera_rotation[c]);
    requests.push_back({r, r});
    targets.push_back({What::kCamera, c});
  }
  for (size_t p = 0; p < jp.covariance_pairs.size(); ++p) {
    const auto [a, b] = jp.covariance_pairs[p];
    if (!free_camera(a) || !free_camera(b)) continue;
    requests.push_back({BlockRef::Rotation(layout.camera_rotation[a]),
                        BlockRef::Rotation(layout.camera_rotation[b])});
    targets.push_back({What::kPair, static_cast<int>(p)});
  }
  for (int e = 0; e < n_exp; ++e) {
    if (layout.mount_rotation[e] < 0) continue;
    const BlockRef r = BlockRef::Rotation(layout.mount_rotation[e]);
    requests.push_back({r, r});
    targets.push_back({What::kMount, e});
  }
  for (int c = 0; c < n_cam; ++c) {
    if (layout.camera[c] < 0 || rp.Camera(layout.camera[c]).NumFree() == 0) continue;
    const BlockRef k = BlockRef::Camera(layout.camera[c]);
    requests.push_back({k, k});
    targets.push_back({What::kSlots, c});
  }
  const reprojection::CovarianceOutcome covariance = rp.Covariance(requests, jp.num_threads);
  if (!covariance.ok) {
    fail_covariance(covariance.message.find("rank") != std::string::npos
                        ? "ceres::Covariance failed: the joint Jacobian is rank-deficient"
                        : covariance.message);
    return out;
  }
  const double variance_factor = chi2 / out.dof;
  for (size_t t = 0; t < targets.size(); ++t) {
    const Eigen::MatrixXd block = variance_factor * covariance.blocks[t];
    const auto [what, index] = targets[t];
    switch (what) {
      case What::kCamera:
        out.camera_rotation_covariance[index] = block;
        break;
      case What::kPair:
        out.pair_rotation_covariance[index] = block;
        break;
      case What::kMount:
        out.mount_covariance[index] = block;
        break;
      case What::kSlots:
        out.slot_covariance[index] = block;
        break;
    }
  }
  out.covariance_ok = true;
  return out;
}

}  // namespace skyreg::register_internal
