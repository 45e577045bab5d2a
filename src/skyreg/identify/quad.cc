#include "skyreg/identify/quad.h"

#include <algorithm>
#include <cmath>

#include "skyreg/util/error.h"

namespace skyreg::identify_internal {
namespace {

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

int Orientation(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  return Cross(b - a, c - a) >= 0 ? 1 : -1;
}

// Relative length margin on the focal window: centroid noise and the projective difference
// between the two gnomonic maps (< 0.5 % for tangent points a few degrees apart).
constexpr double kLengthSlack = 0.005;

}  // namespace

std::optional<QuadFeature> MakeQuadFeature(const std::array<Eigen::Vector2d, 4>& p,
                                           const std::array<int, 4>& id) {
  // The three ways to split four points into two segments.
  static constexpr int kPairings[3][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}};
  for (const auto& pr : kPairings) {
    const Eigen::Vector2d& pi = p[pr[0]];
    const Eigen::Vector2d d1 = p[pr[1]] - pi;
    const Eigen::Vector2d& pk = p[pr[2]];
    const Eigen::Vector2d d2 = p[pr[3]] - pk;
    const double n1 = d1.norm(), n2 = d2.norm();
    const double denom = Cross(d1, d2);
    if (n1 <= 0 || n2 <= 0 || std::abs(denom) <= 1e-12 * n1 * n2) continue;
    // pi + t d1 = pk + s d2.
    const double t = Cross(pk - pi, d2) / denom;
    const double s = Cross(pk - pi, d1) / denom;
    if (!(t > 0 && t < 1 && s > 0 && s < 1)) continue;
    // Segment 1 = (pr0, pr1) at parameter t, segment 2 = (pr2, pr3) at s. Main = longer.
    int a = pr[0], b = pr[1], c = pr[2], d = pr[3];
    double ta = t, sc = s, la = n1, lc = n2;
    if (n2 > n1) {
      std::swap(a, c);
      std::swap(b, d);
      std::swap(ta, sc);
      std::swap(la, lc);
    }
    if (ta > 0.5) {
      std::swap(a, b);
      ta = 1 - ta;
    }
    if (sc > 0.5) {
      std::swap(c, d);
      sc = 1 - sc;
    }
    QuadFeature f;
    f.vertex = {id[a], id[b], id[c], id[d]};
    f.ratio_main = ta;
    f.ratio_other = sc;
    f.main_px = la;
    f.other_px = lc;
    f.crossing_sine = std::abs(denom) / (n1 * n2);
    f.orientation = Orientation(p[a], p[b], p[c]);
    return f;
  }
  return std::nullopt;
}

double QuadScore(const QuadFeature& observed, const QuadFeature& reference, double lambda1) {
  const double dx_percent = 100.0 * std::abs(std::log(observed.main_px / reference.main_px));
  return std::abs(observed.ratio_main - reference.ratio_main) +
         std::abs(observed.ratio_other - reference.ratio_other) + lambda1 * dx_percent;
}

std::vector<QuadFeature> ObservedQuads(const std::vector<Eigen::Vector2d>& uv,
                                       int k_prev,
                                       int k,
                                       const ObservedQuadLimits& limits) {
  std::vector<QuadFeature> quads;
  k = std::min<int>(k, static_cast<int>(uv.size()));
  for (int i3 = std::max(3, k_prev); i3 < k; ++i3) {  // i3 = the faintest star, new in tier
    for (int i0 = 0; i0 < i3; ++i0) {
      for (int i1 = i0 + 1; i1 < i3; ++i1) {
        for (int i2 = i1 + 1; i2 < i3; ++i2) {
          auto f = MakeQuadFeature({uv[i0], uv[i1], uv[i2], uv[i3]}, {i0, i1, i2, i3});
          if (!f) continue;
          if (f->main_px < limits.min_main_px || f->ratio_main < limits.min_ratio ||
              f->ratio_other < limits.min_ratio ||
              f->other_px < limits.min_other_fraction * f->main_px ||
              f->crossing_sine < limits.min_crossing_sine) {
            continue;
          }
          const Eigen::Vector2d crossing =
              uv[f->vertex[0]] + f->ratio_main * (uv[f->vertex[1]] - uv[f->vertex[0]]);
          if ((crossing - limits.centre).norm() > limits.max_crossing_radius_px) continue;
          quads.push_back(*f);
        }
      }
    }
  }
  std::stable_sort(quads.begin(), quads.end(), [](const QuadFeature& x, const QuadFeature& y) {
    return x.main_px > y.main_px;
  });
  return quads;
}

ReferenceQuadIndex::ReferenceQuadIndex(double ratio_tolerance, double focal_tolerance)
    : ratio_tolerance_(ratio_tolerance) {
  SKYREG_CHECK(ratio_tolerance > 0 && focal_tolerance >= 0 && focal_tolerance < 1,
               "ratio_tolerance " << ratio_tolerance << ", focal_tolerance " << focal_tolerance);
  // ln L_obs - ln L_ref = ln(f_true / f_nominal) in [ln(1 - ft), ln(1 + ft)].
  const double lo = std::log(1 - focal_tolerance), hi = std::log(1 + focal_tolerance);
  log_center_ = 0.5 * (lo + hi);
  log_half_width_ = 0.5 * (hi - lo) + kLengthSlack;
  length_axis_scale_ = ratio_tolerance_ / log_half_width_;
}

std::array<double, 3> ReferenceQuadIndex::Key(double ratio_main,
                                              double ratio_other,
                                              double main_px) const {
  return {ratio_main, ratio_other, length_axis_scale_ * std::log(main_px)};
}

void ReferenceQuadIndex::AddTier(const std::vector<Eigen::Vector2d>& uv,
                                 int m_prev,
                                 int m,
                                 const Limits& limits) {
  m = std::min<int>(m, static_cast<int>(uv.size()));
  const int first_quad = size();
  // Rough upper bound of the new quads (a third of all 4-subsets are convex with a crossing in
  // range), to avoid repeated reallocation.
  const double subsets = double(m) * (m - 1) * (m - 2) * (m - 3) / 24.0;
  quads_.reserve(quads_.size() + static_cast<size_t>(std::min(subsets / 3, 2e6)));
  const double amb = ratio_tolerance_;  // ambiguity band for the labelling choices
  const double max_extent2 = limits.max_extent_px * limits.max_extent_px;
  const double max_crossing2 = limits.max_crossing_radius_px * limits.max_crossing_radius_px;
  struct Side {
    int star;
    double along;     // coordinate along a->b from a
    double distance;  // unsigned distance from the line ab
  };
  std::vector<Side> left, right;
  auto emit = [&](int a, int b, double t, int c, int d, double s, double lab, double lcd) {
    // Canonical labels, plus the other labelling when a choice is within the ambiguity band.
    const int n_ab = std::abs(t - 0.5) < amb ? 2 : 1;
    const int n_cd = std::abs(s - 0.5) < amb ? 2 : 1;
    if (t > 0.5) {
      std::swap(a, b);
      t = 1 - t;
    }
    if (s > 0.5) {
      std::swap(c, d);
      s = 1 - s;
    }
    for (int i = 0; i < n_ab; ++i) {
      for (int j = 0; j < n_cd; ++j) {
        QuadFeature f;
        const int A = i ? b : a, B = i ? a : b, C = j ? d : c, D = j ? c : d;
        f.vertex = {A, B, C, D};
        f.ratio_main = i ? 1 - t : t;
        f.ratio_other = j ? 1 - s : s;
        f.main_px = lab;
        f.other_px = lcd;
        f.orientation = Orientation(uv[A], uv[B], uv[C]);
        const Eigen::Vector2d d1 = uv[B] - uv[A], d2 = uv[D] - uv[C];
        f.crossing_sine = std::abs(Cross(d1, d2)) / (lab * lcd);
        quads_.push_back(f);
      }
    }
  };
  for (int a = 0; a < m; ++a) {
    for (int b = a + 1; b < m; ++b) {
      const Eigen::Vector2d ab = uv[b] - uv[a];
      const double lab = ab.norm();
      if (lab < limits.min_main_px || lab > limits.max_main_px) continue;
      const Eigen::Vector2d dir = ab / lab;
      left.clear();
      right.clear();
      for (int c = 0; c < m; ++c) {
        if (c == a || c == b) continue;
        const Eigen::Vector2d ac = uv[c] - uv[a];
        if (ac.squaredNorm() > max_extent2 || (uv[c] - uv[b]).squaredNorm() > max_extent2) continue;
        const double along = dir.dot(ac);
        const double side = Cross(dir, ac);
        if (side > 0) left.push_back({c, along, side});
        if (side < 0) right.push_back({c, along, -side});
      }
      for (const Side& sc : left) {
        for (const Side& sd : right) {
          if (std::max({a, b, sc.star, sd.star}) < m_prev) continue;  // in an earlier tier
          // Where cd crosses the line ab, as a fraction of ab, and of cd from c.
          const double s = sc.distance / (sc.distance + sd.distance);
          const double t = (sc.along + s * (sd.along - sc.along)) / lab;
          if (t < limits.min_ratio || t > 1 - limits.min_ratio) continue;
          if (s < limits.min_ratio || s > 1 - limits.min_ratio) continue;
          if ((uv[a] + t * ab - limits.centre).squaredNorm() > max_crossing2) continue;
          const double lcd = (uv[sd.star] - uv[sc.star]).norm();
          // ab must be the main (longer) diagonal, or within the ambiguity band of it.
          if (lcd > lab * (1 + amb)) continue;
          emit(a, b, t, sc.star, sd.star, s, lab, lcd);
        }
      }
    }
  }
  Tier tier;
  tier.first_quad = first_quad;
  std::vector<std::array<double, 3>> keys;
  keys.reserve(quads_.size() - first_quad);
  for (int i = first_quad; i < size(); ++i) {
    keys.push_back(Key(quads_[i].ratio_main, quads_[i].ratio_other, quads_[i].main_px));
  }
  tier.grid.Build(std::move(keys), 2 * ratio_tolerance_);
  tiers_.push_back(std::move(tier));
}

void ReferenceQuadIndex::KeyGrid::Build(std::vector<std::array<double, 3>> points,
                                        double min_cell) {
  keys = std::move(points);
  const size_t n = keys.size();
  std::array<double, 3> lo{}, hi{};
  for (int d = 0; d < 3; ++d) {
    lo[d] = n ? keys[0][d] : 0.0;
    hi[d] = lo[d];
  }
  for (const auto& k : keys) {
    for (int d = 0; d < 3; ++d) {
      SKYREG_CHECK(std::isfinite(k[d]), "non-finite quad key");
      lo[d] = std::min(lo[d], k[d]);
      hi[d] = std::max(hi[d], k[d]);
    }
  }
  // Cells of min_cell, grown when they would far outnumber the points (a sparse tier).
  double cell = min_cell;
  for (int grow = 0; grow < 100; ++grow) {
    double total = 1;
    for (int d = 0; d < 3; ++d) total *= std::floor((hi[d] - lo[d]) / cell) + 1;
    if (total <= 4.0 * static_cast<double>(n) + 64) break;
    cell *= 1.5;
  }
  origin = lo;
  inv_cell = 1.0 / cell;
  size_t total = 1;
  for (int d = 0; d < 3; ++d) {
    cells[d] = static_cast<int>(std::floor((hi[d] - lo[d]) * inv_cell)) + 1;
    total *= static_cast<size_t>(cells[d]);
  }
  auto cell_of = [&](const std::array<double, 3>& k) {
    size_t index = 0;
    for (int d = 0; d < 3; ++d) {
      const int c = std::clamp(static_cast<int>((k[d] - origin[d]) * inv_cell), 0, cells[d] - 1);
      index = index * static_cast<size_t>(cells[d]) + static_cast<size_t>(c);
    }
    return index;
  };
  start.assign(total + 1, 0);
  for (const auto& k : keys) ++start[cell_of(k) + 1];
  for (size_t c = 0; c < total; ++c) start[c + 1] += start[c];
  order.resize(n);
  std::vector<uint32_t> fill(start.begin(), start.end() - 1);
  for (size_t i = 0; i < n; ++i) order[fill[cell_of(keys[i])]++] = static_cast<uint32_t>(i);
}

void ReferenceQuadIndex::KeyGrid::Box(const std::array<double, 3>& key, double half_width,
                                      std::vector<uint32_t>& out) const {
  if (keys.empty()) return;
  std::array<int, 3> c0{}, c1{};
  for (int d = 0; d < 3; ++d) {
    const double a = std::floor((key[d] - half_width - origin[d]) * inv_cell);
    const double b = std::floor((key[d] + half_width - origin[d]) * inv_cell);
    if (b < 0 || a > cells[d] - 1) return;  // the box misses the grid on this axis
    c0[d] = static_cast<int>(std::max(a, 0.0));
    c1[d] = static_cast<int>(std::min(b, double(cells[d] - 1)));
  }
  for (int x = c0[0]; x <= c1[0]; ++x) {
    for (int y = c0[1]; y <= c1[1]; ++y) {
      for (int z = c0[2]; z <= c1[2]; ++z) {
        const size_t c = (static_cast<size_t>(x) * cells[1] + y) * cells[2] + z;
        for (uint32_t j = start[c]; j < start[c + 1]; ++j) {
          const uint32_t i = order[j];
          const auto& k = keys[i];
          if (std::abs(k[0] - key[0]) <= half_width && std::abs(k[1] - key[1]) <= half_width &&
              std::abs(k[2] - key[2]) <= half_width) {
            out.push_back(i);
          }
        }
      }
    }
  }
}

void ReferenceQuadIndex::Query(const QuadFeature& observed,
                               double lambda1,
                               int first_tier,
                               std::vector<QuadCandidate>& out) const {
  const auto key =
      Key(observed.ratio_main, observed.ratio_other, observed.main_px * std::exp(-log_center_));
  for (int t = std::max(0, first_tier); t < tiers(); ++t) {
    const Tier& tier = tiers_[t];
    scratch_.clear();
    tier.grid.Box(key, ratio_tolerance_, scratch_);
    for (uint32_t i : scratch_) {
      const int q = tier.first_quad + static_cast<int>(i);
      out.push_back({q, QuadScore(observed, quads_[q], lambda1)});
    }
  }
}

}  // namespace skyreg::identify_internal
