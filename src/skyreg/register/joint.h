// skyreg/register/joint.h: the joint Ceres problem of register.h (internal header of register).
//
// Model and gauge: register.h. Built on calibrate/reprojection_problem.h (the least-squares core
// shared with Calibrate: the same scaled intrinsics blocks, principal-point prior, outlier rule,
// rejection rounds and covariance conversion), with the rotation chain
// (cam_from_mount_c, mount_from_world_e). Steps: build (MakeReprojection), reject
// (ReprojectionProblem::RejectOutliers with a plain loss), final solve, covariance of only the
// blocks reported (every camera's and exposure's own block, and the camera pairs asked for).
// Sparse throughout: the solver and the covariance switch to sparse factorisations beyond
// dense_max_parameters, so the cost grows about linearly with the number of cameras.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <utility>
#include <vector>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/camera/intrinsics_params.h"

namespace skyreg::register_internal {

struct JointStar {
  int view = -1;  // index of the view (camera c, exposure e)
  int camera = -1;
  int exposure = -1;
  int solved_star = -1;  // index into the view's SolveResult::stars
  Eigen::Vector3d dir_in_enu = Eigen::Vector3d::UnitZ();  // observed, full sky model
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();        // measured centroid
  double sigma_px = 1;  // relative centroid sigma (scaled by the fit's robust scale)
};

struct JointCamera {
  bool present = false;  // has at least one star
  bool gauge = false;    // cam_from_mount held fixed
  IntrinsicsParamSet params;
  Intrinsics initial;  // base of the reduced parameterisation
  Eigen::Quaterniond cam_from_mount = Eigen::Quaterniond::Identity();  // initial value
  Eigen::Vector2d prior_centre_px = Eigen::Vector2d::Zero();
  double prior_sigma_px = 0;  // 0 = no principal-point prior
};

struct JointProblem {
  std::vector<JointStar> stars;
  std::vector<JointCamera> cameras;
  std::vector<Eigen::Quaterniond> mount_from_enu;  // initial, per exposure
  std::vector<char> exposure_present;
  double outlier_threshold_sigma = 5.0;
  double min_outlier_residual_px = 0.05;
  int max_rejection_rounds = 3;
  int max_iterations = 100;
  int num_threads = 1;
  // Dense solver and covariance up to this many tangent parameters, sparse beyond.
  int dense_max_parameters = 100;
  // Camera pairs (a, b), a < b, whose cross-covariance of cam_from_mount is wanted.
  std::vector<std::pair<int, int>> covariance_pairs;
};

struct JointSolution {
  bool success = false;
  std::string message;
  std::string termination;
  std::vector<Intrinsics> intrinsics;              // per camera
  std::vector<Eigen::Quaterniond> cam_from_mount;  // per camera
  std::vector<Eigen::Quaterniond> mount_from_enu;  // per exposure
  std::vector<char> inlier;                        // per star
  std::vector<Eigen::Vector2d> residual_px;        // per star, predicted - measured
  double rms_px = 0;                               // per axis over inliers
  double unit_weight_sigma = 0;
  int n_inliers = 0;
  int dof = 0;
  bool covariance_ok = false;
  std::string covariance_message;
  // Per camera: covariance of the rotation vector of cam_from_mount (camera frame), rad^2,
  // scaled by chi2 / dof (zero for the gauge camera and cameras not in the fit).
  std::vector<Eigen::Matrix3d> camera_rotation_covariance;
  // Per JointProblem::covariance_pairs entry (a, b): cov(rot_a, rot_b), rad^2 (zero when a or b
  // is the gauge).
  std::vector<Eigen::Matrix3d> pair_rotation_covariance;
  // Per exposure: covariance of mount_from_enu's rotation vector (mount frame), rad^2.
  std::vector<Eigen::Matrix3d> mount_covariance;
  // Per camera: the reduced slots' names and covariance (unscaled units: px, dimensionless).
  std::vector<std::vector<std::string>> slot_names;
  std::vector<Eigen::MatrixXd> slot_covariance;
};

JointSolution SolveJoint(const JointProblem& problem);

}  // namespace skyreg::register_internal
