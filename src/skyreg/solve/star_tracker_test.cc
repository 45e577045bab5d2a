// Star-tracker frames (issue 21 section 2) solved hinted and blind, scored against the
// simulator's truth: a dozen to a few dozen stars among ~1000 (star-tracker) or ~2000
// (star-tracker-wide) hot and warm pixels, column noise, vignetting, 8-bit (docs/detect.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "eval/testing/test_util.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/solve.h"

namespace skyreg {
namespace {

using testing::DefaultCatalog;
using testing::HaveDefaultCatalog;

struct TrackerScore {
  int identified = 0;
  int wrong = 0;            // the named star's light is not at the detection
  double mapping_rms_px = 0;  // solved prediction vs the exact rendered position
  double mapping_max_px = 0;
};

// An identification is right when its catalogue star was rendered within 1.5 px of the
// detection and no rendered star more than 1 mag brighter is nearer to it (then the light is
// that star's, and naming the faint one is wrong). Hot pixels and noise have no rendered star
// near them, so a chance match with one is wrong.
TrackerScore Score(const SolveResult& result, const simulate::SimulatedImage& image) {
  std::map<std::string, const simulate::TruthStar*> by_id;
  for (const simulate::TruthStar& t : image.stars) by_id[t.star.id] = &t;
  TrackerScore score;
  double sum_sq = 0;
  for (const SolvedStar& s : result.stars) {
    if (s.outlier) continue;
    ++score.identified;
    auto it = by_id.find(s.id);
    bool right = it != by_id.end() && (it->second->star.uv_px - s.measured_uv_px).norm() <= 1.5;
    if (right) {
      const double d_named = (it->second->star.uv_px - s.measured_uv_px).norm();
      for (const simulate::TruthStar& t : image.stars) {
        if (t.star.mag < it->second->star.mag - 1.0 && (t.star.uv_px - s.measured_uv_px).norm() < d_named) right = false;
      }
    }
    if (!right) {
      ++score.wrong;
      continue;
    }
    const double e = (s.predicted_uv_px - it->second->star.uv_px).norm();
    sum_sq += e * e;
    score.mapping_max_px = std::max(score.mapping_max_px, e);
  }
  const int right = score.identified - score.wrong;
  score.mapping_rms_px = right > 0 ? std::sqrt(sum_sq / right) : 1e9;
  return score;
}

struct Bounds {
  int min_identified = 0;
  double max_mapping_rms_px = 0;
};

// Solves every exposure of `scenario` hinted and blind; each of `must_solve` (exposure names)
// must be solved, every solution (of any exposure) must have no wrong star, at least
// min_identified identified and its mapping within the bounds (an exposure's own in
// `per_exposure`, else `bounds`).
void SolveEveryExposure(const char* scenario,
                        const std::vector<std::string>& must_solve,
                        Bounds bounds,
                        const std::map<std::string, Bounds>& per_exposure = {}) {
  const Rig input = ParseRig(simulate::ScenarioRig(scenario), scenario);
  const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog(), {});
  for (const simulate::SimulatedImage& image : sim.images) {
    const bool needed = std::find(must_solve.begin(), must_solve.end(), image.exposure) != must_solve.end();
    const auto own = per_exposure.find(image.exposure);
    const int min_identified = own != per_exposure.end() ? own->second.min_identified : bounds.min_identified;
    const double max_mapping_rms_px =
        own != per_exposure.end() ? own->second.max_mapping_rms_px : bounds.max_mapping_rms_px;
    const RigCamera& camera = sim.user_rig.Camera(image.camera);
    const RigExposure& exposure = sim.user_rig.Exposure(image.exposure);
    for (const bool blind : {false, true}) {
      const SolveHints hints = blind ? SolveHints{} : HintsFromRig(sim.user_rig, camera, exposure);
      const SolveResult result = SolveImage(image.render.image, hints, DefaultCatalog());
      const std::string what = std::string(scenario) + " " + image.stem + (blind ? " blind" : " hinted");
      if (!result.solved) {
        std::printf("  %s: not solved (%s)\n", what.c_str(), result.summary.reason.c_str());
        EXPECT_FALSE(needed) << what << ": " << result.summary.reason;
        continue;
      }
      const TrackerScore score = Score(result, image);
      std::printf("  %s: %d detected, %d identified, %d wrong, mapping vs truth %.3f px rms, %.3f max%s\n",
                  what.c_str(), result.summary.detected, score.identified, score.wrong,
                  score.mapping_rms_px, score.mapping_max_px,
                  result.epoch.fitted ? (", epoch fitted " + std::to_string(result.epoch.jyear) + " +- " +
                                         std::to_string(result.epoch.sigma_years)).c_str()
                                      : "");
      EXPECT_EQ(score.wrong, 0) << what;
      EXPECT_GE(score.identified, min_identified) << what;
      EXPECT_LT(score.mapping_rms_px, max_mapping_rms_px) << what;
      // The worst star: 3.5 x the rms bound (a Rayleigh tail over ~50-80 stars reaches ~2.5-3 x).
      // Hinted only: a blind solve has no time, its epoch comes from the stars' proper motions
      // (t1: 2011.6 +- 8.5 for 2024.6), and a fast-moving star's prediction carries that error
      // (t1 blind: one V 7.1 star 0.44 px off its truth with its detection 0.02 px from it;
      // the WCS there is within 0.18 px, tools/tracker_check.py).
      if (!blind) {
        EXPECT_LT(score.mapping_max_px, 3.5 * max_mapping_rms_px) << what;
      }
    }
  }
}

// Measured (docs/detect.md, 2026-12-24): 41-44 identified per frame, 0 wrong, WCS vs truth
// 0.032-0.067 px rms; before the detection changes 11-17 identified. The bounds leave room
// for a different machine's last bits, not for the stars lost before (at most 18).
TEST(StarTracker, FewStarsAmongHotPixelsAreSolvedWithoutAWrongStar) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  // The per-star centroid error of these 8-bit frames is ~0.1-0.2 px (their fit rms): the
  // mapping averages it over ~40 stars to ~0.03-0.07 px; bound 0.1 px.
  SolveEveryExposure("star-tracker", {"t1", "t2", "t3"}, {30, 0.1});
}

// Measured: 68-81 identified, 0 wrong, 0.033-0.049 px rms; before 26-28.
TEST(StarTracker, WideNoisyFramesAreSolvedWithoutAWrongStar) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  SolveEveryExposure("star-tracker-wide", {"t1", "t2", "t3"}, {55, 0.1});
}

// Measured (docs/detect.md, 2026-12-24): all six solved hinted and blind, 0 wrong. t1, t2 and
// t5 with 13-14 stars, 0.05-0.11 px rms; t3 with 10 (its PSF now measured: 11 detections where
// the 2.5 px first guess kept 6); t4 and t6 with 7 of 8-9 detections, by the leave-one-out
// test's tight gates (identify/chance.h item 4: blind log-odds 31.5-31.9 at 0.375 px, where the
// 1.5 px gate gave 15.8-16.7), mapping 0.06-0.22 px rms. Before the detection changes none of
// the six (2-5 stars detected).
TEST(StarTracker, SparseFieldsSolveWhereTheEvidenceAllowsAndNeverWrongly) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  // Fewer stars over the frame: the mapping's rms is the centroid error over ~13 stars
  // (0.15-0.2 px / sqrt(13) ~ 0.05 px) with the corners extrapolated; bound 0.15 px. Over the 7
  // stars of t4 and t6, a fit of rotation and focal length on 7 centroids of 0.15-0.2 px
  // (blind: no time, the proper motions from the stars' epoch): bound 0.3 px.
  SolveEveryExposure("star-tracker-sparse", {"t1", "t2", "t3", "t4", "t5", "t6"}, {10, 0.15},
                     {{"t3", {9, 0.2}}, {"t4", {6, 0.3}}, {"t6", {6, 0.3}}});
}

}  // namespace
}  // namespace skyreg
