#include "skyreg/detect/background.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "skyreg/detect/parallel.h"

namespace skyreg {
namespace {

using detect_internal::ParallelFor;

struct CellStats {
  float background = 0.0f;
  float rms = 0.0f;
  bool valid = false;
};

float Median(std::vector<float>& values) {
  const size_t k = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

// Median of data that may be integer-valued (ADU counts): when many values tie at the median,
// spread each tied value uniformly over [m - 1/2, m + 1/2] and interpolate, so the estimate
// moves smoothly instead of in whole ADU (a 1 ADU step would move the mode by 2.5 ADU).
double InterpolatedMedian(std::vector<float>& values) {
  const float m = Median(values);
  size_t below = 0, equal = 0;
  for (float v : values) {
    below += v < m;
    equal += v == m;
  }
  if (equal < 3) return m;
  const double half = 0.5 * static_cast<double>(values.size());
  return m - 0.5 + (half - static_cast<double>(below)) / static_cast<double>(equal);
}

// Sigma-clipped mode and rms of one cell (Bertin & Arnouts 1996, sec. 3.1): clip at
// +-clip_sigma about the median until the kept set stops changing, then
// mode = 2.5 median - 1.5 mean of the kept values. The clipping passes only compute sums; the
// median is taken once on all values (to centre the clip) and once on the final kept set.
CellStats ClipCell(std::vector<float>& values, size_t cell_pixels, double clip_sigma) {
  CellStats stats;
  if (values.size() < std::max<size_t>(8, cell_pixels / 2)) return stats;
  const double centre = InterpolatedMedian(values);
  double lo = -INFINITY, hi = INFINITY;
  double mean = 0.0, sigma = 0.0;
  size_t previous = 0, kept = 0;
  for (int iteration = 0; iteration < 10; ++iteration) {
    double sum = 0.0, sum2 = 0.0;
    kept = 0;
    for (float v : values) {
      if (v < lo || v > hi) continue;
      const double d = v - centre;
      sum += d;
      sum2 += d * d;
      ++kept;
    }
    if (kept < 8) return stats;
    const double n = static_cast<double>(kept);
    mean = centre + sum / n;
    sigma = std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)));
    if (kept == previous || sigma <= 0.0) break;
    previous = kept;
    lo = centre - clip_sigma * sigma;
    hi = centre + clip_sigma * sigma;
  }
  auto end = std::remove_if(values.begin(), values.end(), [&](float v) { return v < lo || v > hi; });
  values.erase(end, values.end());
  const double median = InterpolatedMedian(values);
  stats.valid = true;
  stats.rms = static_cast<float>(sigma);
  // Skewed (crowded) cells: the median is the safer estimate (SExtractor's rule).
  const bool skewed = sigma > 0.0 && std::abs(mean - median) > 0.3 * sigma;
  stats.background = static_cast<float>(skewed ? median : 2.5 * median - 1.5 * mean);
  return stats;
}

// Fills invalid cells with the mean of valid neighbours, growing outward.
void FillInvalid(std::vector<CellStats>& cells, int nx, int ny) {
  bool any_valid = std::any_of(cells.begin(), cells.end(), [](const CellStats& c) { return c.valid; });
  if (!any_valid) {
    for (CellStats& c : cells) c = {0.0f, 1.0f, true};
    return;
  }
  for (;;) {
    bool changed = false, missing = false;
    std::vector<CellStats> next = cells;
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        if (cells[j * nx + i].valid) continue;
        double b = 0.0, r = 0.0;
        int n = 0;
        for (int dj = -1; dj <= 1; ++dj) {
          for (int di = -1; di <= 1; ++di) {
            const int ii = i + di, jj = j + dj;
            if (ii < 0 || jj < 0 || ii >= nx || jj >= ny || !cells[jj * nx + ii].valid) continue;
            b += cells[jj * nx + ii].background;
            r += cells[jj * nx + ii].rms;
            ++n;
          }
        }
        if (n > 0) {
          next[j * nx + i] = {float(b / n), float(r / n), true};
          changed = true;
        } else {
          missing = true;
        }
      }
    }
    cells = std::move(next);
    if (!missing || !changed) break;
  }
}

std::vector<float> MedianFilter(const std::vector<float>& grid, int nx, int ny, int size) {
  if (size <= 1) return grid;
  const int half = size / 2;
  std::vector<float> out(grid.size());
  std::vector<float> window;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      // The window shrinks to stay symmetric about the cell near the borders, so a linear
      // gradient passes unchanged (a one-sided window would pull edge cells inward).
      const int hx = std::min({half, i, nx - 1 - i}), hy = std::min({half, j, ny - 1 - j});
      window.clear();
      for (int jj = j - hy; jj <= j + hy; ++jj)
        for (int ii = i - hx; ii <= i + hx; ++ii) window.push_back(grid[jj * nx + ii]);
      out[j * nx + i] = Median(window);
    }
  }
  return out;
}

// Natural cubic spline through (x_k, y_k), x_k = x0 + k * step: second derivatives m_k.
std::vector<double> SplineSecondDerivatives(const double* y, int n) {
  std::vector<double> m(n, 0.0);
  if (n < 3) return m;
  // Uniform knots: m_{k-1} + 4 m_k + m_{k+1} = 6 (y_{k+1} - 2 y_k + y_{k-1}) / h^2 (h = 1 here).
  std::vector<double> c(n, 0.0), d(n, 0.0);
  for (int k = 1; k < n - 1; ++k) {
    const double rhs = 6.0 * (y[k + 1] - 2.0 * y[k] + y[k - 1]);
    const double denom = 4.0 - (k > 1 ? c[k - 1] : 0.0);
    c[k] = 1.0 / denom;
    d[k] = (rhs - (k > 1 ? d[k - 1] : 0.0)) / denom;
  }
  for (int k = n - 2; k >= 1; --k) m[k] = d[k] - c[k] * m[k + 1];
  return m;
}

// Evaluates the spline at t (in knot units; outside [0, n-1] the end segment is extended).
inline double SplineAt(const double* y, const double* m, int n, double t) {
  if (n == 1) return y[0];
  int k = static_cast<int>(std::floor(t));
  k = std::clamp(k, 0, n - 2);
  const double a = t - k, b = 1.0 - a;
  return b * y[k] + a * y[k + 1] + ((b * b * b - b) * m[k] + (a * a * a - a) * m[k + 1]) / 6.0;
}

// Interpolates a coarse grid (node (i, j) at the centre of cell i, j; cells of width W / nx)
// to the full image.
void Interpolate(const std::vector<float>& grid, int nx, int ny, Image& out, int threads) {
  // Spline along v for each mesh column.
  std::vector<std::vector<double>> column_values(nx), column_m(nx);
  for (int i = 0; i < nx; ++i) {
    column_values[i].resize(ny);
    for (int j = 0; j < ny; ++j) column_values[i][j] = grid[j * nx + i];
    column_m[i] = SplineSecondDerivatives(column_values[i].data(), ny);
  }
  // Pixel centre u sits at cell coordinate (u + 1/2) / cell_width - 1/2.
  const double cell_u = double(out.width) / nx, cell_v = double(out.height) / ny;
  ParallelFor(out.height, threads, [&](long long begin, long long end, int) {
    std::vector<double> row(nx);
    std::vector<double> tu(out.width);
    for (int u = 0; u < out.width; ++u) tu[u] = (u + 0.5) / cell_u - 0.5;
    for (long long v = begin; v < end; ++v) {
      const double tv = (v + 0.5) / cell_v - 0.5;
      for (int i = 0; i < nx; ++i) {
        row[i] = SplineAt(column_values[i].data(), column_m[i].data(), ny, tv);
      }
      std::vector<double> m = SplineSecondDerivatives(row.data(), nx);
      float* dst = &out.pixels[size_t(v) * out.width];
      for (int u = 0; u < out.width; ++u) {
        dst[u] = static_cast<float>(SplineAt(row.data(), m.data(), nx, tu[u]));
      }
    }
  });
}

}  // namespace

void BackgroundOptions::Check() const {
  SKYREG_REQUIRE(mesh_px >= 4, "background mesh must be >= 4 px, got " << mesh_px);
  SKYREG_REQUIRE(filter_cells >= 1 && filter_cells % 2 == 1,
                 "background filter size must be odd and >= 1, got " << filter_cells);
  SKYREG_REQUIRE(clip_sigma > 1.0, "clip sigma must exceed 1, got " << clip_sigma);
}

BackgroundMap EstimateBackground(const Image& image, const BackgroundOptions& options) {
  options.Check();
  SKYREG_REQUIRE(!image.empty(), "cannot estimate the background of an empty image");
  // Equal cells: n = round(size / mesh) per axis, so no thin leftover cell at the far edge.
  const int nx = std::max(1, static_cast<int>(std::lround(double(image.width) / options.mesh_px)));
  const int ny = std::max(1, static_cast<int>(std::lround(double(image.height) / options.mesh_px)));
  auto edge_u = [&](int i) { return static_cast<int>(static_cast<long long>(i) * image.width / nx); };
  auto edge_v = [&](int j) { return static_cast<int>(static_cast<long long>(j) * image.height / ny); };
  std::vector<CellStats> cells(size_t(nx) * ny);
  ParallelFor(ny, options.num_threads, [&](long long begin, long long end, int) {
    std::vector<float> values;
    for (long long j = begin; j < end; ++j) {
      for (int i = 0; i < nx; ++i) {
        values.clear();
        const int u0 = edge_u(i), u1 = edge_u(i + 1);
        const int v0 = edge_v(static_cast<int>(j)), v1 = edge_v(static_cast<int>(j) + 1);
        for (int v = v0; v < v1; ++v) {
          const float* row = &image.pixels[size_t(v) * image.width];
          for (int u = u0; u < u1; ++u) {
            if (std::isfinite(row[u])) values.push_back(row[u]);
          }
        }
        cells[j * nx + i] = ClipCell(values, size_t(u1 - u0) * (v1 - v0), options.clip_sigma);
      }
    }
  });
  FillInvalid(cells, nx, ny);
  std::vector<float> back(cells.size()), rms(cells.size());
  for (size_t k = 0; k < cells.size(); ++k) {
    back[k] = cells[k].background;
    rms[k] = cells[k].rms;
  }
  back = MedianFilter(back, nx, ny, options.filter_cells);
  rms = MedianFilter(rms, nx, ny, options.filter_cells);
  BackgroundMap map;
  map.mesh_nx = nx;
  map.mesh_ny = ny;
  std::vector<float> sorted = back;
  map.global_background = Median(sorted);
  sorted = rms;
  map.global_rms = Median(sorted);
  // A zero-noise cell (synthetic or clipped data) would make every fluctuation infinitely
  // significant; floor the rms at a small fraction of the global value.
  const float floor_rms = static_cast<float>(std::max(1e-6, 1e-3 * map.global_rms));
  for (float& r : rms) r = std::max(r, floor_rms);
  map.background = Image(image.width, image.height);
  map.rms = Image(image.width, image.height);
  Interpolate(back, nx, ny, map.background, options.num_threads);
  Interpolate(rms, nx, ny, map.rms, options.num_threads);
  for (float& r : map.rms.pixels) r = std::max(r, floor_rms);
  return map;
}

}  // namespace skyreg
