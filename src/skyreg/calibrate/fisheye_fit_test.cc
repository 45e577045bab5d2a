// Wide and fisheye cameras end to end against the simulator's truth (issue 20 sections 1 and 5):
// the simulator renders the lens (image circle and ground unlit, stars where the true model puts
// them), and the camera fit, given the simulator's truth pairs with 0.1 px centroid noise,
// chooses the rendered projection by BIC and reproduces the true model over the usable frame.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "eval/testing/test_util.h"
#include "skyreg/calibrate/projection_choice.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using simulate::SimulatedImage;
using simulate::SimulationResult;
using testing::DefaultCatalog;

SimulationResult Simulate(const char* scenario) {
  return simulate::SimulateRig(ParseRig(simulate::ScenarioRig(scenario), scenario),
                               DefaultCatalog());
}

// The truth pairs of the stars above the horizon, 0.1 px Gaussian centroid noise, and a start
// 1 deg off the true attitude with the nominal camera of the user's rig.
CalibrationProblem TruthProblem(const SimulationResult& sim, const SimulatedImage& image,
                                uint64_t seed) {
  CalibrationProblem problem;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.1);
  for (const simulate::TruthStar& t : image.stars) {
    if (!t.star.in_image || t.star.el_rad <= 0 || t.companion) continue;
    CalibrationStar s;
    s.uv_px = t.star.uv_px + Eigen::Vector2d(noise(rng), noise(rng));
    s.dir_in_enu = t.star.dir_in_world;
    problem.stars.push_back(s);
  }
  problem.intrinsics = sim.user_rig.cameras[0].NominalIntrinsics();
  problem.intrinsics.projection = Projection::kPerspective;  // the data must choose
  const Eigen::Quaterniond tilt(Eigen::AngleAxisd(1.0 * kDegToRad, Eigen::Vector3d(0.6, 0.8, 0)));
  problem.cam_from_enu = tilt * image.true_cam_from_enu;
  return problem;
}

// RMS and worst distance between the fitted model's pixel and the true one over a 64 x 64 grid
// of the usable frame (inside the image circle) where the true ray is above `min_el_deg`.
void ModelVsTruth(const CameraFit& fit, const SimulatedImage& image, double min_el_deg,
                  double* rms_px, double* worst_px, int* points) {
  const Intrinsics& truth = image.true_intrinsics;
  double sum = 0;
  *worst_px = 0;
  *points = 0;
  for (int j = 0; j < 64; ++j) {
    for (int i = 0; i < 64; ++i) {
      const Eigen::Vector2d uv((i + 0.5) * truth.width / 64.0 - 0.5,
                               (j + 0.5) * truth.height / 64.0 - 0.5);
      if (!truth.IsInImage(uv)) continue;
      const Eigen::Vector3d dir_in_enu =
          image.true_cam_from_enu.conjugate() * truth.CamFromImg(uv);
      if (!dir_in_enu.allFinite() || AzElFromEnu(dir_in_enu).el_rad < min_el_deg * kDegToRad) {
        continue;
      }
      const Eigen::Vector2d model =
          fit.calibration.intrinsics.ImgFromCam(fit.calibration.cam_from_enu * dir_in_enu);
      const double d = model.allFinite() ? (model - uv).norm() : 1e9;
      sum += d * d;
      *worst_px = std::max(*worst_px, d);
      ++*points;
    }
  }
  *rms_px = std::sqrt(sum / std::max(1, *points));
}

// Mean ADU of the pixels selected by `which` (every 4th pixel each way).
template <typename Which>
double MeanAdu(const SimulatedImage& image, const Which& which) {
  double sum = 0;
  int n = 0;
  for (int v = 0; v < image.true_intrinsics.height; v += 4) {
    for (int u = 0; u < image.true_intrinsics.width; u += 4) {
      if (!which(Eigen::Vector2d(u, v))) continue;
      sum += image.render.image.at(u, v);
      ++n;
    }
  }
  return n > 0 ? sum / n : std::nan("");
}

TEST(FisheyeFit, AllSkyRendersItsCircleAndFitsEquisolidFromTheData) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const SimulationResult sim = Simulate("allsky");
  ASSERT_EQ(sim.images.size(), 1u);
  const SimulatedImage& image = sim.images[0];
  const Intrinsics& truth = image.true_intrinsics;
  ASSERT_EQ(truth.projection, Projection::kEquisolid);
  // Rendering: bias 256 ADU, sky 50 e = 50 ADU inside the circle, nothing outside it.
  const double outside = MeanAdu(image, [&](const Eigen::Vector2d& uv) {
    return std::hypot(uv.x() - truth.cx, uv.y() - truth.cy) > truth.image_circle_px + 3;
  });
  const double inside = MeanAdu(image, [&](const Eigen::Vector2d& uv) {
    return std::hypot(uv.x() - truth.cx, uv.y() - truth.cy) < truth.image_circle_px - 50;
  });
  EXPECT_NEAR(outside, 256.0, 1.0);
  EXPECT_GT(inside, 256.0 + 45.0);
  int below_horizon = 0, in_image = 0;
  for (const simulate::TruthStar& t : image.stars) {
    below_horizon += t.star.el_rad < 0;
    in_image += t.star.in_image;
    if (t.star.in_image) {
      EXPECT_LE(std::hypot(t.star.uv_px.x() - truth.cx, t.star.uv_px.y() - truth.cy),
                truth.image_circle_px);
    }
  }
  EXPECT_EQ(below_horizon, 0);
  EXPECT_GT(in_image, 500);

  const CalibrationProblem problem = TruthProblem(sim, image, 20);
  const ProjectionChoice choice = FitCameraChoosingProjection(problem, PlaneCorrection{});
  std::cout << choice.explanation << "\n";
  ASSERT_GE(choice.chosen_index, 0);
  EXPECT_EQ(choice.projection, Projection::kEquisolid);
  const CalibrationResult& fit = choice.fit.calibration;
  std::cout << fit.summary.BriefReport() << "\n" << fit.intrinsics.ToString() << "\n";
  double rms = 0, worst = 0;
  int points = 0;
  ModelVsTruth(choice.fit, image, 5.0, &rms, &worst, &points);
  std::cout << "all-sky model vs truth above 5 deg: " << rms << " px RMS, worst " << worst
            << " px over " << points << " grid points, " << problem.stars.size() << " stars\n";
  EXPECT_LE(rms, 0.05);
  EXPECT_GT(points, 2000);
  // Honest covariance: the focal length within 3 sigma of the truth.
  EXPECT_LT(std::abs(fit.uncertainty.fx_px.value - std::abs(truth.fx)),
            3 * fit.uncertainty.fx_px.sigma + 1e-9);
  // The candidates on two threads: the same fits, so the same choice to the last bit.
  ProjectionChoiceOptions two_threads;
  two_threads.fit.threads = 2;
  const ProjectionChoice parallel = FitCameraChoosingProjection(problem, PlaneCorrection{}, two_threads);
  EXPECT_EQ(parallel.explanation, choice.explanation);
  EXPECT_EQ(parallel.fit.calibration.intrinsics.fx, fit.intrinsics.fx);
  EXPECT_EQ(parallel.fit.calibration.intrinsics.k1, fit.intrinsics.k1);
  EXPECT_EQ(parallel.fit.calibration.summary.n_used, fit.summary.n_used);
  // The screen (projection_choice.h): the orthographic model cannot hold a lens to 86 deg off
  // its axis and is not fitted; with no screen it is, and loses, and the choice is the same fit.
  bool orthographic_screened = false;
  for (const ProjectionCandidate& c : choice.candidates) {
    if (c.projection == Projection::kOrthographic) orthographic_screened = c.message.rfind("screened out", 0) == 0;
  }
  EXPECT_TRUE(orthographic_screened) << choice.explanation;
  ProjectionChoiceOptions unscreened;
  unscreened.screen_variance_ratio = 1e300;
  const ProjectionChoice every = FitCameraChoosingProjection(problem, PlaneCorrection{}, unscreened);
  std::cout << "unscreened: " << every.explanation << "\n";
  EXPECT_EQ(every.projection, choice.projection);
  EXPECT_EQ(every.fit.calibration.intrinsics.fx, fit.intrinsics.fx);
  EXPECT_EQ(every.fit.calibration.intrinsics.k1, fit.intrinsics.k1);
}

TEST(FisheyeFit, DiagonalFisheyeRendersTheGroundDarkAndFitsEquisolid) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const SimulationResult sim = Simulate("fisheye-diagonal");
  const SimulatedImage& image = sim.images[0];
  const Intrinsics& truth = image.true_intrinsics;
  auto elevation_deg = [&](const Eigen::Vector2d& uv) {
    return AzElFromEnu(image.true_cam_from_enu.conjugate() * truth.CamFromImg(uv)).el_rad *
           kRadToDeg;
  };
  const double ground = MeanAdu(image, [&](const Eigen::Vector2d& uv) { return elevation_deg(uv) < -1; });
  const double sky = MeanAdu(image, [&](const Eigen::Vector2d& uv) { return elevation_deg(uv) > 1; });
  EXPECT_NEAR(ground, 256.0, 1.0);
  EXPECT_GT(sky, 256.0 + 45.0);
  const CalibrationProblem problem = TruthProblem(sim, image, 15);
  const ProjectionChoice choice = FitCameraChoosingProjection(problem, PlaneCorrection{});
  std::cout << choice.explanation << "\n";
  EXPECT_EQ(choice.projection, Projection::kEquisolid);
  double rms = 0, worst = 0;
  int points = 0;
  ModelVsTruth(choice.fit, image, 5.0, &rms, &worst, &points);
  std::cout << "diagonal fisheye model vs truth above 5 deg: " << rms << " px RMS, worst "
            << worst << " px over " << points << " grid points, " << problem.stars.size()
            << " stars\n";
  EXPECT_LE(rms, 0.05);
}

// The meteor camera is a perspective lens with strong barrel distortion: FitCamera with the
// perspective model as a solve runs it. (ImplausibleDistortion's shift rule was 25 % of the
// half diagonal, which the true lens itself breaks, 399 px at the corners; it is 50 % since.)
TEST(FisheyeFit, MeteorCameraFitsPerspective) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const SimulationResult sim = Simulate("meteor");
  const SimulatedImage& image = sim.images[0];
  EXPECT_EQ(image.true_intrinsics.projection, Projection::kPerspective);
  const CalibrationProblem problem = TruthProblem(sim, image, 88);
  const CameraFit fit = FitCamera(problem, PlaneCorrection{});
  std::cout << fit.calibration.summary.BriefReport() << "\n";
  ASSERT_TRUE(fit.calibration.summary.success);
  double rms = 0, worst = 0;
  int points = 0;
  ModelVsTruth(fit, image, 5.0, &rms, &worst, &points);
  std::cout << "meteor model vs truth above 5 deg: " << rms << " px RMS, worst " << worst
            << " px over " << points << " grid points, " << problem.stars.size() << " stars\n";
  EXPECT_LE(rms, 0.02);
}

}  // namespace
}  // namespace skyreg
