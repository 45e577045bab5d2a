#include "skyreg/detect/column_pattern.h"

#include <algorithm>
#include <cmath>

#include "skyreg/util/median.h"

namespace skyreg::detect_internal {

ColumnPattern MeasureColumnPattern(const Image& image,
                                   const BackgroundMap& bkg,
                                   double saturation_adu,
                                   double clip_sigma) {
  ColumnPattern out;
  const int w = image.width, h = image.height;
  if (h < 16 || w < 2) return out;
  std::vector<double> sum(w, 0.0), sum_var(w, 0.0);
  std::vector<int> count(w, 0);
  std::vector<float> back(w), rms(w);
  const bool clip_saturated = saturation_adu > 0;
  // One clipped pass about the background (a column's offset is a fraction of the rms, so the
  // +-clip_sigma window about the background keeps its noise and drops stars and hot pixels).
  // At most ~kMaxRows rows, evenly spaced: a column's mean of 512 pixels is good to 4 % of the
  // pixel noise, and the pass stays a few ms on a 17 Mpx frame (all 3702 rows of the paper's
  // frame cost 170 ms, as much as the whole background).
  constexpr int kMaxRows = 512;
  const int step = std::max(1, h / kMaxRows);
  for (int v = step / 2; v < h; v += step) {
    bkg.Row(v, back.data(), rms.data());
    const float* row = image.pixels.data() + static_cast<size_t>(v) * w;
    for (int u = 0; u < w; ++u) {
      const float x = row[u];
      if (!std::isfinite(x) || (clip_saturated && x >= saturation_adu)) continue;
      const double r = x - back[u];
      if (std::abs(r) > clip_sigma * rms[u]) continue;
      sum[u] += r;
      sum_var[u] += double(rms[u]) * rms[u];
      ++count[u];
    }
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
