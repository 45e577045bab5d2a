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

// Wide scenarios solved with no hint at all: ICRS world, so the fit carries a plane correction
// (camera/plane_correction.h), and the first camera is a central patch's, grown out by
// refine.cc. Every identified star is checked against the truth: its truth position within
// 1 px of its detection, and no detection identified as another star than the true star on it.
// The true stars in the image are counted by elevation band.
//
// fisheye-diagonal (2000 x 1333, 184 deg diagonal, 35 deg elevation): before the re-match went
// through the plane correction (refine.cc PredictThroughSolution), 429 of the 577 true stars
// above 5 deg were identified (74.4 %: 138 of 166 at 15-30 deg); after, 465 (80.6 %: 165 of
// 166; 0 of 65 at 5-10 deg, 20 of 63 at 10-15); with refraction modelled about a fitted zenith
// (2026-12-24), 564 (97.7 %: 65 of 65 at 5-10 deg, 54 of 63 at 10-15). allsky: 670 of 729
// (91.9 %; 53 of 82 at 5-10 deg) before, 703 (96.4 %; 76 of 82) with refraction, as many as the
// solve hinted with the site and time. Bounds: about 2/3 of the way from before to now.
struct WideCase {
  const char* scenario;
  double min_above5, min_5_to_15;  // fractions of the true stars identified
};

class SolveWideBlind : public ::testing::TestWithParam<WideCase> {};

TEST_P(SolveWideBlind, IdentifiesTheStarsOutToTheHorizon) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent (apt-get install kstars-data)";
  const WideCase& c = GetParam();
  const Rig input = ParseRig(simulate::ScenarioRig(c.scenario), c.scenario);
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
  const double bands_deg[] = {5, 10, 15, 30, 60, 90.01};
  int band_true[5] = {}, band_found[5] = {};
  for (const auto& [id, t] : truth) {
    if (!t->in_image) continue;
    const double el_deg = t->el_rad * kRadToDeg;
    for (int b = 0; b < 5; ++b) {
      if (el_deg >= bands_deg[b] && el_deg < bands_deg[b + 1]) {
        ++band_true[b];
        band_found[b] += identified.count(id) ? 1 : 0;
      }
    }
  }
  int above = 0, found = 0;
  std::cout << "blind " << c.scenario << ":";
  for (int b = 0; b < 5; ++b) {
    above += band_true[b];
    found += band_found[b];
    std::cout << " " << bands_deg[b] << "-" << std::lround(bands_deg[b + 1]) << " deg " << band_found[b] << "/"
              << band_true[b] << ";";
  }
  std::cout << " above 5 deg " << found << " of " << above << ", " << wrong << " wrong; "
            << result.calibration.summary.param_choice << "\n";
  EXPECT_EQ(wrong, 0);
  EXPECT_GT(above, 500);
  EXPECT_GE(found, c.min_above5 * above);
  EXPECT_GE(band_found[0] + band_found[1], c.min_5_to_15 * (band_true[0] + band_true[1]));
  EXPECT_GE(band_found[2], 0.95 * band_true[2]);
}

INSTANTIATE_TEST_SUITE_P(Scenarios, SolveWideBlind,
                         ::testing::Values(WideCase{"fisheye-diagonal", 0.92, 0.6}, WideCase{"allsky", 0.95, 0.85}),
                         [](const ::testing::TestParamInfo<WideCase>& info) {
                           std::string name = info.param.scenario;
                           std::replace(name.begin(), name.end(), '-', '_');
                           return name;
                         });

}  // namespace
}  // namespace skyreg
