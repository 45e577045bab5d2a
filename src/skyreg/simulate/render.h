// skyreg/simulate/render.h: renders point sources into a realistic sensor image.
//
// The renderer knows nothing of the sky: it takes sources already placed at exact pixel
// positions (the predicted star map driven with TRUE parameters puts refraction and lens
// distortion into those positions) with their total flux in photo-electrons, and makes the
// image a camera would record:
//   electrons(u, v) = sum over sources of T(source) * flux_e * PSF pixel integral
//                   + V(u, v) * sky_e_per_px_s * exposure_s + hot pixel excess
// then Poisson shot noise on that mean (Gaussian above poisson_exact_below_e), Gaussian read
// noise, saturation at the full well, a fixed offset per column (column_noise_e: a sensor's
// column pattern, drawn with the hot pixel map), conversion to ADU through gain and bias, and
// the ADC range (adc_bits: 16, or 8 for a machine-vision camera's 8-bit output).
//   T(source) = V(u, v) * C(u, v) at the source position (vignetting times cloud),
//   V = 1 - vignetting_corner_loss * (r / r_corner)^2 (r from the image centre),
//   C = 10^(-0.4 * extinction_mag * s), s a linear ramp from 0 to 1 across the cloud edge.
// The sky background passes the vignetting but not the cloud (a cloud scatters the sky's own
// light back as much as it absorbs it).
//
// PSF (per camera): a Gaussian, integrated exactly over each pixel as a product of erf
// differences, or a Moffat profile I(r) = F (beta - 1) / (pi alpha^2) (1 + r^2 / alpha^2)^-beta
// (Moffat 1969, A&A 3, 455), integrated over each pixel by Gauss-Legendre quadrature (5 x 5
// points near the core, fewer in the wings). Both are normalised to total flux F over the
// plane. Only a window around each source is rendered: +-window_fwhm * FWHM, widened for
// bright sources until the PSF falls below wing_threshold_e, capped at max_window_fwhm; Moffat
// windows are circular (a square cut of power-law wings would pull the centroid).
//
// Pixels follow docs/conventions.md: the centre of pixel (0, 0) is at (u, v) = (0, 0), so
// pixel (i, j) covers [i - 0.5, i + 0.5] x [j - 0.5, j + 0.5].
//
// Determinism: all noise comes from RandomSampler (random.h) seeded with
// DeriveSeed(seed, kNoiseStream), the hot and warm pixel map from DeriveSeed(hot_pixel_seed,
// kHotPixelStream) and the column offsets from DeriveSeed(hot_pixel_seed, kColumnStream):
// the same seed and inputs give bit-identical images with the same build. The random draws do not
// depend on the standard library; only last-bit differences of libm's erf/exp/log between
// platforms could change an output value.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "skyreg/image/image.h"

namespace skyreg::simulate {

enum class PsfType { kGaussian, kMoffat };

// "gaussian" / "moffat"; ParsePsfType throws InputError naming `what` for anything else.
const char* PsfTypeName(PsfType type);
PsfType ParsePsfType(const std::string& name, const std::string& what);

// A partial cloud: attenuation over the part of the field beyond a straight, soft edge.
struct CloudModel {
  // Extinction deep inside the cloud, magnitudes. 0 = no cloud.
  double extinction_mag = 0;
  // Direction of the edge's normal pointing INTO the cloud, in the image, degrees from +u
  // toward +v (0 = the cloud covers the right side, 90 = the bottom).
  double direction_deg = 0;
  // Signed distance of the edge's middle line from the image centre along that normal, px.
  double offset_px = 0;
  // Width of the linear ramp from clear to full extinction, px (> 0).
  double edge_width_px = 200;
};

// The physical image model of one camera and exposure.
struct ImageModel {
  PsfType psf = PsfType::kGaussian;  // PSF shape
  double fwhm_px = 2.5;              // PSF full width at half maximum, px
  double moffat_beta = 3.0;          // Moffat exponent beta (> 1), used for kMoffat
  double zero_point_mag = 19.0;      // magnitude that gives 1 photo-electron per second in total
  double exposure_s = 1.0;           // exposure time, s
  double sky_e_per_px_s = 20.0;      // sky background, photo-electrons per pixel per second
  double read_noise_e = 5.0;         // Gaussian read noise, electrons RMS
  double gain_e_per_adu = 1.0;       // electrons per ADU
  double bias_adu = 500.0;           // offset added to every pixel, ADU
  double full_well_e = 60000.0;      // a pixel holds at most this many electrons
  bool noise = true;                 // false: the expected image, no shot or read noise
  // Shot noise is drawn exactly from the Poisson law below this mean; at and above it, shot
  // and read noise together are one Gaussian of variance mean + read_noise_e^2 (skewness
  // 1/sqrt(mean) <= 0.1 is ignored; three times faster on a bright sky). 0 = always Gaussian.
  double poisson_exact_below_e = 100.0;
  bool quantize = true;              // round ADU to integers and clip to [0, 65535]
  double hot_pixel_fraction = 0;     // fraction of pixels that are hot
  double hot_pixel_e = 20000.0;      // a hot pixel's excess is uniform in [0.2, 1] x this, e-
  double warm_pixel_fraction = 0;    // fraction of pixels that are warm (drawn after the hot ones)
  double warm_pixel_e = 500.0;       // a warm pixel's excess is uniform in [0.2, 1] x this, e-
  double column_noise_e = 0;         // fixed-pattern column offsets: Gaussian sigma, e- (per sensor)
  int adc_bits = 16;                 // ADC depth: ADU are clipped to [0, 2^adc_bits - 1] (8..16)
  double vignetting_corner_loss = 0; // fraction of light lost at the corners (0 = none, < 1)
  CloudModel cloud;                  // partial cloud (extinction_mag 0 = none)
  double window_fwhm = 5.0;          // half-width of a source's render window, in FWHM
  double max_window_fwhm = 40.0;     // the window never exceeds this half-width, in FWHM
  double wing_threshold_e = 0.05;    // bright sources: widen until the PSF is below this, e-

  // Throws InputError naming the field when a value is out of range.
  void Check() const;
  // The ADC's top value, 2^adc_bits - 1 ADU.
  double AdcMax() const;
  // Total photo-electrons of a source of magnitude `mag` in this exposure (before T).
  double FluxFromMag(double mag) const;
};

// A point source at an exact pixel position.
struct RenderSource {
  double u_px = 0;
  double v_px = 0;
  double flux_e = 0;  // total photo-electrons above the atmosphere/cloud and vignetting
};

// What the renderer did with each source (same order as the input).
struct RenderedSource {
  double transmission = 1;   // T at the source: vignetting x cloud
  double flux_e = 0;         // T * input flux: the electrons that reach the sensor
  double peak_e = 0;         // expected electrons in the brightest pixel (source + sky)
  bool saturated = false;    // the expected brightest pixel reaches the full well or ADC top
  bool in_image = false;     // any part of its window falls on the sensor
};

struct HotPixel {
  int u = 0;
  int v = 0;
  double excess_e = 0;
  bool warm = false;  // drawn from the warm population (warm_pixel_fraction)
};

struct RenderResult {
  Image image;                           // ADU (bias included), see ImageModel::quantize
  std::vector<RenderedSource> sources;   // one per input source
  std::vector<HotPixel> hot_pixels;      // the hot (then warm) pixel map that was applied
  std::vector<float> column_offset_e;    // per column offset applied (empty: no column noise)
};

// Stream numbers of DeriveSeed used by Render.
inline constexpr uint64_t kNoiseStream = 1;
inline constexpr uint64_t kHotPixelStream = 2;
inline constexpr uint64_t kColumnStream = 3;

// Renders a width x height image. Noise is drawn from DeriveSeed(seed, kNoiseStream), the hot
// pixel map from DeriveSeed(hot_pixel_seed, kHotPixelStream) (hot_pixel_seed defaults to seed;
// give one per sensor to keep its hot pixels fixed across exposures). dark_mask (optional,
// width * height, row-major): a nonzero pixel receives no light (no sky, no stars: outside a
// fisheye's image circle, the ground below the horizon); it keeps its noise, bias and hot
// pixel. Throws InputError for a bad model or size.
RenderResult Render(int width,
                    int height,
                    const std::vector<RenderSource>& sources,
                    const ImageModel& model,
                    uint64_t seed,
                    std::optional<uint64_t> hot_pixel_seed = std::nullopt,
                    const std::vector<uint8_t>* dark_mask = nullptr);

// Transmission V * C at a pixel position (exposed for the truth file and tests).
double Transmission(const ImageModel& model, int width, int height, double u_px, double v_px);

}  // namespace skyreg::simulate
