// skyreg/identify/quad_source.h: the paper's candidate source, quadrilaterals of the observed
// stars against those of the hinted reference map (internal header of identify; namespace
// skyreg::identify_internal). Zhang et al. 2017 section 2.2-3.1, PAPER.md steps 3-4.
//
// Candidate generation only: the hypotheses it yields still have to pass VerifyHypothesis
// (verify.h). In order:
//  1. observed quads (quad.h ObservedQuads) of the brightest initial_quad_stars stars, main
//     diagonal >= min_quad_diagonal_fraction of the image diagonal, crossing within
//     max_crossing_radius_fraction of it from the principal point;
//  2. the reference quad index (quad.h ReferenceQuadIndex) over the brightest reference stars
//     (as many as the observed quad stars times the reference area over the image area, times
//     reference_star_margin), lengths within the focal tolerance, crossings within the
//     observed crossing radius plus the pointing tolerance;
//  3. per observed quad (in ObservedQuads' order), the index's candidates ranked by eq. 22,
//     the best max_candidates_per_quad of them;
//  4. per candidate, FitQuadHypothesis: yielded when it fits;
//  5. when all are spent, a tier: quad_stars_step more observed stars (up to max_quad_stars)
//     and the matching reference stars; old observed quads meet only the new reference tier.
// Every candidate that reaches step 4 counts as one of IdentifyOptions::max_hypotheses.
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

#include "skyreg/identify/hypothesis.h"
#include "skyreg/identify/identify.h"
#include "skyreg/identify/quad.h"

namespace skyreg::identify_internal {

// Relative slack on the scale check beyond focal_tolerance (noise of a 4-star fit).
inline constexpr double kScaleSlack = 0.01;

// The 4-star alignment of observed quad `observed` with reference quad `reference` (vertex
// ranks into `field`), eq. 13 and Wahba's problem:
//   parity = +1 when the two quads have the same orientation, else -1;
//   scale  = (main + other diagonal, observed) / (the same, reference), then twice corrected by
//            the ratio of the summed angular vertex separations (independent of where in the
//            gnomonic reference map the quad lies);
//   rotation = SolveWahba of the four observed dirs onto the four reference dirs.
// False (no hypothesis) when the parity is not options.parity (if fixed), the scale is beyond
// focal_tolerance (+kScaleSlack), a vertex misses its reference star by more than
// match_gate_px (as an angle at the fitted scale), or the boresight moved by more than
// pointing_tolerance_rad + pointing_slack_rad (when pointing_tolerance_rad > 0).
bool FitQuadHypothesis(const StarField& field,
                       const QuadFeature& observed,
                       const QuadFeature& reference,
                       const IdentifyOptions& options,
                       Alignment* alignment);

// Counters of the search (the matching IdentifySummary fields).
struct QuadSourceStats {
  int tiers = 0;                 // tiers of quad stars started
  int observed_quads = 0;        // observed quads queried
  int reference_quads = 0;       // entries in the reference quad index
  int reference_quad_stars = 0;  // reference stars used for quads (last tier)
  int candidates = 0;            // (observed quad, reference quad) pairs from the index
  int hypotheses = 0;            // candidates given to FitQuadHypothesis
  // CPU spent, ms.
  double observed_quads_ms = 0;
  double reference_index_ms = 0;
  double search_ms = 0;  // index queries and eq. 22 ranking
  double fit_ms = 0;     // FitQuadHypothesis
};

class QuadHypothesisSource final : public HypothesisSource {
 public:
  // `field` and `options` must outlive the source; options are assumed Check()ed.
  QuadHypothesisSource(const StarField& field, const IdentifyOptions& options);

  bool Next(Hypothesis* hypothesis) override;
  void Report(IdentifySummary* summary, IdentifyTimings* timings) const override;

  const QuadSourceStats& stats() const { return stats_; }

 private:
  // Starts the next tier; false when the tiers are exhausted.
  bool StartTier();
  bool BudgetSpent() const { return stats_.hypotheses >= options_.max_hypotheses; }

  const StarField& field_;
  const IdentifyOptions& options_;
  QuadSourceStats stats_;
  double area_ratio_ = 1;  // reference area / image area (>= 1)
  ObservedQuadLimits observed_limits_;
  ReferenceQuadIndex::Limits reference_limits_;
  ReferenceQuadIndex index_;
  bool done_ = false;
  bool in_tier_ = false;
  int k_ = 0, m_ = 0, k_prev_ = 0, m_prev_ = 0;  // observed / reference quad stars
  std::vector<QuadFeature> old_quads_, new_quads_;
  // This tier's observed quads and the first reference tier each meets.
  std::vector<std::pair<const QuadFeature*, int>> queue_;
  size_t queue_next_ = 0;
  const QuadFeature* current_ = nullptr;  // observed quad of `candidates_`
  std::vector<QuadCandidate> candidates_;
  int n_keep_ = 0, candidate_next_ = 0;
};

}  // namespace skyreg::identify_internal
