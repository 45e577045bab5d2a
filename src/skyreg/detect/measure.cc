#include "skyreg/detect/measure.h"

#include <ceres/ceres.h>

#include "skyreg/util/units.h"

#include <algorithm>
#include <cmath>

namespace skyreg::detect_internal {
namespace {

constexpr double kFwhmPerSigma = 2.3548200450309493;  // 2 sqrt(2 ln 2)

// The background-subtracted pixel, a non-finite one as 0 (= the background).
inline float Sub(PixelCache& pixels, int u, int v) {
  const float x = pixels.Diff(u, v);
  return std::isfinite(x) ? x : 0.0f;
}

// Fraction of a unit 1-D Gaussian (sigma) centred at `centre` falling in pixel k.
double PixelFraction(int k, double centre, double sigma) {
  const double s = sigma * std::sqrt(2.0);
  return 0.5 * (std::erf((k + 0.5 - centre) / s) - std::erf((k - 0.5 - centre) / s));
}

// Weighted least squares of a pixel-integrated circular Gaussian plus constant:
//   model(i, j) = F * Px(i) * Py(j) + b,   Px(i) = integral of N(x, sigma^2) over pixel i,
// residual = (data - model) / sigma_pixel. Parameters: x, y, F, sigma, b.
struct GaussianResidual {
  const std::vector<float>* data;
  const std::vector<float>* inv_sigma;
  int u0, v0, w, h;

  template <typename T>
  bool operator()(const T* const p, T* residual) const {
    T ex[32], ey[32];
    const T s = p[3] * T(std::sqrt(2.0));
    for (int i = 0; i < w; ++i) {
      ex[i] = T(0.5) * (erf((T(u0 + i) + T(0.5) - p[0]) / s) - erf((T(u0 + i) - T(0.5) - p[0]) / s));
    }
    for (int j = 0; j < h; ++j) {
      ey[j] = T(0.5) * (erf((T(v0 + j) + T(0.5) - p[1]) / s) - erf((T(v0 + j) - T(0.5) - p[1]) / s));
    }
    for (int j = 0; j < h; ++j) {
      for (int i = 0; i < w; ++i) {
        const size_t k = size_t(j) * w + i;
        residual[k] = (T((*data)[k]) - p[2] * ex[i] * ey[j] - p[4]) * T((*inv_sigma)[k]);
      }
    }
    return true;
  }
};

// The same residuals with their Jacobian written out (the fast path; GaussianResidual through
// Ceres' automatic differentiation is the reference path, MeasureContext::reference_path).
// Automatic differentiation carries a 5-derivative jet through every pixel's residual; here
// the erf terms and their derivatives are computed once per column and per row, and a pixel's
// row of the Jacobian costs a few products. The residuals are GaussianResidual's expression in
// the same order (the same bits); the derivatives agree with the jets' to rounding, so the fit
// converges to the same point (detect_paths_test: within 1e-3 px, in practice ~1e-12).
//   Px(i) = (erf(zp) - erf(zm)) / 2, zp/m = (u0 + i +/- 1/2 - x) / s, s = sqrt(2) sigma;
//   dPx/dx = (g(zm) - g(zp)) / s, dPx/dsigma = (zm g(zm) - zp g(zp)) / sigma,
//   g(z) = exp(-z^2) / sqrt(pi) (= half of erf's derivative).
class GaussianCost : public ceres::CostFunction {
 public:
  GaussianCost(const std::vector<float>* data, const std::vector<float>* inv_sigma, int u0,
               int v0, int w, int h)
      : data_(data), inv_sigma_(inv_sigma), u0_(u0), v0_(v0), w_(w), h_(h) {
    set_num_residuals(w * h);
    mutable_parameter_block_sizes()->push_back(5);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double* p = parameters[0];
    double ex[32], ey[32], dex_dx[32], dey_dy[32], dex_ds[32], dey_ds[32];
    const double s = p[3] * std::sqrt(2.0);
    const bool jacobian = jacobians != nullptr && jacobians[0] != nullptr;
    // Pixel i's upper edge is pixel i + 1's lower one (first + i + 1/2 is exact in double),
    // so erf and g are evaluated once per edge: n + 1 of them.
    auto axis = [&](int first, int n, double centre, double* e, double* de_dc, double* de_ds) {
      double z_low = (double(first) - 0.5 - centre) / s;
      double erf_low = std::erf(z_low);
      double g_low = jacobian ? std::exp(-z_low * z_low) * kInvSqrtPi : 0.0;
      for (int i = 0; i < n; ++i) {
        const double z_high = (double(first + i) + 0.5 - centre) / s;
        const double erf_high = std::erf(z_high);
        e[i] = 0.5 * (erf_high - erf_low);
        if (jacobian) {
          const double g_high = std::exp(-z_high * z_high) * kInvSqrtPi;
          de_dc[i] = (g_low - g_high) / s;
          de_ds[i] = (z_low * g_low - z_high * g_high) / p[3];
          g_low = g_high;
        }
        z_low = z_high;
        erf_low = erf_high;
      }
    };
    axis(u0_, w_, p[0], ex, dex_dx, dex_ds);
    axis(v0_, h_, p[1], ey, dey_dy, dey_ds);
    const float* data = data_->data();
    const float* inv_sigma = inv_sigma_->data();
    for (int j = 0; j < h_; ++j) {
      for (int i = 0; i < w_; ++i) {
        const size_t k = size_t(j) * w_ + i;
        const double is = inv_sigma[k];
        residuals[k] = (double(data[k]) - p[2] * ex[i] * ey[j] - p[4]) * is;
        if (!jacobian) continue;
        double* row = jacobians[0] + 5 * k;
        const double f_is = p[2] * is;
        row[0] = -f_is * dex_dx[i] * ey[j];
        row[1] = -f_is * ex[i] * dey_dy[j];
        row[2] = -ex[i] * ey[j] * is;
        row[3] = -f_is * (dex_ds[i] * ey[j] + ex[i] * dey_ds[j]);
        row[4] = -is;
      }
    }
    return true;
  }

 private:
  static constexpr double kInvSqrtPi = 0.56418958354775628695;  // 1 / sqrt(pi)
  const std::vector<float>* data_;
  const std::vector<float>* inv_sigma_;
  int u0_, v0_, w_, h_;
};

// Refines (u, v) by the Gaussian fit; false when the fit fails or wanders off. With
// extra_radius_px > 0 (a saturated star: the plateau's radius) the window grows by it and
// pixels at or above the saturation level get no weight, so the unclipped wings alone place the
// star.
bool FitGaussian(PixelCache& pixels, double flux_guess, double& u, double& v,
                 double extra_radius_px = 0.0) {
  const MeasureContext& c = pixels.context();
  const double sigma0 = std::sqrt(std::max(0.09, c.psf_sigma_px * c.psf_sigma_px - 1.0 / 12.0));
  const int radius = std::min(
      15, static_cast<int>(std::ceil(3.0 * c.psf_sigma_px + extra_radius_px)) + 1);
  const bool mask = extra_radius_px > 0 && c.saturation_adu > 0;
  const int u0 = std::max(0, static_cast<int>(std::lround(u)) - radius);
  const int v0 = std::max(0, static_cast<int>(std::lround(v)) - radius);
  const int u1 = std::min(c.image->width - 1, static_cast<int>(std::lround(u)) + radius);
  const int v1 = std::min(c.image->height - 1, static_cast<int>(std::lround(v)) + radius);
  const int w = u1 - u0 + 1, h = v1 - v0 + 1;
  if (w < 5 || h < 5) return false;
  std::vector<float> data(size_t(w) * h), inv_sigma(size_t(w) * h);
  for (int j = 0; j < h; ++j) {
    for (int i = 0; i < w; ++i) {
      const size_t k = size_t(j) * w + i;
      data[k] = Sub(pixels, u0 + i, v0 + j);
      double var = std::pow(c.background->Rms(u0 + i, v0 + j), 2);
      if (c.gain_e_per_adu > 0) var += std::max(0.0f, data[k]) / c.gain_e_per_adu;
      inv_sigma[k] = static_cast<float>(1.0 / std::sqrt(std::max(var, 1e-12)));
      if (mask && c.image->at(u0 + i, v0 + j) >= c.saturation_adu) inv_sigma[k] = 0.0f;
    }
  }
  double p[5] = {u, v, std::max(flux_guess, 1e-3), sigma0, 0.0};
  ceres::Problem problem;
  ceres::CostFunction* cost =
      c.reference_path
          ? static_cast<ceres::CostFunction*>(
                new ceres::AutoDiffCostFunction<GaussianResidual, ceres::DYNAMIC, 5>(
                    new GaussianResidual{&data, &inv_sigma, u0, v0, w, h}, w * h))
          : new GaussianCost(&data, &inv_sigma, u0, v0, w, h);
  problem.AddResidualBlock(cost, nullptr, p);
  problem.SetParameterLowerBound(p, 3, 0.2);
  problem.SetParameterUpperBound(p, 3, 4.0 * sigma0 + 1.0);
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 30;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (!summary.IsSolutionUsable() || summary.termination_type == ceres::FAILURE) return false;
  if (!(p[2] > 0) || std::hypot(p[0] - u, p[1] - v) > 1.5) return false;
  u = p[0];
  v = p[1];
  return true;
}

// Centre of the 4-connected plateau of pixels at or above saturation containing (pu, pv) or a
// neighbour of it; false when there is none.
bool PlateauCentre(const MeasureContext& c, int pu, int pv, double& u, double& v,
                   size_t* pixels = nullptr) {
  if (c.saturation_adu <= 0) return false;
  const Image& image = *c.image;
  int su = -1, sv = -1;
  for (int dv = -1; dv <= 1 && su < 0; ++dv)
    for (int du = -1; du <= 1; ++du)
      if (image.Contains(pu + du, pv + dv) && image.at(pu + du, pv + dv) >= c.saturation_adu) {
        su = pu + du;
        sv = pv + dv;
        break;
      }
  if (su < 0) return false;
  // Flood fill inside a local box (plateaus of even the brightest stars are compact).
  constexpr int kBox = 96;
  const int side = 2 * kBox + 1;
  std::vector<uint8_t> visited(size_t(side) * side, 0);
  std::vector<std::pair<int, int>> stack{{su, sv}};
  double sum_u = 0, sum_v = 0;
  size_t count = 0;
  while (!stack.empty()) {
    auto [x, y] = stack.back();
    stack.pop_back();
    const int bx = x - su + kBox, by = y - sv + kBox;
    if (bx < 0 || by < 0 || bx >= side || by >= side || !image.Contains(x, y)) continue;
    uint8_t& mark = visited[size_t(by) * side + bx];
    if (mark || image.at(x, y) < c.saturation_adu) continue;
    mark = 1;
    sum_u += x;
    sum_v += y;
    ++count;
    stack.push_back({x + 1, y});
    stack.push_back({x - 1, y});
    stack.push_back({x, y + 1});
    stack.push_back({x, y - 1});
  }
  u = sum_u / count;
  v = sum_v / count;
  if (pixels != nullptr) *pixels = count;
  return true;
}
}  // namespace

double PsfNeighbourRatio(double sigma_px) {
  double lowest = 1.0;
  for (double phase = 0.0; phase <= 0.5 + 1e-9; phase += 0.05) {
    const double centre = PixelFraction(0, phase, sigma_px);
    const double pair = 0.5 * (PixelFraction(-1, phase, sigma_px) + PixelFraction(1, phase, sigma_px));
    lowest = std::min(lowest, pair / centre);
  }
  return lowest;
}

PixelCache::PixelCache(const MeasureContext& c, int centre_u, int centre_v, int half_side)
    : c_(c) {
  if (c.reference_path) return;
  u0_ = centre_u - half_side;
  v0_ = centre_v - half_side;
  side_ = 2 * half_side + 1;
  values_.resize(size_t(side_) * side_);
  filled_.assign(size_t(side_) * side_, 0);
}

bool WindowedCentroid(PixelCache& pixels, double sigma_w, double& u, double& v) {
  const Image& image = *pixels.context().image;
  const double rmax = 4.0 * sigma_w;
  const double inv2 = 1.0 / (2.0 * sigma_w * sigma_w);
  const int span = static_cast<int>(std::ceil(rmax)) + 1;
  std::vector<double> wx(2 * span + 2), wy(2 * span + 2);
  for (int iteration = 0; iteration < 16; ++iteration) {
    const int u0 = std::max(0, static_cast<int>(std::floor(u - rmax)));
    const int u1 = std::min(image.width - 1, static_cast<int>(std::ceil(u + rmax)));
    const int v0 = std::max(0, static_cast<int>(std::floor(v - rmax)));
    const int v1 = std::min(image.height - 1, static_cast<int>(std::ceil(v + rmax)));
    for (int x = u0; x <= u1; ++x) wx[x - u0] = std::exp(-(x - u) * (x - u) * inv2);
    for (int y = v0; y <= v1; ++y) wy[y - v0] = std::exp(-(y - v) * (y - v) * inv2);
    double sum = 0.0, sum_x = 0.0, sum_y = 0.0;
    const double r2max = rmax * rmax;
    for (int y = v0; y <= v1; ++y) {
      const double dy = y - v;
      for (int x = u0; x <= u1; ++x) {
        const double dx = x - u;
        if (dx * dx + dy * dy > r2max) continue;
        float value = pixels.Diff(x, y);
        if (!std::isfinite(value)) continue;
        const double wi = wx[x - u0] * wy[y - v0] * value;
        sum += wi;
        sum_x += wi * dx;
        sum_y += wi * dy;
      }
    }
    if (!(sum > 0.0)) return false;
    const double du = 2.0 * sum_x / sum, dv = 2.0 * sum_y / sum;
    u += du;
    v += dv;
    if (!(u > -0.5 && v > -0.5 && u < image.width - 0.5 && v < image.height - 0.5)) return false;
    if (std::abs(du) < 2e-4 && std::abs(dv) < 2e-4) break;
  }
  return true;
}

DetectedStar MeasureCandidate(const Candidate& candidate, const MeasureContext& c) {
  const Image& image = *c.image;
  DetectedStar star;
  star.detection_sigma = candidate.peak_sigma;
  star.area_px = candidate.area_px;
  if (candidate.blended) star.flags |= kDetectBlended;
  if (candidate.touches_edge) star.flags |= kDetectEdge;
  if (candidate.structure) star.flags |= kDetectExtended;

  // The background-subtracted pixels the measurements below read, kept once computed: a box
  // holding the centroid's window (4 sigma) after the largest move it may make (3 sigma + 1),
  // and the fit's (3 sigma + 1); at most 81 x 81 (beyond it they are computed as read).
  const int window = static_cast<int>(std::ceil(4.0 * c.psf_sigma_px));
  PixelCache pixels(c, candidate.peak_u, candidate.peak_v,
                    std::min(40, window + static_cast<int>(std::ceil(3.0 * c.psf_sigma_px)) + 3));

  // Peak: the brightest background-subtracted pixel next to the significance peak.
  int pu = candidate.peak_u, pv = candidate.peak_v;
  float peak = -INFINITY;
  for (int dv = -1; dv <= 1; ++dv) {
    for (int du = -1; du <= 1; ++du) {
      const int x = candidate.peak_u + du, y = candidate.peak_v + dv;
      if (!image.Contains(x, y)) continue;
      const float value = Sub(pixels, x, y);
      if (value > peak) {
        peak = value;
        pu = x;
        pv = y;
      }
    }
  }
  star.peak_adu = peak;

  // Hot pixel / cosmic-ray test against the PSF's own neighbour ratio. A clipped (saturated)
  // peak is only a lower bound of the true one, so the test still holds for it (a real star's
  // neighbours are at least the ratio times the clipped value); only a saturated PLATEAU (a
  // 4-neighbour clipped too: a bright star's flat top) has no usable ratio. A single saturated
  // pixel is the commonest hot pixel (and sets the automatic saturation level when there are
  // many), so it must not be exempt. A peak on the image's first or last column (row) has one
  // complete pair, the one along that border: the PSF is separable, so along the border its
  // neighbours hold the same ratio wherever the centre lies across it (a hot pixel in column 0
  // escaped every test before); only a corner pixel has no complete pair.
  const bool inside_u = pu > 0 && pu < image.width - 1;
  const bool inside_v = pv > 0 && pv < image.height - 1;
  if ((inside_u || inside_v) && peak > 0) {
    const auto clipped = [&](int x, int y) {
      return x >= 0 && y >= 0 && x < image.width && y < image.height && c.saturation_adu > 0 &&
             image.at(x, y) >= c.saturation_adu;
    };
    const bool plateau_top = clipped(pu, pv) && (clipped(pu - 1, pv) || clipped(pu + 1, pv) ||
                                                 clipped(pu, pv - 1) || clipped(pu, pv + 1));
    double lower_pair = INFINITY;
    if (inside_u) lower_pair = 0.5 * (Sub(pixels, pu - 1, pv) + Sub(pixels, pu + 1, pv));
    if (inside_v) {
      lower_pair =
          std::min(lower_pair, 0.5 * (Sub(pixels, pu, pv - 1) + Sub(pixels, pu, pv + 1)));
    }
    if (!plateau_top && lower_pair < c.sharpness_fraction * c.neighbour_ratio * peak) {
      star.flags |= kDetectTooSharp;
    }
  }
  // Blank (NaN) or infinite pixels near the peak: the star's profile is unknown there (they
  // would read as background and pull the centroid), so it is masked out, not measured.
  {
    const int r = std::max(1, static_cast<int>(std::ceil(1.5 * c.psf_sigma_px)));
    for (int y = std::max(0, pv - r); y <= std::min(image.height - 1, pv + r); ++y) {
      for (int x = std::max(0, pu - r); x <= std::min(image.width - 1, pu + r); ++x) {
        if (!std::isfinite(image.at(x, y))) star.flags |= kDetectMasked;
      }
    }
  }

  // Windowed centroid with the PSF's own width as the window; a clipped (saturated) core has
  // no usable profile, so there the centre of the clipped plateau is taken instead.
  double u = pu, v = pv;
  size_t plateau_pixels = 0;
  const bool plateau = PlateauCentre(c, pu, pv, u, v, &plateau_pixels);
  if (!plateau) {
    if (!WindowedCentroid(pixels, c.psf_sigma_px, u, v) ||
        std::hypot(u - pu, v - pv) > 3.0 * c.psf_sigma_px + 1.0) {
      u = pu;
      v = pv;
    }
  }

  // Aperture flux and its noise.
  const double fwhm_psf = kFwhmPerSigma * c.psf_sigma_px;
  const double r_ap = std::max(2.0, 1.5 * fwhm_psf);
  const int span = static_cast<int>(std::ceil(r_ap));
  const int cu = static_cast<int>(std::lround(u)), cv = static_cast<int>(std::lround(v));
  double flux = 0.0, noise2 = 0.0;
  bool saturated = false;
  for (int y = cv - span; y <= cv + span; ++y) {
    for (int x = cu - span; x <= cu + span; ++x) {
      if ((x - u) * (x - u) + (y - v) * (y - v) > r_ap * r_ap) continue;
      if (!image.Contains(x, y)) {
        star.flags |= kDetectEdge;
        continue;
      }
      flux += Sub(pixels, x, y);
      noise2 += double(c.background->Rms(x, y)) * c.background->Rms(x, y);
      if (c.saturation_adu > 0 && image.at(x, y) >= c.saturation_adu) saturated = true;
    }
  }
  if (saturated) star.flags |= kDetectSaturated;
  if (c.gain_e_per_adu > 0) noise2 += std::max(0.0, flux) / c.gain_e_per_adu;
  star.flux_adu = flux;
  star.flux_sigma_adu = std::sqrt(noise2);
  star.snr = noise2 > 0 ? flux / std::sqrt(noise2) : 0.0;
  star.background_adu = c.background->Background(std::clamp(cu, 0, image.width - 1),
                                                  std::clamp(cv, 0, image.height - 1));

  // Windowed second moments, corrected for the Gaussian window: C = (Cm^-1 - W^-1)^-1.
  {
    const double sw2 = c.psf_sigma_px * c.psf_sigma_px;
    const double rmax = 4.0 * c.psf_sigma_px;
    const int s = static_cast<int>(std::ceil(rmax));
    double sum = 0, sxx = 0, syy = 0, sxy = 0;
    for (int y = cv - s; y <= cv + s; ++y) {
      for (int x = cu - s; x <= cu + s; ++x) {
        if (!image.Contains(x, y)) continue;
        const double dx = x - u, dy = y - v, r2 = dx * dx + dy * dy;
        if (r2 > rmax * rmax) continue;
        const double wi = std::exp(-r2 / (2.0 * sw2)) * Sub(pixels, x, y);
        sum += wi;
        sxx += wi * dx * dx;
        syy += wi * dy * dy;
        sxy += wi * dx * dy;
      }
    }
    if (sum > 0) {
      const double mxx = sxx / sum, myy = syy / sum, mxy = sxy / sum;
      const double det = mxx * myy - mxy * mxy;
      if (det > 0 && mxx > 0 && myy > 0) {
        // Inverse of Cm minus the window's inverse 1/sw2 on the diagonal.
        const double ixx = myy / det - 1.0 / sw2, iyy = mxx / det - 1.0 / sw2, ixy = -mxy / det;
        const double idet = ixx * iyy - ixy * ixy;
        if (idet > 0 && ixx > 0 && iyy > 0) {
          const double cxx = iyy / idet, cyy = ixx / idet, cxy = -ixy / idet;
          const double mean = 0.5 * (cxx + cyy);
          const double diff = std::sqrt(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy);
          const double l1 = mean + diff, l2 = std::max(1e-9, mean - diff);
          star.fwhm_px = kFwhmPerSigma * std::pow(l1 * l2, 0.25);
          star.ellipticity = 1.0 - std::sqrt(l2 / l1);
          star.theta_rad = 0.5 * std::atan2(2.0 * cxy, cxx - cyy);
        }
      }
    }
  }

  const bool fit = c.centroid == CentroidMethod::kGaussianFit ||
                   (c.centroid == CentroidMethod::kAuto && star.snr >= c.fit_min_snr);
  if (plateau && !star.Has(kDetectTooSharp)) {
    // A clipped core: the plateau's centre is off by up to a few tenths of a pixel (its edge
    // is ragged at the pixel scale); a fit of the unclipped wings does better. Kept only when
    // it converges within 1.5 px of the plateau's centre.
    const double plateau_radius = std::sqrt(static_cast<double>(plateau_pixels) / kPi);
    double fu = u, fv = v;
    if (FitGaussian(pixels, flux, fu, fv, std::max(1.0, plateau_radius))) {
      u = fu;
      v = fv;
    } else {
      star.flags |= kDetectFitFailed;
    }
  } else if (fit && !star.Has(kDetectSaturated) && !star.Has(kDetectTooSharp)) {
    double fu = u, fv = v;
    if (FitGaussian(pixels, flux, fu, fv)) {
      u = fu;
      v = fv;
    } else {
      star.flags |= kDetectFitFailed;
    }
  }
  star.u_px = u;
  star.v_px = v;
  // Background-limited matched-filter bound: sigma_x = sqrt(2) sigma_psf / SNR.
  star.position_sigma_px =
      star.snr > 0 ? std::sqrt(2.0) * c.psf_sigma_px / star.snr : c.psf_sigma_px;
  return star;
}

}  // namespace skyreg::detect_internal
