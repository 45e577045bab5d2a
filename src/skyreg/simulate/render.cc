#include "skyreg/simulate/render.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "skyreg/simulate/random.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::simulate {
namespace {

constexpr double kFwhmPerSigma = 2.3548200450309493;  // 2 sqrt(2 ln 2)
constexpr double kAdcMax = 65535.0;

// Integral of the unit Gaussian density of width sigma centred at `centre` over
// [lo, hi]; erfc on the far side of the centre avoids cancellation in the wings.
double GaussianInterval(double lo, double hi, double centre, double sigma) {
  const double scale = 1.0 / (std::sqrt(2.0) * sigma);
  const double a = (lo - centre) * scale;
  const double b = (hi - centre) * scale;
  if (a >= 0) return 0.5 * (std::erfc(a) - std::erfc(b));
  if (b <= 0) return 0.5 * (std::erfc(-b) - std::erfc(-a));
  return 0.5 * (std::erf(b) - std::erf(a));
}

// Gauss-Legendre nodes and weights on [-0.5, 0.5] (weights sum to 1).
struct Quadrature {
  int n;
  std::array<double, 5> x;
  std::array<double, 5> w;
};
constexpr Quadrature kGauss5{5,
                             {-0.4530899229693320, -0.2692346550528416, 0.0,
                              0.2692346550528416, 0.4530899229693320},
                             {0.1184634425280945, 0.2393143352496832, 0.2844444444444444,
                              0.2393143352496832, 0.1184634425280945}};
constexpr Quadrature kGauss3{3,
                             {-0.3872983346207417, 0.0, 0.3872983346207417, 0, 0},
                             {0.2777777777777778, 0.4444444444444444, 0.2777777777777778, 0, 0}};
constexpr Quadrature kGauss1{1, {0.0, 0, 0, 0, 0}, {1.0, 0, 0, 0, 0}};

struct Window {
  int u0, u1, v0, v1;  // inclusive pixel bounds, clipped to the image
  bool empty() const { return u0 > u1 || v0 > v1; }
};

Window SourceWindow(const RenderSource& s, double half_width_px, int width, int height) {
  Window w;
  w.u0 = std::max(0, static_cast<int>(std::floor(s.u_px - half_width_px)));
  w.u1 = std::min(width - 1, static_cast<int>(std::ceil(s.u_px + half_width_px)));
  w.v0 = std::max(0, static_cast<int>(std::floor(s.v_px - half_width_px)));
  w.v1 = std::min(height - 1, static_cast<int>(std::ceil(s.v_px + half_width_px)));
  return w;
}

// Half-width of the render window for a source of `flux_e` electrons.
double WindowHalfWidth(const ImageModel& m, double flux_e) {
  double r = m.window_fwhm * m.fwhm_px;
  const double threshold = std::max(m.wing_threshold_e, 1e-12);
  if (m.psf == PsfType::kGaussian) {
    const double sigma = m.fwhm_px / kFwhmPerSigma;
    const double peak = flux_e / (kTwoPi * sigma * sigma);
    if (peak > threshold) r = std::max(r, sigma * std::sqrt(2.0 * std::log(peak / threshold)));
  } else {
    const double beta = m.moffat_beta;
    const double alpha = m.fwhm_px / (2.0 * std::sqrt(std::pow(2.0, 1.0 / beta) - 1.0));
    const double peak = flux_e * (beta - 1.0) / (kPi * alpha * alpha);
    if (peak > threshold) {
      r = std::max(r, alpha * std::sqrt(std::pow(peak / threshold, 1.0 / beta) - 1.0));
    }
  }
  return std::min(r, m.max_window_fwhm * m.fwhm_px);
}

void AddGaussian(const ImageModel& m, const RenderSource& s, double flux_e, const Window& w,
                 int width, PixelVector& electrons) {
  const double sigma = m.fwhm_px / kFwhmPerSigma;
  std::vector<double> fu(w.u1 - w.u0 + 1), fv(w.v1 - w.v0 + 1);
  for (int u = w.u0; u <= w.u1; ++u) fu[u - w.u0] = GaussianInterval(u - 0.5, u + 0.5, s.u_px, sigma);
  for (int v = w.v0; v <= w.v1; ++v) fv[v - w.v0] = flux_e * GaussianInterval(v - 0.5, v + 0.5, s.v_px, sigma);
  for (int v = w.v0; v <= w.v1; ++v) {
    float* row = electrons.data() + static_cast<size_t>(v) * width;
    const double fvv = fv[v - w.v0];
    for (int u = w.u0; u <= w.u1; ++u) row[u] += static_cast<float>(fvv * fu[u - w.u0]);
  }
}

void AddMoffat(const ImageModel& m, const RenderSource& s, double flux_e, double radius_px,
               const Window& w, int width, PixelVector& electrons) {
  const double beta = m.moffat_beta;
  const double alpha = m.fwhm_px / (2.0 * std::sqrt(std::pow(2.0, 1.0 / beta) - 1.0));
  const double inv_alpha2 = 1.0 / (alpha * alpha);
  const double norm = flux_e * (beta - 1.0) / (kPi * alpha * alpha);
  const bool beta_is_3 = beta == 3.0;
  auto profile = [&](double dx, double dy) {
    const double q = 1.0 + (dx * dx + dy * dy) * inv_alpha2;
    return beta_is_3 ? 1.0 / (q * q * q) : std::pow(q, -beta);
  };
  const double core_px = 3.0 * m.fwhm_px;
  const double mid_px = 8.0 * m.fwhm_px;
  for (int v = w.v0; v <= w.v1; ++v) {
    float* row = electrons.data() + static_cast<size_t>(v) * width;
    const double dy0 = v - s.v_px;
    for (int u = w.u0; u <= w.u1; ++u) {
      const double dx0 = u - s.u_px;
      const double d = std::sqrt(dx0 * dx0 + dy0 * dy0);
      if (d > radius_px) continue;
      const Quadrature& q = d < core_px ? kGauss5 : (d < mid_px ? kGauss3 : kGauss1);
      double sum = 0;
      for (int j = 0; j < q.n; ++j) {
        double row_sum = 0;
        for (int i = 0; i < q.n; ++i) row_sum += q.w[i] * profile(dx0 + q.x[i], dy0 + q.x[j]);
        sum += q.w[j] * row_sum;
      }
      row[u] += static_cast<float>(norm * sum);
    }
  }
}

double Vignetting(const ImageModel& m, int width, int height, double u, double v) {
  if (m.vignetting_corner_loss == 0) return 1.0;
  const double cu = 0.5 * (width - 1), cv = 0.5 * (height - 1);
  const double r2_corner = cu * cu + cv * cv;
  const double r2 = (u - cu) * (u - cu) + (v - cv) * (v - cv);
  return 1.0 - m.vignetting_corner_loss * r2 / r2_corner;
}

}  // namespace

const char* PsfTypeName(PsfType type) {
  return type == PsfType::kGaussian ? "gaussian" : "moffat";
}

PsfType ParsePsfType(const std::string& name, const std::string& what) {
  if (name == "gaussian") return PsfType::kGaussian;
  if (name == "moffat") return PsfType::kMoffat;
  SKYREG_REQUIRE(false, what << ": expected \"gaussian\" or \"moffat\", got \"" << name << "\"");
  return PsfType::kGaussian;
}

void ImageModel::Check() const {
  SKYREG_REQUIRE(std::isfinite(fwhm_px) && fwhm_px > 0.3 && fwhm_px < 200,
                 "image model: fwhm_px must be in (0.3, 200), got " << fwhm_px);
  SKYREG_REQUIRE(psf != PsfType::kMoffat || (moffat_beta > 1.0 && moffat_beta < 50),
                 "image model: moffat_beta must be in (1, 50), got " << moffat_beta);
  SKYREG_REQUIRE(std::isfinite(zero_point_mag), "image model: zero_point_mag must be finite");
  SKYREG_REQUIRE(exposure_s > 0 && std::isfinite(exposure_s),
                 "image model: exposure_s must be positive, got " << exposure_s);
  SKYREG_REQUIRE(sky_e_per_px_s >= 0 && std::isfinite(sky_e_per_px_s),
                 "image model: sky_e_per_px_s must be >= 0, got " << sky_e_per_px_s);
  SKYREG_REQUIRE(read_noise_e >= 0 && std::isfinite(read_noise_e),
                 "image model: read_noise_e must be >= 0, got " << read_noise_e);
  SKYREG_REQUIRE(gain_e_per_adu > 0 && std::isfinite(gain_e_per_adu),
                 "image model: gain_e_per_adu must be positive, got " << gain_e_per_adu);
  SKYREG_REQUIRE(std::isfinite(bias_adu) && bias_adu >= 0 && bias_adu < kAdcMax,
                 "image model: bias_adu must be in [0, 65535), got " << bias_adu);
  SKYREG_REQUIRE(full_well_e > 0 && std::isfinite(full_well_e),
                 "image model: full_well_e must be positive, got " << full_well_e);
  SKYREG_REQUIRE(hot_pixel_fraction >= 0 && hot_pixel_fraction <= 0.01,
                 "image model: hot_pixel_fraction must be in [0, 0.01], got " << hot_pixel_fraction);
  SKYREG_REQUIRE(hot_pixel_e >= 0 && std::isfinite(hot_pixel_e),
                 "image model: hot_pixel_e must be >= 0, got " << hot_pixel_e);
  SKYREG_REQUIRE(warm_pixel_fraction >= 0 && warm_pixel_fraction <= 0.01,
                 "image model: warm_pixel_fraction must be in [0, 0.01], got " << warm_pixel_fraction);
  SKYREG_REQUIRE(warm_pixel_e >= 0 && std::isfinite(warm_pixel_e),
                 "image model: warm_pixel_e must be >= 0, got " << warm_pixel_e);
  SKYREG_REQUIRE(column_noise_e >= 0 && std::isfinite(column_noise_e),
                 "image model: column_noise_e must be >= 0, got " << column_noise_e);
  SKYREG_REQUIRE(adc_bits >= 8 && adc_bits <= 16,
                 "image model: adc_bits must be in [8, 16], got " << adc_bits);
  SKYREG_REQUIRE(bias_adu < AdcMax(),
                 "image model: bias_adu must be below the ADC top " << AdcMax() << ", got " << bias_adu);
  SKYREG_REQUIRE(vignetting_corner_loss >= 0 && vignetting_corner_loss < 1,
                 "image model: vignetting_corner_loss must be in [0, 1), got "
                     << vignetting_corner_loss);
  SKYREG_REQUIRE(cloud.extinction_mag >= 0 && cloud.extinction_mag <= 20,
                 "image model: cloud.extinction_mag must be in [0, 20], got "
                     << cloud.extinction_mag);
  SKYREG_REQUIRE(cloud.edge_width_px > 0 && std::isfinite(cloud.edge_width_px),
                 "image model: cloud.edge_width_px must be positive, got " << cloud.edge_width_px);
  SKYREG_REQUIRE(std::isfinite(cloud.direction_deg) && std::isfinite(cloud.offset_px),
                 "image model: cloud.direction_deg and cloud.offset_px must be finite");
  SKYREG_REQUIRE(window_fwhm >= 2 && max_window_fwhm >= window_fwhm,
                 "image model: need window_fwhm >= 2 and max_window_fwhm >= window_fwhm, got "
                     << window_fwhm << ", " << max_window_fwhm);
  SKYREG_REQUIRE(poisson_exact_below_e >= 0 && std::isfinite(poisson_exact_below_e),
                 "image model: poisson_exact_below_e must be >= 0, got " << poisson_exact_below_e);
  SKYREG_REQUIRE(wing_threshold_e > 0, "image model: wing_threshold_e must be positive");
}

double ImageModel::AdcMax() const { return std::ldexp(1.0, adc_bits) - 1.0; }

double ImageModel::FluxFromMag(double mag) const {
  return exposure_s * std::pow(10.0, -0.4 * (mag - zero_point_mag));
}

double Transmission(const ImageModel& m, int width, int height, double u_px, double v_px) {
  double t = Vignetting(m, width, height, u_px, v_px);
  if (m.cloud.extinction_mag > 0) {
    const double angle = m.cloud.direction_deg * kDegToRad;
    const double d = (u_px - 0.5 * (width - 1)) * std::cos(angle) +
                     (v_px - 0.5 * (height - 1)) * std::sin(angle) - m.cloud.offset_px;
    const double s = std::clamp(d / m.cloud.edge_width_px + 0.5, 0.0, 1.0);
    t *= std::pow(10.0, -0.4 * m.cloud.extinction_mag * s);
  }
  return t;
}

RenderResult Render(int width,
                    int height,
                    const std::vector<RenderSource>& sources,
                    const ImageModel& model,
                    uint64_t seed,
                    std::optional<uint64_t> hot_pixel_seed,
                    const std::vector<uint8_t>* dark_mask) {
  model.Check();
  SKYREG_REQUIRE(width > 0 && height > 0 && width <= 100000 && height <= 100000,
                 "render: image size must be positive, got " << width << " x " << height);
  RenderResult result;
  result.image = Image(width, height, 0.0f);
  PixelVector& e = result.image.pixels;  // expected electrons first, ADU at the end

  // Sources.
  result.sources.resize(sources.size());
  std::vector<Window> windows(sources.size());
  for (size_t i = 0; i < sources.size(); ++i) {
    const RenderSource& s = sources[i];
    SKYREG_REQUIRE(std::isfinite(s.u_px) && std::isfinite(s.v_px) && std::isfinite(s.flux_e) &&
                       s.flux_e >= 0,
                   "render: source " << i << " has a non-finite position or negative flux");
    RenderedSource& out = result.sources[i];
    out.transmission = Transmission(model, width, height, s.u_px, s.v_px);
    out.flux_e = s.flux_e * out.transmission;
    const double half_width_px = WindowHalfWidth(model, out.flux_e);
    windows[i] = SourceWindow(s, half_width_px, width, height);
    out.in_image = !windows[i].empty();
    if (!out.in_image || out.flux_e == 0) continue;
    if (model.psf == PsfType::kGaussian) {
      AddGaussian(model, s, out.flux_e, windows[i], width, e);
    } else {
      AddMoffat(model, s, out.flux_e, half_width_px, windows[i], width, e);
    }
  }

  // Hot pixels (a fixed pattern for a seed, drawn from its own stream).
  const size_t n_pixels = e.size();
  if (model.hot_pixel_fraction > 0) {
    RandomSampler hot(DeriveSeed(hot_pixel_seed.value_or(seed), kHotPixelStream));
    const size_t count = static_cast<size_t>(std::llround(model.hot_pixel_fraction * n_pixels));
    result.hot_pixels.reserve(count);
    for (size_t k = 0; k < count; ++k) {
      const uint64_t index = hot.Index(n_pixels);
      HotPixel h;
      h.u = static_cast<int>(index % width);
      h.v = static_cast<int>(index / width);
      h.excess_e = model.hot_pixel_e * (0.2 + 0.8 * hot.Uniform());
      result.hot_pixels.push_back(h);
    }
  }
  if (model.warm_pixel_fraction > 0) {
    // Its own stream: adding warm pixels leaves a sensor's hot pixels where they were.
    RandomSampler warm(DeriveSeed(DeriveSeed(hot_pixel_seed.value_or(seed), kHotPixelStream), 1));
    const size_t count = static_cast<size_t>(std::llround(model.warm_pixel_fraction * n_pixels));
    for (size_t k = 0; k < count; ++k) {
      const uint64_t index = warm.Index(n_pixels);
      HotPixel h;
      h.u = static_cast<int>(index % width);
      h.v = static_cast<int>(index / width);
      h.excess_e = model.warm_pixel_e * (0.2 + 0.8 * warm.Uniform());
      h.warm = true;
      result.hot_pixels.push_back(h);
    }
  }
  if (model.column_noise_e > 0) {
    RandomSampler columns(DeriveSeed(hot_pixel_seed.value_or(seed), kColumnStream));
    result.column_offset_e.resize(width);
    for (int u = 0; u < width; ++u) {
      result.column_offset_e[u] = static_cast<float>(model.column_noise_e * columns.Normal());
    }
  }

  // Sky background through the vignetting.
  const double sky_e = model.sky_e_per_px_s * model.exposure_s;
  if (sky_e > 0) {
    for (int v = 0; v < height; ++v) {
      float* row = e.data() + static_cast<size_t>(v) * width;
      if (model.vignetting_corner_loss == 0) {
        for (int u = 0; u < width; ++u) row[u] += static_cast<float>(sky_e);
      } else {
        for (int u = 0; u < width; ++u) {
          row[u] += static_cast<float>(sky_e * Vignetting(model, width, height, u, v));
        }
      }
    }
  }
  // Pixels no light reaches (outside a fisheye's image circle, the ground): no sky, no stars.
  if (dark_mask != nullptr) {
    SKYREG_REQUIRE(dark_mask->size() == e.size(),
                   "render: dark mask has " << dark_mask->size() << " pixels, expected "
                                            << e.size());
    for (size_t i = 0; i < e.size(); ++i) {
      if ((*dark_mask)[i]) e[i] = 0.0f;
    }
  }
  for (const HotPixel& h : result.hot_pixels) {
    e[static_cast<size_t>(h.v) * width + h.u] += static_cast<float>(h.excess_e);
  }

  // Saturation flags from the expected image, before noise.
  const double adc_max = model.AdcMax();
  const double adc_top_e = (adc_max - model.bias_adu) * model.gain_e_per_adu;
  const double saturation_e = std::min(model.full_well_e, adc_top_e);
  for (size_t i = 0; i < sources.size(); ++i) {
    RenderedSource& out = result.sources[i];
    if (!out.in_image) continue;
    const int uc = static_cast<int>(std::lround(sources[i].u_px));
    const int vc = static_cast<int>(std::lround(sources[i].v_px));
    double peak = 0;
    for (int v = vc - 1; v <= vc + 1; ++v) {
      for (int u = uc - 1; u <= uc + 1; ++u) {
        if (u >= 0 && v >= 0 && u < width && v < height) {
          peak = std::max(peak, static_cast<double>(e[static_cast<size_t>(v) * width + u]));
        }
      }
    }
    out.peak_e = peak;
    out.saturated = peak >= saturation_e;
  }

  // Noise, full well, gain, bias, ADC.
  RandomSampler noise(DeriveSeed(seed, kNoiseStream));
  const double inv_gain = 1.0 / model.gain_e_per_adu;
  const double read_var = model.read_noise_e * model.read_noise_e;
  for (size_t k = 0; k < n_pixels; ++k) {
    double electrons = e[k];
    if (model.noise) {
      if (electrons < model.poisson_exact_below_e) {
        electrons = noise.Poisson(electrons);
        if (model.read_noise_e > 0) electrons += model.read_noise_e * noise.Normal();
      } else {
        electrons += std::sqrt(electrons + read_var) * noise.Normal();
      }
    }
    electrons = std::min(electrons, model.full_well_e);
    if (!result.column_offset_e.empty()) electrons += result.column_offset_e[k % width];
    double adu = model.bias_adu + electrons * inv_gain;
    if (model.quantize) adu = std::clamp(std::nearbyint(adu), 0.0, adc_max);
    e[k] = static_cast<float>(adu);
  }
  return result;
}

}  // namespace skyreg::simulate
