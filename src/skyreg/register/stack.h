// skyreg/register/stack.h: fusing the images of registered cameras (`skyreg stack`).
//
// What: every input image is resampled into the frame of one reference camera through the
//   registered pixel mapping (pixel_map.h: undistort, rotate through ENU, distort), with flux
//   conserved, and the resampled images are co-added per pixel (mean, median, or
//   sigma-clipped mean) with a weight map (the number of inputs that contributed).
// Resampling: the output pixel p of the reference camera comes from the source position
//   T(p) = MapPixel(source <- reference). Its value is I_src(T(p)) * |det dT/dp|: a reference
//   pixel covers |det dT/dp| source pixels, so the total flux of a star is kept (surface
//   brightness times pixel area). I_src(T(p)) is interpolated with a Lanczos-3 kernel
//   (Duchon 1979, "Lanczos filtering in one and two dimensions", J. Appl. Meteor. 18, 1016;
//   separable sinc(x) sinc(x/3) on |x| < 3, weights renormalised to sum 1 so a flat field
//   stays flat) or bilinearly. T and det dT/dp are evaluated exactly on a grid every
//   map_step_px pixels and interpolated bilinearly in between (the mapping is smooth; error
//   ~1e-4 px for 16 px cells on the rigs we register). A source position outside the source
//   image [-0.5, w - 0.5] x [-0.5, h - 0.5] gives no value; Lanczos taps outside the image are
//   dropped and the remaining weights renormalised.
// Background: with subtract_background (default) each image's median (sky + bias, estimated
//   on a subsample) is subtracted BEFORE resampling, so the flux scaling does not scale the
//   pedestal and the stack's background is ~0.
// Co-adding: mean of the values present; median; sigma-clipped mean: values farther than
//   clip_sigma * s from the median are dropped, s = max(1.4826 MAD of the pixel's values, the
//   inputs' background noise in quadrature-mean), repeated clip_iterations times.
// Only images of ONE exposure are stacked (the mapping through ENU is exact only at one
//   instant); StackImages does not check it.
// Failure: bad options or an input whose size does not match its camera throw InputError.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "skyreg/image/image.h"
#include "skyreg/register/pixel_map.h"

namespace skyreg {

enum class StackMethod { kMean, kMedian, kSigmaClip };
enum class ResampleKernel { kLanczos3, kBilinear };

// "mean", "median", "sigma-clip"; "lanczos3", "bilinear". Throw InputError naming the choices.
StackMethod ParseStackMethod(std::string_view name);
ResampleKernel ParseResampleKernel(std::string_view name);
const char* StackMethodName(StackMethod method);
const char* ResampleKernelName(ResampleKernel kernel);

struct StackOptions {
  StackMethod method = StackMethod::kMean;
  ResampleKernel kernel = ResampleKernel::kLanczos3;
  // Subtract each input's median background before resampling (see the header comment).
  bool subtract_background = true;
  // Multiply by |det dT/dp| (flux conservation); false keeps surface brightness per pixel.
  bool conserve_flux = true;
  double clip_sigma = 3.0;  // sigma-clip threshold
  int clip_iterations = 3;
  int map_step_px = 16;  // grid step of the exactly evaluated mapping
  int num_threads = 2;   // 0 = hardware threads
  void Check() const;    // throws InputError naming the field
};

// One image and the camera that took it (registered model).
struct StackInput {
  std::string name;
  const Image* image = nullptr;
  CameraModel camera;
};

struct StackInputSummary {
  std::string name;
  double background_adu = 0;     // median subtracted (0 when subtract_background is off)
  double noise_adu = 0;          // 1.4826 MAD of the input
  double coverage_fraction = 0;  // share of the reference pixels this input contributes to
  double mean_flux_scale = 0;    // mean |det dT/dp| over the covered pixels
};

struct StackResult {
  Image stack;   // reference camera's size; 0 where no input contributes
  Image weight;  // number of inputs that contributed to each pixel (after clipping)
  std::vector<StackInputSummary> inputs;
};

// Resamples `source` (taken by camera `src`) into the frame of camera `dst` (see the header
// comment). Pixels with no source value are NaN.
Image ResampleToCamera(const Image& source,
                       const CameraModel& src,
                       const CameraModel& dst,
                       const StackOptions& options,
                       double* mean_flux_scale = nullptr);

// Resamples every input into `reference`'s frame and co-adds them.
StackResult StackImages(const std::vector<StackInput>& inputs,
                        const CameraModel& reference,
                        const StackOptions& options = {});

// Median and 1.4826 MAD of an image's finite values (on a subsample of at most ~1e6 pixels).
void RobustBackground(const Image& image, double* median, double* noise);

}  // namespace skyreg
