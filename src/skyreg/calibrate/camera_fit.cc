#include "skyreg/calibrate/camera_fit.h"

#include "skyreg/calibrate/calibrate_report.h"
#include "skyreg/util/error.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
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

bool UpdatePlaneCorrection(const CalibrationProblem& problem,
                           const CalibrationResult& c,
                           PlaneCorrection* correction,
                           double* change) {
  std::vector<int> stars;  // the used stars (a fisheye's beyond 90 deg too: plane_correction.h)
  std::vector<Eigen::Vector2d> model;  // their plane points under `c`
  for (const CalibrationStarResidual& r : c.residuals) {
    if (!r.used) continue;
    const Eigen::Vector3d q = c.cam_from_enu * problem.stars[r.star_index].dir_in_enu;
    if (!q.allFinite()) continue;
    stars.push_back(r.star_index);
    model.push_back(PlanePointOfRay(q));
  }
  const int n = static_cast<int>(stars.size());
  if (n < 10) return false;
  IntrinsicsParamSet free_set = c.summary.solved;
  free_set.principal_point = false;
  const bool second_order = n >= 60 && !free_set.tangential;
  const int own = second_order ? 6 : 2;
  const int unknowns = own + 3 + free_set.NumFree();
  // The displacement of a plane point under the correction's unknowns `e`.
  auto displacement = [&](const Eigen::Vector2d& p, const Eigen::VectorXd& e) {
    const double x = p.x(), y = p.y();
    Eigen::Vector2d d(e(0) * x + e(1) * y, e(1) * x - e(0) * y);
    if (second_order) {
      d.x() += e(2) * x * x + e(3) * x * y + e(4) * y * y;
      d.y() += -e(2) * x * y - e(3) * y * y + e(5) * x * x;
    }
    return d;
  };
  // Predicted pixels of the stars for a camera, a turn of its attitude and correction
  // unknowns `e` applied to the model's plane points (plane_correction.h).
  auto predict = [&](const Intrinsics& k, const Eigen::Quaterniond& turn, const Eigen::VectorXd& e) {
    Eigen::VectorXd uv(2 * n);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d q = turn * c.cam_from_enu * problem.stars[stars[i]].dir_in_enu;
      const Eigen::Vector2d t = PlanePointOfRay(q) + displacement(model[i], e);
      uv.segment<2>(2 * i) = k.ImgFromCam(RayOfPlanePoint(t));
    }
    return uv;
  };
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(own);
  const Eigen::Quaterniond none = Eigen::Quaterniond::Identity();
  const Eigen::VectorXd base = predict(c.intrinsics, none, zero);
  Eigen::VectorXd target(2 * n);
  for (int i = 0; i < n; ++i) target.segment<2>(2 * i) = problem.stars[stars[i]].uv_px - base.segment<2>(2 * i);
  Eigen::MatrixXd design(2 * n, unknowns);
  for (int j = 0; j < own; ++j) {
    constexpr double kStep = 1e-7;  // plane units (radians)
    Eigen::VectorXd e = zero;
    e(j) = kStep;
    design.col(j) = (predict(c.intrinsics, none, e) - base) / kStep;
  }
  for (int axis = 0; axis < 3; ++axis) {
    constexpr double kAngleStep = 1e-7;  // rad
    const Eigen::Quaterniond turn(Eigen::AngleAxisd(kAngleStep, Eigen::Vector3d::Unit(axis)));
    design.col(own + axis) = (predict(c.intrinsics, turn, zero) - base) / kAngleStep;
  }
  std::vector<double> reduced(free_set.NumFree());
  free_set.Reduce(c.intrinsics, reduced.data());
  for (int p = 0; p < free_set.NumFree(); ++p) {
    std::vector<double> moved = reduced;
    const double h = 1e-6 * std::max(1.0, std::abs(reduced[p]));
    moved[p] += h;
    design.col(own + 3 + p) = (predict(free_set.Apply(moved.data(), c.intrinsics), none, zero) - base) / h;
  }
  if (!design.allFinite() || !target.allFinite()) return false;
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(design);
  if (qr.rank() < unknowns) return false;
  const Eigen::VectorXd e = qr.solve(target);
  PlaneCorrection step;
  step.linear << 1 + e(0), e(1), e(1), 1 - e(0);
  if (second_order) {
    // Rows: the x and y displacements; columns: x^2, x y, y^2.
    step.quadratic << e(2), e(3), e(4), e(5), -e(2), -e(3);
  }
  // Compose: new(p) = step(old(p)); to first order in the small terms the quadratic parts add.
  PlaneCorrection composed;
  composed.linear = step.linear * correction->linear;
  composed.quadratic = correction->quadratic + step.quadratic;
  *correction = composed;
  double worst = 0;
  for (const Eigen::Vector2d& p : model) worst = std::max(worst, (step.Apply(p) - p).norm());
  *change = worst;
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
    const int turns = sky_frame ? options.max_plane_turns : 0;
    for (int turn = 0; turn < turns; ++turn) {
      double change = 0;
      if (!UpdatePlaneCorrection(*fitted_problem, *last, &out.plane_correction, &change)) break;
      if (change * std::abs(last->intrinsics.fx) < options.plane_change_px) break;
      WarmStart(*last, &held);
      const IntrinsicsParamSet solved = last->summary.solved;
      ApplyPlaneCorrection(out.plane_correction, held.cam_from_enu, held_raw, &held);
      fit = Calibrate(held, HeldFitOptions(calibrate_options, solved));
      refit = true;
      if (!fit.summary.success) break;
      fitted_problem = &held;
      last = &fit;
    }
    if (refit) {
      WarmStart(*last, &problem);
      if (sky_frame) ApplyPlaneCorrection(out.plane_correction, problem.cam_from_enu, raw_dirs, &problem);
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
