#include "skyreg/identify/quad.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <random>

namespace skyreg::identify_internal {
namespace {

// Hand-worked quad: AB from (0,0) to (10,0), CD from (3,2) to (3,-3). They cross at E = (3,0):
// |AE|/|AB| = 3/10, |CE|/|CD| = 2/5, (B - A) x (C - A) = 10*2 - 0*3 = 20 > 0.
const std::array<Eigen::Vector2d, 4> kQuad = {
    Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 0), Eigen::Vector2d(3, 2), Eigen::Vector2d(3, -3)};

TEST(MakeQuadFeature, HandWorkedExample) {
  auto f = MakeQuadFeature(kQuad, {0, 1, 2, 3});
  ASSERT_TRUE(f);
  EXPECT_EQ(f->vertex, (std::array<int, 4>{0, 1, 2, 3}));
  EXPECT_NEAR(f->ratio_main, 0.3, 1e-12);  // exact arithmetic up to rounding
  EXPECT_NEAR(f->ratio_other, 0.4, 1e-12);
  EXPECT_NEAR(f->main_px, 10.0, 1e-12);
  EXPECT_NEAR(f->other_px, 5.0, 1e-12);
  EXPECT_NEAR(f->crossing_sine, 1.0, 1e-12);
  EXPECT_EQ(f->orientation, 1);
}

TEST(MakeQuadFeature, CanonicalOrderIgnoresInputOrder) {
  std::array<int, 4> perm = {0, 1, 2, 3};
  do {
    std::array<Eigen::Vector2d, 4> p;
    std::array<int, 4> id;
    for (int i = 0; i < 4; ++i) {
      p[i] = kQuad[perm[i]];
      id[i] = perm[i] + 100;
    }
    auto f = MakeQuadFeature(p, id);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->vertex, (std::array<int, 4>{100, 101, 102, 103}));
    EXPECT_NEAR(f->ratio_main, 0.3, 1e-12);
    EXPECT_NEAR(f->ratio_other, 0.4, 1e-12);
  } while (std::next_permutation(perm.begin(), perm.end()));
}

TEST(MakeQuadFeature, InvariantUnderSimilarityAndMirror) {
  const Eigen::Rotation2Dd rot(0.77);
  for (int mirror : {1, -1}) {
    std::array<Eigen::Vector2d, 4> p;
    for (int i = 0; i < 4; ++i) {
      p[i] = 2.3 * (rot * Eigen::Vector2d(mirror * kQuad[i].x(), kQuad[i].y())) +
             Eigen::Vector2d(500, -20);
    }
    auto f = MakeQuadFeature(p, {0, 1, 2, 3});
    ASSERT_TRUE(f);
    EXPECT_EQ(f->vertex, (std::array<int, 4>{0, 1, 2, 3}));
    EXPECT_NEAR(f->ratio_main, 0.3, 1e-12);
    EXPECT_NEAR(f->ratio_other, 0.4, 1e-12);
    EXPECT_NEAR(f->main_px, 23.0, 1e-9);
    EXPECT_EQ(f->orientation, mirror);  // a mirror reverses the orientation: the parity
  }
}

TEST(MakeQuadFeature, NonConvexHasNoCrossingDiagonals) {
  // (5,2) lies inside the triangle of the other three.
  EXPECT_FALSE(MakeQuadFeature(
      {Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 0), Eigen::Vector2d(5, 8), Eigen::Vector2d(5, 2)},
      {0, 1, 2, 3}));
}

TEST(QuadScore, Eq22WithLengthInPercent) {
  QuadFeature a, b;
  a.ratio_main = 0.30;
  a.ratio_other = 0.40;
  a.main_px = 1000;
  b.ratio_main = 0.31;
  b.ratio_other = 0.38;
  b.main_px = 1000 / std::exp(0.02);  // 2 % shorter in the log sense
  // 0.01 + 0.02 + 0.005 * 2 = 0.04.
  EXPECT_NEAR(QuadScore(a, b, 0.005), 0.04, 1e-12);
}

TEST(ObservedQuads, LongestMainDiagonalFirstAndNewStarsOnly) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> uni(0, 1000);
  std::vector<Eigen::Vector2d> uv;
  for (int i = 0; i < 10; ++i) uv.emplace_back(uni(rng), uni(rng));
  ObservedQuadLimits limits;
  const auto quads = ObservedQuads(uv, 6, 10, limits);
  ASSERT_FALSE(quads.empty());
  for (size_t i = 0; i < quads.size(); ++i) {
    if (i > 0) {
      EXPECT_GE(quads[i - 1].main_px, quads[i].main_px);
    }
    EXPECT_GE(*std::max_element(quads[i].vertex.begin(), quads[i].vertex.end()), 6);
  }
}

// A quad of a random field, moved by rotation, scale, shift and mirror, is found in the index
// with the corresponding vertices.
TEST(ReferenceQuadIndex, FindsTransformedQuad) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> uni(0, 2000);
  std::vector<Eigen::Vector2d> ref;
  for (int i = 0; i < 25; ++i) ref.emplace_back(uni(rng), uni(rng));
  ReferenceQuadIndex index(0.01, 0.1);
  ReferenceQuadIndex::Limits limits;
  limits.min_main_px = 100;
  limits.max_main_px = 4000;
  limits.max_extent_px = 4000;
  index.AddTier(ref, 0, 15, limits);
  index.AddTier(ref, 15, 25, limits);
  ASSERT_EQ(index.tiers(), 2);
  const Eigen::Rotation2Dd rot(2.1);
  int found_quads = 0, tried = 0;
  for (int trial = 0; trial < 50; ++trial) {
    std::array<int, 4> ids;
    std::uniform_int_distribution<int> pick(0, 24);
    for (int i = 0; i < 4; ++i) ids[i] = pick(rng);
    std::array<int, 4> sorted = ids;
    std::sort(sorted.begin(), sorted.end());
    if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) continue;
    std::array<Eigen::Vector2d, 4> p;
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector2d q = ref[ids[i]];
      p[i] = 1.07 * (rot * Eigen::Vector2d(-q.x(), q.y()));
    }
    auto f = MakeQuadFeature(p, ids);
    if (!f || f->ratio_main < 0.05 || f->ratio_other < 0.05 || f->main_px < 300) continue;
    ++tried;
    std::vector<QuadCandidate> out;
    index.Query(*f, 0.005, 0, out);
    bool found = false;
    for (const auto& c : out) found |= index.quad(c.reference_quad).vertex == f->vertex;
    found_quads += found;
  }
  ASSERT_GT(tried, 10);
  EXPECT_EQ(found_quads, tried);  // exact geometry: every quad must be found
}

ReferenceQuadIndex::Limits WideLimits() {
  ReferenceQuadIndex::Limits limits;
  limits.min_main_px = 10;
  limits.max_main_px = 5000;
  limits.max_extent_px = 5000;
  return limits;
}

// AB (0,0)-(1000,0) and CD (502,150)-(502,-350) cross at E = (502, 0): |AE|/|AB| = 0.502, in the
// 0.01 tie band, so both labellings are stored: A = star 1 with ratio 0.498 (canonical) and
// A = star 0 with 0.502. |CE|/|CD| = 150/500 = 0.3 is no tie; |CD| = 500 is no length tie.
TEST(ReferenceQuadIndex, StoresBothLabelsNearARatioTie) {
  std::vector<Eigen::Vector2d> ref = {Eigen::Vector2d(0, 0),
                                      Eigen::Vector2d(1000, 0),
                                      Eigen::Vector2d(502, 150),
                                      Eigen::Vector2d(502, -350)};
  ReferenceQuadIndex index(0.01, 0.1);
  index.AddTier(ref, 0, 4, WideLimits());
  ASSERT_EQ(index.size(), 2);
  EXPECT_EQ(index.quad(0).vertex, (std::array<int, 4>{1, 0, 2, 3}));
  EXPECT_NEAR(index.quad(0).ratio_main, 0.498, 1e-12);
  EXPECT_EQ(index.quad(1).vertex, (std::array<int, 4>{0, 1, 2, 3}));
  EXPECT_NEAR(index.quad(1).ratio_main, 0.502, 1e-12);
  EXPECT_NEAR(index.quad(1).ratio_other, 0.3, 1e-12);
}

// AB (0,0)-(1000,0), CD (300,600)-(300,-399): |CD| = 999, within 1 % of |AB|, so the quad is
// stored once with AB as the main diagonal and once with CD. Ratios: on AB 0.3; on CD from the
// nearer end (300,-399): 399/999.
TEST(ReferenceQuadIndex, StoresBothDiagonalsNearALengthTie) {
  std::vector<Eigen::Vector2d> ref = {Eigen::Vector2d(0, 0),
                                      Eigen::Vector2d(1000, 0),
                                      Eigen::Vector2d(300, 600),
                                      Eigen::Vector2d(300, -399)};
  ReferenceQuadIndex index(0.01, 0.1);
  index.AddTier(ref, 0, 4, WideLimits());
  ASSERT_EQ(index.size(), 2);
  EXPECT_EQ(index.quad(0).vertex, (std::array<int, 4>{0, 1, 3, 2}));
  EXPECT_NEAR(index.quad(0).ratio_main, 0.3, 1e-12);
  EXPECT_NEAR(index.quad(0).ratio_other, 399.0 / 999.0, 1e-12);
  EXPECT_EQ(index.quad(1).vertex, (std::array<int, 4>{3, 2, 0, 1}));
  EXPECT_NEAR(index.quad(1).main_px, 999.0, 1e-9);
}

// The length window: a quad 30 % larger than any allowed focal error is not returned.
TEST(ReferenceQuadIndex, LengthWindowFollowsFocalTolerance) {
  ReferenceQuadIndex index(0.01, 0.1);
  index.AddTier({kQuad.begin(), kQuad.end()}, 0, 4, WideLimits());
  auto f = MakeQuadFeature(kQuad, {0, 1, 2, 3});
  ASSERT_TRUE(f);
  std::vector<QuadCandidate> out;
  f->main_px = 10 * 1.09;  // inside +-10 %
  index.Query(*f, 0.005, 0, out);
  EXPECT_EQ(out.size(), 1u);
  out.clear();
  f->main_px = 10 * 1.3;
  index.Query(*f, 0.005, 0, out);
  EXPECT_TRUE(out.empty());
}

}  // namespace
}  // namespace skyreg::identify_internal
