// skyreg/calibrate/calibrate.cc: the robust Ceres calibration (see calibrate.h).
#include "skyreg/calibrate/calibrate.h"
#include "skyreg/util/units.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <sstream>
#include <string>

#include "skyreg/calibrate/calibrate_report.h"
#include "skyreg/calibrate/reprojection_problem.h"
#include "skyreg/util/error.h"

namespace skyreg {
namespace {

using reprojection::BlockRef;
using reprojection::ReprojectionProblem;
using L = IntrinsicsLayout;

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

// At most `count` of the eligible stars, spread over the image: a grid of about count / 4
// cells, and from every cell in turn its next star (in the caller's order) until `count` are
// taken, so every part of the field keeps stars (the distortion needs the edges).
std::vector<char> SpreadSample(const CalibrationProblem& problem, const ReprojectionProblem& rp,
                               int count) {
  const int n = static_cast<int>(problem.stars.size());
  const double width = std::max(1, problem.intrinsics.width);
  const double height = std::max(1, problem.intrinsics.height);
  const double cell_px = std::sqrt(width * height / std::max(1.0, count / 4.0));
  const int nu = std::max(1, static_cast<int>(std::ceil(width / cell_px)));
  const int nv = std::max(1, static_cast<int>(std::ceil(height / cell_px)));
  std::vector<std::vector<int>> cells(static_cast<size_t>(nu) * nv);
  for (int i = 0; i < n; ++i) {
    if (!rp.At(i).eligible) continue;
    const Eigen::Vector2d& uv = problem.stars[i].uv_px;
    const int cu = std::clamp(static_cast<int>(std::floor(uv.x() / cell_px)), 0, nu - 1);
    const int cv = std::clamp(static_cast<int>(std::floor(uv.y() / cell_px)), 0, nv - 1);
    cells[static_cast<size_t>(cv) * nu + cu].push_back(i);
  }
  std::vector<char> taken(n, 0);
  int n_taken = 0;
  for (size_t depth = 0; n_taken < count; ++depth) {
    bool any = false;
    for (const std::vector<int>& cell : cells) {
      if (depth >= cell.size() || n_taken >= count) continue;
      taken[cell[depth]] = 1;
      ++n_taken;
      any = true;
    }
    if (!any) break;
  }
  return taken;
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
  SKYREG_REQUIRE(max_rejection_stars == 0 || max_rejection_stars >= 50,
                 "CalibrateOptions.max_rejection_stars must be 0 (all) or >= 50, got "
                     << max_rejection_stars);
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
  problem.intrinsics.CheckPlausible("CalibrationProblem.intrinsics (the fit's start)");
  SKYREG_REQUIRE(!(problem.directions_in_icrs && problem.frame != nullptr),
                 "CalibrationProblem: directions_in_icrs (a sky-frame solve) takes no "
                 "ObservedFrame; frame must be nullptr");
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

  CalibrationResult result;
  CalibrationSummary& summary = result.summary;
  summary.n_stars = n;
  result.intrinsics = problem.intrinsics;
  result.cam_from_enu = problem.cam_from_enu.normalized();

  // Build: one rotation (cam_from_world), one camera, one observation per star. The world
  // frame is whatever the directions are in (ENU, or ICRS for a sky-frame solve).
  ReprojectionProblem rp;
  rp.AddRotation(result.cam_from_enu);
  const double prior_sigma_px = options.principal_point_prior_fraction *
                                std::hypot(problem.intrinsics.width, problem.intrinsics.height);
  int n_valid = 0;
  for (int i = 0; i < n; ++i) {
    // Stars behind the camera at the initial attitude cannot be used (a fisheye sees them).
    const bool valid =
        CanProject(problem.intrinsics.projection, result.cam_from_enu * stars[i].dir_in_enu);
    n_valid += valid;
  }
  summary.requested = options.auto_params
                          ? AutoParamSet(problem.intrinsics, n_valid, &summary.param_choice)
                          : options.params;
  if (!options.auto_params) summary.param_choice = "given: " + options.params.ToString();
  std::vector<FixedParameter> fixed;
  rp.AddCamera(problem.intrinsics,
               TrimForRedundancy(summary.requested, n_valid, options.min_redundancy, &fixed),
               Eigen::Vector2d(problem.intrinsics.cx, problem.intrinsics.cy), prior_sigma_px);
  for (int i = 0; i < n; ++i) {
    reprojection::Observation o;
    o.chain = {0, -1};
    o.camera = 0;
    o.dir_in_world = stars[i].dir_in_enu;
    o.uv_px = stars[i].uv_px;
    o.sigma_px = sigmas_given ? stars[i].sigma_px : options.default_sigma_px;
    o.eligible = o.used =
        CanProject(problem.intrinsics.projection, result.cam_from_enu * stars[i].dir_in_enu);
    rp.AddObservation(o);
  }
  if (n_valid < 2) {
    summary.message = "too few stars in front of the camera: " + std::to_string(n_valid) +
                      " (the attitude needs at least 2)";
    summary.n_outliers = n - n_valid;
    return result;
  }

  // Many stars: the rejection rounds run on an even spread of max_rejection_stars of them.
  std::vector<int> held_back;  // valid stars left out of the rounds
  if (options.max_rejection_stars > 0 && n_valid > options.max_rejection_stars) {
    const std::vector<char> sample = SpreadSample(problem, rp, options.max_rejection_stars);
    for (int i = 0; i < n; ++i) {
      if (rp.At(i).eligible && !sample[i]) {
        rp.At(i).eligible = rp.At(i).used = false;
        held_back.push_back(i);
      }
    }
  }
  summary.rejection_sample = n - static_cast<int>(held_back.size());

  // Reject: round 0 plain least squares, then robust rounds; each change of the inlier set
  // re-trims the parameter set for redundancy. Unknown centroid sigmas adopt the robust scale.
  reprojection::RejectionSettings rejection;
  rejection.solve.loss = options.loss;
  rejection.solve.max_iterations = options.max_iterations;
  rejection.solve.num_threads = options.num_threads;
  rejection.loss_scale_sigma = options.loss_scale_sigma;
  rejection.outlier_threshold_sigma = options.outlier_threshold_sigma;
  rejection.min_outlier_residual_px = options.min_outlier_residual_px;
  rejection.max_rounds = options.max_rejection_rounds;
  rejection.adopt_scale_as_sigma = !sigmas_given;
  rejection.min_used = 2;
  const reprojection::RejectionOutcome rejected =
      rp.RejectOutliers(rejection, [&](ReprojectionProblem& p) {
        fixed.clear();
        p.Camera(0).SetParamSet(
            TrimForRedundancy(summary.requested, p.NumUsed(), options.min_redundancy, &fixed));
      });
  summary.initial_cost = rejected.initial_cost;
  summary.iterations += rejected.iterations;
  summary.solves += rejected.solves;
  summary.rejection_rounds = rejected.rounds;
  if (!held_back.empty()) {
    // The held-back stars against the rule, with the model and the robust scale of the rounds
    // (their sigmas were rescaled with the others when the scale was adopted).
    for (int i : held_back) rp.At(i).eligible = true;
    const std::vector<double> normalized = rp.NormalizedResiduals();
    const double scale = rp.RobustScale(normalized);
    for (int i : held_back) {
      const double residual_px = normalized[i] * rp.At(i).sigma_px;
      rp.At(i).used = !reprojection::IsOutlier(normalized[i], residual_px, scale, rejection);
    }
  }
  if (rp.NumUsed() < 2) {
    summary.message = "outlier rejection left fewer than 2 stars";
    return result;
  }

  // Final plain least-squares solve over the inliers, with the covariance; a rank-deficient
  // covariance fixes the weakest parameter and solves again.
  fixed.clear();
  IntrinsicsParamSet final_set =
      TrimForRedundancy(summary.requested, rp.NumUsed(), options.min_redundancy, &fixed);
  const int n_used = rp.NumUsed();
  reprojection::SolveSettings plain = rejection.solve;
  plain.loss = RobustLoss::kTrivial;
  reprojection::SolveOutcome outcome;
  reprojection::CovarianceOutcome covariance;
  for (;;) {
    rp.Camera(0).SetParamSet(final_set);
    outcome = rp.Solve(plain);
    summary.iterations += outcome.iterations;
    ++summary.solves;
    if (!options.compute_covariance || !outcome.usable) break;
    std::vector<std::pair<BlockRef, BlockRef>> pairs = {
        {BlockRef::Rotation(0), BlockRef::Rotation(0)}};
    if (rp.Camera(0).NumFree() > 0) {
      pairs.push_back({BlockRef::Rotation(0), BlockRef::Camera(0)});
      pairs.push_back({BlockRef::Camera(0), BlockRef::Camera(0)});
    }
    covariance = rp.Covariance(pairs, options.num_threads);
    if (covariance.ok) break;
    const std::string name = DropWeakest(&final_set);
    if (name.empty()) break;
    fixed.push_back({name, "covariance rank-deficient with it free (degenerate parameter)"});
  }
  const std::vector<double> normalized = rp.NormalizedResiduals();
  const double scale = rp.RobustScale(normalized);
  const IntrinsicsParamSet& solved_set = rp.Camera(0).param_set();
  summary.termination = outcome.termination;
  summary.final_cost = outcome.final_cost;
  summary.success = outcome.usable;
  if (!outcome.usable) summary.message = "the final Ceres solve failed: " + outcome.termination;
  summary.solved = solved_set;
  summary.fixed = fixed;
  summary.principal_point_prior = rp.HasPrior(0);
  summary.principal_point_prior_sigma_px = rp.HasPrior(0) ? prior_sigma_px : 0;
  summary.n_used = n_used;
  summary.n_outliers = n - n_used;
  summary.dof = 2 * n_used + (rp.HasPrior(0) ? 2 : 0) - NumParameters(solved_set);
  const double chi2 = 2.0 * outcome.final_cost;
  summary.unit_weight_sigma = summary.dof > 0 ? std::sqrt(chi2 / summary.dof) : std::nan("");

  // Refined model.
  result.cam_from_enu = rp.Rotation(0);
  result.intrinsics = rp.Camera(0).Current();

  // Residuals and outliers.
  double sum_sq = 0, max_px = 0;
  result.residuals.resize(n);
  for (int i = 0; i < n; ++i) {
    auto& residual = result.residuals[i];
    residual.star_index = i;
    residual.predicted_uv_px = rp.Predict(i);
    residual.residual_px = stars[i].uv_px - residual.predicted_uv_px;
    residual.normalized = normalized[i] / scale;
    residual.used = rp.At(i).used;
    const double residual_px = residual.residual_px.norm();
    if (residual.used) {
      sum_sq += residual.residual_px.squaredNorm();
      max_px = std::max(max_px, residual_px);
      continue;
    }
    std::ostringstream why;
    if (!rp.At(i).eligible) {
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

  // Covariance and the reported uncertainties: (rot_x, rot_y, rot_z, free slots), with the
  // single focal slot |fx| turned into the signed fx the names promise.
  summary.covariance_ok = outcome.usable && covariance.ok;
  summary.covariance_message = covariance.message;
  summary.covariance_scaled =
      options.covariance_scaling == CovarianceScaling::kAlways ||
      (options.covariance_scaling == CovarianceScaling::kAuto && !sigmas_given);
  if (summary.covariance_ok) {
    const int nb = rp.Camera(0).NumFree();
    Eigen::MatrixXd full(3 + nb, 3 + nb);
    full.topLeftCorner(3, 3) = covariance.blocks[0];
    if (nb > 0) {
      full.topRightCorner(3, nb) = covariance.blocks[1];
      full.bottomLeftCorner(nb, 3) = covariance.blocks[1].transpose();
      full.bottomRightCorner(nb, nb) = covariance.blocks[2];
    }
    if (solved_set.focal == IntrinsicsParamSet::Focal::kSingle && problem.intrinsics.fx < 0) {
      full.row(3) *= -1.0;
      full.col(3) *= -1.0;
    }
    result.covariance = full;
    if (summary.covariance_scaled && summary.dof > 0) {
      result.covariance *= chi2 / summary.dof;
    }
    result.covariance_names = {"rot_x_rad", "rot_y_rad", "rot_z_rad"};
    for (int index : solved_set.FullIndices()) result.covariance_names.push_back(L::kNames[index]);
  } else if (options.compute_covariance && summary.covariance_message.empty()) {
    summary.covariance_message = "no covariance: the solve failed";
  }
  calibrate_internal::FillCamFromIcrs(problem, &result);
  calibrate_internal::FillUncertainty(problem, solved_set, &result);
  return result;
}

namespace {

// ImplausibleDistortion for a fisheye: over the usable frame (the image circle's disc within
// the image, when there is one) every grid pixel must have a ray inside the valid region
// (camera/intrinsics.h IsFisheyeThetaValid: r(theta) increasing from the axis out to it), and
// the theta polynomial must move no pixel by more than kMaxFisheyeTermShiftFraction of the half
// diagonal (f |g(theta_d) - g(theta)|, the projection without its terms as the reference).
// The widest half field of a fisheye lens: 190 deg circular fisheyes see 95 deg off the axis.
constexpr double kMaxFisheyeHalfFieldRad = 100.0 * kDegToRad;

template <typename Describe>
std::string ImplausibleFisheyeTerms(const Intrinsics& intrinsics, double within_radius_px, const Describe& describe) {
  const double half_diagonal_px = 0.5 * std::hypot(intrinsics.width, intrinsics.height);
  Intrinsics bare = intrinsics;
  bare.k1 = bare.k2 = bare.k3 = 0;
  constexpr int kGrid = 17;
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const double u = -0.5 + intrinsics.width * i / (kGrid - 1.0);
      const double v = -0.5 + intrinsics.height * j / (kGrid - 1.0);
      if (!intrinsics.IsInImage(Eigen::Vector2d(u, v))) continue;  // outside the circle
      if (std::hypot(u - intrinsics.cx, v - intrinsics.cy) > within_radius_px) continue;
      // Without an image circle, the pixels the bare projection puts beyond kMaxFisheyeHalfFieldRad
      // off the axis (a circular fisheye's black corners) see nothing any lens sees.
      const Eigen::Vector3d bare_ray = bare.CamFromImg(Eigen::Vector2d(u, v));
      if (!bare_ray.allFinite() || std::atan2(bare_ray.head<2>().norm(), bare_ray.z()) > kMaxFisheyeHalfFieldRad) continue;
      const Eigen::Vector3d ray = intrinsics.CamFromImg(Eigen::Vector2d(u, v));
      if (!ray.allFinite()) return describe("is not monotonic or cannot be inverted", u, v);
      const Eigen::Vector2d bare_uv = bare.ImgFromCam(ray);
      if (!bare_uv.allFinite()) {  // beyond the bare projection's own range (orthographic)
        return describe("reaches beyond the projection's range", u, v);
      }
      const double shift_px = (bare_uv - Eigen::Vector2d(u, v)).norm();
      if (!(shift_px <= kMaxFisheyeTermShiftFraction * half_diagonal_px)) {
        std::ostringstream what;
        what << "moves a pixel by " << std::lround(shift_px) << " px (more than "
             << kMaxFisheyeTermShiftFraction * 100 << " % of the half diagonal)";
        return describe(what.str().c_str(), u, v);
      }
    }
  }
  return {};
}

}  // namespace

std::string ImplausibleDistortion(const Intrinsics& intrinsics, double within_radius_px) {
  if (!intrinsics.HasDistortion()) return {};
  const std::array<double, IntrinsicsLayout::kNumParams> params = intrinsics.Params();
  const double fx = std::abs(intrinsics.fx), fy = std::abs(intrinsics.fy);
  const double half_diagonal_px = 0.5 * std::hypot(intrinsics.width, intrinsics.height);
  auto describe = [&](const char* what, double u, double v) {
    std::ostringstream os;
    os << "the fitted distortion (k1 " << intrinsics.k1 << ", k2 " << intrinsics.k2 << ", k3 "
       << intrinsics.k3 << ", p1 " << intrinsics.p1 << ", p2 " << intrinsics.p2 << ") " << what
       << " at pixel (" << std::lround(u) << ", " << std::lround(v)
       << "): implausible for a lens (too few or badly placed stars)";
    return os.str();
  };
  if (IsFisheye(intrinsics.projection)) return ImplausibleFisheyeTerms(intrinsics, within_radius_px, describe);
  // Radial profile from the centre to beyond the farthest corner (normalised radius).
  double r_max = 0;
  for (double u : {-0.5, intrinsics.width - 0.5}) {
    for (double v : {-0.5, intrinsics.height - 0.5}) {
      r_max = std::max(r_max, std::hypot((u - intrinsics.cx) / fx, (v - intrinsics.cy) / fy));
    }
  }
  r_max = std::min(r_max, within_radius_px / std::max(fx, fy));
  for (int k = 1; k <= 64; ++k) {
    const double r = 1.05 * r_max * k / 64, r2 = r * r;
    const double slope = 1 + r2 * (3 * intrinsics.k1 + r2 * (5 * intrinsics.k2 + r2 * 7 * intrinsics.k3));
    if (!(slope > 0)) {
      return describe("folds back (radial profile not increasing)", intrinsics.cx + r * fx,
                      intrinsics.cy);
    }
  }
  constexpr int kGrid = 17;
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const double u = -0.5 + intrinsics.width * i / (kGrid - 1.0);
      const double v = -0.5 + intrinsics.height * j / (kGrid - 1.0);
      if (std::hypot(u - intrinsics.cx, v - intrinsics.cy) > within_radius_px) continue;
      const Eigen::Vector3d ray = intrinsics.CamFromImg(Eigen::Vector2d(u, v));
      if (!ray.allFinite() || !(ray.z() > 0)) return describe("cannot be inverted", u, v);
      const double xn = ray.x() / ray.z(), yn = ray.y() / ray.z();
      if (!IsDistortionValid(params.data(), xn, yn)) return describe("is not monotonic", u, v);
      // The shift: where the pixel would be without distortion.
      const double shift_px = std::hypot(intrinsics.fx * xn + intrinsics.cx - u,
                                         intrinsics.fy * yn + intrinsics.cy - v);
      if (shift_px > kMaxDistortionShiftFraction * half_diagonal_px) {
        std::ostringstream what;
        what << "moves a pixel by " << std::lround(shift_px) << " px (more than "
             << kMaxDistortionShiftFraction * 100 << " % of the half diagonal)";
        return describe(what.str().c_str(), u, v);
      }
    }
  }
  return {};
}

}  // namespace skyreg
