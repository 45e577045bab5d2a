#include "skyreg/night/sky_obstruction.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <vector>

#include "skyreg/predict/predicted_map.h"
#include "skyreg/sky/observed.h"
#include "skyreg/util/binomial.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {

void SkyObstructionOptions::Check() const {
  SKYREG_REQUIRE(cell_px == 0 || (cell_px >= 2 && cell_px <= 4096),
                 "sky obstruction: cell_px must be 0 (automatic) or in [2, 4096], got " << cell_px);
  SKYREG_REQUIRE(min_predicted >= 3, "sky obstruction: min_predicted must be >= 3, got " << min_predicted);
  SKYREG_REQUIRE(std::isfinite(max_chance_probability) && max_chance_probability > 0 && max_chance_probability < 0.5,
                 "sky obstruction: max_chance_probability must be in (0, 0.5), got " << max_chance_probability);
}

namespace {

constexpr double kBandDeg = 5.0;
constexpr double kClearElevationDeg = 30.0;
constexpr int kMinClearStars = 50;
// An obstructed cell finds at most this fraction of its band's rate.
constexpr double kObstructedRateFraction = 0.2;

struct Sighting {
  Eigen::Vector2d uv;
  double mag = 0;
  double el_deg = 0;
  bool found = false;
};

// The limiting magnitude of step 2: sightings sorted by magnitude, 0.5-mag bins from the
// brightest; the upper edge of the last bin (of at least 10 sightings) with a rate >= 0.5
// before the first below it. NaN when no bin qualifies.
double LimitingMagnitude(std::vector<Sighting> s) {
  std::sort(s.begin(), s.end(), [](const Sighting& a, const Sighting& b) { return a.mag < b.mag; });
  double limit = std::nan("");
  size_t i = 0;
  while (i < s.size()) {
    const double low = s[i].mag, high = low + 0.5;
    size_t n = 0, found = 0;
    size_t j = i;
    for (; j < s.size() && s[j].mag < high; ++j) {
      ++n;
      found += s[j].found;
    }
    if (n >= 10) {
      if (2 * found < n) break;
      limit = s[j - 1].mag;
    }
    i = j;
  }
  return limit;
}

}  // namespace

SkyObstruction LearnSkyObstruction(const NightResult& night, const Catalog& catalog,
                                   const SkyObstructionOptions& options) {
  options.Check();
  SkyObstruction out;
  if (!night.success || night.registration.cameras.empty()) {
    out.message = "not learned: the night was not calibrated (" + night.message + ")";
    return out;
  }
  const Intrinsics& camera = night.registration.cameras[0].intrinsics;
  const int width = camera.width, height = camera.height;
  out.cell_px = options.cell_px > 0 ? options.cell_px : std::max(8, std::min(width, height) / 32);
  out.cells_x = (width + out.cell_px - 1) / out.cell_px;
  out.cells_y = (height + out.cell_px - 1) / out.cell_px;

  // 1. Sightings: every predicted star of every solved frame above the horizon, in the image.
  std::vector<Sighting> sightings;
  for (size_t k = 0; k < night.registration.views.size(); ++k) {
    const RegisteredView& v = night.registration.views[k];
    if (!v.solved) continue;
    const ObservedFrame frame(SiteOf(night.rig), UtcOf(night.rig.exposures[v.exposure_index]), WeatherOf(night.rig),
                              EarthOrientationOf(night.rig));
    std::set<uint32_t> found;
    for (const SolvedStar& s : v.solve.stars) {
      if (!s.outlier) found.insert(s.catalog_index);
    }
    PredictedMapOptions map_options;
    map_options.margin_deg = 0;
    const PredictedMap map = PredictStarMap(catalog, frame, v.model.intrinsics, v.model.cam_from_enu, map_options);
    for (const PredictedStar& p : map.stars) {
      if (!p.in_image || p.el_rad <= 0 || !v.model.intrinsics.IsInImage(p.uv_px)) continue;
      sightings.push_back({p.uv_px, p.mag, p.el_rad * kRadToDeg, found.count(p.catalog_index) > 0});
    }
  }
  // 2. The limiting magnitude.
  std::vector<Sighting> clear;
  for (const Sighting& s : sightings) {
    if (s.el_deg >= kClearElevationDeg) clear.push_back(s);
  }
  out.limit_mag = LimitingMagnitude(static_cast<int>(clear.size()) >= kMinClearStars ? clear : sightings);
  if (!std::isfinite(out.limit_mag)) {
    out.message = "not learned: too few stars identified to set a limiting magnitude";
    return out;
  }
  // 3. Counts per cell.
  const size_t n_cells = static_cast<size_t>(out.cells_x) * out.cells_y;
  std::vector<int> predicted(n_cells, 0), identified(n_cells, 0);
  std::vector<double> el_sum(n_cells, 0.0);
  for (const Sighting& s : sightings) {
    if (s.mag > out.limit_mag) continue;
    const int cx = std::clamp(static_cast<int>(std::floor((s.uv.x() + 0.5) / out.cell_px)), 0, out.cells_x - 1);
    const int cy = std::clamp(static_cast<int>(std::floor((s.uv.y() + 0.5) / out.cell_px)), 0, out.cells_y - 1);
    const size_t c = static_cast<size_t>(cy) * out.cells_x + cx;
    ++predicted[c];
    identified[c] += s.found;
    el_sum[c] += s.el_deg;
    ++out.predicted;
    out.identified += s.found;
  }
  // 4. Each judged cell against its elevation band's upper-quartile rate.
  const int n_bands = static_cast<int>(std::ceil(90.0 / kBandDeg));
  auto band_of = [&](size_t c) {
    return std::clamp(static_cast<int>(el_sum[c] / predicted[c] / kBandDeg), 0, n_bands - 1);
  };
  std::vector<std::vector<double>> band_rates(n_bands);
  for (size_t c = 0; c < n_cells; ++c) {
    if (predicted[c] >= options.min_predicted) {
      band_rates[band_of(c)].push_back(static_cast<double>(identified[c]) / predicted[c]);
    }
  }
  // A band's rate: pooled over its judged cells at or above the band's median rate (the clear
  // ones; obstacles covering much of a band do not lower it), held below 1 by one miss more
  // (a band where every star was found must not make one miss impossible).
  std::vector<double> band_rate(n_bands, std::nan(""));
  {
    std::vector<std::vector<size_t>> band_cells(n_bands);
    for (size_t c = 0; c < n_cells; ++c) {
      if (predicted[c] >= options.min_predicted) band_cells[band_of(c)].push_back(c);
    }
    for (int b = n_bands - 1; b >= 0; --b) {
      std::vector<size_t>& cells = band_cells[b];
      if (cells.size() >= 4) {
        auto rate_of = [&](size_t c) { return static_cast<double>(identified[c]) / predicted[c]; };
        std::vector<double> rates;
        for (size_t c : cells) rates.push_back(rate_of(c));
        const size_t mid = rates.size() / 2;
        std::nth_element(rates.begin(), rates.begin() + mid, rates.end());
        const double median = rates[mid];
        double n = 0, found = 0;
        for (size_t c : cells) {
          if (rate_of(c) >= median) {
            n += predicted[c];
            found += identified[c];
          }
        }
        band_rate[b] = found / (n + 1.0);
      } else if (b + 1 < n_bands) {
        band_rate[b] = band_rate[b + 1];  // too few cells: the band above's
      }
    }
  }
  const double max_log_odds = -std::log(options.max_chance_probability);
  std::vector<uint8_t> cell_sky(n_cells, 1);
  for (size_t c = 0; c < n_cells; ++c) {
    if (predicted[c] < options.min_predicted) continue;
    ++out.cells_judged;
    const double rate = band_rate[band_of(c)];
    if (!(rate > 0)) continue;
    // An obstacle hides (nearly) every star: the cell's rate is a small fraction of the band's,
    // and finding so few is improbable at the band's rate (the two together: identification
    // rates vary from cell to cell more than a binomial does, with crowding and bright stars).
    // -ln P(X <= found | n, rate) = -ln P(n - X >= n - found | n, 1 - rate).
    const bool few = identified[c] <= kObstructedRateFraction * rate * predicted[c];
    const double log_odds =
        BinomialTailLogOdds(predicted[c], predicted[c] - identified[c], 1.0 - rate);
    if (few && log_odds > max_log_odds) {
      cell_sky[c] = 0;
      ++out.cells_obstructed;
    }
  }
  // Cells with too few stars to judge alone, none of them found, among obstructed neighbours
  // (at least 3 of the 8) are the same obstacle's (two sweeps: a tree line's cells with 3-7
  // predicted stars over a short night).
  for (int sweep = 0; sweep < 2; ++sweep) {
    std::vector<uint8_t> next = cell_sky;
    for (int cy = 0; cy < out.cells_y; ++cy) {
      for (int cx = 0; cx < out.cells_x; ++cx) {
        const size_t c = static_cast<size_t>(cy) * out.cells_x + cx;
        if (!cell_sky[c] || predicted[c] >= options.min_predicted || predicted[c] == 0 || identified[c] > 0) continue;
        int blocked = 0;
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            const int x = cx + dx, y = cy + dy;
            if ((dx || dy) && x >= 0 && y >= 0 && x < out.cells_x && y < out.cells_y &&
                !cell_sky[static_cast<size_t>(y) * out.cells_x + x]) {
              ++blocked;
            }
          }
        }
        if (blocked >= 3) {
          next[c] = 0;
          ++out.cells_filled;
        }
      }
    }
    cell_sky = std::move(next);
  }
  // 5. Cells looking below the astronomical horizon (through the first solved frame's
  // attitude: the camera is fixed).
  std::vector<uint8_t> below_horizon(n_cells, 0);
  const CameraModel* model = nullptr;
  for (size_t k = 0; k < night.registration.views.size() && model == nullptr; ++k) model = night.FrameModel(k);
  if (model != nullptr) {
    const Eigen::Matrix3d enu_from_cam = model->cam_from_enu.conjugate().toRotationMatrix();
    for (int cy = 0; cy < out.cells_y; ++cy) {
      for (int cx = 0; cx < out.cells_x; ++cx) {
        const size_t c = static_cast<size_t>(cy) * out.cells_x + cx;
        const Eigen::Vector2d centre(std::min(width - 1.0, (cx + 0.5) * out.cell_px - 0.5),
                                     std::min(height - 1.0, (cy + 0.5) * out.cell_px - 0.5));
        const Eigen::Vector3d ray = model->intrinsics.CamFromImg(centre);
        if (ray.allFinite() && (enu_from_cam * ray.normalized()).z() < 0 && cell_sky[c]) {
          cell_sky[c] = 0;
          below_horizon[c] = 1;
          ++out.cells_below_horizon;
        }
      }
    }
  }
  out.cell_state.assign(n_cells, 0);
  for (size_t c = 0; c < n_cells; ++c) {
    if (!cell_sky[c]) out.cell_state[c] = below_horizon[c] ? 2 : 1;
  }
  out.cell_predicted = predicted;
  out.cell_identified = identified;
  out.mask.width = width;
  out.mask.height = height;
  out.mask.sky.resize(static_cast<size_t>(width) * height);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const uint8_t sky = cell_sky[static_cast<size_t>(v / out.cell_px) * out.cells_x + u / out.cell_px];
      out.mask.sky[static_cast<size_t>(v) * width + u] = sky;
      out.mask.masked_px += sky == 0;
    }
  }
  out.learned = true;
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(1);
  os << out.cells_obstructed << " of " << out.cells_judged << " judged cells of " << out.cell_px
     << " px obstructed and " << out.cells_filled << " more among them (stars to mag " << out.limit_mag << ": "
     << out.identified << " of " << out.predicted << " identified), " << out.cells_below_horizon << " below the horizon; " << 100.0 * out.mask.MaskedFraction()
     << " % of the frame masked";
  out.message = os.str();
  return out;
}

}  // namespace skyreg
