// skyreg/register/stack.cc: resampling into a reference camera and co-adding (stack.h).
#include "skyreg/register/stack.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "skyreg/util/error.h"
#include "skyreg/util/median.h"
#include "skyreg/util/threads.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

// Lanczos-3 kernel L(x) = sinc(x) sinc(x / 3) for |x| < 3.
double Lanczos3Exact(double x) {
  if (x == 0) return 1.0;
  if (std::abs(x) >= 3.0) return 0.0;
  const double px = kPi * x;
  return 3.0 * std::sin(px) * std::sin(px / 3.0) / (px * px);
}

// The six weights of a Lanczos-3 resampling at sub-pixel phase t in [0, 1) (taps at
// offsets -2..3 from floor(u)), tabulated for t = k / kLanczosPhases and interpolated linearly
// (error < 1e-6, |L''| < 10 over the step): a 17 Mpx resampling needs 2e8 kernel values.
constexpr int kLanczosPhases = 1024;
struct LanczosTable {
  std::vector<float> w;  // (kLanczosPhases + 1) x 6
  LanczosTable() : w(size_t(kLanczosPhases + 1) * 6) {
    for (int k = 0; k <= kLanczosPhases; ++k) {
      const double t = static_cast<double>(k) / kLanczosPhases;
      for (int tap = 0; tap < 6; ++tap) w[size_t(k) * 6 + tap] = static_cast<float>(Lanczos3Exact(t + 2 - tap));
    }
  }
  void Weights(double t, float* out) const {
    const double x = t * kLanczosPhases;
    const int k = std::min(static_cast<int>(x), kLanczosPhases - 1);
    const float f = static_cast<float>(x - k);
    const float* a = &w[size_t(k) * 6];
    const float* b = a + 6;
    for (int tap = 0; tap < 6; ++tap) out[tap] = a[tap] + f * (b[tap] - a[tap]);
  }
};
const LanczosTable kLanczos;

// Interpolated source value at (u, v); NaN outside the image.
float Sample(const Image& src, double u, double v, ResampleKernel kernel) {
  if (!(u >= -0.5 && v >= -0.5 && u <= src.width - 0.5 && v <= src.height - 0.5)) return kNaNf;
  if (kernel == ResampleKernel::kBilinear) {
    const double uc = std::clamp(u, 0.0, src.width - 1.0);
    const double vc = std::clamp(v, 0.0, src.height - 1.0);
    const int u0 = std::min(static_cast<int>(uc), src.width - 2 < 0 ? 0 : src.width - 2);
    const int v0 = std::min(static_cast<int>(vc), src.height - 2 < 0 ? 0 : src.height - 2);
    const int u1 = std::min(u0 + 1, src.width - 1), v1 = std::min(v0 + 1, src.height - 1);
    const double tu = uc - u0, tv = vc - v0;
    return static_cast<float>((1 - tv) * ((1 - tu) * src.at(u0, v0) + tu * src.at(u1, v0)) +
                              tv * ((1 - tu) * src.at(u0, v1) + tu * src.at(u1, v1)));
  }
  // floor without a libm call (u, v >= -0.5 here; SSE2 has no rounding instruction).
  int iu = static_cast<int>(u), iv = static_cast<int>(v);
  iu -= u < iu;
  iv -= v < iv;
  float wu[6], wv[6];
  kLanczos.Weights(u - iu, wu);
  kLanczos.Weights(v - iv, wv);
  if (iu >= 2 && iv >= 2 && iu + 3 < src.width && iv + 3 < src.height) {
    // Interior: all 36 taps inside. Columns first: six independent accumulators (vector
    // lanes) instead of one dependent chain of additions per row.
    float column[6] = {0, 0, 0, 0, 0, 0};
    const float* base = &src.pixels[size_t(iv - 2) * src.width + (iu - 2)];
    for (int b = 0; b < 6; ++b) {
      const float* row = base + size_t(b) * src.width;
      const float wb = wv[b];
      for (int a = 0; a < 6; ++a) column[a] += wb * row[a];
    }
    const float sum = (wu[0] * column[0] + wu[1] * column[1]) + (wu[2] * column[2] + wu[3] * column[3]) +
                      (wu[4] * column[4] + wu[5] * column[5]);
    const float weight = ((wu[0] + wu[1]) + (wu[2] + wu[3]) + (wu[4] + wu[5])) *
                         ((wv[0] + wv[1]) + (wv[2] + wv[3]) + (wv[4] + wv[5]));
    return weight > 1e-6f ? sum / weight : kNaNf;
  }
  double sum = 0, weight = 0;
  for (int b = 0; b < 6; ++b) {
    const int y = iv - 2 + b;
    if (y < 0 || y >= src.height || wv[b] == 0) continue;
    for (int a = 0; a < 6; ++a) {
      const int x = iu - 2 + a;
      if (x < 0 || x >= src.width) continue;
      const double w = double(wu[a]) * wv[b];
      sum += w * src.at(x, y);
      weight += w;
    }
  }
  return weight > 1e-6 ? static_cast<float>(sum / weight) : kNaNf;
}

// numpy's median (util/median.h), NaN for no values.
double MedianOf(std::vector<float>& v) { return MedianInPlace(v); }

}  // namespace

StackMethod ParseStackMethod(std::string_view name) {
  if (name == "mean") return StackMethod::kMean;
  if (name == "median") return StackMethod::kMedian;
  if (name == "sigma-clip") return StackMethod::kSigmaClip;
  SKYREG_REQUIRE(false, "stack method \"" << name << "\": expected mean, median or sigma-clip");
  return StackMethod::kMean;
}

ResampleKernel ParseResampleKernel(std::string_view name) {
  if (name == "lanczos3") return ResampleKernel::kLanczos3;
  if (name == "bilinear") return ResampleKernel::kBilinear;
  SKYREG_REQUIRE(false, "resampling kernel \"" << name << "\": expected lanczos3 or bilinear");
  return ResampleKernel::kLanczos3;
}

const char* StackMethodName(StackMethod method) {
  switch (method) {
    case StackMethod::kMean:
      return "mean";
    case StackMethod::kMedian:
      return "median";
    case StackMethod::kSigmaClip:
      return "sigma-clip";
  }
  return "?";
}

const char* ResampleKernelName(ResampleKernel kernel) {
  return kernel == ResampleKernel::kLanczos3 ? "lanczos3" : "bilinear";
}

void StackOptions::Check() const {
  SKYREG_REQUIRE(std::isfinite(clip_sigma) && clip_sigma > 0,
                 "clip_sigma must be > 0, got " << clip_sigma);
  SKYREG_REQUIRE(clip_iterations >= 1, "clip_iterations must be >= 1, got " << clip_iterations);
  SKYREG_REQUIRE(map_step_px >= 1 && map_step_px <= 256,
                 "map_step_px must be in [1, 256], got " << map_step_px);
  SKYREG_REQUIRE(num_threads >= 0, "num_threads must be >= 0");
}

void RobustBackground(const Image& image, double* median, double* noise) {
  const size_t n = image.pixels.size();
  const size_t stride = std::max<size_t>(1, n / 1000000);
  std::vector<float> values;
  values.reserve(n / stride + 1);
  for (size_t i = 0; i < n; i += stride) {
    if (std::isfinite(image.pixels[i])) values.push_back(image.pixels[i]);
  }
  const double m = MedianOf(values);
  for (float& v : values) v = static_cast<float>(std::abs(v - m));
  *median = m;
  *noise = 1.4826 * MedianOf(values);
}

Image ResampleToCamera(const Image& source,
                       const CameraModel& src,
                       const CameraModel& dst,
                       const StackOptions& options,
                       double* mean_flux_scale) {
  options.Check();
  SKYREG_REQUIRE(source.width == src.intrinsics.width && source.height == src.intrinsics.height,
                 "stack input is " << source.width << " x " << source.height
                                   << " px but its camera is " << src.intrinsics.width << " x "
                                   << src.intrinsics.height);
  const int w = dst.intrinsics.width, h = dst.intrinsics.height;
  // T: destination pixel -> source pixel, sampled, and its Jacobian determinant at the nodes
  // (central differences of the exact mapping, 0.5 px steps).
  const SampledPixelMap map = SamplePixelMap(src, dst, options.map_step_px);
  std::vector<double> det(map.uv_i.size(), std::numeric_limits<double>::quiet_NaN());
  for (int b = 0; b < map.rows; ++b) {
    for (int a = 0; a < map.columns; ++a) {
      const double u = map.SampleU(a, w), v = map.SampleV(b, h);
      const Eigen::Vector2d du =
          MapPixel(src, dst, {u + 0.5, v}) - MapPixel(src, dst, {u - 0.5, v});
      const Eigen::Vector2d dv =
          MapPixel(src, dst, {u, v + 0.5}) - MapPixel(src, dst, {u, v - 0.5});
      det[static_cast<size_t>(b) * map.columns + a] = std::abs(du.x() * dv.y() - du.y() * dv.x());
    }
  }
  SampledPixelMap det_map = map;  // reuse the interpolation: det in the x slot
  for (size_t k = 0; k < det.size(); ++k) det_map.uv_i[k] = Eigen::Vector2d(det[k], 0);
  Image out(w, h, kNaNf);
  std::vector<double> row_scale(h, 0.0);
  std::vector<long> row_count(h, 0);
  ParallelForEach(h, options.num_threads, [&](int v) {
    thread_local std::vector<Eigen::Vector2d> where, jacobian;
    where.resize(w);
    map.InterpolateRow(v, w, where.data());
    if (options.conserve_flux) {
      jacobian.resize(w);
      det_map.InterpolateRow(v, w, jacobian.data());
    }
    // Row sums kept local: rows of neighbouring v run on other threads, and updating
    // row_scale[v] per pixel made the threads fight over its cache lines.
    double scale_sum = 0;
    long count = 0;
    for (int u = 0; u < w; ++u) {
      const Eigen::Vector2d& t = where[u];
      if (!t.allFinite()) continue;
      const float value = Sample(source, t.x(), t.y(), options.kernel);
      if (!std::isfinite(value)) continue;
      const double scale = options.conserve_flux ? jacobian[u].x() : 1.0;
      if (!std::isfinite(scale)) continue;
      out.at(u, v) = static_cast<float>(value * scale);
      scale_sum += scale;
      ++count;
    }
    row_scale[v] = scale_sum;
    row_count[v] = count;
  });
  if (mean_flux_scale != nullptr) {
    double sum = 0;
    long count = 0;
    for (int v = 0; v < h; ++v) sum += row_scale[v], count += row_count[v];
    *mean_flux_scale = count > 0 ? sum / count : 0.0;
  }
  return out;
}

StackResult StackImages(const std::vector<StackInput>& inputs,
                        const CameraModel& reference,
                        const StackOptions& options) {
  options.Check();
  SKYREG_REQUIRE(!inputs.empty(), "stack: no input images");
  const int w = reference.intrinsics.width, h = reference.intrinsics.height;
  StackResult result;
  std::vector<Image> resampled;
  double noise_sq_sum = 0;
  for (const StackInput& input : inputs) {
    SKYREG_REQUIRE(input.image != nullptr && !input.image->empty(),
                   "stack input \"" << input.name << "\" has no image");
    StackInputSummary summary;
    summary.name = input.name;
    double median = 0, noise = 0;
    RobustBackground(*input.image, &median, &noise);
    summary.noise_adu = noise;
    noise_sq_sum += noise * noise;
    const Image* source = input.image;
    Image subtracted;
    if (options.subtract_background) {
      summary.background_adu = median;
      subtracted = *input.image;
      for (float& p : subtracted.pixels) p = static_cast<float>(p - median);
      source = &subtracted;
    }
    resampled.push_back(
        ResampleToCamera(*source, input.camera, reference, options, &summary.mean_flux_scale));
    long covered = 0;
    for (float p : resampled.back().pixels) covered += std::isfinite(p) ? 1 : 0;
    summary.coverage_fraction = static_cast<double>(covered) / (static_cast<double>(w) * h);
    result.inputs.push_back(summary);
  }
  const double noise_floor = std::sqrt(noise_sq_sum / inputs.size());
  result.stack = Image(w, h, 0.0f);
  result.weight = Image(w, h, 0.0f);
  const size_t n = resampled.size();
  ParallelForEach(h, options.num_threads, [&](int v) {
    std::vector<float> values, work;
    values.reserve(n);
    for (int u = 0; u < w; ++u) {
      values.clear();
      for (const Image& r : resampled) {
        const float p = r.at(u, v);
        if (std::isfinite(p)) values.push_back(p);
      }
      if (values.empty()) continue;
      double out = 0;
      size_t used = values.size();
      if (options.method == StackMethod::kMedian) {
        work = values;
        out = MedianOf(work);
      } else {
        if (options.method == StackMethod::kSigmaClip && values.size() >= 3) {
          for (int iteration = 0; iteration < options.clip_iterations; ++iteration) {
            work = values;
            const double median = MedianOf(work);
            for (float& x : work) x = static_cast<float>(std::abs(x - median));
            const double s = std::max(1.4826 * MedianOf(work), noise_floor);
            const size_t before = values.size();
            values.erase(std::remove_if(values.begin(),
                                        values.end(),
                                        [&](float x) {
                                          return std::abs(x - median) > options.clip_sigma * s;
                                        }),
                         values.end());
            if (values.size() == before || values.size() < 3) break;
          }
        }
        double sum = 0;
        for (float x : values) sum += x;
        used = values.size();
        out = used > 0 ? sum / used : 0.0;
      }
      result.stack.at(u, v) = static_cast<float>(out);
      result.weight.at(u, v) = static_cast<float>(used);
    }
  });
  return result;
}

}  // namespace skyreg
