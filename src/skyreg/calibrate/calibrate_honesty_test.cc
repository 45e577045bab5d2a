// Honesty of the reported uncertainties (issues 6 and 14): over 400 synthetic frames with known
// truth and Gaussian centroid noise of known sigma, (estimate - truth) / reported sigma must
// have an RMS in [0.9, 1.1] for every solved parameter. With 400 frames the RMS of 400 unit
// normal z-scores has a standard deviation of about 1/sqrt(800) = 0.035, so the band is about
// +-2.8 of those around 1 (the seeds are fixed: the test is deterministic). Sigmas 20 % too
// large give an RMS of 1/1.2 = 0.83 and sigmas 20 % too small 1.2, both outside; the test also
// checks that this particular run would have caught either (rms / 1.2 < 0.9, rms * 1.2 > 1.1).
// The narrow-field frames go through FitCamera (camera_fit.h), the path a solve takes, so the
// distortion model choice and its widened sigmas are covered (docs/solve.md, "Model choice").
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "eval/testing/calibrate_synthetic.h"
#include "skyreg/calibrate/calibrate.h"
#include "skyreg/calibrate/camera_fit.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using calibrate_synthetic::AttitudeError;
using calibrate_synthetic::MakeProblem;
using calibrate_synthetic::SyntheticSpec;
using calibrate_synthetic::SyntheticTruth;

constexpr int kFrames = 400;

constexpr double kLow = 0.9;
constexpr double kHigh = 1.1;

class ZScores {
 public:
  void Add(const std::string& name, double error, double sigma) {
    ASSERT_TRUE(std::isfinite(sigma) && sigma > 0) << name;
    auto& [sum, count] = sums_[name];
    sum += (error / sigma) * (error / sigma);
    ++count;
  }
  void ExpectHonest() const {
    for (const auto& [name, entry] : sums_) {
      const double rms = std::sqrt(entry.first / entry.second);
      EXPECT_GE(rms, kLow) << name << ": z-score RMS " << rms << " over " << entry.second;
      EXPECT_LE(rms, kHigh) << name << ": z-score RMS " << rms << " over " << entry.second;
      // Sigmas 20 % too large (too small) would have failed this run.
      EXPECT_LT(rms / 1.2, kLow) << name;
      EXPECT_GT(rms * 1.2, kHigh) << name;
      ::testing::Test::RecordProperty("zrms_" + name, std::to_string(rms));
      printf("  z-score RMS %-9s %.3f over %d frames\n", name.c_str(), rms, entry.second);
    }
  }

 private:
  std::map<std::string, std::pair<double, int>> sums_;
};

void AddFrame(const CalibrationResult& result, const SyntheticTruth& truth, ZScores* z) {
  ASSERT_TRUE(result.summary.success) << result.summary.BriefReport();
  ASSERT_TRUE(result.summary.covariance_ok) << result.summary.BriefReport();
  const auto& u = result.uncertainty;
  const auto& t = truth.intrinsics;
  const Eigen::Vector3d rot = AttitudeError(truth.cam_from_enu, result.cam_from_enu);
  z->Add("rot_x", rot.x() * kRadToArcsec, u.rot_x_sigma_arcsec);
  z->Add("rot_y", rot.y() * kRadToArcsec, u.rot_y_sigma_arcsec);
  z->Add("roll", rot.z() * kRadToArcsec, u.roll_sigma_arcsec);
  const std::pair<const Estimate*, double> values[] = {{&u.fx_px, t.fx},
                                                       {&u.fy_px, t.fy},
                                                       {&u.cx_px, t.cx},
                                                       {&u.cy_px, t.cy},
                                                       {&u.k1, t.k1},
                                                       {&u.k2, t.k2},
                                                       {&u.k3, t.k3},
                                                       {&u.p1, t.p1},
                                                       {&u.p2, t.p2}};
  const char* names[] = {"fx", "fy", "cx", "cy", "k1", "k2", "k3", "p1", "p2"};
  for (int i = 0; i < 9; ++i) {
    if (values[i].first->solved)
      z->Add(names[i], values[i].first->value - values[i].second, values[i].first->sigma);
  }
  z->Add("focal_mm", u.focal_mm.value - std::abs(t.fx) * 6.5e-3, u.focal_mm.sigma);
}

TEST(CalibrateHonesty, NarrowFieldWithPrincipalPointPrior) {
  // The paper's camera; the true principal point is drawn from the same Gaussian the prior
  // states (sigma 1 % of the diagonal), so the posterior sigma is the honest one.
  ZScores z;
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int frame = 0; frame < kFrames; ++frame) {
    SyntheticSpec spec = calibrate_synthetic::PaperSpec();
    const double prior_sigma_px = 0.01 * std::hypot(4608, 3702);
    spec.truth.cx = spec.initial.cx + prior_sigma_px * gauss(rng);
    spec.truth.cy = spec.initial.cy + prior_sigma_px * gauss(rng);
    spec.truth.k1 = 0.5 * gauss(rng);
    spec.pointing.az_rad += 0.5 * gauss(rng);
    spec.pointing.roll_rad += 0.5 * gauss(rng);
    spec.n_stars = 60 + frame % 100;  // 60..159 stars
    SyntheticTruth truth;
    const CalibrationProblem problem = MakeProblem(spec, 1000 + frame, &truth);
    // The path a solve takes (calibrate/camera_fit.h): the automatic parameter set, then the
    // distortion model choice by BIC, which drops k1 where the stars do not support it.
    AddFrame(FitCamera(problem, PlaneCorrection{}).calibration, truth, &z);
  }
  z.ExpectHonest();
}

TEST(CalibrateHonesty, WideFieldWithDistortionAndUnknownSigma) {
  // A small wide-angle camera (1280 x 960, half-diagonal ~30 deg), every parameter free,
  // noise 0.3 px not told to the calibrator: the covariance is scaled by chi2 / dof.
  ZScores z;
  std::mt19937_64 rng(77);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int frame = 0; frame < kFrames; ++frame) {
    SyntheticSpec spec;
    spec.truth = Intrinsics::FromNominal(8.0, 5.0, 1280, 960);  // fx = 1600 px
    spec.truth.fy = spec.truth.fx * (1 + 0.002 * gauss(rng));
    const double prior_sigma_px = 0.01 * std::hypot(1280, 960);
    spec.truth.cx += prior_sigma_px * gauss(rng);
    spec.truth.cy += prior_sigma_px * gauss(rng);
    spec.truth.k1 = -0.1 + 0.02 * gauss(rng);
    spec.truth.k2 = 0.01 * gauss(rng);
    spec.truth.p1 = 5e-4 * gauss(rng);
    spec.truth.p2 = 5e-4 * gauss(rng);
    spec.initial = Intrinsics::FromNominal(8.0, 5.0, 1280, 960);
    spec.pointing = {gauss(rng), 0.8 + 0.2 * gauss(rng), gauss(rng)};
    spec.attitude_error_rad = 3e-3;
    spec.n_stars = 120 + frame % 80;
    spec.sigma_px = 0.3;
    spec.give_sigma = false;
    SyntheticTruth truth;
    const CalibrationProblem problem = MakeProblem(spec, 5000 + frame, &truth);
    CalibrateOptions options;
    options.auto_params = false;
    options.params = IntrinsicsParamSet::Parse("fxfy,pp,k1,k2,p");
    const CalibrationResult result = Calibrate(problem, options);
    ASSERT_TRUE(result.summary.covariance_scaled);
    AddFrame(result, truth, &z);
  }
  z.ExpectHonest();
}

}  // namespace
}  // namespace skyreg
