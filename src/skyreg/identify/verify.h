// skyreg/identify/verify.h: verification and refinement of one hypothesis (internal header of
// identify; namespace skyreg::identify_internal). PAPER.md steps 5-6 and "No verification".
//
// VerifyHypothesis is the whole stage, for every candidate source (the hinted quad sources and
// blind's pattern index): the steps are one, a VerifyPlan holds the numbers in which the
// sources differ (gates, refinement passes, the match order, thresholds). The pieces are
// separate so that they can be tested on their own:
//   PassesQuickTest      3 of the 16 brightest non-quad stars within the gate (cheap reject);
//   MatchGated           one-to-one gated nearest-neighbour matching (eq. 23 with unit vectors);
//   ChanceTest           the match count against random positions (chance.h: the one
//                        false-positive argument, shared with blind identification);
//   RefitAlignment       rotation + focal scale least squares over matched pairs (refit.h);
//   RobustRmsResidualPx  the rms residual from the median (sets the second gate).
// All work on ranks of a StarField (hypothesis.h) and on observed-image pixels, through the
// alignment's full camera (camera/intrinsics.h: a hypothesis may carry distortion).
#pragma once

#include <vector>

#include <Eigen/Core>
#include <span>

#include "skyreg/camera/intrinsics.h"
#include "skyreg/identify/chance.h"
#include "skyreg/identify/hypothesis.h"
#include "skyreg/identify/identify.h"
#include "skyreg/identify/refit.h"

namespace skyreg::identify_internal {

// The quick test: the brightest non-quad observed stars tried first, and the matches needed
// among them. A random alignment matches one of them with probability ~ n p ~ 0.1.
inline constexpr int kQuickTestStars = 16;
inline constexpr int kQuickTestMinMatches = 3;

// A matched pair of ranks.
struct StarPair {
  int observed = -1;   // observed rank
  int reference = -1;  // reference rank
  double distance_px = 0;
};

// False when, of the brightest kQuickTestStars observed stars not in `skip_observed`, fewer
// than kQuickTestMinMatches have a reference star within gate_px under `alignment`. True when
// fewer than kQuickTestStars stars could be tested (too few to judge; the chance test decides).
bool PassesQuickTest(const StarField& field,
                     const Alignment& alignment,
                     const std::vector<int>& skip_observed,
                     double gate_px);

// Which pairs a gated matching keeps where stars compete.
enum class MatchOrder {
  // Each observed star pairs with its nearest reference star; where two claim one, the closer
  // keeps it (MatchGated). For a reference set of about the observed stars' depth.
  kByDistance,
  // The reference stars in magnitude order, each taking the nearest observed star not yet
  // taken within its gate (of equal distances the later rank). For a reference set deeper
  // than the detections (the blind plan's twice the observed stars): of two catalogue stars
  // near one detection the brighter is the likelier to be the detected one.
  kByReferenceMagnitude,
};

// Every observed rank except `skip_observed` paired with its nearest reference star under
// `alignment` when that is within gate_px and not in `reserved_reference`; one-to-one: where
// two observed stars claim one reference star the closer keeps it. Sorted by distance.
// With MatchOrder::kByReferenceMagnitude, the reference stars not in `reserved_reference` in
// magnitude order instead, each taking its nearest observed star within gate_px of its
// prediction that is not taken or skipped (in the order found).
std::vector<StarPair> MatchGated(const StarField& field,
                                 const Alignment& alignment,
                                 double gate_px,
                                 const std::vector<int>& skip_observed,
                                 const std::vector<int>& reserved_reference,
                                 MatchOrder order = MatchOrder::kByDistance);

// Reference stars whose prediction under `alignment` falls inside the image
// ([-0.5, width - 0.5] x [-0.5, height - 0.5]).
int CountReferenceInImage(const StarField& field, const Alignment& alignment);

// The chance-alignment test of one matching pass: n_matched of n_tested observed stars within
// gate_px of a star of a field of density_per_px2 (stars per observed pixel^2 that a tested
// star could match by chance); log_odds = -ln P(>= n_matched | Binomial(n_tested, p)),
// p = ChanceMatchProbability(density_per_px2, gate_px) (chance.h). n_reference_in_image is
// left 0 for the caller. Shared with any identifier that verifies a matching pass this way.
IdentifyVerification ChanceTest(int n_tested, int n_matched, double gate_px, double density_per_px2);

// Rotation + focal scale least squares over `pairs` in observed pixels: identification's one
// refit (refit.h, Ceres LM; by default no robust loss, k1 held); parity, principal point and
// the other distortion terms of a->camera held. Needs >= 2 pairs in front of the camera (else a is unchanged).
// With `refit`, the refit of those options (a Cauchy loss, k1 freed).
void RefitAlignment(const StarField& field,
                    const std::vector<StarPair>& pairs,
                    Alignment* a,
                    const RefitOptions& refit = {});

// RMS of |predicted - observed| over the pairs, pixels (0 when none is in front).
double RmsResidualPx(const StarField& field, const std::vector<StarPair>& pairs, const Alignment& a);
// The same from the median, so that a few chance matches do not widen the second gate:
// for Gaussian errors the residual norm is Rayleigh, rms / median = 1 / sqrt(ln 2).
double RobustRmsResidualPx(const StarField& field,
                           const std::vector<StarPair>& pairs,
                           const Alignment& a);
// That rule on residual norms (pixels): the upper median / sqrt(ln 2); 0 when empty. The one
// robust rms of identification (hinted and blind).
double RobustRmsFromNormsPx(std::vector<double> norms_px);

// chance.h item 4 on matched pairs: `reference_dir` (in the frame `cam_from_ref` turns into the
// camera's) and `observed_uv_px`, of which those indexed by `tested` are counted (the others,
// a pattern's, are always fitted and never counted), with n_tested stars tested at density
// `density` per px^2, over the gates from wide_gate_px down to min_gate_px, the refit of
// RefitCamera(`refit`). The leave-one-out residuals cost one refit per tested pair, so first
// the refit on every pair: its residuals are no larger than the leave-one-out ones (for least
// squares, r_loo = r / (1 - h) with leverage h in [0, 1)), so when their test cannot reach
// `needed_log_odds` neither can the leave-one-out one, and that is returned (log_odds below
// the need, leave_one_out false) without the refits. The one tight-gate test of both
// verifications.
TightGateEvidence TightGateTest(std::span<const Eigen::Vector3d> reference_dir,
                                std::span<const Eigen::Vector2d> observed_uv_px,
                                const Eigen::Matrix3d& cam_from_ref,
                                const Intrinsics& camera,
                                std::span<const int> tested,
                                const RefitOptions& refit,
                                int n_tested,
                                double wide_gate_px,
                                double min_gate_px,
                                double density,
                                double needed_log_odds);

// How far a hypothesis got.
enum class VerifyStage {
  kQuickTest,  // failed the quick test
  kFirstPass,  // reached the first chance test and failed it
  kFinalPass,  // passed the first, failed the final chance test (or a refinement pass)
  kAccepted,
};

struct VerifyOutcome {
  VerifyStage stage = VerifyStage::kQuickTest;
  bool accepted() const { return stage == VerifyStage::kAccepted; }
  // The chance test that rejected it (kFirstPass: first_pass, kFinalPass: final_pass).
  const IdentifyVerification& rejection() const {
    return stage == VerifyStage::kFinalPass ? final_pass : first_pass;
  }
  IdentifyVerification first_pass;  // quad's stars excluded and reserved, the first gate
  IdentifyVerification final_pass;  // every star, refined gate
  double rms_px = 0;                // robust rms residual of the last refit (RobustRmsResidualPx)
  double final_gate_px = 0;         // the final pass's gate (final_pass.gate_px unless tight_gate)
  double log_odds_needed = 0;       // the plan's final threshold
  bool rms_refused = false;         // kFinalPass only because rms_px > the plan's max_rms_px
  bool too_few_pairs = false;       // kFinalPass: a refinement pass kept fewer than its reject_below
  Alignment alignment;              // refined (accepted or kFinalPass), else the hypothesis's
  std::vector<StarPair> matches;    // the final pass (accepted or kFinalPass)
  double refine_ms = 0;             // CPU of the refit and the second pass
  int tight_gate_runs = 0;          // passes that ran chance.h item 4's leave-one-out refits
};

// A gate of a refinement pass: clamp(sigmas x the robust rms of the pairs, min_px, max_px) +
// growth x |observed star - the hypothesis's quad centroid| (pixels per pixel: a hypothesis
// whose rotation and scale come from 4 stars errs more away from them).
struct GateRule {
  double sigmas = 5;
  double min_px = 2;
  double max_px = 10;
  double growth = 0;
};

// One refinement pass: a gate from the last refit's rms, the pairs it keeps, the refit.
struct RefinePass {
  GateRule gate;
  // true: every observed star matched again at the gate (MatchGated); false: the current
  // pairs within the gate kept (when at least refit_min_pairs remain and some were dropped;
  // else the pass changes nothing).
  bool rematch = true;
  // Fewer pairs than this after the pass: the hypothesis is refused (0: never).
  int reject_below = 0;
  // The refit runs with at least this many pairs (else the alignment is kept).
  int refit_min_pairs = 4;
  // The refit's Cauchy scale, max(robust_min_px, robust_sigmas x rms); robust_sigmas 0: plain
  // least squares.
  double robust_sigmas = 0;
  double robust_min_px = 0;
  // Free k1 in the refit when it has at least kRefitK1MinPairs pairs.
  bool fit_k1 = false;
};
inline constexpr int kRefitK1MinPairs = 10;

// How VerifyHypothesis matches, refits and decides, for the candidate source that feeds it:
// HintedPlan (the quad sources of the hinted reference map, IdentifyOptions) or the pattern
// index's (blind/blind.cc, BlindOptions: a focal length and no distortion from 4 stars). The
// steps are the same for both; only these numbers differ.
struct VerifyPlan {
  // PassesQuickTest at the first gate's base before anything else.
  bool quick_test = true;
  MatchOrder match_order = MatchOrder::kByDistance;
  // The first pass's gate of an observed star at uv: gate_px + gate_growth x |uv - quad
  // centroid| + gate_radial_px x (|uv - principal point| / fy)^3 (distortion not yet fitted).
  double gate_px = 10;
  double gate_growth = 0;
  double gate_radial_px = 0;
  // The first pass needs log-odds >= first_log_odds and at least first_min_matched matches
  // besides the quad's 4 pairs; short of the log-odds with few pairs, the tight-gate test
  // (chance.h item 4) when first_pass_tight_gate.
  double first_log_odds = 20.7232658369464;
  int first_min_matched = 2;
  bool first_pass_tight_gate = true;
  // The refit on the quad's and the first pass's pairs: Cauchy scale (0: plain least squares).
  double initial_robust_px = 0;
  std::vector<RefinePass> passes;
  // After the last pass, every star matched again at its gate with the refined alignment
  // (true), or the last pass's pairs tested as they are (false).
  bool final_rematch = false;
  // The final test: the refit's freed parameters discounted (chance.h item 2), the threshold,
  // at least min_matches pairs (the quad's included), the robust rms at most max_rms_px.
  int freed_parameters = 0;
  double log_odds_threshold = 20.7232658369464;
  int min_matches = 6;
  double max_rms_px = 1e300;
  // The tight-gate test's smallest gate and whether its refit frees k1.
  double tight_min_gate_px = kTightGateMinPx;
  bool tight_fit_k1 = false;
};

// The hinted plan of `options` (identify.h method steps 4-5):
//  1. PassesQuickTest at match_gate_px;
//  2. first pass: MatchGated of all but the quad's observed stars, its reference stars
//     reserved; ChanceTest over n_observed - 4 stars; needs log_odds >= log_odds_threshold and
//     (matches + 4) >= min_matches;
//  3. refit on quad + first-pass pairs; pairs beyond the robust gate (refined_gate_sigmas x
//     RobustRmsResidualPx, clamped to [min_refined_gate_px, match_gate_px]) dropped and refit;
//  4. second pass: MatchGated of every star at the robust gate, refit, ChanceTest (the quad's
//     re-matched pairs not counted); the same two thresholds.
VerifyPlan HintedPlan(const IdentifyOptions& options);

// The verification stage, the one of every candidate source:
//  1. the quick test (plan.quick_test);
//  2. the first pass: MatchGated of all but the quad's observed stars at the first gate, the
//     quad's reference stars reserved; ChanceTest over n_observed - 4 stars (the mean chance of
//     the gates when they vary); the plan's first thresholds;
//  3. the refit on the quad's and the first pass's pairs, then the plan's refinement passes;
//  4. the final pairs (the last pass's, or rematched), the chance test with the quad's
//     re-matched pairs not counted and the freed parameters discounted; the plan's thresholds.
// A chance test of step 2 or 4 short of its threshold with at most kTightGateMaxPairs pairs
// (and at least min_matches) is tried again on the pairs' leave-one-out residuals at tighter
// gates (chance.h item 4; IdentifyVerification::tight_gate): a frame of few stars whose
// residuals are a fraction of the gate.
VerifyOutcome VerifyHypothesis(const StarField& field,
                               const Hypothesis& hypothesis,
                               const VerifyPlan& plan);

}  // namespace skyreg::identify_internal
