// skyreg/detect/centroid_list.h: a star list given as centroids, as the solver takes it.
//
// What tetra3 and cedar-solve users pass (a numpy array of centroids), what an astrometry.net
// .xyls / .axy table holds (dropin/star_table.h) and what skyreg serve's url_upload receives:
// positions only, brightest first or with fluxes. They become the DetectionResult the solver
// takes (solve.h SolveDetections), each star with a nominal centroid sigma (weights only: the
// calibration measures the real scatter) and no shape flags (nothing to judge a shape from).
// Pixels are skyreg's (docs/conventions.md: the centre of the first pixel is (0, 0)); a FITS
// table's 1-based X, Y are converted by its reader.
// Failure: InputError naming `what`, the star and what was expected.
#pragma once

#include <string>
#include <vector>

#include "skyreg/detect/detect.h"

namespace skyreg {

struct CentroidList {
  std::vector<double> u_px, v_px;  // centroids, conventions.md pixels
  // Optional: one per star, larger = brighter; the stars are then ordered by it (stable).
  // Empty: the given order is the brightness order.
  std::vector<double> flux;
  int width = 0, height = 0;       // the image the centroids came from, pixels
  double position_sigma_px = 0.1;  // nominal centroid error per axis
};

// At most this many stars (a frame of a few thousand is plenty for a solve).
inline constexpr size_t kMaxCentroids = 1000000;

// Checks the list (1..kMaxCentroids finite centroids inside the image, within half a pixel of
// its edge; matching flux; a size of 1..1e6 px; a positive sigma) and returns it as a
// detection, brightest first.
DetectionResult DetectionFromCentroids(const CentroidList& list, const std::string& what);

}  // namespace skyreg
