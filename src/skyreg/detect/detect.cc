#include "skyreg/detect/detect.h"

#include "skyreg/detect/column_pattern.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <sstream>

#include "skyreg/detect/background.h"
#include "skyreg/detect/measure.h"
#include "skyreg/detect/simd.h"
#include "skyreg/util/median.h"
#include "skyreg/util/threads.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using detect_internal::Candidate;
using detect_internal::MeasureContext;
using detect_internal::Floats8;
using detect_internal::Ints8;
using detect_internal::Load8;
using detect_internal::Store8;

constexpr double kFwhmPerSigma = 2.3548200450309493;
constexpr double kInitialFwhmPx = 2.5;  // first guess when the PSF width is to be estimated
// The narrowest second guess when too few sources are clean under the first (a PSF sampled at
// 1 px FWHM is already undersampled; below it a star and a hot pixel look alike).
constexpr double kNarrowestGuessFwhmPx = 1.0;

struct Run {
  int v, u0, u1;  // inclusive
};

// The pixels of the significance map above a threshold, as runs along rows (in row order)
// with their values, from one streaming pass; the map itself is never stored.
struct RunSet {
  std::vector<Run> runs;
  std::vector<size_t> offset;  // offset[i]: first value of run i in `values`
  std::vector<float> values;
  std::vector<float> sample;   // S at every `step`-th pixel (raster order), for its noise
  void Append(const RunSet& other) {
    const size_t base = values.size();
    runs.insert(runs.end(), other.runs.begin(), other.runs.end());
    for (size_t o : other.offset) offset.push_back(base + o);
    values.insert(values.end(), other.values.begin(), other.values.end());
    sample.insert(sample.end(), other.sample.begin(), other.sample.end());
  }
};

// The hot loops of the matched filter (simd.h: AVX2 and SSE2 clones with the same bits). The
// callers of Load8/Store8 with vectors by value are inlined, so GCC's -Wpsabi note is moot.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

// out[u] = sum_k g[k] src[u + k], k = 0 .. taps - 1, summed in that order from 0. Four blocks
// of 8 outputs share each broadcast tap. kTaps > 0: that many taps, known to the compiler
// (the tap loop unrolled: its counter and branch were a quarter of the instructions); 0: `taps`.
template <int kTaps>
[[gnu::always_inline]] inline void ConvolveRowOf(const float* __restrict src,
                                                 const float* __restrict g, int taps, int w,
                                                 float* __restrict out) {
  if (kTaps > 0) taps = kTaps;
  int u = 0;
  for (; u + 32 <= w; u += 32) {
    Floats8 a0 = {}, a1 = {}, a2 = {}, a3 = {};
#pragma GCC unroll 16
    for (int k = 0; k < taps; ++k) {
      const float gk = g[k];
      const float* s = src + u + k;
      a0 += gk * Load8(s);
      a1 += gk * Load8(s + 8);
      a2 += gk * Load8(s + 16);
      a3 += gk * Load8(s + 24);
    }
    Store8(out + u, a0);
    Store8(out + u + 8, a1);
    Store8(out + u + 16, a2);
    Store8(out + u + 24, a3);
  }
  for (; u + 8 <= w; u += 8) {
    Floats8 a = {};
    for (int k = 0; k < taps; ++k) a += g[k] * Load8(src + u + k);
    Store8(out + u, a);
  }
  for (; u < w; ++u) {
    float a = 0.0f;
    for (int k = 0; k < taps; ++k) a += g[k] * src[u + k];
    out[u] = a;
  }
}

// The filter's usual widths (PSF sigma 0.67-2 px: 7-13 taps) with the tap count fixed.
SKYREG_DETECT_CLONES
void ConvolveRow(const float* __restrict src, const float* __restrict g, int taps, int w,
                 float* __restrict out) {
  switch (taps) {
    case 7: return ConvolveRowOf<7>(src, g, taps, w, out);
    case 9: return ConvolveRowOf<9>(src, g, taps, w, out);
    case 11: return ConvolveRowOf<11>(src, g, taps, w, out);
    case 13: return ConvolveRowOf<13>(src, g, taps, w, out);
    default: return ConvolveRowOf<0>(src, g, taps, w, out);
  }
}

// out[u] = (sum_i weight[i] rows[i][u]) * inv_norm / rms[u] (rows summed in order from 0);
// returns how many outputs exceed `threshold`. kRows as kTaps above.
template <int kRows>
[[gnu::always_inline]] inline int CombineRowsOf(const float* const* rows, const float* weight,
                                                int n, int w, float inv_norm,
                                                const float* __restrict rms, float threshold,
                                                float* __restrict out) {
  if (kRows > 0) n = kRows;
  Ints8 above8 = {};
  int u = 0;
  auto finish = [&](int at, const Floats8& a) {
    const Floats8 x = a * inv_norm / Load8(rms + at);
    Store8(out + at, x);
    above8 -= x > threshold;  // a true comparison is -1
  };
  for (; u + 32 <= w; u += 32) {
    Floats8 a0 = {}, a1 = {}, a2 = {}, a3 = {};
#pragma GCC unroll 16
    for (int i = 0; i < n; ++i) {
      const float gi = weight[i];
      const float* s = rows[i] + u;
      a0 += gi * Load8(s);
      a1 += gi * Load8(s + 8);
      a2 += gi * Load8(s + 16);
      a3 += gi * Load8(s + 24);
    }
    finish(u, a0);
    finish(u + 8, a1);
    finish(u + 16, a2);
    finish(u + 24, a3);
  }
  for (; u + 8 <= w; u += 8) {
    Floats8 a = {};
    for (int i = 0; i < n; ++i) a += weight[i] * Load8(rows[i] + u);
    finish(u, a);
  }
  int above = 0;
  for (int j = 0; j < 8; ++j) above += above8[j];
  for (; u < w; ++u) {
    float a = 0.0f;
    for (int i = 0; i < n; ++i) a += weight[i] * rows[i][u];
    const float x = a * inv_norm / rms[u];
    out[u] = x;
    above += x > threshold;
  }
  return above;
}

SKYREG_DETECT_CLONES
int CombineRows(const float* const* rows, const float* weight, int n, int w, float inv_norm,
                const float* __restrict rms, float threshold, float* __restrict out) {
  switch (n) {
    case 7: return CombineRowsOf<7>(rows, weight, n, w, inv_norm, rms, threshold, out);
    case 9: return CombineRowsOf<9>(rows, weight, n, w, inv_norm, rms, threshold, out);
    case 11: return CombineRowsOf<11>(rows, weight, n, w, inv_norm, rms, threshold, out);
    case 13: return CombineRowsOf<13>(rows, weight, n, w, inv_norm, rms, threshold, out);
    default: return CombineRowsOf<0>(rows, weight, n, w, inv_norm, rms, threshold, out);
  }
}

// The first u' >= u with row[u'] > threshold, or w when there is none; 32 at a time over the
// long stretches of sky, then 8 at a time and one by one in the block that holds it.
SKYREG_DETECT_CLONES
int NextAbove(const float* row, int u, int w, float threshold) {
  for (; u + 32 <= w; u += 32) {
    const Ints8 above = (Load8(row + u) > threshold) | (Load8(row + u + 8) > threshold) |
                        (Load8(row + u + 16) > threshold) | (Load8(row + u + 24) > threshold);
    uint64_t lanes[4];
    std::memcpy(lanes, &above, sizeof lanes);
    if ((lanes[0] | lanes[1] | lanes[2] | lanes[3]) != 0) break;
  }
  for (; u + 8 <= w; u += 8) {
    const Ints8 above = Load8(row + u) > threshold;
    uint64_t lanes[4];
    std::memcpy(lanes, &above, sizeof lanes);
    if ((lanes[0] | lanes[1] | lanes[2] | lanes[3]) != 0) break;
  }
  while (u < w && !(row[u] > threshold)) ++u;
  return u;
}
#pragma GCC diagnostic pop

// The matched-filter significance map S = (g * (I - B)) / (rms * sqrt(sum g^2)), with g a
// truncated separable Gaussian of the PSF sigma; pixels outside the image count as background.
// Each thread takes a band of rows: the background row is subtracted and the row filtered
// along u into a ring of 2r + 1 rows, the ring is combined along v, and the output row is
// divided by the rms row, sampled and cut into runs above `threshold`.
RunSet SignificanceRuns(const Image& image, const BackgroundMap& bkg, double sigma_px,
                        float threshold, size_t sample_step, int threads) {
  const int radius = std::max(1, static_cast<int>(std::ceil(3.0 * sigma_px)));
  const int taps = 2 * radius + 1;
  std::vector<float> g(taps);
  double sum_g2 = 0.0;
  for (int k = -radius; k <= radius; ++k) {
    g[k + radius] = static_cast<float>(std::exp(-0.5 * k * k / (sigma_px * sigma_px)));
    sum_g2 += double(g[k + radius]) * g[k + radius];
  }
  const float inv_norm = static_cast<float>(1.0 / sum_g2);  // 1 / sqrt(sum_g2^2) in 2-D
  const int w = image.width, h = image.height;
  const int bands = std::max(1, threads);
  std::vector<RunSet> parts(bands);
  ParallelFor(bands, threads, [&](long long begin, long long end, int) {
    for (long long band = begin; band < end; ++band) {
      const int v_begin = static_cast<int>(h * band / bands);
      const int v_end = static_cast<int>(h * (band + 1) / bands);
      RunSet& out = parts[band];
      std::vector<float> ring(size_t(taps) * w);
      std::vector<float> padded(size_t(w) + 2 * radius, 0.0f);
      std::vector<float> rms(w), acc(w);
      std::vector<const float*> rows(taps);
      std::vector<float> weights(taps);
      auto filter_row = [&](int y) {
        bkg.SubtractRow(y, &image.pixels[size_t(y) * w], padded.data() + radius);
        ConvolveRow(padded.data(), g.data(), taps, w, &ring[size_t(y % taps) * w]);
      };
      int next = std::max(0, v_begin - radius);
      for (int v = v_begin; v < v_end; ++v) {
        for (; next <= std::min(h - 1, v + radius); ++next) filter_row(next);
        int n = 0;
        for (int k = -radius; k <= radius; ++k) {
          const int y = v + k;
          if (y < 0 || y >= h) continue;  // outside the image: background, adds nothing
          rows[n] = &ring[size_t(y % taps) * w];
          weights[n] = g[k + radius];
          ++n;
        }
        bkg.Row(v, nullptr, rms.data());
        const int above = CombineRows(rows.data(), weights.data(), n, w, inv_norm, rms.data(),
                                      threshold, acc.data());
        const size_t row_index = size_t(v) * w;
        for (size_t u = (sample_step - row_index % sample_step) % sample_step; u < size_t(w);
             u += sample_step) {
          out.sample.push_back(acc[u]);
        }
        if (above == 0) continue;
        for (int u = NextAbove(acc.data(), 0, w, threshold); u < w;
             u = NextAbove(acc.data(), u, w, threshold)) {
          const int u0 = u;
          out.offset.push_back(out.values.size());
          while (u < w && acc[u] > threshold) out.values.push_back(acc[u++]);
          out.runs.push_back({v, u0, u - 1});
        }
      }
    }
  });
  RunSet all = std::move(parts[0]);
  for (int band = 1; band < bands; ++band) all.Append(parts[band]);
  return all;
}

// Keeps the parts of runs whose values, multiplied by `scale`, exceed `threshold`.
RunSet Rethreshold(const RunSet& in, float scale, float threshold) {
  RunSet out;
  for (size_t i = 0; i < in.runs.size(); ++i) {
    const Run& run = in.runs[i];
    const float* values = &in.values[in.offset[i]];
    int u = run.u0;
    while (u <= run.u1) {
      if (values[u - run.u0] * scale > threshold) {
        const int u0 = u;
        out.offset.push_back(out.values.size());
        while (u <= run.u1 && values[u - run.u0] * scale > threshold) {
          out.values.push_back(values[u - run.u0] * scale);
          ++u;
        }
        out.runs.push_back({run.v, u0, u - 1});
      } else {
        ++u;
      }
    }
  }
  return out;
}

// Union-find over runs.
int FindRoot(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

struct Region {
  std::vector<int> runs;
  int area = 0;
  int u_min = 0, u_max = 0, v_min = 0, v_max = 0;
};

// 8-connected regions of the runs (given in row order).
std::vector<Region> Segment(const std::vector<Run>& runs, int height) {
  std::vector<int> row_start(height + 1, static_cast<int>(runs.size()));
  for (int i = static_cast<int>(runs.size()) - 1; i >= 0; --i) row_start[runs[i].v] = i;
  for (int v = height - 1; v >= 0; --v) row_start[v] = std::min(row_start[v], row_start[v + 1]);
  std::vector<int> parent(runs.size());
  std::iota(parent.begin(), parent.end(), 0);
  for (int v = 1; v < height; ++v) {
    int j = row_start[v - 1];
    for (int i = row_start[v]; i < row_start[v + 1]; ++i) {
      while (j < row_start[v] && runs[j].u1 < runs[i].u0 - 1) ++j;
      for (int k = j; k < row_start[v] && runs[k].u0 <= runs[i].u1 + 1; ++k) {
        const int a = FindRoot(parent, i), b = FindRoot(parent, k);
        if (a != b) parent[std::max(a, b)] = std::min(a, b);
      }
    }
  }
  std::vector<int> region_of(runs.size(), -1);
  std::vector<Region> regions;
  for (size_t i = 0; i < runs.size(); ++i) {
    const int root = FindRoot(parent, static_cast<int>(i));
    if (region_of[root] < 0) {
      region_of[root] = static_cast<int>(regions.size());
      Region r;
      r.u_min = runs[i].u0;
      r.u_max = runs[i].u1;
      r.v_min = r.v_max = runs[i].v;
      regions.push_back(r);
    }
    Region& r = regions[region_of[root]];
    r.runs.push_back(static_cast<int>(i));
    r.area += runs[i].u1 - runs[i].u0 + 1;
    r.u_min = std::min(r.u_min, runs[i].u0);
    r.u_max = std::max(r.u_max, runs[i].u1);
    r.v_min = std::min(r.v_min, runs[i].v);
    r.v_max = std::max(r.v_max, runs[i].v);
  }
  return regions;
}

// The significance values of one region on its bounding box; pixels of the box outside the
// region (all below the threshold) read as the threshold.
struct RegionPatch {
  int u0 = 0, v0 = 0, w = 0, h = 0;
  std::vector<float> values;
  bool Contains(int u, int v) const { return u >= u0 && v >= v0 && u < u0 + w && v < v0 + h; }
  float at(int u, int v) const { return values[size_t(v - v0) * w + (u - u0)]; }
};

RegionPatch MakePatch(const Region& region, const RunSet& set, float threshold) {
  RegionPatch p;
  p.u0 = region.u_min;
  p.v0 = region.v_min;
  p.w = region.u_max - region.u_min + 1;
  p.h = region.v_max - region.v_min + 1;
  p.values.assign(size_t(p.w) * p.h, threshold);
  for (int index : region.runs) {
    const Run& run = set.runs[index];
    std::copy(&set.values[set.offset[index]], &set.values[set.offset[index]] + (run.u1 - run.u0 + 1),
              &p.values[size_t(run.v - p.v0) * p.w + (run.u0 - p.u0)]);
  }
  return p;
}

// Lowest S on the straight segment between two pixels (the saddle estimate).
float SaddleBetween(const RegionPatch& s, int u0, int v0, int u1, int v1) {
  const int steps = 2 * std::max(std::abs(u1 - u0), std::abs(v1 - v0));
  float lowest = INFINITY;
  for (int k = 0; k <= steps; ++k) {
    const double t = steps > 0 ? double(k) / steps : 0.0;
    const int u = static_cast<int>(std::lround(u0 + t * (u1 - u0)));
    const int v = static_cast<int>(std::lround(v0 + t * (v1 - v0)));
    lowest = std::min(lowest, s.at(u, v));
  }
  return lowest;
}

// Local maxima of S inside a region, deblended into candidates.
void Deblend(const RegionPatch& s, const Region& region, const std::vector<Run>& runs,
             int image_width, int image_height, const DetectionOptions& options,
             std::vector<Candidate>& out) {
  struct Peak {
    int u, v;
    float value;
  };
  std::vector<Peak> peaks;
  for (int index : region.runs) {
    const Run& run = runs[index];
    for (int u = run.u0; u <= run.u1; ++u) {
      const float value = s.at(u, run.v);
      bool is_max = true;
      for (int dv = -1; dv <= 1 && is_max; ++dv) {
        for (int du = -1; du <= 1; ++du) {
          if (du == 0 && dv == 0) continue;
          const int x = u + du, y = run.v + dv;
          if (!s.Contains(x, y)) continue;
          const float other = s.at(x, y);
          // Ties go to the earlier pixel in raster order so a plateau yields one peak.
          if (other > value || (other == value && (dv < 0 || (dv == 0 && du < 0)))) {
            is_max = false;
            break;
          }
        }
      }
      if (is_max) peaks.push_back({u, run.v, value});
    }
  }
  std::sort(peaks.begin(), peaks.end(), [](const Peak& a, const Peak& b) { return a.value > b.value; });
  constexpr size_t kMaxPeaksPerRegion = 64;  // bounds the work in huge foreground regions
  if (peaks.size() > kMaxPeaksPerRegion) peaks.resize(kMaxPeaksPerRegion);
  std::vector<Peak> kept;
  for (const Peak& p : peaks) {
    bool separate = true;
    for (const Peak& q : kept) {
      const float saddle = SaddleBetween(s, p.u, p.v, q.u, q.v);
      const float rise = p.value - saddle;
      if (rise < options.deblend_sigma || rise < options.deblend_contrast * p.value) {
        separate = false;
        break;
      }
    }
    if (separate) kept.push_back(p);
  }
  const bool edge = region.u_min == 0 || region.v_min == 0 || region.u_max == image_width - 1 ||
                    region.v_max == image_height - 1;
  for (const Peak& p : kept) {
    Candidate c;
    c.peak_u = p.u;
    c.peak_v = p.v;
    c.peak_sigma = p.value;
    c.area_px = region.area;
    c.blended = kept.size() > 1;
    c.touches_edge = edge;
    out.push_back(c);
  }
}

// The image maximum when at least two pixels share it (a clipped plateau), else 0 (none).
double AutoSaturation(const BackgroundMap& bkg) {
  if (!std::isfinite(bkg.pixel_maximum())) return 0.0;
  return bkg.pixel_maximum_count() >= 2 ? bkg.pixel_maximum() : 0.0;
}

struct Pass {
  std::vector<Candidate> candidates;
  int regions = 0;
  int rejected_small = 0;
};

Pass DetectCandidates(const Image& image, const BackgroundMap& bkg, double sigma_px,
                      const DetectionOptions& options, int threads, DetectionSummary& summary) {
  Stopwatch clock;
  const float threshold = static_cast<float>(options.threshold_sigma);
  const size_t pixels = size_t(image.width) * image.height;
  // ~50k sampled pixels (the MAD's relative error is then ~0.4 %, 0.02 sigma at a 5-sigma
  // threshold; its two selections over 250k were 60 % of the detection of a 0.26 Mpx frame),
  // at an odd step so that the samples do not keep one phase of 8-pixel JPEG blocks.
  size_t step = std::max<size_t>(1, pixels / 50000);
  if (step % 2 == 0) ++step;
  // The runs are cut at the threshold before the noise scale below is known; the scale is
  // never below 1, so every pixel that can pass the final cut is among them.
  RunSet set = SignificanceRuns(image, bkg, sigma_px, threshold, step, threads);
  // Correlated noise (JPEG blocks, demosaicing, binning) makes the filtered noise larger than
  // rms * sqrt(sum g^2) predicts for white noise. Measure the significance map's own robust
  // sigma (1.4826 MAD of the sampled pixels; the few star pixels barely move it) and rescale
  // when it is larger, so the threshold stays in true sigma.
  {
    std::vector<float>& sample = set.sample;
    const float median = UpperMedianInPlace(sample);
    for (float& x : sample) x = std::abs(x - median);
    const double sigma_s = 1.4826 * UpperMedianInPlace(sample);
    summary.filter_noise_scale = std::max(1.0, sigma_s);
    if (sigma_s > 1.0) set = Rethreshold(set, static_cast<float>(1.0 / sigma_s), threshold);
  }
  summary.time_filter_ms += clock.ElapsedMs();
  clock.Restart();
  std::vector<Region> regions = Segment(set.runs, image.height);
  Pass pass;
  pass.regions = static_cast<int>(regions.size());
  // The area cut keeps a point source whose filtered peak rises about 1.4 x above the
  // threshold at the default PSF (FWHM kInitialFwhmPx): its region above t covers
  // 4 pi sigma^2 ln(S0 / t) pixels (PSF and filter both of width sigma). A sharper PSF makes
  // every region smaller, and the fixed 5 px cut then threw away stars up to 11 sigma at FWHM
  // 1.5 px (the star-tracker scenario: 11 of 25 stars brighter than V 7 kept); scaled with
  // sigma^2 (never above min_area_px, never below 1) it keeps the same peak significance.
  const double reference_sigma_px = kInitialFwhmPx / kFwhmPerSigma;
  const int min_area_px = std::clamp(
      static_cast<int>(std::lround(options.min_area_px * std::pow(sigma_px / reference_sigma_px, 2))),
      1, options.min_area_px);
  for (const Region& region : regions) {
    if (region.area < min_area_px) {
      ++pass.rejected_small;
      continue;
    }
    const size_t first = pass.candidates.size();
    Deblend(MakePatch(region, set, threshold), region, set.runs, image.width, image.height,
            options, pass.candidates);
    // A region much larger than a star holding many peaks is structure (foreground edges,
    // tree branches, nebulosity), not a star group: its peaks are marked extended.
    const double psf_area = kPi * std::pow(kFwhmPerSigma * sigma_px, 2);
    if (pass.candidates.size() - first > 8 && region.area > 50.0 * psf_area) {
      for (size_t i = first; i < pass.candidates.size(); ++i) pass.candidates[i].structure = true;
    }
  }
  // Resource limit (docs/limits.md): at most kMaxStarsPerFrame candidates are measured, the
  // most significant ones; a threshold in the noise would otherwise measure millions.
  if (pass.candidates.size() > size_t(kMaxStarsPerFrame)) {
    std::nth_element(pass.candidates.begin(), pass.candidates.begin() + kMaxStarsPerFrame,
                     pass.candidates.end(), [](const Candidate& a, const Candidate& b) {
                       return a.peak_sigma > b.peak_sigma;
                     });
    summary.candidates_dropped =
        static_cast<long long>(pass.candidates.size()) - kMaxStarsPerFrame;
    pass.candidates.resize(kMaxStarsPerFrame);
  }
  summary.time_segment_ms += clock.ElapsedMs();
  return pass;
}

std::vector<DetectedStar> MeasureAll(const std::vector<Candidate>& candidates,
                                     const MeasureContext& context, int threads) {
  std::vector<DetectedStar> stars(candidates.size());
  ParallelFor(static_cast<long long>(candidates.size()), threads,
              [&](long long begin, long long end, int) {
                for (long long i = begin; i < end; ++i) {
                  stars[i] = detect_internal::MeasureCandidate(candidates[i], context);
                }
              });
  return stars;
}

// Two estimates of the PSF FWHM from the brightest clean, isolated sources (both 0 when fewer
// than 3): `median`, the upper median of the 50 brightest (photographic plates, whose bright
// stars are wider than the faint, need it), and `locus`, the width of the stellar locus: the
// 100 brightest, their widths in bins of 0.05 dex, the upper median of the fullest window of 3
// bins (+-12 %; the narrowest on a tie). Stars share one width; what else comes out clean and
// bright (aurora and airglow knots, a moonlit cloud edge, a fisheye circle's rim) spreads over
// many, and there the median follows the extended sources.
struct FwhmEstimate {
  double median = 0;
  double locus = 0;
};

FwhmEstimate EstimateFwhm(const std::vector<DetectedStar>& stars) {
  // Bright (SNR >= 20) sources when there are 3; a frame with few stars (a star tracker's
  // dozen, most of them at SNR 5-20) takes its clean sources down to SNR 8 instead: without
  // them the width stayed at the first guess (2.5 px for stars of 1.5 px), and the sharpness
  // and area cuts, made for the guess, were wrong for the frame's stars.
  std::vector<const DetectedStar*> clean;
  for (double min_snr : {20.0, 8.0}) {
    clean.clear();
    for (const DetectedStar& s : stars) {
      if (s.flags != 0 || s.fwhm_px <= 0 || s.snr < min_snr || s.ellipticity > 0.5) continue;
      clean.push_back(&s);
    }
    if (clean.size() >= 3) break;
  }
  if (clean.size() < 3) return {};
  std::sort(clean.begin(), clean.end(),
            [](const DetectedStar* a, const DetectedStar* b) { return a->snr > b->snr; });
  FwhmEstimate out;
  std::vector<double> fwhm;
  for (size_t i = 0; i < std::min<size_t>(clean.size(), 50); ++i) fwhm.push_back(clean[i]->fwhm_px);
  out.median = UpperMedianInPlace(fwhm);
  if (clean.size() > 100) clean.resize(100);
  constexpr double kBinDex = 0.05;
  std::vector<int> bin(clean.size());
  int lo = std::numeric_limits<int>::max(), hi = std::numeric_limits<int>::min();
  for (size_t i = 0; i < clean.size(); ++i) {
    bin[i] = static_cast<int>(std::floor(std::log10(clean[i]->fwhm_px) / kBinDex));
    lo = std::min(lo, bin[i]);
    hi = std::max(hi, bin[i]);
  }
  int best_bin = lo, best_count = -1;
  for (int b = lo; b <= hi; ++b) {
    int count = 0;
    for (int k : bin) count += std::abs(k - b) <= 1;
    if (count > best_count) {
      best_count = count;
      best_bin = b;
    }
  }
  fwhm.clear();
  for (size_t i = 0; i < clean.size(); ++i) {
    if (std::abs(bin[i] - best_bin) <= 1) fwhm.push_back(clean[i]->fwhm_px);
  }
  out.locus = UpperMedianInPlace(fwhm);
  return out;
}

}  // namespace

void DetectionOptions::Check() const {
  SKYREG_REQUIRE(threshold_sigma > 0, "detection threshold must be > 0 sigma, got "
                                          << threshold_sigma);
  SKYREG_REQUIRE(min_area_px >= 1, "minimum area must be >= 1 px, got " << min_area_px);
  SKYREG_REQUIRE(psf_fwhm_px == 0 || (psf_fwhm_px >= 0.5 && psf_fwhm_px <= 50),
                 "PSF FWHM must be 0 (estimate) or in [0.5, 50] px, got " << psf_fwhm_px);
  SKYREG_REQUIRE(deblend_sigma >= 0 && deblend_contrast >= 0 && deblend_contrast < 1,
                 "deblend thresholds out of range");
  SKYREG_REQUIRE(saturation_adu >= 0 && gain_e_per_adu >= 0,
                 "saturation and gain must be >= 0");
  SKYREG_REQUIRE(sharpness_fraction >= 0 && sharpness_fraction < 1,
                 "sharpness fraction must be in [0, 1), got " << sharpness_fraction);
  SKYREG_REQUIRE(max_fwhm_ratio > 1, "max FWHM ratio must exceed 1, got " << max_fwhm_ratio);
  SKYREG_REQUIRE(background_mesh_px >= 8, "background mesh must be >= 8 px, got "
                                              << background_mesh_px);
  SKYREG_REQUIRE(max_stars >= 0 && num_threads >= 0, "max_stars and num_threads must be >= 0");
}

std::string DetectionSummary::BriefReport() const {
  std::ostringstream os;
  os << stars << " stars in " << width << " x " << height << " px (" << candidates
     << " candidates from " << regions << " regions; rejected " << rejected_small << " small, "
     << rejected_sharp << " too sharp, " << rejected_extended << " extended; " << blended
     << " blended, " << saturated << " saturated); background " << background_adu << " ADU, noise "
     << noise_adu << " ADU (filtered noise x" << filter_noise_scale << ")"
     << (column_pattern_removed ? ", column pattern removed (rms " + std::to_string(column_pattern_rms_adu) + " ADU)" : "")
     << ", PSF FWHM "
     << psf_fwhm_px << " px"
     << (psf_fwhm_estimated ? " (estimated)" : "") << "; " << time_total_ms << " ms on "
     << threads << " threads (background " << time_background_ms << ", filter " << time_filter_ms
     << ", segment " << time_segment_ms << ", measure " << time_measure_ms << ")";
  if (candidates_dropped > 0) {
    os << "; " << candidates_dropped << " fainter candidates not measured (limit "
       << kMaxStarsPerFrame << " per frame, docs/limits.md)";
  }
  if (!message.empty()) os << "; " << message;
  return os.str();
}

DetectionResult DetectStars(const Image& image, const DetectionOptions& options) {
  return detect_internal::DetectStarsOnPath(image, options, false);
}

DetectionResult detect_internal::DetectStarsOnPath(const Image& image,
                                                   const DetectionOptions& options,
                                                   bool reference_path) {
  options.Check();
  SKYREG_REQUIRE(!image.empty() && image.pixels.size() == size_t(image.width) * image.height,
                 "cannot detect stars in an empty or inconsistent image");
  Stopwatch total;
  DetectionResult result;
  DetectionSummary& summary = result.summary;
  summary.width = image.width;
  summary.height = image.height;
  const int threads = ResolveThreads(options.num_threads, image.height);
  summary.threads = threads;

  Stopwatch clock;
  BackgroundOptions bkg_options;
  bkg_options.mesh_px = options.background_mesh_px;
  bkg_options.num_threads = threads;
  BackgroundMap bkg = EstimateBackground(image, bkg_options);
  summary.saturation_adu =
      options.saturation_adu > 0 ? options.saturation_adu : AutoSaturation(bkg);
  // A sensor's column pattern (column_pattern.h): removed from a copy when significant, and
  // the background measured again on it (its noise no longer holds the pattern).
  const Image* work = &image;
  Image corrected;
  if (options.remove_column_pattern) {
    const detect_internal::ColumnPattern pattern =
        detect_internal::MeasureColumnPattern(image, bkg, summary.saturation_adu);
    summary.column_pattern_rms_adu = pattern.rms_adu;
    if (pattern.significant) {
      corrected = detect_internal::SubtractColumnPattern(image, pattern, summary.saturation_adu);
      bkg = EstimateBackground(corrected, bkg_options);
      work = &corrected;
      summary.column_pattern_removed = true;
    }
  }
  summary.background_adu = bkg.global_background();
  summary.noise_adu = bkg.global_rms();
  summary.time_background_ms = clock.ElapsedMs();

  MeasureContext context;
  context.image = work;
  context.background = &bkg;
  context.saturation_adu = summary.saturation_adu;
  context.gain_e_per_adu = options.gain_e_per_adu;
  context.sharpness_fraction = options.sharpness_fraction;
  context.fit_min_snr = options.fit_min_snr;
  context.reference_path = reference_path;

  double fwhm = options.psf_fwhm_px > 0 ? options.psf_fwhm_px : kInitialFwhmPx;
  summary.psf_fwhm_estimated = options.psf_fwhm_px <= 0;
  auto set_width = [&](double fwhm_px) {
    context.psf_sigma_px = fwhm_px / kFwhmPerSigma;
    // The neighbour ratio is for the PSF before pixel integration (sigma^2 - 1/12).
    context.neighbour_ratio = detect_internal::PsfNeighbourRatio(
        std::sqrt(std::max(0.01, context.psf_sigma_px * context.psf_sigma_px - 1.0 / 12.0)));
  };
  auto measure = [&](const Pass& p, CentroidMethod method) {
    Stopwatch watch;
    context.centroid = method;
    std::vector<DetectedStar> measured = MeasureAll(p.candidates, context, threads);
    summary.time_measure_ms += watch.ElapsedMs();
    return measured;
  };
  set_width(fwhm);
  Pass pass = DetectCandidates(*work, bkg, context.psf_sigma_px, options, threads, summary);
  if (summary.psf_fwhm_estimated) {
    // Unknown PSF: estimate the FWHM from the clean bright stars and detect again with it,
    // while it moves by more than 20 % (at most three passes).
    double first_locus = 0;
    for (int attempt = 0; attempt < 2; ++attempt) {
      // Only candidates that can come out clean: a blended, edge or structure candidate keeps
      // its flag through the measurement, and EstimateFwhm skips every flagged star, so
      // measuring them here would not change the estimate.
      Pass clean;
      for (const Candidate& c : pass.candidates) {
        if (!c.blended && !c.touches_edge && !c.structure) clean.candidates.push_back(c);
      }
      FwhmEstimate estimate = EstimateFwhm(measure(clean, CentroidMethod::kWindowed));
      if (estimate.median <= 0 && attempt == 0) {
        // Too few clean sources under the first guess: a star sharper than the guess fails the
        // sharpness test made for it (a star tracker's 1.6 px stars against 2.5 px: t3-t5 of
        // star-tracker-sparse kept 2.5 px and lost most of their stars to the area and sharpness
        // cuts). Narrower guesses, a factor 1.25 apart down to kNarrowestGuessFwhmPx, until
        // three sources come out clean; the widest such guess, so that the stars, wider than
        // the single hot pixels, pass before those do. The estimate is their measured width.
        for (double guess = fwhm / 1.25; guess >= kNarrowestGuessFwhmPx && estimate.median <= 0; guess /= 1.25) {
          set_width(guess);
          estimate = EstimateFwhm(measure(clean, CentroidMethod::kWindowed));
        }
        set_width(fwhm);
      }
      if (estimate.median <= 0) break;  // too few clean stars: keep the current width
      if (attempt == 0) first_locus = estimate.locus;
      double next = std::clamp(estimate.median, 0.8, 30.0);
      if (attempt > 0 && next > 2.0 * fwhm) {
        // The estimate runs away with the filter (a wider filter finds wider sources: 2.5 ->
        // 5.2 -> 43 px on a real all-sky frame with aurora, for stars of 3 px): the first
        // pass's stellar locus instead, detected once more.
        next = std::clamp(first_locus, 0.8, 30.0);
        fwhm = next;
        set_width(fwhm);
        pass = DetectCandidates(*work, bkg, context.psf_sigma_px, options, threads, summary);
        break;
      }
      const bool moved = std::abs(next / fwhm - 1.0) > 0.2;
      fwhm = next;
      set_width(fwhm);
      if (!moved) break;
      pass = DetectCandidates(*work, bkg, context.psf_sigma_px, options, threads, summary);
    }
  }
  std::vector<DetectedStar> stars = measure(pass, options.centroid);
  summary.psf_fwhm_px = fwhm;
  summary.regions = pass.regions;
  summary.rejected_small = pass.rejected_small;
  summary.candidates = static_cast<int>(pass.candidates.size());

  if (options.find_image_circle) {
    Stopwatch watch;
    result.image_circle = FindImageCircle(image, {}, &result.image_circle_why_not);
    summary.time_image_circle_ms = watch.ElapsedMs();
  }
  std::vector<DetectedStar> kept;
  kept.reserve(stars.size());
  for (DetectedStar& star : stars) {
    // A source without positive, finite flux is a residue of rounding, not a star.
    if (!(star.flux_adu > 0) || !std::isfinite(star.flux_adu) || !std::isfinite(star.u_px) ||
        !std::isfinite(star.v_px)) {
      ++summary.rejected_small;
      continue;
    }
    if (star.snr >= 15 && !star.Has(kDetectSaturated) &&
        (star.fwhm_px <= 0 || star.fwhm_px > options.max_fwhm_ratio * fwhm)) {
      star.flags |= kDetectExtended;
    }
    if (star.Has(kDetectTooSharp)) ++summary.rejected_sharp;
    if (star.Has(kDetectExtended)) ++summary.rejected_extended;
    if (star.Has(kDetectMasked)) ++summary.rejected_masked;
    // Within a PSF FWHM of the rim a star is cut by it; beyond, the frame sees no sky.
    if (result.image_circle &&
        std::hypot(star.u_px - result.image_circle->cx_px, star.v_px - result.image_circle->cy_px) >
            result.image_circle->radius_px - fwhm) {
      star.flags |= kDetectOutsideCircle;
      ++summary.rejected_outside_circle;
    }
    const bool rejected = star.Rejected();
    if (rejected && !options.keep_rejected) continue;
    if (star.Has(kDetectBlended)) ++summary.blended;
    if (star.Has(kDetectSaturated)) ++summary.saturated;
    kept.push_back(star);
  }
  std::stable_sort(kept.begin(), kept.end(), [](const DetectedStar& a, const DetectedStar& b) {
    return a.flux_adu > b.flux_adu;
  });
  if (options.max_stars > 0 && kept.size() > size_t(options.max_stars)) kept.resize(options.max_stars);
  result.stars = std::move(kept);
  summary.stars = static_cast<int>(result.stars.size());
  if (result.stars.empty()) {
    summary.message = pass.candidates.empty()
                          ? "no source above " + std::to_string(options.threshold_sigma) + " sigma"
                          : "every candidate was rejected (too sharp, extended or on blank pixels)";
  }
  summary.time_total_ms = total.ElapsedMs();
  return result;
}

}  // namespace skyreg
