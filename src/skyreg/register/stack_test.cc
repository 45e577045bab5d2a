// Stacking registered cameras, measured on simulated rigs (the simulator's noise model and PSF
// are the reference) and on hand-made images.
#include "skyreg/register/stack.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>

#include "eval/testing/test_util.h"
#include "skyreg/detect/detect.h"
#include "skyreg/register/register.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

Intrinsics Pinhole(double f_px, int width, int height) {
  Intrinsics k;
  k.width = width;
  k.height = height;
  k.fx = f_px;
  k.fy = f_px;
  k.cx = (width - 1) / 2.0;
  k.cy = (height - 1) / 2.0;
  return k;
}

// A Gaussian spot of total flux `flux` at (u0, v0), sampled at pixel centres.
Image Spot(int w, int h, double u0, double v0, double sigma, double flux) {
  Image image(w, h, 0.0f);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const double r2 = (u - u0) * (u - u0) + (v - v0) * (v - v0);
      image.at(u, v) = static_cast<float>(flux / (2 * kPi * sigma * sigma) *
                                          std::exp(-0.5 * r2 / (sigma * sigma)));
    }
  }
  return image;
}

double Sum(const Image& image) {
  double s = 0;
  for (float p : image.pixels) s += std::isfinite(p) ? p : 0.0;
  return s;
}

TEST(ResampleToCamera, FluxIsConservedAcrossAFocalChange) {
  // The source camera has 1.25 x the focal length of the destination: a destination pixel
  // covers 1.25^2 source pixels. A spot of flux 1000 (sigma 2.5 px in the source, 2 px in the
  // destination, well sampled) keeps its total flux when the Jacobian scaling is on, and is
  // 1.25^2 = 1.5625 x too faint without it.
  const CameraModel src{Pinhole(1250, 200, 200), Eigen::Quaterniond::Identity()};
  const CameraModel dst{Pinhole(1000, 200, 200), Eigen::Quaterniond::Identity()};
  const Image image = Spot(200, 200, 99.5 + 12.5, 99.5 - 7.5, 2.5, 1000.0);
  for (ResampleKernel kernel : {ResampleKernel::kLanczos3, ResampleKernel::kBilinear}) {
    StackOptions options;
    options.kernel = kernel;
    double mean_scale = 0;
    const Image out = ResampleToCamera(image, src, dst, options, &mean_scale);
    // Interpolation of a 2.5 px Gaussian is good to ~0.5 % in total flux (bilinear smooths
    // but keeps the sum of a well-sampled profile).
    EXPECT_NEAR(Sum(out), 1000.0, 5.0) << ResampleKernelName(kernel);
    EXPECT_NEAR(mean_scale, 1.5625, 1e-6);
    // The spot moved to 10 px right and 6 px above the centre (offsets scale by 1000/1250).
    double su = 0, sv = 0, s = 0;
    for (int v = 0; v < 200; ++v) {
      for (int u = 0; u < 200; ++u) {
        const double p = std::isfinite(out.at(u, v)) ? out.at(u, v) : 0.0;
        su += p * u, sv += p * v, s += p;
      }
    }
    EXPECT_NEAR(su / s, 99.5 + 10.0, 0.02);
    EXPECT_NEAR(sv / s, 99.5 - 6.0, 0.02);
    options.conserve_flux = false;
    EXPECT_NEAR(Sum(ResampleToCamera(image, src, dst, options)), 1000.0 / 1.5625, 4.0);
  }
}

TEST(StackImages, SigmaClipRejectsAHotPixelThatTheMeanKeeps) {
  // Three flat frames of 100 with noise-free values; one has a hot pixel of 10000.
  const CameraModel cam{Pinhole(1000, 32, 32), Eigen::Quaterniond::Identity()};
  Image a(32, 32, 100.0f), b(32, 32, 100.0f), c(32, 32, 100.0f);
  c.at(10, 10) = 10000.0f;
  std::vector<StackInput> inputs = {{"a", &a, cam}, {"b", &b, cam}, {"c", &c, cam}};
  StackOptions options;
  options.subtract_background = false;
  options.kernel = ResampleKernel::kBilinear;  // identity mapping: exact copy
  options.method = StackMethod::kMean;
  EXPECT_NEAR(StackImages(inputs, cam, options).stack.at(10, 10), (100 + 100 + 10000) / 3.0, 1e-2);
  options.method = StackMethod::kSigmaClip;
  const StackResult clipped = StackImages(inputs, cam, options);
  EXPECT_NEAR(clipped.stack.at(10, 10), 100.0, 1e-3);
  EXPECT_EQ(clipped.weight.at(10, 10), 2.0f);
  EXPECT_EQ(clipped.weight.at(3, 3), 3.0f);
  options.method = StackMethod::kMedian;
  EXPECT_NEAR(StackImages(inputs, cam, options).stack.at(10, 10), 100.0, 1e-3);
}

// Four identical small cameras on one mount (same true focal length, principal point and
// distortion, no mounting offsets), one exposure: a rig written for this test.
nlohmann::json IdenticalCamerasRig(int n) {
  nlohmann::json cameras = nlohmann::json::array();
  nlohmann::json truth = nlohmann::json::object();
  for (int i = 0; i < n; ++i) {
    const std::string name = std::string("cam") + static_cast<char>('1' + i);
    cameras.push_back(
        {{"name", name}, {"width", 640}, {"height", 480}, {"focal_mm", 50.0}, {"pixel_um", 9.0}});
    truth[name] = {
        {"focal_mm", 50.4}, {"cx_px", 321.3}, {"cy_px", 238.6}, {"distortion", {{"k1", -0.02}}}};
  }
  return {{"skyreg_rig_version", 1},
          {"site", {{"lon_deg", 116.4075}, {"lat_deg", 39.904}, {"height_m", 50.0}}},
          {"time", "2016-12-07T15:09:29Z"},
          {"mount", {{"az_deg", 146.3578}, {"el_deg", 43.5525}, {"roll_deg", -24.3}}},
          {"cameras", cameras},
          {"simulation",
           {{"seed", 99},
            {"mount_error", {{"sigma_deg", {0.05, 0.05, 0.05}}, {"max_abs_deg", 0.1}}},
            {"image",
             {{"psf", "moffat"},
              {"fwhm_px", 2.2},
              {"moffat_beta", 3.0},
              {"zero_point_mag", 16.0},
              {"exposure_s", 2.0},
              {"sky_e_per_px_s", 20.0},
              {"read_noise_e", 4.0},
              {"gain_e_per_adu", 1.0},
              {"bias_adu", 500.0},
              {"full_well_e", 60000.0},
              {"hot_pixel_fraction", 1e-4}}},
            {"cameras", truth}}}};
}

// 1.4826 MAD of the pixels farther than 8 px from every rendered star (the truth's list):
// the background noise alone. (Star light is the same in every camera and does not average
// down, so it must not enter the noise measurement.)
double SkyNoise(const Image& image, const simulate::SimulatedImage& truth) {
  std::vector<char> masked(image.pixels.size(), 0);
  for (const simulate::TruthStar& s : truth.stars) {
    const int u0 = static_cast<int>(std::lround(s.star.uv_px.x()));
    const int v0 = static_cast<int>(std::lround(s.star.uv_px.y()));
    for (int v = std::max(0, v0 - 8); v <= std::min(image.height - 1, v0 + 8); ++v) {
      for (int u = std::max(0, u0 - 8); u <= std::min(image.width - 1, u0 + 8); ++u) {
        masked[static_cast<size_t>(v) * image.width + u] = 1;
      }
    }
  }
  std::vector<float> values;
  for (size_t i = 0; i < image.pixels.size(); ++i) {
    if (!masked[i]) values.push_back(image.pixels[i]);
  }
  auto median = [](std::vector<float> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return static_cast<double>(v[v.size() / 2]);
  };
  const double m = median(values);
  for (float& x : values) x = static_cast<float>(std::abs(x - m));
  return 1.4826 * median(values);
}

// Median FWHM of isolated bright stars (S/N > 40) measured by detection.
double MedianFwhm(const Image& image) {
  const DetectionResult d = DetectStars(image);
  std::vector<double> fwhm;
  for (const DetectedStar& s : d.stars) {
    if (s.snr > 40 && s.flags == 0 && s.fwhm_px > 0) fwhm.push_back(s.fwhm_px);
  }
  if (fwhm.empty()) return 0;
  std::nth_element(fwhm.begin(), fwhm.begin() + fwhm.size() / 2, fwhm.end());
  return fwhm[fwhm.size() / 2];
}

TEST(StackImages, IdenticalCamerasBeatNoiseAsOneOverRootNAndKeepStarsSharp) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Catalog& catalog = testing::DefaultCatalog();
  constexpr int kCameras = 4;
  const Rig input = ParseRig(IdenticalCamerasRig(kCameras), "identical-cameras");
  const simulate::SimulationResult sim = simulate::SimulateRig(input, catalog);
  std::vector<Image> images;
  for (const simulate::SimulatedImage& image : sim.images) images.push_back(image.render.image);
  const RegistrationResult reg = RegisterImages(sim.user_rig, images, catalog);
  ASSERT_EQ(reg.summary.solved, kCameras) << reg.summary.message;
  std::vector<StackInput> inputs;
  for (int c = 0; c < kCameras; ++c)
    inputs.push_back({reg.views[c].camera, &images[c], reg.views[c].model});
  const StackResult stack = StackImages(inputs, reg.views[0].model);
  const double single_noise = SkyNoise(images[0], sim.images[0]);
  const double stack_noise = SkyNoise(stack.stack, sim.images[0]);
  double stack_median = 0, stack_mad = 0;
  RobustBackground(stack.stack, &stack_median, &stack_mad);
  const double ratio = stack_noise / single_noise;
  std::cout << "noise: single " << single_noise << " ADU, stack " << stack_noise << " ADU, ratio "
            << ratio << " (1/sqrt(N) = " << 1 / std::sqrt(kCameras) << ")\n";
  // Issue 7: the background noise falls as 1/sqrt(N) within 10 %. The cameras are identical
  // and aligned, so the mapping is the identity to the registration error (~0.01 px) and the
  // resampling does not smooth the noise.
  EXPECT_NEAR(ratio * std::sqrt(kCameras), 1.0, 0.10);
  EXPECT_NEAR(stack_median, 0.0, 0.1 * stack_noise);  // backgrounds were subtracted
  // Issue 7: stars in the stack are no wider than 1.1 x those in any single camera.
  const double stack_fwhm = MedianFwhm(stack.stack);
  for (int c = 0; c < kCameras; ++c) {
    const double single_fwhm = MedianFwhm(images[c]);
    std::cout << "fwhm " << reg.views[c].camera << " " << single_fwhm << " px, stack " << stack_fwhm
              << " px\n";
    ASSERT_GT(single_fwhm, 0);
    EXPECT_LE(stack_fwhm, 1.1 * single_fwhm);
  }
  // Every input covers the whole reference frame (identical pointing) up to the edges.
  for (const StackInputSummary& s : stack.inputs) EXPECT_GT(s.coverage_fraction, 0.97) << s.name;
}

}  // namespace
}  // namespace skyreg
