// skyreg/detect/centroid_list.cc: a star list given as centroids (see the header).
#include "skyreg/detect/centroid_list.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "skyreg/util/error.h"

namespace skyreg {

DetectionResult DetectionFromCentroids(const CentroidList& list, const std::string& what) {
  const size_t n = list.u_px.size();
  SKYREG_REQUIRE(list.v_px.size() == n, what << ": " << n << " u (x) values but " << list.v_px.size()
                                             << " v (y) values");
  SKYREG_REQUIRE(n >= 1 && n <= kMaxCentroids,
                 what << ": expected 1.." << kMaxCentroids << " centroids, got " << n);
  SKYREG_REQUIRE(list.flux.empty() || list.flux.size() == n,
                 what << ": " << list.flux.size() << " fluxes for " << n << " centroids");
  SKYREG_REQUIRE(list.width >= 1 && list.width <= 1000000 && list.height >= 1 && list.height <= 1000000,
                 what << ": the image size must be 1..1000000 pixels each way, got " << list.width << " x "
                      << list.height);
  SKYREG_REQUIRE(std::isfinite(list.position_sigma_px) && list.position_sigma_px > 0,
                 what << ": the centroid sigma must be a positive number of pixels");
  for (size_t i = 0; i < n; ++i) {
    const double u = list.u_px[i], v = list.v_px[i];
    SKYREG_REQUIRE(std::isfinite(u) && std::isfinite(v), what << ": centroid " << i << " is not finite");
    SKYREG_REQUIRE(u >= -0.5 && v >= -0.5 && u <= list.width - 0.5 && v <= list.height - 0.5,
                   what << ": centroid " << i << " (" << u << ", " << v << ") is outside the " << list.width << " x "
                        << list.height << " image (pixel centres 0.." << list.width - 1 << ", 0.."
                        << list.height - 1 << ": docs/conventions.md)");
    SKYREG_REQUIRE(list.flux.empty() || std::isfinite(list.flux[i]), what << ": flux " << i << " is not finite");
  }
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  if (!list.flux.empty()) {
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return list.flux[a] > list.flux[b]; });
  }
  DetectionResult out;
  out.stars.reserve(n);
  for (size_t rank = 0; rank < n; ++rank) {
    const size_t i = order[rank];
    DetectedStar d;
    d.u_px = list.u_px[i];
    d.v_px = list.v_px[i];
    d.position_sigma_px = list.position_sigma_px;
    // The order is the brightness order the solver uses; without fluxes, the rank stands in.
    d.flux_adu = list.flux.empty() ? static_cast<double>(n - rank) : list.flux[i];
    d.snr = 100;
    d.detection_sigma = 100;
    out.stars.push_back(d);
  }
  out.summary.width = list.width;
  out.summary.height = list.height;
  out.summary.stars = static_cast<int>(n);
  return out;
}

}  // namespace skyreg
