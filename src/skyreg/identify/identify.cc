#include "skyreg/identify/identify.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "skyreg/identify/hypothesis.h"
#include "skyreg/identify/quad_source.h"
#include "skyreg/identify/verify.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"

namespace skyreg {

void IdentifyOptions::Check() const {
  SKYREG_REQUIRE(pointing_tolerance_rad >= 0 && pointing_tolerance_rad < kPi / 2,
                 "IdentifyOptions.pointing_tolerance_rad must be in [0, pi/2), got "
                     << pointing_tolerance_rad);
  SKYREG_REQUIRE(pointing_slack_rad >= 0, "IdentifyOptions.pointing_slack_rad must be >= 0");
  SKYREG_REQUIRE(focal_tolerance >= 0 && focal_tolerance < 0.5,
                 "IdentifyOptions.focal_tolerance must be in [0, 0.5), got " << focal_tolerance);
  SKYREG_REQUIRE(parity == 0 || parity == 1 || parity == -1,
                 "IdentifyOptions.parity must be 0, +1 or -1, got " << parity);
  SKYREG_REQUIRE(ratio_tolerance > 0 && ratio_tolerance < 0.25,
                 "IdentifyOptions.ratio_tolerance must be in (0, 0.25), got " << ratio_tolerance);
  SKYREG_REQUIRE(lambda1 >= 0, "IdentifyOptions.lambda1 must be >= 0");
  SKYREG_REQUIRE(
      initial_quad_stars >= 4 && quad_stars_step >= 1 && max_quad_stars >= initial_quad_stars,
      "IdentifyOptions: need initial_quad_stars >= 4, quad_stars_step >= 1, "
      "max_quad_stars >= initial_quad_stars");
  SKYREG_REQUIRE(reference_star_margin >= 1 && max_reference_quad_stars >= 4,
                 "IdentifyOptions: need reference_star_margin >= 1, max_reference_quad_stars >= 4");
  SKYREG_REQUIRE(min_quad_diagonal_fraction >= 0 && min_quad_diagonal_fraction < 1,
                 "IdentifyOptions.min_quad_diagonal_fraction must be in [0, 1)");
  SKYREG_REQUIRE(max_crossing_radius_fraction > 0,
                 "IdentifyOptions.max_crossing_radius_fraction must be > 0");
  SKYREG_REQUIRE(max_candidates_per_quad >= 1 && max_hypotheses >= 1,
                 "IdentifyOptions: max_candidates_per_quad and max_hypotheses must be >= 1");
  SKYREG_REQUIRE(match_gate_px > 0 && min_refined_gate_px > 0 && refined_gate_sigmas > 0,
                 "IdentifyOptions: match gates must be positive");
  SKYREG_REQUIRE(log_odds_threshold > 0, "IdentifyOptions.log_odds_threshold must be > 0");
  SKYREG_REQUIRE(min_matches >= 4, "IdentifyOptions.min_matches must be >= 4");
}

Eigen::Vector3d ObservedDirInObsCam(const Eigen::Vector2d& uv_px,
                                    const NominalCamera& camera,
                                    int parity,
                                    double scale) {
  return Eigen::Vector3d(parity * (uv_px.x() - camera.cx_px) / (scale * camera.fx_px),
                         (uv_px.y() - camera.cy_px) / (scale * camera.fy_px),
                         1.0)
      .normalized();
}

std::string IdentifySummary::BriefReport() const {
  char buf[256];
  std::snprintf(buf,
                sizeof(buf),
                "%s (%d tiers, %d observed quads, %d reference quads, %d candidates, %d "
                "hypotheses, %d verified)",
                reason.c_str(),
                tiers,
                observed_quads,
                reference_quads,
                candidates,
                hypotheses,
                full_verifications);
  return buf;
}

namespace {

using identify_internal::Alignment;
using identify_internal::Hypothesis;
using identify_internal::HypothesisSource;
using identify_internal::kQuickTestMinMatches;
using identify_internal::kQuickTestStars;
using identify_internal::QuadHypothesisSource;
using identify_internal::StarField;
using identify_internal::StarPair;
using identify_internal::VerifyHypothesis;
using identify_internal::VerifyOutcome;
using identify_internal::VerifyStage;

// The accepted hypothesis as the caller's result (ranks back to the caller's indices).
void FillResult(const StarField& field,
                const Hypothesis& hypothesis,
                const VerifyOutcome& outcome,
                IdentifyResult* result) {
  const Alignment& m = outcome.alignment;
  result->identified = true;
  result->ref_cam_from_obs_cam = m.ref_cam_from_obs_cam;
  result->parity = m.parity();
  result->scale = field.Scale(m);
  result->rms_residual_px = identify_internal::RmsResidualPx(field, outcome.matches, m);
  result->first_pass = outcome.first_pass;
  result->final_pass = outcome.final_pass;
  for (const StarPair& p : outcome.matches) {
    IdentifyMatch match;
    match.observed_index = field.observed_index(p.observed);
    match.reference_index = field.reference_index(p.reference);
    field.PredictInImage(p.reference, m, &match.predicted_uv_px);
    match.residual_px = (match.predicted_uv_px - field.observed_uv_px()[p.observed]).norm();
    result->matches.push_back(match);
  }
  std::sort(result->matches.begin(),
            result->matches.end(),
            [](const IdentifyMatch& x, const IdentifyMatch& y) {
              return x.observed_index < y.observed_index;
            });
  const identify_internal::QuadFeature& oq = hypothesis.observed_quad;
  const identify_internal::QuadFeature& rq = hypothesis.reference_quad;
  IdentifyQuad& q = result->quad;
  for (int i = 0; i < 4; ++i) {
    q.observed[i] = field.observed_index(oq.vertex[i]);
    q.reference[i] = field.reference_index(rq.vertex[i]);
  }
  q.observed_ratio_main = oq.ratio_main;
  q.observed_ratio_other = oq.ratio_other;
  q.reference_ratio_main = rq.ratio_main;
  q.reference_ratio_other = rq.ratio_other;
  q.observed_main_px = oq.main_px;
  q.reference_main_px = rq.main_px;
  q.score = hypothesis.score;
}

void RequireFinite(const Eigen::Vector2d& v, const char* what, int i) {
  SKYREG_REQUIRE(v.allFinite(), "IdentifyStars: " << what << "[" << i << "].uv_px is not finite");
}

}  // namespace

namespace identify_internal {

IdentifyResult IdentifyFromSource(const StarField& field,
                                  HypothesisSource& source,
                                  const IdentifyOptions& options) {
  IdentifyResult result;
  IdentifySummary& summary = result.summary;
  IdentifyTimings& timings = result.timings;
  Stopwatch total;
  double best_rejected_log_odds = -1;
  double verify_ms = 0, refine_ms = 0;
  // The counters and timings so far (the verification's, then the source's).
  auto report = [&]() {
    timings.verify_ms = verify_ms;
    timings.refine_ms = refine_ms;
    source.Report(&summary, &timings);
  };
  auto finish = [&](std::string reason) {
    report();
    summary.reason = std::move(reason);
    timings.total_ms = total.ElapsedMs();
    return result;
  };
  if (field.num_observed() < 4) return finish("fewer than 4 observed stars");
  if (field.num_reference() < 4) return finish("fewer than 4 reference stars");

  const identify_internal::VerifyPlan plan = identify_internal::HintedPlan(options);
  Hypothesis hypothesis;
  while (source.Next(&hypothesis)) {
    Stopwatch watch;
    const VerifyOutcome outcome = VerifyHypothesis(field, hypothesis, plan);
    verify_ms += watch.ElapsedMs() - outcome.refine_ms;
    refine_ms += outcome.refine_ms;
    if (outcome.stage == VerifyStage::kQuickTest) continue;
    ++summary.full_verifications;
    if (outcome.accepted()) {
      FillResult(field, hypothesis, outcome, &result);
      return finish("identified");
    }
    const IdentifyVerification& v = outcome.rejection();
    if (v.log_odds > best_rejected_log_odds) {
      best_rejected_log_odds = v.log_odds;
      summary.best_rejected_matched = v.n_matched;
      summary.best_rejected_expected = v.n_expected_by_chance;
      summary.best_rejected_log_odds = v.log_odds;
    }
  }
  report();
  char buf[200];
  if (summary.full_verifications > 0) {
    std::snprintf(buf,
                  sizeof(buf),
                  "no quad hypothesis verified: best had %d matches, %.1f expected by chance",
                  summary.best_rejected_matched,
                  summary.best_rejected_expected);
  } else if (summary.hypotheses > 0) {
    std::snprintf(buf,
                  sizeof(buf),
                  "no quad hypothesis verified: %d candidates fitted no rotation within the "
                  "tolerances or matched fewer than %d of the brightest %d other stars",
                  summary.hypotheses,
                  kQuickTestMinMatches,
                  kQuickTestStars);
  } else {
    std::snprintf(buf,
                  sizeof(buf),
                  "no reference quad resembles any of %d observed quads",
                  summary.observed_quads);
  }
  return finish(buf);
}

}  // namespace identify_internal

IdentifyResult IdentifyStars(const std::vector<ObservedStar>& observed,
                             const std::vector<ReferenceStar>& reference,
                             const NominalCamera& camera,
                             const IdentifyOptions& options) {
  options.Check();
  SKYREG_REQUIRE(std::isfinite(camera.fx_px) && std::isfinite(camera.fy_px) && camera.fx_px > 0 &&
                     camera.fy_px > 0,
                 "IdentifyStars: NominalCamera fx_px, fy_px must be positive, got "
                     << camera.fx_px << ", " << camera.fy_px);
  SKYREG_REQUIRE(std::isfinite(camera.cx_px) && std::isfinite(camera.cy_px),
                 "IdentifyStars: NominalCamera principal point is not finite");
  SKYREG_REQUIRE(camera.width_px > 0 && camera.height_px > 0,
                 "IdentifyStars: NominalCamera width_px, height_px must be positive, got "
                     << camera.width_px << " x " << camera.height_px);
  for (size_t i = 0; i < observed.size(); ++i) {
    RequireFinite(observed[i].uv_px, "observed", static_cast<int>(i));
    SKYREG_REQUIRE(std::isfinite(observed[i].flux),
                   "IdentifyStars: observed[" << i << "].flux is not finite");
  }
  for (size_t i = 0; i < reference.size(); ++i) {
    RequireFinite(reference[i].uv_px, "reference", static_cast<int>(i));
    const Eigen::Vector3d& d = reference[i].dir_in_cam;
    SKYREG_REQUIRE(d.allFinite() && d.norm() > 0 && d.z() > 0,
                   "IdentifyStars: reference[" << i
                                               << "].dir_in_cam must be a finite direction "
                                                  "in front of the camera (z > 0)");
    SKYREG_REQUIRE(std::isfinite(reference[i].mag),
                   "IdentifyStars: reference[" << i << "].mag is not finite");
  }
  const StarField field(observed, reference, camera);
  QuadHypothesisSource source(field, options);
  return IdentifyFromSource(field, source, options);
}

}  // namespace skyreg
