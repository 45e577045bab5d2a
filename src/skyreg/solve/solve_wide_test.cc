// A blind sky-frame solve of a wide lens identifies the stars out to the frame's edge (issue 20:
// the blind growth from the centre), each one checked against the simulator's truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <string>

#include "eval/testing/test_util.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/solve/solve.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using testing::DefaultCatalog;
using testing::HaveDefaultCatalog;

// The fisheye-diagonal scenario (2000 x 1333, 184 deg diagonal, 35 deg elevation) solved with no
// hint at all: ICRS world, so the fit carries a plane correction (camera/plane_correction.h),
// and the first camera is a central patch's, grown out by refine.cc. Before the re-match went
// through the plane correction (refine.cc PredictThroughSolution), 429 of the 577 true stars
// above 5 deg were identified (74.4 %: 138 of 166 at 15-30 deg); after, 465 (80.6 %: 165 of
// 166); the rest are below 15 deg, where refraction, which a solve without a site does not
// model, moves them by pixels. Every identified star is checked against the truth: its truth
// position within 1 px of its detection, and no detection identified as another star than the
// true star on it.
TEST(SolveWide, BlindFisheyeIdentifiesTheStarsOutToTheEdge) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent (apt-get install kstars-data)";
  const Rig input = ParseRig(simulate::ScenarioRig("fisheye-diagonal"), "fisheye-diagonal");
  const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog());
  ASSERT_EQ(sim.images.size(), 1u);
  const simulate::SimulatedImage& image = sim.images[0];
  const SolveResult result = SolveImage(image.render.image, SolveHints{}, DefaultCatalog());
  ASSERT_TRUE(result.solved) << result.summary.reason;
  EXPECT_EQ(result.method, "blind-index");
  EXPECT_EQ(result.world_frame, "icrs");
  std::map<std::string, const PredictedStar*> truth;  // catalogue id -> true star
  for (const simulate::TruthStar& t : image.stars) {
    if (!t.companion) truth[t.star.id] = &t.star;
  }
  std::map<std::string, bool> identified;
  int wrong = 0;
  for (const SolvedStar& s : result.stars) {
    if (s.outlier) continue;
    auto it = truth.find(s.id);
    if (it != truth.end()) {
      if ((it->second->uv_px - s.measured_uv_px).norm() > 1.0) {
        ++wrong;
        ADD_FAILURE() << s.id << " identified at " << s.measured_uv_px.transpose() << ", true place "
                      << it->second->uv_px.transpose();
      } else {
        identified[s.id] = true;
      }
      continue;
    }
    // A catalogue star fainter than the simulation's limit: its detection is no true star's,
    // but for a pair the frame cannot resolve (HD 56577 / 56578, 27 arcsec apart, 0.1 px here):
    // a true star on the detection, less than a pixel (the lens's scale on the axis) from the
    // identified star on the sky, is the same light.
    const double pixel_rad = 1.0 / image.true_intrinsics.fy;
    for (const auto& [id, t] : truth) {
      if ((t->uv_px - s.measured_uv_px).norm() >= 1.0) continue;
      const Star& a = DefaultCatalog()[t->catalog_index];
      const Star& b = DefaultCatalog()[s.catalog_index];
      const double separation_rad = std::acos(std::clamp(
          std::sin(a.dec_rad) * std::sin(b.dec_rad) + std::cos(a.dec_rad) * std::cos(b.dec_rad) * std::cos(a.ra_rad - b.ra_rad),
          -1.0, 1.0));
      if (separation_rad < pixel_rad) continue;
      ++wrong;
      ADD_FAILURE() << "the detection of " << id << " identified as " << s.id;
    }
  }
  int above = 0, found = 0, above15 = 0, found15 = 0;
  for (const auto& [id, t] : truth) {
    if (!t->in_image || t->el_rad < 5 * kDegToRad) continue;
    ++above;
    found += identified.count(id) ? 1 : 0;
    if (t->el_rad >= 15 * kDegToRad && t->el_rad < 30 * kDegToRad) {
      ++above15;
      found15 += identified.count(id) ? 1 : 0;
    }
  }
  std::cout << "blind fisheye-diagonal: " << found << " of " << above << " true stars above 5 deg identified ("
            << found15 << " of " << above15 << " at 15-30 deg), " << wrong << " wrong\n";
  EXPECT_EQ(wrong, 0);
  EXPECT_GT(above, 500);
  EXPECT_GE(found, 0.78 * above);
  EXPECT_GE(found15, 0.95 * above15);
}

}  // namespace
}  // namespace skyreg
