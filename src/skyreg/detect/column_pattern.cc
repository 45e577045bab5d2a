#include "skyreg/detect/column_pattern.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "skyreg/detect/simd.h"
#include "skyreg/util/median.h"

namespace skyreg::detect_internal {
namespace {

// One row's pixels, clipped about the background, added to the columns' sums: sum[u] += r,
// sum_var[u] += rms[u]^2 and ++count[u] for each pixel kept (finite, below the saturation level
// when there is one, |r| <= clip_sigma rms[u]; r = x - back[u] in float, then widened), 4
// columns at a time (simd.h: AVX2 and SSE2 clones). Each column's sums run over the rows in
// the same order as a scalar loop's, and a pixel left out adds +0.0 (a sum that starts at +0.0
// is never -0.0, so that leaves it unchanged): the sums have the scalar loop's bits.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"  // vectors by value only within this function
SKYREG_DETECT_CLONES
void AccumulateRow(const float* __restrict row, const float* __restrict back,
                   const float* __restrict rms, int w, double saturation_adu, double clip_sigma,
                   double* __restrict sum, double* __restrict sum_var,
                   long long* __restrict count) {
  typedef float Floats4 __attribute__((vector_size(16)));
  typedef int Ints4 __attribute__((vector_size(16)));
  typedef double Doubles4 __attribute__((vector_size(32)));
  typedef long long Longs4 __attribute__((vector_size(32)));
  const double saturation = saturation_adu > 0 ? saturation_adu : INFINITY;
  // The saturation test in float: the smallest float >= the level, so that x < it exactly
  // when double(x) < the level.
  float saturation_f = static_cast<float>(saturation);
  if (static_cast<double>(saturation_f) < saturation) {
    saturation_f = std::nextafter(saturation_f, INFINITY);
  }
  int u = 0;
  for (; u + 4 <= w; u += 4) {
    Floats4 x, b, s4;
    std::memcpy(&x, row + u, sizeof x);
    std::memcpy(&b, back + u, sizeof b);
    std::memcpy(&s4, rms + u, sizeof s4);
    const Doubles4 r = __builtin_convertvector(x - b, Doubles4);
    const Doubles4 s = __builtin_convertvector(s4, Doubles4);
    const Doubles4 limit = clip_sigma * s;
    // x - x is 0 for a finite x, NaN for NaN and infinities.
    const Ints4 usable = ((x - x) == 0.0f) & (x < saturation_f);
    const Longs4 keep = __builtin_convertvector(usable, Longs4) & ~((r > limit) | (-r > limit));
    Doubles4 sum4, var4;
    Longs4 count4;
    std::memcpy(&sum4, sum + u, sizeof sum4);
    std::memcpy(&var4, sum_var + u, sizeof var4);
    std::memcpy(&count4, count + u, sizeof count4);
    sum4 += keep ? r : Doubles4{};
    var4 += keep ? s * s : Doubles4{};
    count4 -= keep;  // true is -1
    std::memcpy(sum + u, &sum4, sizeof sum4);
    std::memcpy(sum_var + u, &var4, sizeof var4);
    std::memcpy(count + u, &count4, sizeof count4);
  }
  for (; u < w; ++u) {
    const float x = row[u];
    const double r = x - back[u];
    const double s = rms[u];
    if (!std::isfinite(x) || !(double(x) < saturation) || std::abs(r) > clip_sigma * s) continue;
    sum[u] += r;
    sum_var[u] += s * s;
    ++count[u];
  }
}
#pragma GCC diagnostic pop

}  // namespace

ColumnPattern MeasureColumnPattern(const Image& image,
                                   const BackgroundMap& bkg,
                                   double saturation_adu,
                                   double clip_sigma) {
  ColumnPattern out;
  const int w = image.width, h = image.height;
  if (h < 16 || w < 2) return out;
  std::vector<double> sum(w, 0.0), sum_var(w, 0.0);
  std::vector<long long> count(w, 0);
  std::vector<float> back(w), rms(w);
  // One clipped pass about the background (a column's offset is a fraction of the rms, so the
  // +-clip_sigma window about the background keeps its noise and drops stars and hot pixels).
  // At most ~kMaxRows rows, evenly spaced: a column's mean of 512 pixels is good to 4 % of the
  // pixel noise, and the pass stays a few ms on a 17 Mpx frame (all 3702 rows of the paper's
  // frame cost 170 ms, as much as the whole background).
  constexpr int kMaxRows = 512;
  const int step = std::max(1, h / kMaxRows);
  for (int v = step / 2; v < h; v += step) {
    bkg.Row(v, back.data(), rms.data());
    AccumulateRow(image.pixels.data() + static_cast<size_t>(v) * w, back.data(), rms.data(), w,
                  saturation_adu, clip_sigma, sum.data(), sum_var.data(), count.data());
  }
  out.offset_adu.assign(w, 0.0f);
  std::vector<float> offsets;
  offsets.reserve(w);
  for (int u = 0; u < w; ++u) {
    if (count[u] >= 8) {
      out.offset_adu[u] = static_cast<float>(sum[u] / count[u]);
      offsets.push_back(out.offset_adu[u]);
    }
  }
  if (offsets.size() < 2) {
    out.offset_adu.clear();
    return out;
  }
  const float median = UpperMedianInPlace(offsets);
  double chi2 = 0, sum2 = 0;
  int n = 0;
  for (int u = 0; u < w; ++u) {
    if (count[u] < 8) continue;
    out.offset_adu[u] -= median;
    // The clipped mean's variance: the pixel variance over the count (the +-3 sigma clip
    // lowers it by 2.7 %, ignored).
    const double var_of_mean = sum_var[u] / (double(count[u]) * count[u]);
    chi2 += double(out.offset_adu[u]) * out.offset_adu[u] / var_of_mean;
    sum2 += double(out.offset_adu[u]) * out.offset_adu[u];
    ++n;
  }
  out.rms_adu = std::sqrt(sum2 / n);
  out.chi2_per_column = chi2 / n;
  out.significant = out.chi2_per_column > kMinChi2PerColumn &&
                    out.rms_adu >= kMinRmsOfNoise * bkg.global_rms();
  return out;
}

Image SubtractColumnPattern(const Image& image, const ColumnPattern& pattern, double saturation_adu) {
  Image out = image;
  if (pattern.offset_adu.size() != static_cast<size_t>(image.width)) return out;
  const bool keep_saturated = saturation_adu > 0;
  for (int v = 0; v < image.height; ++v) {
    float* row = out.pixels.data() + static_cast<size_t>(v) * image.width;
    for (int u = 0; u < image.width; ++u) {
      if (!std::isfinite(row[u]) || (keep_saturated && row[u] >= saturation_adu)) continue;
      row[u] -= pattern.offset_adu[u];
    }
  }
  return out;
}

}  // namespace skyreg::detect_internal
