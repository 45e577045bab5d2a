// The verification stage on its own: matching, the chance test, the refit and VerifyHypothesis,
// on hand-made fields (exact geometry) and the synthetic truth of testing/identify_synthetic.h.
#include "skyreg/identify/verify.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "eval/testing/identify_synthetic.h"
#include "eval/testing/matchers.h"
#include "skyreg/identify/quad_source.h"
#include "skyreg/util/units.h"

namespace skyreg::identify_internal {
namespace {

using identify_synthetic::Frame;
using identify_synthetic::FrameSpec;
using identify_synthetic::MakeFrame;
using identify_synthetic::PaperSky;
using identify_synthetic::Sky;
using identify_synthetic::TrueReferenceOfObserved;
using testing::RotationNear;

// A 101 x 101 px pinhole of f = 1000 px: with the identity alignment a reference star at
// direction normalize((u - 50) / 1000, (v - 50) / 1000, 1) is predicted at exactly (u, v).
const NominalCamera kCamera{1000, 1000, 50, 50, 101, 101};

ReferenceStar ReferenceAt(double u, double v, double mag) {
  ReferenceStar r;
  r.uv_px = Eigen::Vector2d(u, v);
  r.dir_in_cam = Eigen::Vector3d((u - 50) / 1000, (v - 50) / 1000, 1).normalized();
  r.mag = mag;
  return r;
}

// Observed stars in the order given, brightest first (so rank = position).
std::vector<ObservedStar> ObservedAt(const std::vector<Eigen::Vector2d>& uv) {
  std::vector<ObservedStar> out;
  for (size_t i = 0; i < uv.size(); ++i) out.push_back({uv[i], 100.0 - double(i)});
  return out;
}

TEST(MatchGated, OneToOneWithinTheGateClosestKeeps) {
  const std::vector<ReferenceStar> reference = {
      ReferenceAt(50, 50, 1), ReferenceAt(20, 30, 2), ReferenceAt(80, 70, 3)};
  const StarField field(ObservedAt({{50.5, 50}, {51.5, 50}, {20, 33}, {80, 70.2}}),
                        reference,
                        kCamera);
  const Alignment identity = field.NominalAlignment();
  // Observed 0 and 1 both claim reference 0: the closer (0, 0.5 px) keeps it; observed 2 is
  // 3 px from reference 1, beyond the 2 px gate. Sorted by distance.
  std::vector<StarPair> pairs = MatchGated(field, identity, 2.0, {}, {});
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0].observed, 3);
  EXPECT_EQ(pairs[0].reference, 2);
  EXPECT_NEAR(pairs[0].distance_px, 0.2, 1e-9);  // exact geometry up to rounding
  EXPECT_EQ(pairs[1].observed, 0);
  EXPECT_EQ(pairs[1].reference, 0);
  EXPECT_NEAR(pairs[1].distance_px, 0.5, 1e-9);
  // Observed 0 skipped: observed 1 gets reference 0.
  pairs = MatchGated(field, identity, 2.0, {0}, {});
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[1].observed, 1);
  EXPECT_NEAR(pairs[1].distance_px, 1.5, 1e-9);
  // Reference 0 reserved: its claimants stay unmatched (no fall-back to a farther star).
  pairs = MatchGated(field, identity, 2.0, {}, {0});
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].reference, 2);
  // A wider gate takes observed 2 too.
  EXPECT_EQ(MatchGated(field, identity, 3.5, {}, {}).size(), 3u);
}

// A detection between a bright catalogue star and a fainter, closer one (a reference set deeper
// than the detections, as blind's): by distance it takes the fainter star, by reference
// magnitude the brighter one, and the fainter star then takes no other detection that another
// star is closer to.
TEST(MatchGated, ByReferenceMagnitudeTheBrighterStarChoosesFirst) {
  const std::vector<ReferenceStar> reference = {
      ReferenceAt(50, 50, 2), ReferenceAt(52, 50, 6), ReferenceAt(80, 70, 3), ReferenceAt(20, 20, 1)};
  const StarField field(ObservedAt({{51.2, 50}, {80, 70.2}, {20.5, 20}}), reference, kCamera);
  const Alignment identity = field.NominalAlignment();
  // Ranks: references by magnitude, 0 = (20, 20), 1 = (50, 50), 2 = (80, 70), 3 = (52, 50).
  std::vector<StarPair> by_distance = MatchGated(field, identity, 2.0, {}, {});
  ASSERT_EQ(by_distance.size(), 3u);
  for (const StarPair& p : by_distance)
    if (p.observed == 0) {
      EXPECT_EQ(p.reference, 3);  // 0.8 px from the faint star, 1.2 from the bright
    }
  std::vector<StarPair> by_mag = MatchGated(field, identity, 2.0, {}, {}, MatchOrder::kByReferenceMagnitude);
  ASSERT_EQ(by_mag.size(), 3u);
  // In magnitude order: (20, 20) takes observed 2, (50, 50) observed 0, (80, 70) observed 1.
  EXPECT_EQ(by_mag[0].reference, 0);
  EXPECT_EQ(by_mag[0].observed, 2);
  EXPECT_EQ(by_mag[1].reference, 1);
  EXPECT_EQ(by_mag[1].observed, 0);
  EXPECT_NEAR(by_mag[1].distance_px, 1.2, 1e-9);
  EXPECT_EQ(by_mag[2].reference, 2);
  EXPECT_EQ(by_mag[2].observed, 1);
  // Skipped observed and reserved references stay out in this order too.
  by_mag = MatchGated(field, identity, 2.0, {0}, {0}, MatchOrder::kByReferenceMagnitude);
  ASSERT_EQ(by_mag.size(), 1u);
  EXPECT_EQ(by_mag[0].reference, 2);
}

TEST(CountReferenceInImage, OnlyPredictionsInsideTheImage) {
  const StarField field(ObservedAt({{50, 50}}),
                        {ReferenceAt(50, 50, 1), ReferenceAt(100.4, 0, 2), ReferenceAt(150, 50, 3),
                         ReferenceAt(50, -1, 4)},
                        kCamera);
  // (100.4, 0) is inside [-0.5, 100.5]; (150, 50) and (50, -1) are not.
  EXPECT_EQ(CountReferenceInImage(field, field.NominalAlignment()), 2);
}

TEST(ChanceTest, AgreesWithTheClosedForm) {
  // n = 5 tested, k = 2 matched: P(K >= 2) = 1 - q^5 - 5 p q^4, p = 1 - exp(-rho pi g^2).
  const double density = 1e-4, gate_px = 10;
  const double p = 1 - std::exp(-density * kPi * gate_px * gate_px);
  const double q = 1 - p;
  const double tail = 1 - std::pow(q, 5) - 5 * p * std::pow(q, 4);
  const IdentifyVerification v = ChanceTest(5, 2, gate_px, density);
  EXPECT_EQ(v.n_tested, 5);
  EXPECT_EQ(v.n_matched, 2);
  EXPECT_EQ(v.gate_px, gate_px);
  EXPECT_NEAR(v.n_expected_by_chance, 5 * p, 1e-15);
  EXPECT_NEAR(v.log_odds, -std::log(tail), 1e-10);  // lgamma sums vs the closed form
  EXPECT_EQ(ChanceTest(5, 0, gate_px, density).log_odds, 0);  // no match: no evidence
}

TEST(ResidualsPx, RmsAndRobustRmsOfKnownOffsets) {
  const StarField field(ObservedAt({{51, 50}, {20, 32}, {80, 73}, {10, 10}}),
                        {ReferenceAt(50, 50, 1), ReferenceAt(20, 30, 2), ReferenceAt(80, 70, 3),
                         ReferenceAt(10, 10, 4)},
                        kCamera);
  const std::vector<StarPair> pairs = {{0, 0, 0}, {1, 1, 0}, {2, 2, 0}};  // offsets 1, 2, 3 px
  EXPECT_NEAR(RmsResidualPx(field, pairs, field.NominalAlignment()), std::sqrt(14.0 / 3.0), 1e-9);
  // Median 2 px; Rayleigh rms / median = 1 / sqrt(ln 2).
  EXPECT_NEAR(RobustRmsResidualPx(field, pairs, field.NominalAlignment()), 2 / std::sqrt(std::log(2.0)), 1e-9);
  EXPECT_EQ(RmsResidualPx(field, {}, field.NominalAlignment()), 0);
}

// A synthetic frame, its StarField, and the true hypothesis on its four brightest stars.
struct TrueHypothesis {
  Frame frame;
  Hypothesis hypothesis;
  std::vector<StarPair> pairs;  // every observed star with a counterpart
};
TrueHypothesis MakeTrueHypothesis(const FrameSpec& spec, uint64_t seed, const StarField** field_out,
                                  std::unique_ptr<StarField>* holder) {
  static const Sky sky = PaperSky(5);
  std::mt19937_64 rng(seed);
  TrueHypothesis t;
  t.frame = MakeFrame(sky, spec, 5 * kDegToRad, rng);
  *holder = std::make_unique<StarField>(t.frame.observed, t.frame.reference, t.frame.camera);
  const StarField& field = **holder;
  *field_out = &field;
  const std::vector<int> truth = TrueReferenceOfObserved(t.frame);
  std::vector<int> ref_rank(field.num_reference());
  for (int r = 0; r < field.num_reference(); ++r) ref_rank[field.reference_index(r)] = r;
  for (int r = 0; r < field.num_observed(); ++r) {
    const int ref = truth[field.observed_index(r)];
    if (ref >= 0) t.pairs.push_back({r, ref_rank[ref], 0});
  }
  t.hypothesis.alignment.ref_cam_from_obs_cam = t.frame.ref_cam_from_obs_cam;
  t.hypothesis.alignment.camera = ScaledCamera(t.frame.camera, t.frame.parity, t.frame.scale);
  for (int i = 0; i < 4; ++i) {
    t.hypothesis.observed_quad.vertex[i] = t.pairs[i].observed;
    t.hypothesis.reference_quad.vertex[i] = t.pairs[i].reference;
  }
  return t;
}

TEST(RefitAlignment, RecoversRotationAndScaleFromExactPairs) {
  FrameSpec spec;
  spec.centroid_sigma_px = 0;
  spec.focal_error = 0.03;
  spec.pointing_error_rad = 0.5 * kDegToRad;
  const StarField* field = nullptr;
  std::unique_ptr<StarField> holder;
  const TrueHypothesis t = MakeTrueHypothesis(spec, 3, &field, &holder);
  ASSERT_GE(t.pairs.size(), 50u);
  Alignment a = t.hypothesis.alignment;
  a.camera.fx *= 1.002;  // 0.2 % = 0.2 px per 100 px from the centre
  a.camera.fy *= 1.002;
  a.ref_cam_from_obs_cam =
      Eigen::AngleAxisd(20 * kArcsecToRad, Eigen::Vector3d(1, 2, 3).normalized()) *
      a.ref_cam_from_obs_cam;
  RefitAlignment(*field, t.pairs, &a);
  EXPECT_EQ(a.parity(), t.frame.parity);
  // Exact pairs: the alternation converges geometrically; three rounds leave well under
  // 1e-7 of scale (0.006 px at 61538 px) and 0.01 arcsec.
  EXPECT_NEAR(field->Scale(a), t.frame.scale, 1e-7);
  EXPECT_THAT(a.ref_cam_from_obs_cam, RotationNear(t.frame.ref_cam_from_obs_cam, 0.01 * kArcsecToRad));
  EXPECT_LT(RmsResidualPx(*field, t.pairs, a), 0.01);
}

TEST(PassesQuickTest, TheTruthPassesAndAHalfDegreeOffDoesNot) {
  const StarField* field = nullptr;
  std::unique_ptr<StarField> holder;
  const TrueHypothesis t = MakeTrueHypothesis(FrameSpec{}, 4, &field, &holder);
  const std::vector<int> quad(t.hypothesis.observed_quad.vertex.begin(),
                              t.hypothesis.observed_quad.vertex.end());
  EXPECT_TRUE(PassesQuickTest(*field, t.hypothesis.alignment, quad, 10.0));
  Alignment off = t.hypothesis.alignment;
  off.ref_cam_from_obs_cam =
      Eigen::AngleAxisd(0.5 * kDegToRad, Eigen::Vector3d::UnitX()) * off.ref_cam_from_obs_cam;
  EXPECT_FALSE(PassesQuickTest(*field, off, quad, 10.0));
}

TEST(VerifyHypothesis, AcceptsTheTruthWithEveryStarAndRejectsAWrongAlignment) {
  const StarField* field = nullptr;
  std::unique_ptr<StarField> holder;
  const TrueHypothesis t = MakeTrueHypothesis(FrameSpec{}, 6, &field, &holder);
  IdentifyOptions options;
  const VerifyOutcome ok = VerifyHypothesis(*field, t.hypothesis, HintedPlan(options));
  ASSERT_TRUE(ok.accepted());
  EXPECT_GE(ok.first_pass.log_odds, options.log_odds_threshold);
  EXPECT_GE(ok.final_pass.log_odds, options.log_odds_threshold);
  // Every true pair found, nothing else: 0.3 px noise against a >= 2 px gate, and the
  // spurious detections fall within 2 px of a reference star with probability ~1e-4 each.
  int correct = 0;
  for (const StarPair& p : ok.matches) {
    for (const StarPair& q : t.pairs) correct += (p.observed == q.observed && p.reference == q.reference);
  }
  EXPECT_EQ(correct, static_cast<int>(t.pairs.size()));
  EXPECT_EQ(ok.matches.size(), t.pairs.size());
  // The refit is off by the noise only: 0.3 px / sqrt(N ~ 250) in the centre, and a roll of
  // ~sigma / (r sqrt(N)) ~ 3 arcsec, ~0.05 px at the corners; 0.2 px allows 4x that.
  const NominalCamera& c = field->camera();
  for (double u : {0.0, c.width_px - 1.0}) {
    for (double v : {0.0, c.height_px - 1.0}) {
      const Eigen::Vector2d uv(u, v);
      const Alignment& a = ok.alignment;
      const Alignment& truth = t.hypothesis.alignment;
      const Eigen::Vector3d fitted =
          a.ref_cam_from_obs_cam * ObservedDirInObsCam(uv, c, a.parity(), field->Scale(a));
      const Eigen::Vector3d expected =
          truth.ref_cam_from_obs_cam * ObservedDirInObsCam(uv, c, truth.parity(), field->Scale(truth));
      EXPECT_LT(std::acos(std::min(1.0, fitted.dot(expected))) * c.fx_px, 0.2) << u << ", " << v;
    }
  }

  Hypothesis wrong = t.hypothesis;
  wrong.alignment.ref_cam_from_obs_cam =
      Eigen::AngleAxisd(0.5 * kDegToRad, Eigen::Vector3d::UnitY()) *
      wrong.alignment.ref_cam_from_obs_cam;
  const VerifyOutcome bad = VerifyHypothesis(*field, wrong, HintedPlan(options));
  EXPECT_FALSE(bad.accepted());
  EXPECT_EQ(bad.stage, VerifyStage::kQuickTest);
}

// A hypothesis carries the full camera (camera/intrinsics.h): a wide field (f = 500 px over
// 1001 px, corners 45 deg off axis) with barrel distortion k1 = -0.05 and the principal point
// 7 px off centre. The observed stars are the camera's projections of a grid of directions, so
// the truth is exact.
TEST(VerifyHypothesis, TheAlignmentsDistortionIsUsedAndHeldByTheRefit) {
  const NominalCamera nominal{500, 500, 500, 500, 1001, 1001};
  Intrinsics truth = ScaledCamera(nominal, -1, 1.0);
  truth.k1 = -0.05;
  truth.cx += 7;
  std::vector<ReferenceStar> reference;
  std::vector<Eigen::Vector2d> uv;
  for (int i = -4; i <= 4; ++i) {
    for (int j = -4; j <= 4; ++j) {
      ReferenceStar r;
      r.dir_in_cam = Eigen::Vector3d(0.21 * i + 0.01 * j, 0.2 * j, 1).normalized();
      r.mag = 5 + 0.01 * (9 * (i + 4) + j + 4);
      r.uv_px = Eigen::Vector2d(500 + 500 * r.dir_in_cam.x() / r.dir_in_cam.z(),
                                500 + 500 * r.dir_in_cam.y() / r.dir_in_cam.z());
      const Eigen::Vector2d p = truth.ImgFromCam(r.dir_in_cam);
      ASSERT_TRUE(p.allFinite());
      if (!truth.IsInImage(p)) continue;
      reference.push_back(r);
      uv.push_back(p);
    }
  }
  ASSERT_GE(uv.size(), 60u);
  const StarField field(ObservedAt(uv), reference, nominal);
  Alignment right = field.NominalAlignment();
  right.camera = truth;
  // Ranks: observed in the given order, reference by magnitude (the same order here).
  const std::vector<StarPair> all = MatchGated(field, right, 0.5, {}, {});
  ASSERT_EQ(all.size(), uv.size());
  for (const StarPair& p : all) {
    EXPECT_EQ(p.observed, p.reference);
    EXPECT_LT(p.distance_px, 1e-6);
  }
  EXPECT_LT(RmsResidualPx(field, all, right), 1e-9);
  // Without the distortion the outer stars are ~25 px off.
  Alignment pinhole = right;
  pinhole.camera.k1 = 0;
  EXPECT_GT(RmsResidualPx(field, all, pinhole), 5.0);
  // The refit recovers focal length and rotation with k1 and the principal point held.
  Alignment off = right;
  off.camera.fx *= 1.002;
  off.camera.fy *= 1.002;
  off.ref_cam_from_obs_cam =
      Eigen::AngleAxisd(20 * kArcsecToRad, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  RefitAlignment(field, all, &off);
  EXPECT_EQ(off.camera.k1, truth.k1);
  EXPECT_EQ(off.camera.cx, truth.cx);
  EXPECT_EQ(off.parity(), -1);
  // Exact pairs: as RefitAlignment.RecoversRotationAndScaleFromExactPairs.
  EXPECT_NEAR(field.Scale(off), 1.0, 1e-7);
  EXPECT_THAT(off.ref_cam_from_obs_cam, RotationNear(Eigen::Matrix3d::Identity(), 0.01 * kArcsecToRad));
  EXPECT_LT(RmsResidualPx(field, all, off), 0.01);
}

// A second candidate source plugs into the same verification: here one that knows the truth.
class TruthSource final : public HypothesisSource {
 public:
  explicit TruthSource(std::vector<Hypothesis> hypotheses) : hypotheses_(std::move(hypotheses)) {}
  bool Next(Hypothesis* h) override {
    if (next_ >= hypotheses_.size()) return false;
    *h = hypotheses_[next_++];
    return true;
  }
  void Report(IdentifySummary* summary, IdentifyTimings*) const override {
    summary->hypotheses = static_cast<int>(next_);
  }

 private:
  std::vector<Hypothesis> hypotheses_;
  size_t next_ = 0;
};

TEST(IdentifyFromSource, AnotherSourcePlugsIn) {
  const StarField* field = nullptr;
  std::unique_ptr<StarField> holder;
  const TrueHypothesis t = MakeTrueHypothesis(FrameSpec{}, 8, &field, &holder);
  Hypothesis wrong = t.hypothesis;
  wrong.alignment.ref_cam_from_obs_cam =
      Eigen::AngleAxisd(1 * kDegToRad, Eigen::Vector3d::UnitZ()) * wrong.alignment.ref_cam_from_obs_cam;
  TruthSource source({wrong, t.hypothesis});
  const IdentifyResult r = IdentifyFromSource(*field, source, IdentifyOptions{});
  ASSERT_TRUE(r.identified) << r.summary.reason;
  EXPECT_EQ(r.summary.hypotheses, 2);  // the wrong one first, then the truth
  EXPECT_EQ(r.matches.size(), t.pairs.size());
  for (const IdentifyMatch& m : r.matches) {
    EXPECT_EQ(TrueReferenceOfObserved(t.frame)[m.observed_index], m.reference_index);
  }
  TruthSource only_wrong({wrong});
  EXPECT_FALSE(IdentifyFromSource(*field, only_wrong, IdentifyOptions{}).identified);
}

}  // namespace
}  // namespace skyreg::identify_internal
