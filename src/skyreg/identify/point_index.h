// skyreg/identify/point_index.h: a small owning wrapper around a nanoflann k-d tree over
// fixed-dimension points (internal header of identify). Queries share a scratch buffer:
// one PointIndex must not be queried from two threads at once.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <nanoflann.hpp>
#include <utility>
#include <vector>

namespace skyreg::identify_internal {

template <int kDim>
class PointIndex {
 public:
  using Point = std::array<double, kDim>;

  PointIndex() = default;

  // (Re)builds the tree over `points`; indices returned by queries are into this vector.
  // Larger leaves build faster and query slower: use small leaves for many queries, large ones
  // for a big index queried a few hundred times.
  void Build(std::vector<Point> points, int leaf_size = 16) {
    tree_.reset();
    cloud_ = std::make_unique<Cloud>();
    cloud_->points = std::move(points);
    if (!cloud_->points.empty()) {
      tree_ = std::make_unique<Tree>(
          kDim, *cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(leaf_size));
    }
  }

  int size() const { return cloud_ ? static_cast<int>(cloud_->points.size()) : 0; }
  const Point& point(int i) const { return cloud_->points[i]; }

  // All points within Euclidean distance `radius` of `query` (unsorted), appended to `out`.
  void RadiusSearch(const Point& query, double radius, std::vector<uint32_t>& out) const {
    if (!tree_) return;
    matches_.clear();
    tree_->radiusSearch(
        query.data(), radius * radius, matches_, nanoflann::SearchParams(32, 0, false));
    for (const auto& m : matches_) out.push_back(m.first);
  }

  // The nearest point within `radius` of `query` that `taken` (one flag per point) does not
  // mark; of equal distances the larger index (as a scan that keeps the last best would).
  // Returns its index, or -1 when there is none; *distance is Euclidean. The step of the
  // greedy matchings that take their stars one at a time (identify/verify.h
  // MatchOrder::kByReferenceMagnitude, blind's local check).
  int NearestFree(const Point& query, double radius, const std::vector<char>& taken, double* distance) const {
    if (!tree_) return -1;
    matches_.clear();
    tree_->radiusSearch(
        query.data(), radius * radius, matches_, nanoflann::SearchParams(32, 0, false));
    double best = radius * radius;
    int bi = -1;
    for (const auto& m : matches_) {
      const int i = static_cast<int>(m.first);
      if (taken[i]) continue;
      double d2 = 0;
      for (int k = 0; k < kDim; ++k) d2 += (cloud_->points[i][k] - query[k]) * (cloud_->points[i][k] - query[k]);
      if (d2 < best || (d2 == best && i > bi)) {
        best = d2;
        bi = i;
      }
    }
    if (bi >= 0) *distance = std::sqrt(best);
    return bi;
  }

  // Nearest point; returns false when the index is empty. `distance` is Euclidean.
  bool Nearest(const Point& query, int* index, double* distance) const {
    if (!tree_) return false;
    uint32_t i = 0;
    double d2 = 0;
    if (tree_->knnSearch(query.data(), 1, &i, &d2) == 0) return false;
    *index = static_cast<int>(i);
    *distance = std::sqrt(d2);
    return true;
  }

 private:
  struct Cloud {
    std::vector<Point> points;
    size_t kdtree_get_point_count() const { return points.size(); }
    double kdtree_get_pt(size_t i, size_t dim) const { return points[i][dim]; }
    template <class Bbox>
    bool kdtree_get_bbox(Bbox&) const {
      return false;
    }
  };
  using Tree = nanoflann::
      KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud, kDim, uint32_t>;
  std::unique_ptr<Cloud> cloud_;
  std::unique_ptr<Tree> tree_;
  mutable std::vector<std::pair<uint32_t, double>> matches_;  // scratch for RadiusSearch
};

}  // namespace skyreg::identify_internal
