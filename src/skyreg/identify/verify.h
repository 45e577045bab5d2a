// skyreg/identify/verify.h: verification and refinement of one hypothesis (internal header of
// identify; namespace skyreg::identify_internal). PAPER.md steps 5-6 and "No verification".
//
// VerifyHypothesis is the whole stage; the pieces are separate so that they can be tested on
// their own and reused by another identifier:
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

// Every observed rank except `skip_observed` paired with its nearest reference star under
// `alignment` when that is within gate_px and not in `reserved_reference`; one-to-one: where
// two observed stars claim one reference star the closer keeps it. Sorted by distance.
std::vector<StarPair> MatchGated(const StarField& field,
                                 const Alignment& alignment,
                                 double gate_px,
                                 const std::vector<int>& skip_observed,
                                 const std::vector<int>& reserved_reference);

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
// refit (refit.h, Ceres LM, no robust loss, k1 held); parity, principal point and distortion
// of a->camera held. Needs >= 2 pairs in front of the camera (else a is unchanged).
void RefitAlignment(const StarField& field, const std::vector<StarPair>& pairs, Alignment* a);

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
  kFinalPass,  // passed the first, failed the final chance test
  kAccepted,
};

struct VerifyOutcome {
  VerifyStage stage = VerifyStage::kQuickTest;
  bool accepted() const { return stage == VerifyStage::kAccepted; }
  // The chance test that rejected it (kFirstPass: first_pass, kFinalPass: final_pass).
  const IdentifyVerification& rejection() const {
    return stage == VerifyStage::kFinalPass ? final_pass : first_pass;
  }
  IdentifyVerification first_pass;  // quad's stars excluded and reserved, gate match_gate_px
  IdentifyVerification final_pass;  // every star, refined gate
  Alignment alignment;              // refined (accepted or kFinalPass), else the hypothesis's
  std::vector<StarPair> matches;    // the final pass (accepted or kFinalPass)
  double refine_ms = 0;             // CPU of the refit and the second pass
};

// The verification stage (identify.h method steps 4-5):
//  1. PassesQuickTest at match_gate_px;
//  2. first pass: MatchGated of all but the quad's observed stars, its reference stars
//     reserved; ChanceTest over n_observed - 4 stars; needs log_odds >= log_odds_threshold and
//     (matches + 4) >= min_matches;
//  3. refit on quad + first-pass pairs; pairs beyond the robust gate (refined_gate_sigmas x
//     RobustRmsResidualPx, clamped to [min_refined_gate_px, match_gate_px]) dropped and refit;
//  4. second pass: MatchGated of every star at the robust gate, refit, ChanceTest (the quad's
//     re-matched pairs not counted); the same two thresholds.
// A chance test of step 2 or 4 short of the threshold with at most kTightGateMaxPairs pairs
// (and at least min_matches) is tried again on the pairs' leave-one-out residuals at tighter
// gates (chance.h item 4; IdentifyVerification::tight_gate): a frame of few stars whose
// residuals are a fraction of the gate.
VerifyOutcome VerifyHypothesis(const StarField& field,
                               const Hypothesis& hypothesis,
                               const IdentifyOptions& options);

}  // namespace skyreg::identify_internal
