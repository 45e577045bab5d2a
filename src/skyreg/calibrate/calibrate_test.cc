// Tests of Calibrate on synthetic problems with known truth (calibrate_synthetic.h): the truth
// comes from the camera module's projection of a chosen camera, never from the calibrator.
#include "skyreg/calibrate/calibrate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>
#include <string>

#include "eval/testing/calibrate_synthetic.h"
#include "skyreg/calibrate/reprojection_problem.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using calibrate_synthetic::AttitudeError;
using calibrate_synthetic::MakeProblem;
using calibrate_synthetic::PaperSpec;
using calibrate_synthetic::PixelToSkyRmsPx;
using calibrate_synthetic::SyntheticTruth;

double InjectedRmsPx(const SyntheticTruth& truth) {
  double sum = 0;
  for (const auto& e : truth.noise_px) sum += e.squaredNorm();
  return std::sqrt(sum / (2.0 * truth.noise_px.size()));  // per axis, like rms_residual_px
}

// RMS per axis of the residuals of the TRUE model (observed - true projection).
double TrueModelRmsPx(const CalibrationProblem& problem, const SyntheticTruth& truth) {
  double sum = 0;
  for (const auto& star : problem.stars) {
    const Eigen::Vector2d uv = truth.intrinsics.ImgFromCam(truth.cam_from_enu * star.dir_in_enu);
    sum += (star.uv_px - uv).squaredNorm();
  }
  return std::sqrt(sum / (2.0 * problem.stars.size()));
}

// One star's residual and Jacobians from ReprojectionCostAnalytic against Ceres' automatic
// differentiation of ChainReprojectionCost (an independent way to differentiate the same
// projection): the same value to rounding (the compiler contracts and vectorises the double and
// the Jet arithmetic differently), 1e-12 relative, and the Jacobians to `jacobian_tol` of their
// row's largest entry. `what` labels a failure.
void ExpectAnalyticJacobiansEqualAutomatic(const Eigen::Vector3d& dir, const Eigen::Vector2d& uv_obs,
                                           double inv_sigma, const reprojection::ScaledIntrinsics& scaled,
                                           const Eigen::Quaterniond& q, double jacobian_tol,
                                           const std::string& what) {
  using reprojection::ChainReprojectionCost;
  using reprojection::ReprojectionCostAnalytic;
  using reprojection::ScaledIntrinsics;
  ceres::AutoDiffCostFunction<ChainReprojectionCost<1>, 2, 4, ScaledIntrinsics::kBlockSize> automatic(
      new ChainReprojectionCost<1>{dir, uv_obs, inv_sigma, &scaled});
  const ReprojectionCostAnalytic analytic(dir, uv_obs, inv_sigma, &scaled);
  const double* parameters[2] = {q.coeffs().data(), scaled.block()};
  double r_auto[2], r_analytic[2], jq_auto[8], jq_analytic[8], jk_auto[18], jk_analytic[18];
  double* j_auto[2] = {jq_auto, jk_auto};
  double* j_analytic[2] = {jq_analytic, jk_analytic};
  ASSERT_TRUE(automatic.Evaluate(parameters, r_auto, j_auto)) << what;
  ASSERT_TRUE(analytic.Evaluate(parameters, r_analytic, j_analytic)) << what;
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(r_analytic[i], r_auto[i], 1e-12 * std::max(1.0, std::abs(r_auto[i]))) << what;
  }
  for (int row = 0; row < 2; ++row) {
    double scale_q = 0, scale_k = 0;
    for (int c = 0; c < 4; ++c) scale_q = std::max(scale_q, std::abs(jq_auto[row * 4 + c]));
    for (int c = 0; c < 9; ++c) scale_k = std::max(scale_k, std::abs(jk_auto[row * 9 + c]));
    for (int c = 0; c < 4; ++c) {
      EXPECT_NEAR(jq_analytic[row * 4 + c], jq_auto[row * 4 + c], jacobian_tol * scale_q)
          << what << " quaternion row " << row << " col " << c;
    }
    for (int c = 0; c < scaled.NumFree(); ++c) {
      EXPECT_NEAR(jk_analytic[row * 9 + c], jk_auto[row * 9 + c], jacobian_tol * scale_k)
          << what << " row " << row << " slot " << c;
    }
  }
}

// The hand-written Jacobians of the star residual against Ceres' automatic differentiation of
// the templated functor (an independent way to differentiate the same projection): mirrored
// and not, every distortion term, single and separate focal lengths, quaternions of norm 1 and
// slightly off (the solver's ambient coordinates are not exactly unit between steps).
TEST(ReprojectionCost, AnalyticJacobiansEqualAutomaticDifferentiation) {
  using reprojection::ScaledIntrinsics;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(-1, 1);
  const char* sets[] = {"f,pp,k1,k2,k3,p", "fxfy,pp,k1", "f", "none", "f,k1,k2,p"};
  int compared = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Intrinsics k;
    k.width = 2000;
    k.height = 1500;
    k.fx = (trial % 3 == 0 ? -1 : 1) * (1500 + 500 * uni(rng));
    k.fy = std::abs(k.fx) * (1 + 0.01 * uni(rng));
    k.cx = 1000 + 30 * uni(rng);
    k.cy = 750 + 30 * uni(rng);
    k.k1 = 0.05 * uni(rng);
    k.k2 = 0.01 * uni(rng);
    k.k3 = 0.002 * uni(rng);
    k.p1 = 1e-3 * uni(rng);
    k.p2 = 1e-3 * uni(rng);
    const ScaledIntrinsics scaled(k, IntrinsicsParamSet::Parse(sets[trial % 5]));
    const Eigen::Vector3d dir = Eigen::Vector3d(0.3 * uni(rng), 0.3 * uni(rng), 1).normalized();
    Eigen::Quaterniond q(Eigen::AngleAxisd(0.2 * uni(rng), Eigen::Vector3d(uni(rng), uni(rng), uni(rng)).normalized()));
    if (trial % 2 == 1) q.coeffs() *= 1 + 1e-3 * uni(rng);
    const Eigen::Vector2d uv_obs(1000 + 500 * uni(rng), 700 + 400 * uni(rng));
    const double inv_sigma = 1.0 / (0.1 + uni(rng) * uni(rng));
    std::ostringstream what;
    what << "trial " << trial << " set " << sets[trial % 5];
    ExpectAnalyticJacobiansEqualAutomatic(dir, uv_obs, inv_sigma, scaled, q, 1e-12, what.str());
    ++compared;
  }
  EXPECT_EQ(compared, 200);
}

// The fisheye projections' Jacobians (ReprojectionCostAnalytic's Jet<6> branch) against Ceres'
// automatic differentiation of the whole residual, over the whole field of a 190 deg lens
// (off-axis angles 0..95 deg, the axis itself included: FisheyeDistortedFromCam's own branch).
TEST(ReprojectionCost, AnalyticJacobiansEqualAutomaticDifferentiationForFisheyes) {
  using reprojection::ScaledIntrinsics;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uni(-1, 1);
  const Projection projections[] = {Projection::kEquidistant, Projection::kEquisolid,
                                    Projection::kStereographic, Projection::kOrthographic};
  const char* sets[] = {"f,pp,k1,k2,k3", "fxfy,pp,k1", "f", "none", "f,k1,k2"};
  int compared = 0;
  for (int trial = 0; trial < 400; ++trial) {
    Intrinsics k;
    k.projection = projections[trial % 4];
    k.width = 2000;
    k.height = 2000;
    k.fx = (trial % 3 == 0 ? -1 : 1) * (700 + 100 * uni(rng));
    k.fy = std::abs(k.fx) * (1 + 0.01 * uni(rng));
    k.cx = 1000 + 30 * uni(rng);
    k.cy = 1000 + 30 * uni(rng);
    k.k1 = 0.03 * uni(rng);
    k.k2 = 0.003 * uni(rng);
    k.k3 = 3e-4 * uni(rng);
    const ScaledIntrinsics scaled(k, IntrinsicsParamSet::Parse(sets[trial % 5]));
    // The orthographic projection's range ends at 90 deg.
    const double max_theta = (k.projection == Projection::kOrthographic ? 85.0 : 95.0) * M_PI / 180;
    const double theta = trial % 50 == 0 ? 0.0 : max_theta * (0.5 + 0.5 * uni(rng));
    const double phi = M_PI * uni(rng);
    const Eigen::Vector3d dir_in_cam(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
    // The quaternion at the identity (trial % 50 == 0: the star on the axis) or a small turn.
    Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
    if (trial % 50 != 0) {
      q = Eigen::Quaterniond(Eigen::AngleAxisd(0.05 * uni(rng), Eigen::Vector3d(uni(rng), uni(rng), uni(rng)).normalized()));
    }
    const Eigen::Vector3d dir = q.conjugate() * dir_in_cam;
    if (trial % 2 == 1) q.coeffs() *= 1 + 1e-3 * uni(rng);
    const Eigen::Vector2d uv_obs(1000 + 500 * uni(rng), 1000 + 500 * uni(rng));
    const double inv_sigma = 1.0 / (0.1 + uni(rng) * uni(rng));
    // As for the perspective cost above, here to 1e-10 of the row's largest entry: the chain of
    // atan2, the polynomial in theta and g reorders more operations than Brown-Conrady's
    // polynomial does.
    std::ostringstream what;
    what << "trial " << trial << " " << ProjectionName(k.projection) << " set " << sets[trial % 5];
    ExpectAnalyticJacobiansEqualAutomatic(dir, uv_obs, inv_sigma, scaled, q, 1e-10, what.str());
    ++compared;
  }
  EXPECT_EQ(compared, 400);
}

// ProjectWithJacobians (the one derivative of the projection the star costs chain, the plane
// step's included) against automatic differentiation of ImgFromCam over (p, the nine
// coefficients), every projection, points off the axis and on it.
TEST(ReprojectionCost, ProjectWithJacobiansEqualsAutomaticDifferentiationOfImgFromCam) {
  using L = IntrinsicsLayout;
  using Jet = ceres::Jet<double, 3 + L::kNumCoefficients>;
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> uni(-1, 1);
  int compared = 0;
  for (int trial = 0; trial < 500; ++trial) {
    Intrinsics k;
    k.projection = static_cast<Projection>(trial % kNumProjections);
    k.width = 2000;
    k.height = 1600;
    k.fx = (trial % 3 == 0 ? -1 : 1) * (900 + 300 * uni(rng));
    k.fy = std::abs(k.fx) * (1 + 0.01 * uni(rng));
    k.cx = 1000 + 30 * uni(rng);
    k.cy = 800 + 30 * uni(rng);
    const bool fisheye = IsFisheye(k.projection);
    k.k1 = (fisheye ? 0.03 : 0.05) * uni(rng);
    k.k2 = (fisheye ? 0.003 : 0.01) * uni(rng);
    k.k3 = (fisheye ? 3e-4 : 0.002) * uni(rng);
    k.p1 = fisheye ? 0.0 : 1e-3 * uni(rng);
    k.p2 = fisheye ? 0.0 : 1e-3 * uni(rng);
    const double max_theta_deg = !fisheye ? 40 : k.projection == Projection::kOrthographic ? 85 : 95;
    const double theta = trial % 25 == 0 ? 0.0 : max_theta_deg * M_PI / 180 * (0.5 + 0.5 * uni(rng));
    const double phi = M_PI * uni(rng);
    // Not of unit length: the projection takes any point along the ray.
    const Eigen::Vector3d p = (1.5 + uni(rng)) * Eigen::Vector3d(std::sin(theta) * std::cos(phi),
                                                                 std::sin(theta) * std::sin(phi), std::cos(theta));
    const std::array<double, L::kNumParams> full = k.Params();
    Jet params[L::kNumParams], point[3], uv_jet[2];
    for (int i = 0; i < L::kNumParams; ++i) params[i] = Jet(full[i]);
    for (int i = 0; i < L::kNumCoefficients; ++i) params[i].v[3 + i] = 1.0;
    for (int i = 0; i < 3; ++i) point[i] = Jet(p(i), i);
    ImgFromCam(params, point, uv_jet);
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> d_uv_p;
    Eigen::Matrix<double, 2, L::kNumCoefficients> d_uv_full;
    reprojection::ProjectWithJacobians(full.data(), p, &uv, &d_uv_p, &d_uv_full);
    // To rounding: values to 1e-12 of their size, derivatives to 1e-10 of the row's largest.
    for (int r = 0; r < 2; ++r) {
      EXPECT_NEAR(uv(r), uv_jet[r].a, 1e-12 * std::max(1.0, std::abs(uv_jet[r].a))) << "trial " << trial;
      const double scale = uv_jet[r].v.cwiseAbs().maxCoeff();
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(d_uv_p(r, c), uv_jet[r].v(c), 1e-10 * scale)
            << "trial " << trial << " " << ProjectionName(k.projection) << " d/dp row " << r << " col " << c;
      }
      for (int c = 0; c < L::kNumCoefficients; ++c) {
        EXPECT_NEAR(d_uv_full(r, c), uv_jet[r].v(3 + c), 1e-10 * scale)
            << "trial " << trial << " " << ProjectionName(k.projection) << " d/d" << L::kNames[c] << " row " << r;
      }
    }
    ++compared;
  }
  EXPECT_EQ(compared, 500);
}

TEST(Calibrate, PaperSetupMeetsTheAccuracyTargets) {
  const auto spec = PaperSpec();
  for (uint64_t seed : {1u, 2u, 3u}) {
    SyntheticTruth truth;
    const CalibrationProblem problem = MakeProblem(spec, seed, &truth);
    const CalibrationResult result = Calibrate(problem);
    ASSERT_TRUE(result.summary.success) << result.summary.BriefReport();
    SCOPED_TRACE(result.summary.BriefReport());
    EXPECT_EQ(result.summary.n_outliers, 0);
    // Auto picks f, pp, k1 for the 3.5-degree half-diagonal with 150 stars.
    EXPECT_EQ(result.summary.solved.ToString(), "f,pp,k1");
    EXPECT_TRUE(result.summary.principal_point_prior);
    // Issue 6: the fit may not be the limit; the centroid errors are. The injected errors and
    // the true model's residuals are the same numbers here; the fit absorbs 7 of 300 degrees
    // of freedom, so its RMS is below them, and 1.1x is the target.
    const double injected = InjectedRmsPx(truth);
    EXPECT_NEAR(TrueModelRmsPx(problem, truth), injected, 1e-6);  // same noise, checks the helper
    EXPECT_LE(result.summary.rms_residual_px, 1.1 * injected);
    // Issue 6 target: pixel-to-sky over the whole frame vs truth, RMS <= 0.05 px.
    double max_px = 0;
    const double rms_px = PixelToSkyRmsPx(
        truth.intrinsics, truth.cam_from_enu, result.intrinsics, result.cam_from_enu, &max_px);
    EXPECT_LE(rms_px, 0.05) << "max " << max_px;
    // Issue 6 target: focal length error <= 0.02 % (393.02 mm from the 400 mm start).
    const double focal_mm = result.uncertainty.focal_mm.value;
    EXPECT_LE(std::abs(focal_mm - 393.02) / 393.02, 2e-4) << focal_mm;
    // And the reported sigma covers the error (4 sigma: a three-seed check, not a statistic).
    EXPECT_LE(std::abs(focal_mm - 393.02), 4 * result.uncertainty.focal_mm.sigma);
    EXPECT_NEAR(result.uncertainty.k1.value, 0.3, 4 * result.uncertainty.k1.sigma);
    std::printf(
        "seed %d: fit RMS %.4f px vs injected %.4f px; pixel-to-sky RMS %.4f px (max "
        "%.4f); f %.4f +- %.4f mm (error %.5f %%)\n",
        static_cast<int>(seed),
        result.summary.rms_residual_px,
        injected,
        rms_px,
        max_px,
        focal_mm,
        result.uncertainty.focal_mm.sigma,
        100 * (focal_mm - 393.02) / 393.02);
  }
}

TEST(Calibrate, DoubleStarIsFlaggedAndLeavesTheRestUnchanged) {
  // Paper Fig. 5: one blended double star with its centroid several pixels off.
  const auto spec = PaperSpec();
  SyntheticTruth truth;
  CalibrationProblem problem = MakeProblem(spec, 11, &truth);
  CalibrationProblem without = problem;
  const int bad = 17;
  problem.stars[bad].uv_px += Eigen::Vector2d(4.0, -3.0);  // a 5 px blend
  without.stars.erase(without.stars.begin() + bad);

  const CalibrationResult result = Calibrate(problem);
  const CalibrationResult reference = Calibrate(without);
  ASSERT_TRUE(result.summary.success);
  ASSERT_TRUE(reference.summary.success);
  ASSERT_EQ(result.outliers.size(), 1u) << result.summary.BriefReport();
  EXPECT_EQ(result.outliers[0].star_index, bad);
  EXPECT_NEAR(result.outliers[0].residual_px, 5.0, 0.5);  // the fit does not absorb it
  EXPECT_NE(result.outliers[0].reason.find("sigma"), std::string::npos);
  EXPECT_FALSE(result.residuals[bad].used);
  EXPECT_EQ(reference.summary.n_outliers, 0);
  // Same inliers, same final least-squares problem: the solutions agree far inside sigma
  // (0.01 sigma allows for the different LM paths to the same minimum).
  const auto& u = result.uncertainty;
  const auto& r = reference.uncertainty;
  EXPECT_NEAR(u.fx_px.value, r.fx_px.value, 0.01 * r.fx_px.sigma);
  EXPECT_NEAR(u.cx_px.value, r.cx_px.value, 0.01 * r.cx_px.sigma);
  EXPECT_NEAR(u.cy_px.value, r.cy_px.value, 0.01 * r.cy_px.sigma);
  EXPECT_NEAR(u.k1.value, r.k1.value, 0.01 * r.k1.sigma);
  const Eigen::Vector3d rot = AttitudeError(result.cam_from_enu, reference.cam_from_enu);
  EXPECT_LE(std::abs(rot.x()) * kRadToArcsec, 0.01 * r.rot_x_sigma_arcsec);
  EXPECT_LE(std::abs(rot.y()) * kRadToArcsec, 0.01 * r.rot_y_sigma_arcsec);
  EXPECT_LE(std::abs(rot.z()) * kRadToArcsec, 0.01 * r.roll_sigma_arcsec);
}

TEST(Calibrate, SeveralGrossOutliersAreRemoved) {
  // 10 % misidentifications: each star's centroid replaced by a random place 20-200 px away.
  const auto spec = PaperSpec();
  SyntheticTruth truth;
  CalibrationProblem problem = MakeProblem(spec, 5, &truth);
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> angle(0, kTwoPi), radius(20, 200);
  for (int i = 0; i < 15; ++i) {
    const double a = angle(rng), r = radius(rng);
    problem.stars[i * 10].uv_px += r * Eigen::Vector2d(std::cos(a), std::sin(a));
  }
  const CalibrationResult result = Calibrate(problem);
  ASSERT_TRUE(result.summary.success);
  EXPECT_EQ(result.summary.n_outliers, 15) << result.summary.BriefReport();
  for (const auto& outlier : result.outliers) EXPECT_EQ(outlier.star_index % 10, 0);
  EXPECT_LE(
      PixelToSkyRmsPx(truth.intrinsics, truth.cam_from_enu, result.intrinsics, result.cam_from_enu),
      0.05);  // the target holds with the outliers present
}

TEST(Calibrate, TooFewStarsFixesTheWeakestAndSaysSo) {
  auto spec = PaperSpec();
  spec.n_stars = 6;
  spec.truth.k1 = 0;  // the reduced model must be able to fit
  SyntheticTruth truth;
  const CalibrationProblem problem = MakeProblem(spec, 3, &truth);
  CalibrateOptions options;
  options.auto_params = false;
  options.params = IntrinsicsParamSet::Parse("f,pp,k1,k2");
  const CalibrationResult result = Calibrate(problem, options);
  ASSERT_TRUE(result.summary.success) << result.summary.BriefReport();
  // 12 observations: with redundancy 2, at most 6 parameters: attitude + f + pp.
  EXPECT_EQ(result.summary.solved.ToString(), "f,pp");
  ASSERT_EQ(result.summary.fixed.size(), 2u);
  EXPECT_EQ(result.summary.fixed[0].name, "k2");
  EXPECT_EQ(result.summary.fixed[1].name, "k1");
  EXPECT_NE(result.summary.fixed[0].reason.find("too few stars"), std::string::npos);
  EXPECT_NE(result.summary.BriefReport().find("fixed k2"), std::string::npos);
  EXPECT_EQ(result.uncertainty.k1.sigma, 0.0);  // held, not solved
  EXPECT_FALSE(result.uncertainty.k1.solved);
}

TEST(Calibrate, FocalOnlyForTheFewestStarsAndFailureBelowTwo) {
  auto spec = PaperSpec();
  spec.n_stars = 1;
  SyntheticTruth truth;
  const CalibrationResult one = Calibrate(MakeProblem(spec, 3, &truth));
  EXPECT_FALSE(one.summary.success);
  EXPECT_NE(one.summary.BriefReport().find("too few stars"), std::string::npos);
  spec.n_stars = 8;
  spec.truth.k1 = 0;
  spec.truth.cx = spec.initial.cx;
  spec.truth.cy = spec.initial.cy;
  const CalibrationResult eight = Calibrate(MakeProblem(spec, 4, &truth));
  ASSERT_TRUE(eight.summary.success);
  EXPECT_EQ(eight.summary.solved.ToString(), "f");  // auto: pp needs 15 stars, k1 10
  EXPECT_NEAR(eight.uncertainty.focal_mm.value, 393.02, 4 * eight.uncertainty.focal_mm.sigma);
}

TEST(Calibrate, StarBehindTheCameraIsReported) {
  const auto spec = PaperSpec();
  SyntheticTruth truth;
  CalibrationProblem problem = MakeProblem(spec, 8, &truth);
  problem.stars[3].dir_in_enu = -problem.stars[3].dir_in_enu;
  const CalibrationResult result = Calibrate(problem);
  ASSERT_TRUE(result.summary.success);
  ASSERT_EQ(result.outliers.size(), 1u);
  EXPECT_EQ(result.outliers[0].star_index, 3);
  EXPECT_NE(result.outliers[0].reason.find("behind the camera"), std::string::npos);
}

TEST(Calibrate, MirroredImageKeepsItsParity) {
  // A diagonal mirror: fx < 0 in truth and in the start (identification found the parity).
  auto spec = PaperSpec();
  spec.truth.fx = -spec.truth.fx;
  spec.initial.fx = -spec.initial.fx;
  SyntheticTruth truth;
  const CalibrationProblem problem = MakeProblem(spec, 21, &truth);
  const CalibrationResult result = Calibrate(problem);
  ASSERT_TRUE(result.summary.success);
  EXPECT_LT(result.intrinsics.fx, 0);
  EXPECT_GT(result.intrinsics.fy, 0);
  EXPECT_LE(
      PixelToSkyRmsPx(truth.intrinsics, truth.cam_from_enu, result.intrinsics, result.cam_from_enu),
      0.05);
}

// A 35 mm lens on the paper's sensor: half-diagonal 23 deg, strong barrel distortion, the
// principal point off-centre; the start is the data-sheet camera.
calibrate_synthetic::SyntheticSpec WideSpec() {
  calibrate_synthetic::SyntheticSpec spec;
  spec.truth = Intrinsics::FromNominal(35.2, 6.5, 4608, 3702);
  spec.truth.cx += 20;
  spec.truth.cy -= 14;
  spec.truth.k1 = -0.08;
  spec.truth.k2 = 0.02;
  spec.truth.p1 = 2e-4;
  spec.truth.p2 = -1e-4;
  spec.initial = Intrinsics::FromNominal(35.0, 6.5, 4608, 3702);
  spec.pointing = {30 * kDegToRad, 50 * kDegToRad, 10 * kDegToRad};
  return spec;
}

TEST(Calibrate, WideFieldSolvesDistortion) {
  calibrate_synthetic::SyntheticSpec spec = WideSpec();
  spec.n_stars = 300;
  spec.attitude_error_rad = 1e-3;
  SyntheticTruth truth;
  const CalibrationProblem problem = MakeProblem(spec, 31, &truth);
  const CalibrationResult result = Calibrate(problem);
  ASSERT_TRUE(result.summary.success) << result.summary.BriefReport();
  EXPECT_EQ(result.summary.solved.ToString(), "f,pp,k1,k2,k3,p");
  EXPECT_LE(result.summary.rms_residual_px, 1.1 * InjectedRmsPx(truth));
  // Pixel-to-sky against truth: well under the narrow-field target (more stars, 6x the scale).
  EXPECT_LE(
      PixelToSkyRmsPx(truth.intrinsics, truth.cam_from_enu, result.intrinsics, result.cam_from_enu),
      0.05);
}

// Thousands of stars (a wide field, or a deep 24 Mpx frame): the rejection rounds run on 600
// stars spread over the image and the rest are classified afterwards. Against the truth: the
// same outliers found, the full-data final fit as accurate as rejecting on every star, and its
// sigmas from all inliers (so about sqrt(n / 600) smaller than a 600-star fit's).
TEST(Calibrate, ManyStarsRejectOnASpreadSampleAndFitAll) {
  calibrate_synthetic::SyntheticSpec spec = WideSpec();
  spec.n_stars = 4000;
  spec.attitude_error_rad = 1e-3;
  SyntheticTruth truth;
  CalibrationProblem problem = MakeProblem(spec, 77, &truth);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> angle(0, kTwoPi), radius(3, 50);
  for (int i = 0; i < 4000; i += 40) {  // 100 misidentifications, 3-50 px off
    const double a = angle(rng), r = radius(rng);
    problem.stars[i].uv_px += r * Eigen::Vector2d(std::cos(a), std::sin(a));
  }
  CalibrateOptions all;
  all.max_rejection_stars = 0;
  const CalibrationResult full = Calibrate(problem, all);
  const CalibrationResult sampled = Calibrate(problem);  // default: 600
  ASSERT_TRUE(full.summary.success && sampled.summary.success) << sampled.summary.BriefReport();
  EXPECT_EQ(full.summary.rejection_sample, 4000);
  EXPECT_EQ(sampled.summary.rejection_sample, 600);
  // The 100 displaced stars and nothing else (3 px is 30 sigma of the 0.1 px noise).
  for (const CalibrationResult* r : {&full, &sampled}) {
    EXPECT_EQ(r->summary.n_outliers, 100) << r->summary.BriefReport();
    for (const auto& outlier : r->outliers) EXPECT_EQ(outlier.star_index % 40, 0);
  }
  const double full_px =
      PixelToSkyRmsPx(truth.intrinsics, truth.cam_from_enu, full.intrinsics, full.cam_from_enu);
  const double sampled_px = PixelToSkyRmsPx(truth.intrinsics, truth.cam_from_enu,
                                            sampled.intrinsics, sampled.cam_from_enu);
  std::printf("4000 stars: mapping error vs truth %.5f px (rejection on all) / %.5f px (on 600)\n",
              full_px, sampled_px);
  // The final fit is the same least-squares problem over the same inliers, from another start:
  // the same solution to far below its own uncertainty (~0.003 px here).
  EXPECT_NEAR(sampled_px, full_px, 1e-4);
  EXPECT_NEAR(sampled.intrinsics.fx, full.intrinsics.fx, 1e-3 * full.uncertainty.fx_px.sigma);
  EXPECT_NEAR(sampled.uncertainty.fx_px.sigma, full.uncertainty.fx_px.sigma,
              1e-3 * full.uncertainty.fx_px.sigma);
  EXPECT_LE(sampled_px, 0.01);
}

TEST(Calibrate, UnknownSigmaScalesTheCovariance) {
  auto spec = PaperSpec();
  spec.give_sigma = false;
  SyntheticTruth truth;
  const CalibrationResult unknown = Calibrate(MakeProblem(spec, 41, &truth));
  spec.give_sigma = true;
  const CalibrationResult known = Calibrate(MakeProblem(spec, 41, &truth));
  ASSERT_TRUE(unknown.summary.success && known.summary.success);
  EXPECT_TRUE(unknown.summary.covariance_scaled);
  EXPECT_FALSE(known.summary.covariance_scaled);
  // Same data: the scaled sigma is about the known one times the unit-weight sigma of the
  // known fit (~1). Not exactly: with unknown sigma the principal-point prior is weighed
  // against the estimated scatter, not the true 0.1 px; 3 % covers that.
  const double ratio = unknown.uncertainty.fx_px.sigma / known.uncertainty.fx_px.sigma;
  EXPECT_NEAR(ratio, known.summary.unit_weight_sigma, 0.03 * ratio);
  EXPECT_NEAR(known.summary.unit_weight_sigma, 1.0, 0.15);  // chi2/dof of 290 dof: +-8 % (1 sigma)
}

TEST(Calibrate, ReportsDerivedNumbersConsistently) {
  const auto spec = PaperSpec();
  SyntheticTruth truth;
  const CalibrationResult result = Calibrate(MakeProblem(spec, 51, &truth));
  ASSERT_TRUE(result.summary.success);
  const auto& u = result.uncertainty;
  // fx in px and focal in mm: 6.5 um pixels (CONVENTIONS.md: fx_px = focal_mm / pixel_um * 1000).
  EXPECT_NEAR(u.focal_mm.value, std::abs(u.fx_px.value) * 6.5e-3, 1e-9);
  EXPECT_NEAR(u.focal_mm.sigma, u.fx_px.sigma * 6.5e-3, 1e-12);
  // The paper's angular pixel size (3.4" along both axes for 6.5 um at 393 mm).
  EXPECT_NEAR(u.pixel_scale_u_arcsec.value, 6.5e-3 / 393.02 * kRadToArcsec, 1e-3);
  // Mount angles within their sigma of the true pointing (4 sigma).
  EXPECT_NEAR(u.az_rad.value, spec.pointing.az_rad, 4 * u.az_rad.sigma);
  EXPECT_NEAR(u.el_rad.value, spec.pointing.el_rad, 4 * u.el_rad.sigma);
  EXPECT_NEAR(u.mount_roll_rad.value, spec.pointing.roll_rad, 4 * u.mount_roll_rad.sigma);
  ASSERT_EQ(result.covariance_names.size(), 7u);
  EXPECT_EQ(result.covariance_names[3], "fx_px");
  EXPECT_EQ(result.residuals.size(), result.summary.n_stars);
}

TEST(Calibrate, FullSkyModelKeepsRefractionOutOfTheDistortion) {
  // Stars as catalogue places seen through ERFA's full sky model at 20 deg elevation with
  // refraction (~2.6' there, ~10" differential across the field), projected by a camera WITHOUT
  // distortion. Since the directions carry refraction, the fit must find k1 consistent with 0
  // and residuals at the noise level; cam_from_icrs must put the boresight where the sky model
  // says it is.
  Site site;
  site.lon_rad = 116.4075 * kDegToRad;
  site.lat_rad = 39.904 * kDegToRad;
  Weather weather;
  weather.pressure_hpa = 1013;
  weather.temperature_c = 0;
  const ObservedFrame frame(site, ParseIsoUtc("2016-12-20T15:30:00Z"), weather);
  const Intrinsics truth = Intrinsics::FromNominal(393.02, 6.5, 4608, 3702);
  const Eigen::Quaterniond cam_from_enu =
      CamFromEnuFromMount({120 * kDegToRad, 20 * kDegToRad, 15 * kDegToRad});
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> gauss(0, 0.1);
  CalibrationProblem problem;
  problem.frame = &frame;
  problem.pixel_um = 6.5;
  while (problem.stars.size() < 150) {
    // A random pixel's observed direction, turned into a catalogue place at the epoch.
    const Eigen::Vector2d uv(u01(rng) * 4600 + 3, u01(rng) * 3690 + 5);
    const AzEl az_el = AzElFromEnu(cam_from_enu.conjugate() * truth.CamFromImg(uv));
    const RaDec radec = frame.ObservedToIcrs(az_el.az_rad, az_el.el_rad);
    Star star;
    star.ra_rad = radec.ra_rad;
    star.dec_rad = radec.dec_rad;
    star.epoch_jyear = frame.epoch_jyear();
    CalibrationStar calibration_star;
    calibration_star.dir_in_enu = frame.ObservedDirInEnu(star);
    calibration_star.uv_px = truth.ImgFromCam(cam_from_enu * calibration_star.dir_in_enu) +
                             Eigen::Vector2d(gauss(rng), gauss(rng));
    calibration_star.sigma_px = 0.1;
    problem.stars.push_back(calibration_star);
  }
  problem.cam_from_enu = cam_from_enu;
  problem.intrinsics = Intrinsics::FromNominal(400, 6.5, 4608, 3702);
  const CalibrationResult result = Calibrate(problem);
  ASSERT_TRUE(result.summary.success) << result.summary.BriefReport();
  EXPECT_NEAR(result.intrinsics.k1, 0.0, 4 * result.uncertainty.k1.sigma);
  EXPECT_LE(result.summary.rms_residual_px, 0.11);  // noise 0.1 px; fit leaves 7 of 300 dof
  EXPECT_LE(PixelToSkyRmsPx(truth, cam_from_enu, result.intrinsics, result.cam_from_enu), 0.05);
  ASSERT_TRUE(result.has_cam_from_icrs);
  const AzEl boresight = AzElFromEnu(result.cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ());
  const RaDec expected = frame.ObservedToIcrs(boresight.az_rad, boresight.el_rad);
  const Eigen::Vector3d a = IcrsFromRaDec(expected.ra_rad, expected.dec_rad);
  const Eigen::Vector3d b = result.cam_from_icrs.conjugate() * Eigen::Vector3d::UnitZ();
  // The local rigid rotation cannot absorb differential refraction: at 20 deg elevation over a
  // 3.5 deg radius its residual is a few arcsec at the centre.
  EXPECT_LE(std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToArcsec, 5.0);
  EXPECT_TRUE(std::isfinite(result.uncertainty.ra_rad.sigma));
  EXPECT_GT(result.uncertainty.dec_rad.sigma, 0);
}

TEST(Calibrate, SkyFrameProblemWithoutObservedFrame) {
  // A sky-frame solve (the lead's ICRS world): directions in whatever frame the caller gives,
  // no ObservedFrame. The synthetic problem's "ENU" directions stand in for ICRS ones: the fit
  // is the same, cam_from_icrs is the solved cam_from_world, RA/Dec come from it and no
  // horizontal angles are reported.
  SyntheticTruth truth;
  CalibrationProblem problem = MakeProblem(PaperSpec(), 31, &truth);
  problem.directions_in_icrs = true;
  ASSERT_EQ(problem.frame, nullptr);
  const CalibrationResult result = Calibrate(problem);
  ASSERT_TRUE(result.summary.success) << result.summary.BriefReport();
  ASSERT_TRUE(result.summary.covariance_ok);
  ASSERT_TRUE(result.has_cam_from_icrs);
  EXPECT_LT(RotationAngleBetween(result.cam_from_icrs, result.cam_from_enu), 1e-12);
  // The attitude against the truth (the world frame is the caller's): as the ENU case, within
  // 4 sigma of the boresight's reported uncertainty.
  const Eigen::Vector3d error = AttitudeError(truth.cam_from_enu, result.cam_from_enu);
  EXPECT_LT(std::hypot(error.x(), error.y()) * kRadToArcsec,
            4 * result.uncertainty.boresight_sigma_arcsec);
  EXPECT_TRUE(result.uncertainty.ra_rad.solved);
  EXPECT_TRUE(std::isfinite(result.uncertainty.dec_rad.sigma));
  EXPECT_FALSE(result.uncertainty.az_rad.solved);
  // A sky-frame problem with an ObservedFrame is contradictory.
  const ObservedFrame frame(Site{}, ParseIsoUtc("2016-12-20T15:30:00Z"), Weather{});
  problem.frame = &frame;
  EXPECT_THROW(Calibrate(problem), InputError);
}

TEST(Calibrate, RejectsBadInput) {
  const auto spec = PaperSpec();
  SyntheticTruth truth;
  CalibrationProblem problem = MakeProblem(spec, 61, &truth);
  problem.stars[0].sigma_px = 0;  // mixed given / unknown
  EXPECT_THROW(Calibrate(problem), InputError);
  problem = MakeProblem(spec, 61, &truth);
  problem.stars[2].dir_in_enu *= 2;
  EXPECT_THROW(Calibrate(problem), InputError);
  CalibrateOptions options;
  options.outlier_threshold_sigma = 0;
  EXPECT_THROW(Calibrate(MakeProblem(spec, 61, &truth), options), InputError);
}

}  // namespace
}  // namespace skyreg
