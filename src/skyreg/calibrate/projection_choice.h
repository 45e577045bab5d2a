// skyreg/calibrate/projection_choice.h: the camera's projection chosen by the data (issue 20
// section 1): perspective with Brown-Conrady, or one of the fisheye projections of
// camera/intrinsics.h (equidistant, equisolid, stereographic, orthographic) with the
// Kannala-Brandt terms in theta.
//
// CONTRACT
// What: FitCameraChoosingProjection runs FitCamera (camera_fit.h: calibration, the BIC choice
//   of the terms) once per candidate projection, each from the problem's initial intrinsics
//   with that projection and its terms zeroed (p1 = p2 = 0 for a fisheye), and chooses among
//   the successful, plausible fits (ImplausibleDistortion empty) by the Bayesian information
//   criterion on the stars every candidate used: BIC = RSS / s^2 + m ln(N), RSS the sum of
//   squared residuals of those stars, s^2 the smallest per-axis variance (chi^2 / dof) of the
//   candidates (the best model's noise), m the number of solved intrinsics and N = 2 x stars.
//   All four fisheye projections agree to first order near the axis (r = f theta) and their
//   theta polynomials can imitate each other, so the criterion prefers the projection that
//   needs the fewest terms: the lens's own. Candidates: `candidates` when given; else the four
//   fisheye projections, and perspective when every star lies within max_perspective_deg of
//   the axis at the initial attitude (beyond it a perspective model cannot hold the field).
// Screen: before the fits, one plain Calibrate of each candidate (no rejection rounds, no
//   covariance, no plane turns); a candidate whose plain fit's per-axis variance exceeds
//   screen_variance_ratio times the smallest is not fitted (its message says so): it cannot
//   win the criterion, its RSS being (ratio - 1) x dof variances above the best's against the
//   few ln(N) of a term (an orthographic model of the simulated all-sky lens: 40 px RMS against
//   0.01 px, and its robust rounds took most of the choice's time). The same stars for every
//   candidate, so outliers weigh on all alike.
// Threads: the candidates are fitted up to options.fit.threads at once (each the same
//   computation as alone, so the choice does not depend on it).
// Result: the chosen candidate's CameraFit, as FitCamera reports it (its covariance and sigmas
//   are that fit's, with FitCamera's widening for dropped terms; the projection is a discrete
//   choice whose uncertainty is not in the covariance: `explanation` lists every candidate's
//   BIC so a caller can see how clear the choice was).
// Failure: no candidate succeeded: chosen_index = -1, fit is the first candidate's (failed) fit.
#pragma once

#include <string>
#include <vector>

#include "skyreg/calibrate/camera_fit.h"
#include "skyreg/camera/intrinsics.h"

namespace skyreg {

struct ProjectionChoiceOptions {
  CameraFitOptions fit;                // each candidate's FitCamera options
  std::vector<Projection> candidates;  // empty: automatic (see CONTRACT)
  double max_perspective_deg = 80.0;   // automatic candidates: perspective only within this
  double screen_variance_ratio = 100;  // see CONTRACT "Screen" (>= 10)

  // Throws InputError naming the field when a value is out of range.
  void Check() const;
};

struct ProjectionCandidate {
  Projection projection = Projection::kPerspective;
  bool success = false;           // the fit succeeded and is a plausible lens
  std::string message;            // why not, when not
  IntrinsicsParamSet solved;      // the terms FitCamera kept
  double rss_px2 = 0;             // over the common stars
  double unit_variance_px2 = 0;   // chi^2 / dof of its own fit
  double bic = 0;
};

struct ProjectionChoice {
  int chosen_index = -1;  // into candidates; -1: none succeeded
  Projection projection = Projection::kPerspective;
  CameraFit fit;          // the chosen candidate's
  std::vector<ProjectionCandidate> candidates;
  int common_stars = 0;   // stars used by every successful candidate
  std::string explanation;  // "projection by BIC: equisolid f,pp,k1 812.3, ...: chose equisolid"
};

// See CONTRACT. `start` is FitCamera's plane correction start (identity in an ENU world).
ProjectionChoice FitCameraChoosingProjection(const CalibrationProblem& problem,
                                             const PlaneCorrection& start,
                                             const ProjectionChoiceOptions& options = {});

}  // namespace skyreg
