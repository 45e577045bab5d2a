#include "skyreg/detect/background.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "skyreg/detect/simd.h"
#include "skyreg/util/median.h"
#include "skyreg/util/threads.h"

namespace skyreg {
namespace {

using detect_internal::Floats8;
using detect_internal::Ints8;
using detect_internal::Load8;
using detect_internal::Store8;

struct CellStats {
  float background = 0.0f;
  float rms = 0.0f;
  bool valid = false;
  // The cell's largest pixel (infinities included, NaN never) and how many pixels equal it.
  float maximum = -INFINITY;
  long long maximum_count = 0;
};

// The upper median (util/median.h): an element of the data, which InterpolatedMedian's tie
// count needs.
float Median(std::vector<float>& values) { return UpperMedianInPlace(values); }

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
CellStats ClipCellExact(std::vector<float>& values, double clip_sigma) {
  CellStats stats;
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

// The largest value of some pixels (NaN ignored, infinities count; -inf for none) and how many
// of them equal it, accumulated row by row: per lane of 8, the lane's largest value and how
// many of its values equal it; a row's result joins the running one by Join. Exact (a maximum
// and a count), so it gives what a pass for the maximum and a second one counting it would.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"  // vectors by value only in inlined calls (simd.h)
struct MaxCount {
  float maximum = -INFINITY;
  long long count = 0;
  void Join(float value, long long n) {
    if (value > maximum) {
      maximum = value;
      count = n;
    } else if (value == maximum) {
      count += n;
    }
  }
  void Add(float x) {  // one value (a NaN compares false both ways: ignored)
    if (x > maximum) {
      maximum = x;
      count = 1;
    } else if (x == maximum) {
      ++count;
    }
  }
};

struct MaxCount8 {
  Floats8 maximum = Floats8{} - INFINITY;
  Ints8 count = {};
  [[gnu::always_inline]] void Add(const Floats8& x) {
    const Ints8 above = x > maximum, equal = x == maximum;  // true is -1
    maximum = above ? x : maximum;
    count = above ? Ints8{} + 1 : count - equal;
  }
  [[gnu::always_inline]] void JoinInto(MaxCount& out) const {
    for (int j = 0; j < 8; ++j) out.Join(maximum[j], count[j]);
  }
};

// RowMaxCount: the maximum and its count of row[0 .. n) joined into `out` (simd.h: AVX2 and
// SSE2 clones).
SKYREG_DETECT_CLONES
void RowMaxCount(const float* row, int n, MaxCount& out) {
  MaxCount8 m8;
  int i = 0;
  for (; i + 8 <= n; i += 8) m8.Add(Load8(row + i));
  m8.JoinInto(out);
  for (; i < n; ++i) out.Add(row[i]);
}

// Adds the pixels of a cell, rows[r * stride + u] for r in [0, rows) and u in [0, n), to 1-wide
// bins: bin floor(x - origin) when in [0, bins); other finite values are appended to `tails`
// (in raster order), NaN and infinities dropped. The bin indices are computed 8 at a time (and
// tested 32 at a time), and the cell's maximum and its count joined into `max_count` from the
// same loads. One call per
// cell: the per-lane maxima are joined once, not once per row (~1.5 instructions per pixel of
// a 64 px row in call and join overhead).
SKYREG_DETECT_CLONES
void HistogramCell(const float* rows, size_t stride, int row_count, int n, float origin,
                   float bins, int* counts, std::vector<float>& tails, MaxCount& max_count) {
  auto one = [&](float x) {
    const float t = x - origin;
    if (t >= 0.0f && t < bins) {  // false for NaN and infinities
      ++counts[static_cast<int>(t)];
    } else if (std::isfinite(x)) {
      tails.push_back(x);
    }
  };
  MaxCount8 m8;
  for (int r = 0; r < row_count; ++r) {
    const float* row = rows + r * stride;
    int i = 0;
    // 32 values at a time: one test that all of them fall in the bins (the common case: sky),
    // their bin indices stored once and read back as unsigned (no sign extension per index).
    for (; i + 32 <= n; i += 32) {
      Floats8 t[4];
      Ints8 inside = Ints8{} - 1;
      for (int k = 0; k < 4; ++k) {
        const Floats8 x = Load8(row + i + 8 * k);
        m8.Add(x);
        t[k] = x - origin;
        inside &= (t[k] >= 0.0f) & (t[k] < bins);
      }
      uint64_t lanes[4];
      std::memcpy(lanes, &inside, sizeof lanes);
      if ((lanes[0] & lanes[1] & lanes[2] & lanes[3]) == ~uint64_t{0}) {
        alignas(32) uint32_t bin[32];
        for (int k = 0; k < 4; ++k) {
          const Ints8 b = __builtin_convertvector(t[k], Ints8);  // truncation = floor (t >= 0)
          std::memcpy(bin + 8 * k, &b, sizeof b);
        }
#pragma GCC unroll 32
        for (int j = 0; j < 32; ++j) ++counts[bin[j]];
      } else {
        for (int j = 0; j < 32; ++j) one(row[i + j]);
      }
    }
    for (; i + 8 <= n; i += 8) {
      m8.Add(Load8(row + i));
      for (int j = 0; j < 8; ++j) one(row[i + j]);
    }
    for (; i < n; ++i) {
      max_count.Add(row[i]);
      one(row[i]);
    }
  }
  m8.JoinInto(max_count);
}
#pragma GCC diagnostic pop

// The same statistics from a histogram of the cell (see background.h): one pass over the
// pixels and a few passes over ~300 bins, instead of two selections and up to ten passes over
// all values. Values are approximated by their bin centres in the clipped sums (for 1/16-sigma
// bins that moves the variance by 1/3072) and the median is interpolated within its bin.
// Falls back to ClipCellExact when a first robust sigma is zero (flat or nearly so).
CellStats ClipCell(const Image& image, int u0, int u1, int v0, int v1, double clip_sigma,
                   std::vector<float>& scratch, std::vector<int>& counts) {
  CellStats stats;
  const size_t cell_pixels = size_t(u1 - u0) * (v1 - v0);
  // A sample of ~64 finite values on a grid (every 8th row and column of a 64 x 64 cell) for a
  // first median and MAD, which only place the histogram's bins (+-10 MAD sigma: the sample's
  // ~20 % scatter in sigma moves neither the 1-ADU bins nor the result; 1/16-sigma bins vary by
  // as much in width, which moves the variance by (h^2 / 12) ~ 1/3000 of itself). Two selections
  // of 256 values cost 17 ms per 17 Mpx frame in branch mispredictions; of 64, a quarter.
  scratch.clear();
  size_t integers = 0;  // sampled values that are whole numbers
  const int stride = std::max(1, static_cast<int>(std::sqrt(static_cast<double>(cell_pixels) / 64.0)));
  for (int v = v0; v < v1; v += stride) {
    const float* row = &image.pixels[size_t(v) * image.width];
    for (int u = u0; u < u1; u += stride) {
      const float x = row[u];
      if (!std::isfinite(x)) continue;
      scratch.push_back(x);
      integers += x == std::nearbyint(x);
    }
  }
  double m0 = NAN, sigma0 = NAN;
  const size_t sampled = scratch.size();
  if (sampled >= 16) {
    m0 = Median(scratch);
    for (float& x : scratch) x = std::abs(x - static_cast<float>(m0));
    sigma0 = 1.4826 * Median(scratch);
  }
  // Bins: [origin + j h, origin + (j + 1) h), j in [0, bins); none when the sample is too small
  // or flat (the exact statistics below handle those cells).
  const bool binned = sigma0 > 0.0;
  constexpr int kHalfWidthSigma = 10;
  double h = binned ? sigma0 / 16.0 : 1.0;
  // Mostly whole numbers (ADU counts; also 8-bit colour converted to luminance, where grey
  // pixels stay whole): 1-ADU bins centred on the integers, so a median tied on an integer is
  // spread over +-1/2 ADU rather than sticking to it (cell-to-cell jumps of the mode would
  // otherwise reach 1.25 ADU, a sigma at 8 bits).
  const bool integral = 2 * integers >= sampled;
  if (binned && integral && 2.0 * kHalfWidthSigma * sigma0 <= 8192.0) h = 1.0;
  const int half = binned ? static_cast<int>(std::ceil(kHalfWidthSigma * sigma0 / h)) : 0;
  const int bins = binned ? 2 * half + 1 : 0;
  const double origin = binned ? (h == 1.0 ? std::nearbyint(m0) : m0) - (half + 0.5) * h : 0.0;
  const double inv_h = 1.0 / h;
  counts.assign(bins, 0);
  // One pass over the pixels for the histogram and for the maximum (the automatic saturation
  // level) and how many pixels hold it; finite values outside the histogram (stars, hot
  // pixels, strong gradients) are kept as they are, non-finite ones dropped. With 1-ADU bins
  // on a level below 2^22 the bin index is computed in float: x - origin is then exact (origin
  // is a half-integer), so the same bins as in double, at half the cost.
  scratch.clear();
  MaxCount max_count;
  const bool float_bins = binned && h == 1.0 && std::abs(origin) < 4194304.0;
  if (float_bins) {
    HistogramCell(&image.pixels[size_t(v0) * image.width + u0], size_t(image.width), v1 - v0,
                  u1 - u0, static_cast<float>(origin), static_cast<float>(bins), counts.data(),
                  scratch, max_count);
  } else {
    for (int v = v0; v < v1; ++v) {
      const float* row = &image.pixels[size_t(v) * image.width];
      RowMaxCount(row + u0, u1 - u0, max_count);
      for (int u = u0; u < u1; ++u) {
        const float x = row[u];
        if (!std::isfinite(x)) continue;
        const double t = binned ? (x - origin) * inv_h : -1.0;
        if (t >= 0 && t < bins) {
          ++counts[static_cast<int>(t)];
        } else {
          scratch.push_back(x);
        }
      }
    }
  }
  const float maximum = max_count.maximum;
  const long long maximum_count = max_count.count;
  size_t n = scratch.size();
  for (int c : counts) n += static_cast<size_t>(c);
  stats.maximum = maximum;
  stats.maximum_count = maximum_count;
  if (n < std::max<size_t>(8, cell_pixels / 2)) return stats;
  auto exact = [&]() {
    scratch.clear();
    for (int v = v0; v < v1; ++v) {
      const float* row = &image.pixels[size_t(v) * image.width];
      for (int u = u0; u < u1; ++u) {
        if (std::isfinite(row[u])) scratch.push_back(row[u]);
      }
    }
    CellStats e = ClipCellExact(scratch, clip_sigma);
    e.maximum = maximum;
    e.maximum_count = maximum_count;
    return e;
  };
  if (!binned) return exact();
  const std::vector<float>& tails = scratch;
  auto centre_of = [&](int j) { return origin + (j + 0.5) * h; };
  // Median of the values in bins [j0, j1] plus the tail values in [lo, hi], interpolated
  // within the median's bin; NaN when the median falls among the tail values.
  auto median_of = [&](int j0, int j1, double lo, double hi) {
    size_t below = 0, above = 0;
    for (float x : tails) {
      if (x < lo || x > hi) continue;
      (x < origin ? below : above) += 1;
    }
    size_t total = below + above;
    for (int j = j0; j <= j1; ++j) total += counts[j];
    const double target = 0.5 * static_cast<double>(total);
    double cumulative = static_cast<double>(below);
    if (target <= cumulative) return double(NAN);
    for (int j = j0; j <= j1; ++j) {
      if (counts[j] > 0 && cumulative + counts[j] >= target) {
        return origin + j * h + (target - cumulative) / counts[j] * h;
      }
      cumulative += counts[j];
    }
    return double(NAN);
  };
  double lo = -INFINITY, hi = INFINITY;
  const double centre = median_of(0, bins - 1, lo, hi);
  if (!std::isfinite(centre)) return exact();
  int j0 = 0, j1 = bins - 1;
  double mean = 0.0, sigma = 0.0;
  size_t previous = 0, kept = 0;
  for (int iteration = 0; iteration < 10; ++iteration) {
    double sum = 0.0, sum2 = 0.0;
    kept = 0;
    for (int j = j0; j <= j1; ++j) {
      if (counts[j] == 0) continue;
      const double d = centre_of(j) - centre;
      sum += counts[j] * d;
      sum2 += counts[j] * d * d;
      kept += counts[j];
    }
    for (float x : tails) {
      if (x < lo || x > hi) continue;
      const double d = x - centre;
      sum += d;
      sum2 += d * d;
      ++kept;
    }
    if (kept < 8) return stats;
    const double count = static_cast<double>(kept);
    mean = centre + sum / count;
    sigma = std::sqrt(std::max(0.0, sum2 / count - (sum / count) * (sum / count)));
    if (kept == previous || sigma <= 0.0) break;
    previous = kept;
    lo = centre - clip_sigma * sigma;
    hi = centre + clip_sigma * sigma;
    // A bin is kept when its centre lies inside [lo, hi].
    j0 = std::max(0, static_cast<int>(std::ceil((lo - origin) * inv_h - 0.5)));
    j1 = std::min(bins - 1, static_cast<int>(std::floor((hi - origin) * inv_h - 0.5)));
    if (j1 < j0) return exact();
  }
  const double median = median_of(j0, j1, lo, hi);
  if (!std::isfinite(median)) return exact();
  stats.valid = true;
  stats.rms = static_cast<float>(sigma);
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

// Natural cubic spline through (x_k, y_k), x_k = x0 + k * step: second derivatives m_k, into
// `m` (n values), with `work` as scratch (both reused across calls: no allocation per row).
void SplineSecondDerivatives(const double* y, int n, std::vector<double>& m,
                             std::vector<double>& work) {
  m.assign(n, 0.0);
  if (n < 3) return;
  // Uniform knots: m_{k-1} + 4 m_k + m_{k+1} = 6 (y_{k+1} - 2 y_k + y_{k-1}) / h^2 (h = 1 here).
  work.assign(2 * size_t(n), 0.0);
  double* c = work.data();
  double* d = work.data() + n;
  for (int k = 1; k < n - 1; ++k) {
    const double rhs = 6.0 * (y[k + 1] - 2.0 * y[k] + y[k - 1]);
    const double denom = 4.0 - (k > 1 ? c[k - 1] : 0.0);
    c[k] = 1.0 / denom;
    d[k] = (rhs - (k > 1 ? d[k - 1] : 0.0)) / denom;
  }
  for (int k = n - 2; k >= 1; --k) m[k] = d[k] - c[k] * m[k + 1];
}

// Where t (in knot units; outside [0, n-1] the end segment is extended) falls on a spline of n
// knots: segment k and its weights, the same for every spline on those knots.
struct SplinePoint {
  int k = 0;
  double a = 0, b = 1, cubic_a = 0, cubic_b = 0;  // cubic_x = x^3 - x
};

SplinePoint SplinePointAt(int n, double t) {
  SplinePoint p;
  if (n == 1) return p;
  p.k = std::clamp(static_cast<int>(std::floor(t)), 0, n - 2);
  p.a = t - p.k;
  p.b = 1.0 - p.a;
  p.cubic_a = p.a * p.a * p.a - p.a;
  p.cubic_b = p.b * p.b * p.b - p.b;
  return p;
}

// The spline of n knots (values y, second derivatives m) at a point from SplinePointAt; y[0]
// when n == 1.
inline double SplineAt(const double* y, const double* m, int n, const SplinePoint& p) {
  if (n == 1) return y[0];
  const int k = p.k;
  return p.b * y[k] + p.a * y[k + 1] + (p.cubic_b * m[k] + p.cubic_a * m[k + 1]) / 6.0;
}

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"  // vectors by value only in inlined calls (simd.h)
// One row of a spline surface: for each run r of columns [begin[r], begin[r + 1]) with segment
// k = segment[r], value[i] = max(w0[i] y[k] + w1[i] y[k + 1] + w2[i] m[k] + w3[i] m[k + 1],
// lowest); out[i] = value[i], or with kSubtract out[i] = in[i] - value[i], a non-finite
// difference as 0. All the row's runs in one call (a call per run of 64 columns cost ~1.4
// instructions per pixel in dispatch and set-up), the subtraction in the same pass.
template <bool kSubtract>
[[gnu::always_inline]] inline void EvaluateRowOf(
    const int* begin, const int* segment, int runs, const float* __restrict w0,
    const float* __restrict w1, const float* __restrict w2, const float* __restrict w3,
    const float* y, const float* m, float lowest, const float* __restrict in,
    float* __restrict out) {
  for (int r = 0; r < runs; ++r) {
    // One segment at a time: its four node values are constants.
    const int k = segment[r];
    const float y0 = y[k], y1 = y[k + 1], m0 = m[k], m1 = m[k + 1];
    int i = begin[r];
    const int end = begin[r + 1];
    for (; i + 8 <= end; i += 8) {
      const Floats8 value =
          Load8(w0 + i) * y0 + Load8(w1 + i) * y1 + Load8(w2 + i) * m0 + Load8(w3 + i) * m1;
      const Floats8 clamped = value < lowest ? Floats8{} + lowest : value;
      if (kSubtract) {
        const Floats8 x = Load8(in + i) - clamped;
        Store8(out + i, (x - x) == 0.0f ? x : Floats8{});  // x - x is NaN unless x is finite
      } else {
        Store8(out + i, clamped);
      }
    }
    for (; i < end; ++i) {
      const float value = std::max(w0[i] * y0 + w1[i] * y1 + w2[i] * m0 + w3[i] * m1, lowest);
      if (kSubtract) {
        const float x = in[i] - value;
        out[i] = std::isfinite(x) ? x : 0.0f;
      } else {
        out[i] = value;
      }
    }
  }
}

// The two instances (simd.h: AVX2 and SSE2 clones with the same bits).
SKYREG_DETECT_CLONES
void EvaluateRow(const int* begin, const int* segment, int runs, const float* w0,
                 const float* w1, const float* w2, const float* w3, const float* y,
                 const float* m, float lowest, float* out) {
  EvaluateRowOf<false>(begin, segment, runs, w0, w1, w2, w3, y, m, lowest, nullptr, out);
}

SKYREG_DETECT_CLONES
void EvaluateSubtractedRow(const int* begin, const int* segment, int runs, const float* w0,
                           const float* w1, const float* w2, const float* w3, const float* y,
                           const float* m, float lowest, const float* in, float* out) {
  EvaluateRowOf<true>(begin, segment, runs, w0, w1, w2, w3, y, m, lowest, in, out);
}
#pragma GCC diagnostic pop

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
    std::vector<float> scratch;
    std::vector<int> counts;
    for (long long j = begin; j < end; ++j) {
      for (int i = 0; i < nx; ++i) {
        cells[j * nx + i] = ClipCell(image, edge_u(i), edge_u(i + 1), edge_v(static_cast<int>(j)),
                                     edge_v(static_cast<int>(j) + 1), options.clip_sigma, scratch,
                                     counts);
      }
    }
  });
  // The image maximum and its count, from the cells (before invalid cells are refilled).
  float maximum = -INFINITY;
  long long maximum_count = 0;
  for (const CellStats& c : cells) {
    if (c.maximum > maximum) {
      maximum = c.maximum;
      maximum_count = c.maximum_count;
    } else if (c.maximum == maximum) {
      maximum_count += c.maximum_count;
    }
  }
  FillInvalid(cells, nx, ny);
  std::vector<float> back(cells.size()), rms(cells.size());
  for (size_t k = 0; k < cells.size(); ++k) {
    back[k] = cells[k].background;
    rms[k] = cells[k].rms;
  }
  back = MedianFilter(back, nx, ny, options.filter_cells);
  rms = MedianFilter(rms, nx, ny, options.filter_cells);
  BackgroundMap map;
  map.pixel_maximum_ = maximum;
  map.pixel_maximum_count_ = maximum_count;
  map.width_ = image.width;
  map.height_ = image.height;
  map.nx_ = nx;
  map.ny_ = ny;
  std::vector<float> sorted = back;
  map.global_background_ = Median(sorted);
  sorted = rms;
  map.global_rms_ = Median(sorted);
  // A zero-noise cell (synthetic or clipped data) would make every fluctuation infinitely
  // significant; floor the rms at a small fraction of the global value, and at 1e-5 of the
  // background level: float32 keeps ~7 digits, so a flat noiseless frame at 65535 or 30000.5
  // leaves filter residues of ~1e-3 ADU that are rounding, not sources (a floor of 1e-6 made
  // them 5-sigma "stars" of zero flux).
  const float floor_rms = static_cast<float>(std::max(
      {1e-6, 1e-3 * map.global_rms_, 1e-5 * std::abs(double(map.global_background_))}));
  for (float& r : rms) r = std::max(r, floor_rms);
  // Column weights: pixel centre u sits at cell coordinate (u + 1/2) / cell_width - 1/2.
  const double cell_u = double(image.width) / nx;
  map.segment_.resize(image.width);
  map.w0_.resize(image.width);
  map.w1_.resize(image.width);
  map.w2_.resize(image.width);
  map.w3_.resize(image.width);
  for (int u = 0; u < image.width; ++u) {
    int k = 0;
    double a = 0.0;
    if (nx > 1) {
      const double t = (u + 0.5) / cell_u - 0.5;
      k = std::clamp(static_cast<int>(std::floor(t)), 0, nx - 2);
      a = t - k;
    }
    const double b = 1.0 - a;
    map.segment_[u] = k;
    map.w0_[u] = static_cast<float>(nx > 1 ? b : 1.0);
    map.w1_[u] = static_cast<float>(nx > 1 ? a : 0.0);
    map.w2_[u] = static_cast<float>(nx > 1 ? (b * b * b - b) / 6.0 : 0.0);
    map.w3_[u] = static_cast<float>(nx > 1 ? (a * a * a - a) / 6.0 : 0.0);
  }
  for (int u = 0; u < image.width; ++u) {
    if (u == 0 || map.segment_[u] != map.segment_[u - 1]) {
      map.segment_begin_.push_back(u);
      map.segment_of_run_.push_back(map.segment_[u]);
    }
  }
  map.segment_begin_.push_back(image.width);
  map.Build(map.back_, back, -INFINITY, options.num_threads);
  map.Build(map.rms_, rms, floor_rms, options.num_threads);
  return map;
}


void BackgroundMap::Build(Surface& s, const std::vector<float>& grid, float floor,
                          int threads) {
  const int nx = nx_, ny = ny_;
  s.floor = floor;
  // Spline along v for each mesh column, evaluated at every row; then the row spline's second
  // derivatives along u.
  std::vector<std::vector<double>> column_values(nx), column_m(nx);
  std::vector<double> work;
  for (int i = 0; i < nx; ++i) {
    column_values[i].resize(ny);
    for (int j = 0; j < ny; ++j) column_values[i][j] = grid[size_t(j) * nx + i];
    SplineSecondDerivatives(column_values[i].data(), ny, column_m[i], work);
  }
  const double cell_v = double(height_) / ny;
  const size_t stride = size_t(nx) + 1;
  s.nodes.assign(size_t(height_) * stride, 0.0f);
  s.second.assign(size_t(height_) * stride, 0.0f);
  // Rows are independent: split over the threads (the same values on any number of them).
  ParallelFor(height_, threads, [&](long long begin, long long end, int) {
    std::vector<double> row(nx), m, scratch;
    for (long long v = begin; v < end; ++v) {
      const SplinePoint at = SplinePointAt(ny, (static_cast<double>(v) + 0.5) / cell_v - 0.5);
      for (int i = 0; i < nx; ++i) {
        row[i] = SplineAt(column_values[i].data(), column_m[i].data(), ny, at);
      }
      SplineSecondDerivatives(row.data(), nx, m, scratch);
      float* nodes = &s.nodes[size_t(v) * stride];
      float* second = &s.second[size_t(v) * stride];
      for (int i = 0; i < nx; ++i) {
        nodes[i] = static_cast<float>(row[i]);
        second[i] = static_cast<float>(m[i]);
      }
      nodes[nx] = nodes[nx - 1];
    }
  });
}

float BackgroundMap::At(const Surface& s, int u, int v) const {
  const size_t base = size_t(v) * (size_t(nx_) + 1);
  const int k = segment_[u];
  const float* y = &s.nodes[base + k];
  const float* m = &s.second[base + k];
  const float value = w0_[u] * y[0] + w1_[u] * y[1] + w2_[u] * m[0] + w3_[u] * m[1];
  return std::max(value, s.floor);
}

void BackgroundMap::RowOf(const Surface& s, int v, float* out) const {
  const size_t base = size_t(v) * (size_t(nx_) + 1);
  EvaluateRow(segment_begin_.data(), segment_of_run_.data(),
              static_cast<int>(segment_of_run_.size()), w0_.data(), w1_.data(), w2_.data(),
              w3_.data(), &s.nodes[base], &s.second[base], s.floor, out);
}

void BackgroundMap::SubtractRow(int v, const float* in, float* out) const {
  const size_t base = size_t(v) * (size_t(nx_) + 1);
  EvaluateSubtractedRow(segment_begin_.data(), segment_of_run_.data(),
                        static_cast<int>(segment_of_run_.size()), w0_.data(), w1_.data(),
                        w2_.data(), w3_.data(), &back_.nodes[base], &back_.second[base],
                        back_.floor, in, out);
}

void BackgroundMap::Row(int v, float* background, float* rms) const {
  if (background != nullptr) RowOf(back_, v, background);
  if (rms != nullptr) RowOf(rms_, v, rms);
}

Image BackgroundMap::RenderBackground() const {
  Image image(width_, height_);
  for (int v = 0; v < height_; ++v) Row(v, &image.pixels[size_t(v) * width_], nullptr);
  return image;
}

Image BackgroundMap::RenderRms() const {
  Image image(width_, height_);
  for (int v = 0; v < height_; ++v) Row(v, nullptr, &image.pixels[size_t(v) * width_]);
  return image;
}

}  // namespace skyreg
