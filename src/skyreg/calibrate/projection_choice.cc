#include "skyreg/calibrate/projection_choice.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "skyreg/util/error.h"
#include "skyreg/util/threads.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

std::vector<Projection> AutomaticCandidates(const CalibrationProblem& problem,
                                            const ProjectionChoiceOptions& options) {
  std::vector<Projection> candidates;
  double widest_rad = 0;
  for (const CalibrationStar& star : problem.stars) {
    const Eigen::Vector3d d = problem.cam_from_enu * star.dir_in_enu;
    widest_rad = std::max(widest_rad, std::atan2(d.head<2>().norm(), d.z()));
  }
  if (widest_rad <= options.max_perspective_deg * kDegToRad) {
    candidates.push_back(Projection::kPerspective);
  }
  for (Projection p : {Projection::kEquidistant, Projection::kEquisolid,
                       Projection::kStereographic, Projection::kOrthographic}) {
    candidates.push_back(p);
  }
  return candidates;
}

}  // namespace

void ProjectionChoiceOptions::Check() const {
  fit.calibration.Check();
  SKYREG_REQUIRE(std::isfinite(max_perspective_deg) && max_perspective_deg > 0 &&
                     max_perspective_deg < 90,
                 "projection choice: max_perspective_deg must be in (0, 90), got "
                     << max_perspective_deg);
  SKYREG_REQUIRE(std::isfinite(screen_variance_ratio) && screen_variance_ratio >= 10,
                 "projection choice: screen_variance_ratio must be >= 10, got " << screen_variance_ratio);
}

ProjectionChoice FitCameraChoosingProjection(const CalibrationProblem& problem,
                                             const PlaneCorrection& start,
                                             const ProjectionChoiceOptions& options) {
  options.Check();
  ProjectionChoice out;
  const std::vector<Projection> projections =
      options.candidates.empty() ? AutomaticCandidates(problem, options) : options.candidates;
  // The candidates' fits are independent: up to options.fit.threads at once, each fit itself
  // on one thread then (the same computation either way).
  const int n_candidates = static_cast<int>(projections.size());
  std::vector<CalibrationProblem> problems(projections.size(), problem);
  for (int i = 0; i < n_candidates; ++i) {
    Intrinsics& k = problems[i].intrinsics;
    if (projections[i] != k.projection) k.k1 = k.k2 = k.k3 = 0;  // the terms mean other things
    k.projection = projections[i];
    if (IsFisheye(projections[i])) k.p1 = k.p2 = 0;
  }
  // The screen: one plain fit of each (CONTRACT); its per-axis variance, infinite when it failed.
  std::vector<double> screen(projections.size(), std::numeric_limits<double>::infinity());
  CalibrateOptions plain = options.fit.calibration;
  plain.max_rejection_rounds = 0;
  plain.compute_covariance = false;
  // Taken last first, as the fits below: the orthographic candidate's plain fit of an all-sky
  // lens runs to the iteration limit (200 iterations where the others take 10-11: 58 of the
  // screen's 88 ms on the all-sky frame), and started last it ended the screen alone.
  ParallelForEach(n_candidates, options.fit.threads, [&](int taken) {
    const int i = n_candidates - 1 - taken;
    CalibrationProblem p = problems[i];
    if (p.directions_in_icrs) {
      std::vector<Eigen::Vector3d> raw;
      for (const CalibrationStar& star : problem.stars) raw.push_back(star.dir_in_enu);
      ApplyPlaneCorrection(start, p.cam_from_enu, raw, &p);
    }
    const CalibrationResult r = Calibrate(p, plain);
    if (!r.summary.success || r.summary.dof <= 0) return;
    double rss = 0;
    for (const CalibrationStarResidual& s : r.residuals) {
      if (s.used) rss += s.residual_px.squaredNorm();
    }
    screen[i] = rss / r.summary.dof;
  });
  const double best_screen = *std::min_element(screen.begin(), screen.end());
  std::vector<char> screened_out(projections.size(), 0);
  for (int i = 0; i < n_candidates; ++i) {
    screened_out[i] = std::isfinite(screen[i]) && screen[i] > options.screen_variance_ratio * best_screen;
  }
  std::vector<CameraFit> fits(projections.size());
  CameraFitOptions fit_options = options.fit;
  if (ResolveThreads(options.fit.threads, n_candidates) > 1) fit_options.threads = 1;
  // Taken last first: the list ends with the projections furthest from a first guess
  // (orthographic; its fit of an all-sky lens takes longest), which then do not start last.
  ParallelForEach(n_candidates, options.fit.threads, [&](int taken) {
    const int i = n_candidates - 1 - taken;
    if (!screened_out[i]) fits[i] = FitCamera(problems[i], start, fit_options);
  });
  for (int i = 0; i < n_candidates; ++i) {
    const Projection projection = projections[i];
    ProjectionCandidate c;
    c.projection = projection;
    const CalibrationResult& r = fits[i].calibration;
    if (screened_out[i]) {
      std::ostringstream why;
      why.precision(3);
      why << "screened out: its plain fit's variance " << screen[i] / best_screen << " x the best's";
      c.message = why.str();
    } else if (!r.summary.success) {
      c.message = "fit failed: " + r.summary.message;
    } else if (const std::string why = ImplausibleDistortion(r.intrinsics); !why.empty()) {
      c.message = why;
    } else if (r.summary.dof <= 0) {
      c.message = "no degrees of freedom";
    } else {
      c.success = true;
      c.solved = r.summary.solved;
      double rss = 0;
      for (const CalibrationStarResidual& s : r.residuals) {
        if (s.used) rss += s.residual_px.squaredNorm();
      }
      c.unit_variance_px2 = rss / r.summary.dof;
    }
    out.candidates.push_back(c);
  }
  // The stars every successful candidate used: the criterion compares fits of the same data.
  std::vector<char> common(problem.stars.size(), 1);
  double variance = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < fits.size(); ++i) {
    if (!out.candidates[i].success) continue;
    variance = std::min(variance, out.candidates[i].unit_variance_px2);
    for (const CalibrationStarResidual& s : fits[i].calibration.residuals) {
      if (!s.used) common[s.star_index] = 0;
    }
  }
  int n_common = 0;
  for (char c : common) n_common += c;
  out.common_stars = n_common;
  std::ostringstream why;
  why.setf(std::ios::fixed);
  why.precision(1);
  why << "projection by BIC over " << n_common << " common stars:";
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < fits.size(); ++i) {
    ProjectionCandidate& c = out.candidates[i];
    why << (i == 0 ? " " : ", ") << ProjectionName(c.projection);
    if (!c.success || n_common < 10 || !(variance > 0)) {
      c.success = c.success && n_common >= 10 && variance > 0;
      why << " (" << (c.message.empty() ? "too few common stars" : c.message) << ")";
      continue;
    }
    double rss = 0;
    for (const CalibrationStarResidual& s : fits[i].calibration.residuals) {
      if (common[s.star_index]) rss += s.residual_px.squaredNorm();
    }
    c.rss_px2 = rss;
    c.bic = rss / variance + c.solved.NumFree() * std::log(2.0 * n_common);
    why << " " << c.solved.ToString() << " " << c.bic;
    if (c.bic < best) {
      best = c.bic;
      out.chosen_index = static_cast<int>(i);
    }
  }
  if (out.chosen_index < 0) {
    why << ": none succeeded";
    out.fit = fits.empty() ? CameraFit{} : std::move(fits[0]);
  } else {
    out.projection = out.candidates[out.chosen_index].projection;
    why << ": chose " << ProjectionName(out.projection);
    out.fit = std::move(fits[out.chosen_index]);
  }
  out.explanation = why.str();
  return out;
}

}  // namespace skyreg
