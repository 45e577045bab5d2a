// skyreg/identify/refit.h: the one least-squares refit of an identification hypothesis
// (internal header of identify; namespace skyreg::identify_internal).
//
// Both verifications (identify/verify.h for hinted quads, blind/blind.cc for the pattern index)
// refit a hypothesis's camera on its matched pairs before matching again with a tighter gate.
// This is that refit, once: Levenberg-Marquardt (Ceres' TinySolver, the small dense solver
// that allocates nothing per solve: the refit runs for every hypothesis that passes a first
// chance test, so its cost is on the blind hot path) on the pixel residuals through the
// hypothesis's full camera (camera/intrinsics.h ImgFromCam: focal lengths, parity, principal
// point, Brown distortion), with free
//   - the rotation (3, a small rotation left-multiplied onto cam_from_ref),
//   - the focal scale (1, log of a factor on fx and fy together: parity and aspect held),
//   - optionally k1 (1, added to the camera's k1),
// the principal point and the other distortion terms held. With robust_px > 0 each pair's
// squared residual goes through Cauchy's loss of scale robust_px, so chance matches of a wide
// gate pull little (the weight of a pair at e robust scales is 1 / (1 + e^2)); by iterative
// reweighting, 4 rounds of a solve at fixed weights.
// Not thread-safe for one call's outputs; no state.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "skyreg/camera/intrinsics.h"

namespace skyreg::identify_internal {

struct RefitOptions {
  bool fit_k1 = false;     // free the radial k1 term
  double robust_px = 0;    // Cauchy scale, pixels; 0 = plain least squares
  int max_iterations = 20;
};

// Refits `cam_from_ref` (a proper rotation) and `camera` so that
// camera.ImgFromCam(cam_from_ref * reference_dir[k]) ~= observed_uv_px[k]. Pairs whose
// reference direction is behind the camera, or outside the distortion's valid region, at the
// start are left out. Returns the robust rms residual after the fit (RobustRmsFromNormsPx over
// every pair; a pair that cannot be projected counts as a 1e6 px residual); 0 when there are no
// pairs. The inputs are unchanged when the fit cannot start (fewer than 2 usable pairs).
double RefitCamera(std::span<const Eigen::Vector3d> reference_dir,
                   std::span<const Eigen::Vector2d> observed_uv_px,
                   Eigen::Matrix3d* cam_from_ref,
                   Intrinsics* camera,
                   const RefitOptions& options = {});

// The leave-one-out residuals of the refit (chance.h item 4): for each k of `left_out`
// (indices into the pairs), RefitCamera with `options` from (cam_from_ref, camera) on every
// pair but k, and |camera_k.ImgFromCam(cam_from_ref_k * reference_dir[k]) - observed_uv_px[k]|,
// pixels (1e6 when it cannot be projected). A pair's own position cannot pull that
// prediction, so under the null hypothesis (a wrong alignment) it lands near its observed star
// only by chance, whatever the refit's freedom. One refit per left-out pair: for the few-star
// hypotheses that need it (tens of pairs), not the hot path.
std::vector<double> LeaveOneOutResidualsPx(std::span<const Eigen::Vector3d> reference_dir,
                                           std::span<const Eigen::Vector2d> observed_uv_px,
                                           const Eigen::Matrix3d& cam_from_ref,
                                           const Intrinsics& camera,
                                           std::span<const int> left_out,
                                           const RefitOptions& options = {});

}  // namespace skyreg::identify_internal
