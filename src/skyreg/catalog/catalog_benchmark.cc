// Catalogue benchmarks: the default catalogue from its mapped cache (target: a few ms), from the
// text source (no cache, for the ratio), and 5-degree cones (target < 1 ms) at several
// magnitude limits, against a peer: a nanoflann k-d tree radius search on unit vectors followed
// by the same magnitude filter and sort.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>

#include <nanoflann.hpp>

#include "skyreg/catalog/catalog.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

const Catalog& DefaultCatalog() {
  static const Catalog catalog = LoadDefaultCatalog();  // builds the cache if needed
  return catalog;
}

void BM_LoadDefaultFromCache(benchmark::State& state) {
  DefaultCatalog();
  for (auto _ : state) {
    Catalog c = LoadDefaultCatalog();
    if (c.Info().cache_status != "hit") state.SkipWithError("cache miss");
    benchmark::DoNotOptimize(c.size());
  }
}
BENCHMARK(BM_LoadDefaultFromCache)->Unit(benchmark::kMillisecond);

void BM_LoadDefaultFromText(benchmark::State& state) {
  for (auto _ : state) {
    Catalog c = LoadCatalog(DefaultCatalogPath(), CatalogFormat::kKStarsText);
    benchmark::DoNotOptimize(c.size());
  }
}
BENCHMARK(BM_LoadDefaultFromText)->Unit(benchmark::kMillisecond);

// Random cone centres, uniform on the sphere, fixed seed.
std::vector<std::pair<double, double>> Centres() {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<std::pair<double, double>> c(1024);
  for (auto& p : c) p = {kTwoPi * u(rng), std::asin(2 * u(rng) - 1)};
  return c;
}

void BM_Cone5Deg(benchmark::State& state) {
  const Catalog& catalog = DefaultCatalog();
  const double mag_max = state.range(0) == 0 ? 99.0 : static_cast<double>(state.range(0));
  const auto centres = Centres();
  size_t i = 0, found = 0;
  for (auto _ : state) {
    const auto& [ra, dec] = centres[i++ % centres.size()];
    auto cone = catalog.Cone(ra, dec, 5.0 * kDegToRad, mag_max);
    found += cone.size();
    benchmark::DoNotOptimize(cone.data());
  }
  state.counters["stars_per_cone"] = static_cast<double>(found) / state.iterations();
}
BENCHMARK(BM_Cone5Deg)->Arg(0)->Arg(8)->Arg(6)->Unit(benchmark::kMicrosecond);

struct UnitVectors {
  std::vector<double> xyz;
  size_t kdtree_get_point_count() const { return xyz.size() / 3; }
  double kdtree_get_pt(size_t i, size_t d) const { return xyz[3 * i + d]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<double, UnitVectors>, UnitVectors, 3>;

void BM_Cone5DegNanoflannPeer(benchmark::State& state) {
  const Catalog& catalog = DefaultCatalog();
  const double mag_max = state.range(0) == 0 ? 99.0 : static_cast<double>(state.range(0));
  UnitVectors points;
  for (const Star& s : catalog.ToVector()) {
    points.xyz.push_back(std::cos(s.dec_rad) * std::cos(s.ra_rad));
    points.xyz.push_back(std::cos(s.dec_rad) * std::sin(s.ra_rad));
    points.xyz.push_back(std::sin(s.dec_rad));
  }
  KdTree tree(3, points, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  tree.buildIndex();
  const double chord = 2 * std::sin(2.5 * kDegToRad);
  const auto centres = Centres();
  size_t i = 0, found = 0;
  for (auto _ : state) {
    const auto& [ra, dec] = centres[i++ % centres.size()];
    const double q[3] = {std::cos(dec) * std::cos(ra), std::cos(dec) * std::sin(ra), std::sin(dec)};
    std::vector<std::pair<uint32_t, double>> matches;
    tree.radiusSearch(q, chord * chord, matches, nanoflann::SearchParams(32, 0, false));
    std::vector<uint32_t> out;
    for (const auto& m : matches) {
      if (catalog[m.first].mag <= mag_max) {
        out.push_back(m.first);
      }
    }
    std::sort(out.begin(), out.end());
    found += out.size();
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["stars_per_cone"] = static_cast<double>(found) / state.iterations();
}
BENCHMARK(BM_Cone5DegNanoflannPeer)->Arg(0)->Arg(8)->Arg(6)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace skyreg
