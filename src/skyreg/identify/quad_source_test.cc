// The candidate-generation stage on its own: FitQuadHypothesis and QuadHypothesisSource against
// the synthetic truth of testing/identify_synthetic.h (its own sky, cameras and projection).
#include "skyreg/identify/quad_source.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <optional>
#include <random>

#include "eval/testing/identify_synthetic.h"
#include "eval/testing/matchers.h"
#include "skyreg/util/units.h"

namespace skyreg::identify_internal {
namespace {

using identify_synthetic::Frame;
using identify_synthetic::FrameSpec;
using identify_synthetic::MakeFrame;
using identify_synthetic::PaperSky;
using identify_synthetic::Sky;
using identify_synthetic::TrueReferenceOfObserved;
using testing::RotationAngleRad;
using testing::RotationNear;

// A noiseless frame (no centroid noise, nothing missing or spurious).
FrameSpec Noiseless() {
  FrameSpec spec;
  spec.centroid_sigma_px = 0;
  spec.missing_fraction = 0;
  spec.n_spurious = 0;
  return spec;
}

// The observed and reference quads of the same four true stars, from the brightest observed
// stars with a counterpart whose quad has features and whose canonical labels agree (labels
// come from distances only, so they agree for any similarity of the plane).
struct TruePair {
  QuadFeature observed, reference;
};
std::optional<TruePair> TrueQuad(const Frame& f, const StarField& field) {
  const std::vector<int> truth = TrueReferenceOfObserved(f);
  std::vector<int> ref_rank(field.num_reference());
  for (int r = 0; r < field.num_reference(); ++r) ref_rank[field.reference_index(r)] = r;
  std::vector<int> ranks;  // observed ranks with a counterpart, brightest first
  for (int r = 0; r < field.num_observed() && ranks.size() < 8; ++r) {
    if (truth[field.observed_index(r)] >= 0) ranks.push_back(r);
  }
  for (size_t a = 0; a < ranks.size(); ++a)
    for (size_t b = a + 1; b < ranks.size(); ++b)
      for (size_t c = b + 1; c < ranks.size(); ++c)
        for (size_t d = c + 1; d < ranks.size(); ++d) {
          const std::array<int, 4> obs = {ranks[a], ranks[b], ranks[c], ranks[d]};
          std::array<int, 4> ref;
          std::array<Eigen::Vector2d, 4> obs_uv, ref_uv;
          for (int i = 0; i < 4; ++i) {
            ref[i] = ref_rank[truth[field.observed_index(obs[i])]];
            obs_uv[i] = field.observed_uv_px()[obs[i]];
            ref_uv[i] = field.reference_uv_px()[ref[i]];
          }
          const auto oq = MakeQuadFeature(obs_uv, obs);
          const auto rq = MakeQuadFeature(ref_uv, ref);
          if (!oq || !rq) continue;
          bool same_labels = true;
          for (int i = 0; i < 4; ++i) {
            same_labels &= ref_rank[truth[field.observed_index(oq->vertex[i])]] == rq->vertex[i];
          }
          if (same_labels) return TruePair{*oq, *rq};
        }
  return std::nullopt;
}

TEST(FitQuadHypothesis, RecoversTheTrueAlignmentOfANoiselessQuad) {
  const Sky sky = PaperSky(5);
  for (int parity : {1, -1}) {
    std::mt19937_64 rng(11 + parity);
    FrameSpec spec = Noiseless();
    spec.parity = parity;
    spec.focal_error = 0.02;
    spec.pointing_error_rad = 0.3 * kDegToRad;
    spec.roll_error_rad = 0.01;
    const Frame f = MakeFrame(sky, spec, 5 * kDegToRad, rng);
    const StarField field(f.observed, f.reference, f.camera);
    const auto quad = TrueQuad(f, field);
    ASSERT_TRUE(quad.has_value());
    IdentifyOptions options;
    Alignment a;
    ASSERT_TRUE(FitQuadHypothesis(field, quad->observed, quad->reference, options, &a));
    EXPECT_EQ(a.parity(), parity);
    // Noiseless: the only error is the 4-star fit of the scale by angular sizes (two
    // iterations of a contraction), far below a pixel (1e-6 of 61538 px = 0.06 px).
    EXPECT_NEAR(field.Scale(a), 1.02, 1e-6);
    // A quad spanning >= 15 % of the field fixes the rotation to ~scale error x field angle.
    EXPECT_THAT(a.ref_cam_from_obs_cam, RotationNear(f.ref_cam_from_obs_cam, 1 * kArcsecToRad));
    EXPECT_NEAR(a.ref_cam_from_obs_cam.determinant(), 1.0, 1e-12);  // a proper rotation
  }
}

TEST(FitQuadHypothesis, RefusesAFixedParityScaleOrPointingBeyondTolerance) {
  const Sky sky = PaperSky(5);
  std::mt19937_64 rng(21);
  FrameSpec spec = Noiseless();
  spec.parity = -1;
  spec.focal_error = 0.05;
  spec.pointing_error_rad = 1.0 * kDegToRad;
  const Frame f = MakeFrame(sky, spec, 5 * kDegToRad, rng);
  const StarField field(f.observed, f.reference, f.camera);
  const auto quad = TrueQuad(f, field);
  ASSERT_TRUE(quad.has_value());
  IdentifyOptions options;  // focal tolerance 10 %, pointing 2 deg, either parity
  Alignment a;
  ASSERT_TRUE(FitQuadHypothesis(field, quad->observed, quad->reference, options, &a));
  IdentifyOptions fixed = options;
  fixed.parity = 1;
  EXPECT_FALSE(FitQuadHypothesis(field, quad->observed, quad->reference, fixed, &a));
  IdentifyOptions tight_focal = options;
  tight_focal.focal_tolerance = 0.03;  // 5 % > 3 % + 1 % slack
  EXPECT_FALSE(FitQuadHypothesis(field, quad->observed, quad->reference, tight_focal, &a));
  IdentifyOptions tight_pointing = options;
  tight_pointing.pointing_tolerance_rad = 0.5 * kDegToRad;  // 1 deg > 0.5 + 0.25 deg slack
  EXPECT_FALSE(FitQuadHypothesis(field, quad->observed, quad->reference, tight_pointing, &a));
}

TEST(QuadHypothesisSource, YieldsTheTrueAlignmentEarly) {
  const Sky sky = PaperSky(5);
  int found = 0;
  for (int trial = 0; trial < 5; ++trial) {
    std::mt19937_64 rng(100 + trial);
    FrameSpec spec;  // paper-like: 0.3 px noise, 3 % missing, 5 spurious
    spec.pointing_error_rad = 0.05 * kDegToRad;
    const Frame f = MakeFrame(sky, spec, 5 * kDegToRad, rng);
    const StarField field(f.observed, f.reference, f.camera);
    IdentifyOptions options;
    QuadHypothesisSource source(field, options);
    Hypothesis h;
    int yielded = 0;
    while (source.Next(&h) && yielded < 50) {
      ++yielded;
      if (RotationAngleRad(h.alignment.ref_cam_from_obs_cam, f.ref_cam_from_obs_cam) <
          60 * kArcsecToRad) {
        ++found;
        break;
      }
    }
    EXPECT_GE(source.stats().tiers, 1);
    EXPECT_GT(source.stats().observed_quads, 0);
    EXPECT_GE(source.stats().hypotheses, yielded);  // some candidates fit no alignment
  }
  // The paper's envelope identifies every frame within a few hypotheses (identify.h); 50
  // yielded hypotheses is a generous bound for each of these 5 frames.
  EXPECT_EQ(found, 5);
}

TEST(QuadHypothesisSource, EveryHypothesisIsWithinTheTolerancesAndTheBudgetHolds) {
  const Sky sky = PaperSky(5);
  std::mt19937_64 rng(7);
  Frame f = MakeFrame(sky, FrameSpec{}, 5 * kDegToRad, rng);
  identify_synthetic::ReplaceObservedByRandom(&f, 120, rng);
  const StarField field(f.observed, f.reference, f.camera);
  IdentifyOptions options;
  options.max_hypotheses = 300;
  QuadHypothesisSource source(field, options);
  Hypothesis h;
  int yielded = 0;
  while (source.Next(&h)) {
    ++yielded;
    const Alignment& a = h.alignment;
    EXPECT_NEAR(a.ref_cam_from_obs_cam.determinant(), 1.0, 1e-9);
    EXPECT_GE(field.Scale(a), (1 - options.focal_tolerance) * (1 - kScaleSlack));
    EXPECT_LE(field.Scale(a), (1 + options.focal_tolerance) * (1 + kScaleSlack));
    const double offset_rad = std::acos(std::clamp(a.ref_cam_from_obs_cam(2, 2), -1.0, 1.0));
    EXPECT_LE(offset_rad, options.pointing_tolerance_rad + options.pointing_slack_rad);
  }
  EXPECT_FALSE(source.Next(&h));  // stays exhausted
  EXPECT_LE(source.stats().hypotheses, options.max_hypotheses);
  EXPECT_LE(yielded, source.stats().hypotheses);
}

TEST(QuadHypothesisSource, TooFewStarsYieldsNothing) {
  const NominalCamera camera{1000, 1000, 50, 50, 101, 101};
  std::vector<ObservedStar> observed(3);
  std::vector<ReferenceStar> reference(10);
  const StarField field(observed, reference, camera);
  IdentifyOptions options;
  QuadHypothesisSource source(field, options);
  Hypothesis h;
  EXPECT_FALSE(source.Next(&h));
  EXPECT_EQ(source.stats().tiers, 0);
  EXPECT_EQ(source.stats().hypotheses, 0);
}

}  // namespace
}  // namespace skyreg::identify_internal
