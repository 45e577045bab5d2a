// skyreg/identify/quad.h: quadrilateral features of four stars and the reference quad index
// (internal header of identify; Zhang et al. 2017, eq. 17 and 22; PAPER.md steps 3-4).
//
// Four stars in convex position have exactly one pair of crossing "diagonals". With E their
// crossing point, the simple ratio of three collinear points (eq. 17)
//   cross = |P_i E| / |P_i P_j|
// is invariant under every affine map of the plane, so under rotation, scale, shift and
// reflection of the image. The features of a quad are the two ratios and the length of the
// main diagonal (the longer one).
//
// Canonical vertex order (the paper leaves it open, PAPER.md "Vertex labelling"):
//   A B = main diagonal, A the end NEARER the crossing (ratio_main = |AE|/|AB| <= 0.5);
//   C D = other diagonal, C the end nearer the crossing (ratio_other = |CE|/|CD| <= 0.5).
// The rule uses distances only, so it is invariant under rotation, scale AND reflection: a
// mirrored image gives the same labels, and the orientation sign of (A, B, C) tells the parity.
// Where a choice is within noise of a tie (a ratio near 0.5, two diagonals of nearly equal
// length) the reference index also stores the other labelling, so the observed quad finds its
// counterpart whichever way noise tipped it.
//
// Eq. 22 score: |ratio_main(P) - ratio_main(W)| + |ratio_other(P) - ratio_other(W)|
//   + lambda1 * |dx(P) - dx(W)|,
// with dx = 100 ln(main diagonal), i.e. the length difference in PERCENT. Units: the paper
// gives lambda1 = 0.005 without a unit; per pixel it would make a 2 % focal error on a
// 4000 px diagonal cost 0.4, swamping ratio differences of ~1e-3 and ranking by length alone;
// per percent the paper's +-2 % focal envelope costs at most 0.01, the size of the ratio
// tolerance, so the length term ranks candidates without overriding the invariant ratios. It
// is also independent of the image size and the focal-length units.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>


namespace skyreg::identify_internal {

struct QuadFeature {
  std::array<int, 4> vertex = {-1, -1, -1, -1};  // A B C D, caller's ids
  double ratio_main = 0;                         // |AE| / |AB|
  double ratio_other = 0;                        // |CE| / |CD|
  double main_px = 0;                            // |AB|
  double other_px = 0;                           // |CD|
  double crossing_sine = 0;                      // |sin| of the angle between the diagonals
  int orientation = 0;                           // sign of (B - A) x (C - A): +1 or -1
};

// Features of the four points p[0..3] with ids id[0..3]; nullopt when no two of the six
// segments cross (one point inside the triangle of the others) or the points are degenerate.
std::optional<QuadFeature> MakeQuadFeature(const std::array<Eigen::Vector2d, 4>& p,
                                           const std::array<int, 4>& id);

// Eq. 22 (see the top comment for the unit of the length term).
double QuadScore(const QuadFeature& observed, const QuadFeature& reference, double lambda1);

// Quality limits for the observed quads that are queried.
struct ObservedQuadLimits {
  double min_main_px = 0;           // shorter main diagonals are skipped
  double min_ratio = 0.03;          // both ratios at least this (else nearly a triangle)
  double min_other_fraction = 0.2;  // |CD| >= this * |AB| (else ratio_other is noisy)
  double min_crossing_sine = 0.2;   // diagonals not nearly parallel (else E is noisy)
  // The crossing E within this distance of `centre` (the paper prefers crossings near the
  // image centre: there its offset approximates the principal-point offset, section 2.2).
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double max_crossing_radius_px = std::numeric_limits<double>::infinity();
};

// Quads of the stars uv[0..k) (ids = positions in uv, which the caller orders brightest first)
// that contain at least one star of [k_prev, k), pass `limits`, sorted by main diagonal
// length, longest first (the paper's choice, step 3).
std::vector<QuadFeature> ObservedQuads(const std::vector<Eigen::Vector2d>& uv,
                                       int k_prev,
                                       int k,
                                       const ObservedQuadLimits& limits);

// One candidate reference quad for an observed quad.
struct QuadCandidate {
  int reference_quad = -1;  // index into ReferenceQuadIndex::quad()
  double score = 0;         // eq. 22
};

// The reference quads of the brightest reference stars, added tier by tier, searchable by
// features through a bucket grid over (ratio_main, ratio_other, k ln main_px), the third axis
// scaled so that the focal-length window has the same half-width as the ratio tolerance.
class ReferenceQuadIndex {
 public:
  struct Limits {
    double min_main_px = 0;  // main-diagonal window, reference pixels
    double max_main_px = 0;
    double max_extent_px = 0;  // no two vertices further apart (the quad must fit the image)
    double min_ratio = 0;      // both ratios at least this
    // The crossing within this distance of `centre` (where observed crossings can land given
    // the pointing tolerance).
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    double max_crossing_radius_px = std::numeric_limits<double>::infinity();
  };

  // ratio_tolerance: per-ratio tolerance (also the labelling-ambiguity band); focal_tolerance:
  // |f_true / f_nominal - 1| allowed.
  ReferenceQuadIndex(double ratio_tolerance, double focal_tolerance);

  // Adds, as a new tier, the quads of stars uv[0..m) with at least one star in [m_prev, m).
  void AddTier(const std::vector<Eigen::Vector2d>& uv, int m_prev, int m, const Limits& limits);

  // Reference quads whose features are within tolerance of `observed`, from tiers >=
  // first_tier, appended to `out` (unsorted) with their eq. 22 score.
  void Query(const QuadFeature& observed,
             double lambda1,
             int first_tier,
             std::vector<QuadCandidate>& out) const;

  const QuadFeature& quad(int i) const { return quads_[i]; }
  int size() const { return static_cast<int>(quads_.size()); }
  int tiers() const { return static_cast<int>(tiers_.size()); }

 private:
  // A tier's keys bucketed on a regular grid whose cells are at least twice the query
  // half-width, so a query box meets at most 2 x 2 x 2 cells. Built by one counting sort (O(n);
  // a k-d tree build was a third of an identification with a wide prior, ~60k quads per frame).
  struct KeyGrid {
    std::array<double, 3> origin{};
    std::array<int, 3> cells{};
    double inv_cell = 1;
    std::vector<uint32_t> start;                // per cell: first entry in `order`; size cells + 1
    std::vector<uint32_t> order;                // point indices sorted by cell
    std::vector<std::array<double, 3>> keys;    // by point index
    void Build(std::vector<std::array<double, 3>> points, double min_cell);
    // Point indices whose key is within half_width of `key` on every axis, appended to out.
    void Box(const std::array<double, 3>& key, double half_width, std::vector<uint32_t>& out) const;
  };
  struct Tier {
    int first_quad = 0;  // quads_[first_quad + i] is point i of the grid
    KeyGrid grid;
  };
  std::array<double, 3> Key(double ratio_main, double ratio_other, double main_px) const;

  double ratio_tolerance_;
  double log_center_;      // centre of ln(f_true / f_nominal) window
  double log_half_width_;  // its half width
  double length_axis_scale_;
  std::vector<QuadFeature> quads_;
  std::vector<Tier> tiers_;
  mutable std::vector<uint32_t> scratch_;
};

}  // namespace skyreg::identify_internal
