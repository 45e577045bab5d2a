// skyreg/blind/pattern_source.h: the pattern-index search as a candidate source of identify's
// seam (identify/hypothesis.h), for blind identification (blind.h).
//
// CONTRACT
// What: hypotheses, one at a time in search order, for a list of star centroids of a
//   width x height image with nothing known but the field range: each is an
//   identify_internal::Hypothesis whose
//     alignment.ref_cam_from_obs_cam = icrs_from_cam (the reference frame is ICRS),
//     alignment.camera = the pinhole of the 4-star fit: fx = parity * focal, fy = focal,
//                        principal point the image centre ((w - 1) / 2, (h - 1) / 2), no
//                        distortion (the verification fits k1),
//     observed_quad.vertex = the 4 observed stars (indices into the centroid list, which is
//                        brightest first, so they are observed ranks),
//     reference_quad.vertex = their catalogue stars (indices into catalog.stars()),
//   vertex i observed <-> vertex i reference; the quad feature fields are 0.
// Method (docs/blind.md "Identification" steps 1-4):
//  1. observed patterns: phase 1, every 4 of the brightest kPhase1Stars, brightest
//     combinations first, in every band and at each trial focal length; phase 2, per band and
//     trial focal length, each of the max_pattern_stars brightest stars with every 3 of its
//     kPhase2Neighbours brightest neighbours within the band's pattern radius (patterns already
//     tried skipped);
//  2. trial focal lengths: one per band for narrow fields, more for wide ones (the gnomonic
//     unprojection's key error ~0.7 psi^2 x the relative focal error at off-axis angle psi kept
//     below 0.006; phase 2 also within 8 % of any focal length of the band);
//  3. lookup (PatternIndex::ForEachNear) with tolerance 8.5 sigma / pattern size + the trial
//     focal's key error + 2 |k1|max r^2, skipped above 0.08;
//  4. per candidate: implied focal length within the band and the allowed range, vertex
//     correspondence (the best of 24 permutations of the 6 chord ratios, within 1.5 x the
//     tolerance), parity (orientation of the largest triangle), rotation (Wahba SVD) and focal
//     length (least squares over the 4 stars), twice; the 4 stars must fit within
//     4 sigma + 1 px + |k1|max f r^3. Each candidate that fits is one hypothesis.
// Budgets (BlindOptions): max_hypotheses (the source ends after yielding that many),
//   max_patterns and time_budget_ms (checked after each observed pattern; the time from the
//   source's construction, so it includes the verification of what it yielded).
// Not thread-safe for one PatternIndex (its lookup scratch). `observed_uv_px`, `index` and
// `options` must outlive the source; options are assumed Check()ed.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <unordered_set>
#include <vector>

#include "skyreg/blind/blind.h"
#include "skyreg/blind/pattern_index.h"
#include "skyreg/identify/hypothesis.h"
#include "skyreg/util/timer.h"

namespace skyreg::blind_internal {

// Stars of phase 1 (all their 4-combinations) and neighbours per centre star in phase 2.
inline constexpr int kPhase1Stars = 8;
inline constexpr int kPhase2Neighbours = 7;

// The search effort so far (BlindResult's fields of the same names).
struct PatternSourceStats {
  long patterns_tried = 0;  // observed 4-star patterns
  long lookups = 0;         // index lookups (pattern x band x trial focal)
  long candidates = 0;      // index patterns examined
  long hypotheses = 0;      // candidates that fitted and were yielded
};

class PatternIndexSource final : public identify_internal::HypothesisSource {
 public:
  // Throws InputError when the field range is empty (fov_min_deg > fov_max_deg after the
  // index's defaults are applied).
  PatternIndexSource(std::span<const Eigen::Vector2d> observed_uv_px,
                     int width,
                     int height,
                     const PatternIndex& index,
                     const BlindOptions& options);

  bool Next(identify_internal::Hypothesis* hypothesis) override;
  // IdentifySummary: observed_quads = patterns tried, candidates, hypotheses; the timings are
  // not split (the search and the verification interleave).
  void Report(IdentifySummary* summary, IdentifyTimings* timings) const override;

  const PatternSourceStats& stats() const { return stats_; }
  // "hypothesis budget", "time budget" or "" (patterns exhausted, or the pattern budget).
  const std::string& budget_reason() const { return budget_reason_; }
  // Focal lengths (pixels) of the allowed field range: fov_max gives focal_min.
  double focal_min_px() const { return f_min_; }
  double focal_max_px() const { return f_max_; }

 private:
  struct Lookup {  // one band at one trial focal length
    size_t band;
    double f, eps;
  };
  struct Pattern {  // the observed pattern being looked up
    std::array<int, 4> ids;
    std::array<Eigen::Vector2d, 4> uv;
    double r_max_px = 0, tol_noise = 0;
  };
  struct Query {  // the current lookup's geometry
    std::array<Eigen::Vector3d, 4> dir;
    double obs_ratio[6];
    double max_chord = 0, f = 0, tol = 0, f_band_lo = 0, f_band_hi = 0;
  };

  double FocalOf(double fov_rad) const;
  // Focal range of the fields band b serves (10 % overlap into its neighbours) within the
  // allowed range; false when empty.
  bool BandFocalRange(size_t b, double& f_lo, double& f_hi) const;
  // The next observed pattern to look up (its lookups in lookups_); false when none is left.
  bool NextPattern();
  // Starts a pattern: counts it, checks its shape, lists its lookups (every band and trial
  // focal length, or the one given).
  void StartPattern(const std::array<int, 4>& ids, const Lookup* only);
  // Starts lookup `l` of the current pattern: its candidates in records_; false when the
  // lookup is skipped (chord outside the band, tolerance too loose).
  bool StartLookup(const Lookup& l);
  // The hypothesis of candidate `rec` of the current lookup, if it fits.
  bool FitCandidate(const PatternRecord& rec, identify_internal::Hypothesis* hypothesis);
  // The 4-star rotation and focal length (step 4's last part).
  bool FitFour(const std::array<Eigen::Vector3d, 4>& cat,
               const std::array<uint32_t, 4>& cat_ids,
               double f,
               int parity,
               identify_internal::Hypothesis* hypothesis) const;
  // Max patterns and time: true (and exhausted_) when spent.
  bool OutOfBudget();

  const PatternIndex& index_;
  const BlindOptions& opt_;
  std::vector<Eigen::Vector2d> obs_;
  int width_ = 0, height_ = 0;
  double cx_ = 0, cy_ = 0, half_long_ = 0, r_obs_max_ = 0;
  double fov_min_rad_ = 0, fov_max_rad_ = 0, f_min_ = 0, f_max_ = 0;
  Stopwatch watch_;
  PatternSourceStats stats_;
  std::string budget_reason_;
  bool exhausted_ = false;

  // Search state: phase 1 walks phase1_, phase 2 the centre star x trial focal grid.
  int phase_ = 1;
  std::vector<std::array<int, 4>> phase1_;
  size_t phase1_next_ = 0;
  std::unordered_set<uint64_t> tried_;  // phase-1 patterns (sorted observed ids, packed)
  std::vector<Lookup> guesses_;         // phase 2's bands x trial focal lengths
  std::vector<std::unordered_set<uint64_t>> seen_;  // per guess, patterns tried
  int centre_ = 0, centres_ = 0;
  size_t guess_ = 0;
  bool guess_started_ = false;
  std::vector<std::array<int, 4>> combos_;  // patterns of (centre_, guess_)
  size_t combo_next_ = 0;
  bool in_pattern_ = false;
  Pattern pattern_;
  std::vector<Lookup> lookups_;
  size_t lookup_next_ = 0;
  Query query_;
  std::vector<PatternRecord> records_;  // the current lookup's candidates
  size_t record_next_ = 0;
};

}  // namespace skyreg::blind_internal
