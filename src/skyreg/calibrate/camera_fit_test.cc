// FitCamera (camera_fit.h) on its own: the plane correction against ERFA's refraction and
// aberration (a sky-frame problem whose directions leave them out), and the distortion model
// choice against cameras whose true distortion terms are known.
#include "skyreg/calibrate/camera_fit.h"

#include <gtest/gtest.h>

#include <ceres/jet.h>

#include <cmath>
#include <random>
#include <vector>

#include "eval/testing/calibrate_synthetic.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/sky/observed.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using calibrate_synthetic::MakeProblem;
using calibrate_synthetic::PixelToSkyRmsPx;
using calibrate_synthetic::SyntheticSpec;
using calibrate_synthetic::SyntheticTruth;

// The model's pixel of an ICRS direction: camera frame, plane correction, intrinsics.
Eigen::Vector2d ModelPixel(const CameraFit& fit, const Eigen::Vector3d& dir_in_icrs) {
  const Eigen::Vector3d q = fit.calibration.cam_from_enu * dir_in_icrs;
  return fit.calibration.intrinsics.ImgFromCam(fit.plane_correction.ApplyToRay(q.normalized()));
}

// The site and instant of the paper's observation (Beijing, 2016-12-07).
Site BeijingSite() {
  Site site;
  site.lon_rad = 116.4075 * kDegToRad;
  site.lat_rad = 39.904 * kDegToRad;
  return site;
}
UtcTime PaperTime() { return ParseIsoUtc("2016-12-07T15:09:29Z"); }

// The astrometric ICRS place the true camera (truth, cam_from_enu) sees at pixel uv, through
// `frame`'s full sky model.
RaDec TrueRaDecAt(const ObservedFrame& frame, const Intrinsics& truth,
                  const Eigen::Quaterniond& cam_from_enu, const Eigen::Vector2d& uv) {
  const AzEl az_el = AzElFromEnu(cam_from_enu.conjugate() * truth.CamFromImg(uv));
  return frame.ObservedToIcrs(az_el.az_rad, az_el.el_rad);
}

// A sky-frame problem made with the full sky model: a camera at (az 200, el `el_deg`) sees the
// OBSERVED directions (refraction at 10 C, 1013 hPa, aberration, ...); the problem gets each
// star's astrometric ICRS direction (ObservedToIcrs, the catalogue place), as a solve without a
// site does. Truth for a pixel: its observed ray turned back into ICRS by ERFA.
struct SkyFrameCase {
  ObservedFrame frame;
  Intrinsics truth;
  Eigen::Quaterniond cam_from_enu;
  CalibrationProblem problem;
};

SkyFrameCase MakeSkyFrameCase(double el_deg, uint64_t seed) {
  Weather weather;
  weather.pressure_hpa = 1013;
  weather.temperature_c = 10;
  SkyFrameCase c{ObservedFrame(BeijingSite(), PaperTime(), weather),
                 Intrinsics::FromNominal(135.0, 6.5, 4608, 3702), Eigen::Quaterniond::Identity(), {}};
  c.truth.k1 = 0.05;
  c.cam_from_enu = CamFromEnuFromMount({200 * kDegToRad, el_deg * kDegToRad, 10 * kDegToRad});
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> gauss(0, 0.05);
  while (c.problem.stars.size() < 200) {
    const Eigen::Vector2d uv(3 + u01(rng) * 4600, 3 + u01(rng) * 3694);
    const RaDec radec = TrueRaDecAt(c.frame, c.truth, c.cam_from_enu, uv);
    CalibrationStar star;
    star.dir_in_enu = IcrsFromRaDec(radec.ra_rad, radec.dec_rad);  // ICRS (directions_in_icrs)
    star.uv_px = uv + Eigen::Vector2d(gauss(rng), gauss(rng));
    c.problem.stars.push_back(star);
  }
  // The start an identification hands over: the rigid rotation that best fits the field.
  const AzEl centre = AzElFromEnu(c.cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ());
  const RaDec boresight = c.frame.ObservedToIcrs(centre.az_rad, centre.el_rad);
  const LocalRotation local = c.frame.EnuFromIcrsRotationNear(boresight.ra_rad, boresight.dec_rad,
                                                              c.truth.HalfDiagonalFovRad());
  c.problem.cam_from_enu = (c.cam_from_enu * Eigen::Quaterniond(local.enu_from_icrs)).normalized();
  c.problem.intrinsics = Intrinsics::FromNominal(135.0, 6.5, 4608, 3702);
  c.problem.directions_in_icrs = true;
  c.problem.pixel_um = 6.5;
  return c;
}

// RMS over a 21 x 21 grid of |model pixel - pixel| for each pixel's true ICRS direction.
double GridErrorRmsPx(const SkyFrameCase& c, const CameraFit& fit) {
  double sum = 0;
  int n = 0;
  for (int iv = 0; iv <= 20; ++iv) {
    for (int iu = 0; iu <= 20; ++iu) {
      const Eigen::Vector2d uv(-0.5 + 4608.0 * iu / 20, -0.5 + 3702.0 * iv / 20);
      const RaDec radec = TrueRaDecAt(c.frame, c.truth, c.cam_from_enu, uv);
      sum += (ModelPixel(fit, IcrsFromRaDec(radec.ra_rad, radec.dec_rad)) - uv).squaredNorm();
      ++n;
    }
  }
  return std::sqrt(sum / n);
}

TEST(CameraFit, PlaneCorrectionTakesUpRefractionInASkyFrameSolve) {
  // A 135 mm lens on the paper's sensor (12.7 x 10.2 deg). At 25 deg elevation differential
  // refraction deforms the field by ~1 px rms against a rigid rotation with the best focal
  // length. The correction models it (camera/plane_correction.h): a zenith found in the camera
  // frame and a scale of the sea-level standard atmosphere's refraction, with no site given.
  // Measured 2026-12-24 (printed below): el 25: 1.007 px without the correction, 0.0125 px with
  // it (the polynomial stretch and quadratic of before: 0.114), zenith 0.5 deg from the truth;
  // el 40: 0.36 and 0.012; at el 60 and 89.9 the polynomial and the refraction model fit alike
  // (0.012 / 0.010 px) and the model choice may keep either. Bounds: the 0.03 px less a
  // third; where refraction is kept (el <= 40), the zenith within 1.5 deg and the scale within
  // 3 sigma of the truth.
  double a0 = 0, b0 = 0, a_true = 0, b_true = 0;
  RefractionConstants(StandardAtmosphere(0.0), &a0, &b0);
  Weather weather;  // MakeSkyFrameCase's
  weather.pressure_hpa = 1013;
  weather.temperature_c = 10;
  RefractionConstants(weather, &a_true, &b_true);
  for (double el_deg : {25.0, 40.0, 60.0, 89.9}) {
    SCOPED_TRACE(el_deg);
    const SkyFrameCase c = MakeSkyFrameCase(el_deg, 11);
    CameraFitOptions without;
    without.max_plane_turns = 0;
    without.max_refraction_turns = 0;
    const CameraFit plain = FitCamera(c.problem, PlaneCorrection{}, without);
    const CameraFit fit = FitCamera(c.problem, PlaneCorrection{});
    ASSERT_TRUE(plain.calibration.summary.success) << plain.calibration.summary.BriefReport();
    ASSERT_TRUE(fit.calibration.summary.success) << fit.calibration.summary.BriefReport();
    const double plain_px = GridErrorRmsPx(c, plain);
    const double fit_px = GridErrorRmsPx(c, fit);
    const PlaneCorrection& pc = fit.plane_correction;
    // Where refraction shapes the field the model choice keeps it; higher up either model fits.
    if (el_deg <= 40) {
      ASSERT_TRUE(pc.HasRefraction()) << fit.plane_model_choice;
    }
    const Eigen::Vector3d true_zenith = c.cam_from_enu * Eigen::Vector3d::UnitZ();
    const double zenith_error_deg = std::acos(std::min(1.0, pc.zenith.dot(true_zenith))) * kRadToDeg;
    const double scale = pc.refraction_a / a0;
    printf("  el %.1f: grid error vs truth without the correction %.4f px, with it %.4f px; %s; zenith %.2f deg "
           "off, scale %.3f +- %.3f (truth %.3f)\n",
           el_deg, plain_px, fit_px, fit.plane_model_choice.c_str(), zenith_error_deg, scale,
           pc.refraction_scale_sigma, a_true / a0);
    EXPECT_TRUE(plain.plane_correction.IsIdentity());
    // The refraction and polynomial turns on two threads (CameraFitOptions::threads): the same
    // fits, so the same choice and camera to the last bit.
    CameraFitOptions two_threads;
    two_threads.threads = 2;
    const CameraFit parallel = FitCamera(c.problem, PlaneCorrection{}, two_threads);
    EXPECT_EQ(parallel.plane_model_choice, fit.plane_model_choice);
    EXPECT_EQ(parallel.calibration.intrinsics.fx, fit.calibration.intrinsics.fx);
    EXPECT_EQ(parallel.calibration.intrinsics.k1, fit.calibration.intrinsics.k1);
    EXPECT_EQ(parallel.plane_correction.refraction_a, pc.refraction_a);
    EXPECT_LT(fit_px, 0.02);
    if (el_deg <= 40) {
      EXPECT_GT(plain_px, 4 * fit_px);
      EXPECT_LT(zenith_error_deg, 1.5);
      EXPECT_LT(std::abs(scale - a_true / a0), 3 * pc.refraction_scale_sigma + 1e-3);
    }
  }
}

// The plane correction's refraction lift (camera/plane_correction.h RefractTowardZenith)
// against ERFA's: eraAtioq's observed direction with the weather's refraction and without,
// in ENU (whose zenith is +z), from 90 deg down to 1 deg elevation (below 2.9 deg both hold
// the lift by the same precautions), and the inverse back.
TEST(CameraFit, RefractionLiftIsErfasAboutAnyZenith) {
  Weather weather;
  weather.pressure_hpa = 1030;
  weather.temperature_c = -15;
  const ObservedFrame with(BeijingSite(), PaperTime(), weather);
  const ObservedFrame without(BeijingSite(), PaperTime(), Weather{});
  double a = 0, b = 0;
  RefractionConstants(weather, &a, &b);
  EXPECT_DOUBLE_EQ(a, with.refraction_a_rad());
  EXPECT_DOUBLE_EQ(b, with.refraction_b_rad());
  // Any zenith: the same directions turned by a rotation R, about R's zenith.
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()));
  double worst = 0, worst_inverse = 0;
  for (double el_deg : {89.99, 80.0, 60.0, 40.0, 25.0, 15.0, 10.0, 5.0, 3.0, 1.0}) {
    for (double az_deg : {0.0, 100.0, 250.0}) {
      const AzEl observed_without{az_deg * kDegToRad, el_deg * kDegToRad};
      const RaDec place = without.ObservedToIcrs(observed_without.az_rad, observed_without.el_rad);
      const Eigen::Vector3d unrefracted = EnuFromAzEl(observed_without);
      const Eigen::Vector3d refracted = EnuFromAzEl(with.IcrsToObserved(place.ra_rad, place.dec_rad));
      const Eigen::Vector3d lifted = turn.conjugate() * RefractTowardZenith(turn * unrefracted, turn * Eigen::Vector3d::UnitZ(), a, b);
      worst = std::max(worst, (lifted - refracted).norm());
      const Eigen::Vector3d back = UnrefractFromZenith(refracted, Eigen::Vector3d::UnitZ(), a, b);
      worst_inverse = std::max(worst_inverse, (back - unrefracted).norm());
      // The refraction is there: at 25 deg ~2', at 1 deg ~20'.
      if (el_deg < 80) {
        EXPECT_GT((refracted - unrefracted).norm(), 30 * kArcsecToRad) << el_deg;
      }
    }
  }
  printf("  lift vs eraAtioq: worst %.3g uas, inverse %.3g uas\n", worst / kArcsecToRad * 1e6,
         worst_inverse / kArcsecToRad * 1e6);
  EXPECT_LT(worst, 1e-6 * kArcsecToRad * 100);         // 100 micro-arcseconds
  EXPECT_LT(worst_inverse, 1e-6 * kArcsecToRad * 100);
}

// The plane points (camera/plane_correction.h) against closed forms: the tangent plane's
// (x/z, y/z) to third order near the axis, the angle itself as the radius out to 180 deg, and
// a correction that keeps a ray beyond 90 deg on its own side of the sky (the tangent plane's
// (x/z, y/z) sent a fisheye's 92 deg ray to 88 deg on the other side).
TEST(CameraFit, PlanePointsHoldRaysBeyondNinetyDegrees) {
  for (double theta_deg : {0.5, 5.0, 30.0, 89.0, 92.0, 120.0, 179.0}) {
    for (double phi_deg : {0.0, 37.0, 200.0}) {
      const double theta = theta_deg * kDegToRad, phi = phi_deg * kDegToRad;
      const Eigen::Vector3d ray(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      const Eigen::Vector2d p = PlanePointOfRay(3.0 * ray);  // any length
      EXPECT_NEAR(p.norm(), theta, 1e-12) << theta_deg;
      EXPECT_NEAR(std::atan2(p.y(), p.x()), std::atan2(std::sin(phi), std::cos(phi)), 1e-12);
      EXPECT_LT((RayOfPlanePoint(p) - ray).norm(), 1e-12) << theta_deg;
      if (theta_deg <= 5.0) {
        const Eigen::Vector2d tangent(ray.x() / ray.z(), ray.y() / ray.z());
        // tan(theta) - theta = theta^3 / 3 + ...
        EXPECT_NEAR((tangent - p).norm(), std::pow(theta, 3) / 3, 0.2 * std::pow(theta, 3));
      }
      PlaneCorrection c;
      c.linear << 1 + 2e-4, 1e-4, 1e-4, 1 - 2e-4;
      c.quadratic << 1e-5, 0, -2e-5, 0, 1e-5, 3e-5;
      const Eigen::Vector3d moved = c.ApplyToRay(ray);
      // A correction of ~1e-4 moves a ray by ~1e-4 rad (the quadratic part by theta^2 ~ 1e-5 x 10).
      EXPECT_LT(std::acos(std::min(1.0, moved.dot(ray))), 1e-3) << theta_deg;
      EXPECT_LT((c.InvertRay(moved) - ray).norm(), 1e-9) << theta_deg;
    }
  }
  EXPECT_EQ(PlanePointOfRay(Eigen::Vector3d(0, 0, 2)), Eigen::Vector2d::Zero());
  EXPECT_FALSE(PlanePointOfRay(Eigen::Vector3d(0, 0, -1)).allFinite());  // the antipode: none
}

// The templated ray path (CorrectRay<T>, camera/plane_correction.h, which the plane step
// differentiates with Ceres Jets) against central differences of the double PlaneCorrection::
// ApplyToRay, with respect to all its inputs (the linear and quadratic parts, the zenith, A, B
// and the ray), at rays that take each branch: a generic one, one on the axis (the plane
// point's and the ray's first-order branches), refraction just above and just below the 0.05
// clamp of the zenith distance's cosine (the held value has no derivative), a fisheye ray
// 100 deg off the axis, and the identity polynomial (the refraction step's, which the Jets
// still differentiate).
TEST(CameraFit, RayPathJetJacobianMatchesCentralDifferencesOfTheDoublePath) {
  constexpr int kInputs = 4 + 6 + 3 + 2 + 3;
  using Jet = ceres::Jet<double, kInputs>;
  struct Case {
    const char* name;
    Eigen::Vector3d ray;
    Eigen::Vector3d zenith;  // zero: no refraction
    bool identity_polynomial;
  };
  const auto unit = [](double theta_deg, double phi_deg) {
    const double t = theta_deg * kDegToRad, f = phi_deg * kDegToRad;
    return Eigen::Vector3d(std::sin(t) * std::cos(f), std::sin(t) * std::sin(f), std::cos(t));
  };
  // The zenith 60 deg off the axis toward -y; a ray at angle z from it along the same great
  // circle has cos z = cos(z): the clamp cases sit at 87.08 and 87.19 deg from the zenith.
  const Eigen::Vector3d zenith = unit(60.0, -90.0);
  const std::vector<Case> cases = {
      {"generic", unit(20.0, 30.0), zenith, false},
      {"axis", Eigen::Vector3d::UnitZ(), Eigen::Vector3d::Zero(), false},  // refraction would move it
      {"above clamp", unit(60.0 - std::acos(0.051) / kDegToRad, -90.0), zenith, false},
      {"below clamp", unit(60.0 - std::acos(0.049) / kDegToRad, -90.0), zenith, false},
      {"fisheye 100 deg", unit(100.0, 120.0), unit(30.0, 100.0), false},
      {"identity polynomial", unit(15.0, 200.0), zenith, true},
  };
  for (const Case& c : cases) {
    PlaneCorrection k;
    if (!c.identity_polynomial) {
      k.linear << 1 + 2e-4, 1e-4, -3e-4, 1 - 1e-4;
      k.quadratic << 1e-5, -2e-5, 3e-5, 2e-5, 1e-5, -1e-5;
    }
    const bool refraction = c.zenith.squaredNorm() > 0;
    k.zenith = c.zenith;
    if (refraction) RefractionConstants(StandardAtmosphere(0.0), &k.refraction_a, &k.refraction_b);
    ASSERT_NEAR(c.ray.norm(), 1.0, 1e-15);
    double x[kInputs];
    for (int i = 0; i < 4; ++i) x[i] = k.linear(i / 2, i % 2);
    for (int i = 0; i < 6; ++i) x[4 + i] = k.quadratic(i / 3, i % 3);
    for (int i = 0; i < 3; ++i) x[10 + i] = k.zenith(i);
    x[13] = k.refraction_a;
    x[14] = k.refraction_b;
    for (int i = 0; i < 3; ++i) x[15 + i] = c.ray(i);
    // The double path at inputs x (the polynomial acts whenever x makes it other than the
    // identity, as in PlaneCorrection).
    const auto apply = [](const double* in) {
      PlaneCorrection m;
      for (int i = 0; i < 4; ++i) m.linear(i / 2, i % 2) = in[i];
      for (int i = 0; i < 6; ++i) m.quadratic(i / 3, i % 3) = in[4 + i];
      m.zenith = Eigen::Vector3d(in[10], in[11], in[12]);
      m.refraction_a = in[13];
      m.refraction_b = in[14];
      return m.ApplyToRay(Eigen::Vector3d(in[15], in[16], in[17]));
    };
    Jet jx[kInputs];
    for (int i = 0; i < kInputs; ++i) jx[i] = Jet(x[i], i);
    Eigen::Matrix<Jet, 2, 2> linear;
    Eigen::Matrix<Jet, 2, 3> quadratic;
    for (int i = 0; i < 4; ++i) linear(i / 2, i % 2) = jx[i];
    for (int i = 0; i < 6; ++i) quadratic(i / 3, i % 3) = jx[4 + i];
    const Eigen::Matrix<Jet, 3, 1> jet_zenith(jx[10], jx[11], jx[12]);
    const Eigen::Matrix<Jet, 3, 1> jet_ray(jx[15], jx[16], jx[17]);
    const Eigen::Matrix<Jet, 3, 1> out =
        CorrectRay<Jet>(jet_ray, refraction, jet_zenith, jx[13], jx[14], true, linear, quadratic);
    // The value is the double path's (the same code; rounding of the polynomial's round trip at
    // the identity).
    EXPECT_LT((Eigen::Vector3d(out.x().a, out.y().a, out.z().a) - apply(x)).norm(), 1e-15) << c.name;
    for (int i = 0; i < kInputs; ++i) {
      if (!refraction && i >= 10 && i < 15) continue;  // not inputs of a path without refraction
      // Step 1e-7 (relative for A and B): truncation ~h^2 ~ 1e-14, rounding ~eps / h ~ 2e-9 of
      // the ray's unit size; far inside the clamp cases' 1e-3 margin.
      const double h = i == 13 || i == 14 ? 1e-7 * std::abs(x[i]) : 1e-7;
      double plus[kInputs], minus[kInputs];
      std::copy(x, x + kInputs, plus);
      std::copy(x, x + kInputs, minus);
      plus[i] += h;
      minus[i] -= h;
      const Eigen::Vector3d central = (apply(plus) - apply(minus)) / (2 * h);
      const Eigen::Vector3d jet(out.x().v(i), out.y().v(i), out.z().v(i));
      // 1e-6 relative, with a floor for the rounding above scaled by the step (A and B's
      // derivatives are large, their steps small).
      EXPECT_LE((jet - central).norm(), 1e-6 * central.norm() + 4e-16 / h)
          << c.name << " input " << i << ": jet " << jet.transpose() << " central " << central.transpose();
    }
  }
}

TEST(CameraFit, PlaneCorrectionStaysOffInAnEnuWorld) {
  SyntheticTruth truth;
  const CalibrationProblem problem = MakeProblem(calibrate_synthetic::PaperSpec(), 5, &truth);
  const CameraFit fit = FitCamera(problem, PlaneCorrection{});
  ASSERT_TRUE(fit.calibration.summary.success);
  EXPECT_TRUE(fit.plane_correction.IsIdentity());
}

// A wide camera (1280 x 960 at fx 1600 px: half-diagonal ~27 deg), where "auto" solves
// k1, k2, p1, p2 and k3 from 400 stars.
SyntheticSpec WideSpec() {
  SyntheticSpec spec;
  spec.truth = Intrinsics::FromNominal(8.0, 5.0, 1280, 960);
  spec.initial = Intrinsics::FromNominal(8.0, 5.0, 1280, 960);
  spec.pointing = {0.3, 0.9, 0.2};
  spec.attitude_error_rad = 2e-3;
  spec.n_stars = 400;
  spec.sigma_px = 0.2;
  spec.give_sigma = false;
  return spec;
}

TEST(CameraFit, ModelChoiceDropsTermsTheStarsDoNotSupport) {
  // The true lens has k1 only: k3 and p1, p2 are noise in a fit, and their polynomials grow
  // beyond the outermost star. The BIC must drop them and keep k1.
  SyntheticSpec spec = WideSpec();
  spec.truth.k1 = -0.12;
  SyntheticTruth truth;
  const CalibrationProblem problem = MakeProblem(spec, 21, &truth);
  const CameraFit fit = FitCamera(problem, PlaneCorrection{});
  ASSERT_TRUE(fit.calibration.summary.success) << fit.calibration.summary.BriefReport();
  ASSERT_TRUE(fit.distortion_tested);
  ASSERT_TRUE(fit.distortion_narrowed) << fit.model_choice;
  EXPECT_GE(fit.chosen_params.radial_terms, 1) << fit.model_choice;
  EXPECT_LT(fit.chosen_params.radial_terms, 3) << fit.model_choice;
  EXPECT_FALSE(fit.chosen_params.tangential) << fit.model_choice;
  // The reported calibration is the chosen model's, and says how it was chosen.
  EXPECT_EQ(fit.calibration.summary.solved.radial_terms, fit.chosen_params.radial_terms);
  EXPECT_NE(fit.calibration.summary.param_choice.find("distortion by BIC"), std::string::npos);
  // The narrower model is at least as close to the truth over the whole frame.
  CameraFitOptions keep_all;
  keep_all.choose_distortion = false;
  const CameraFit full = FitCamera(problem, PlaneCorrection{}, keep_all);
  ASSERT_TRUE(full.calibration.summary.success);
  EXPECT_EQ(full.calibration.summary.solved.radial_terms, 3);
  const double chosen_px = PixelToSkyRmsPx(truth.intrinsics, truth.cam_from_enu,
                                           fit.calibration.intrinsics, fit.calibration.cam_from_enu);
  const double full_px = PixelToSkyRmsPx(truth.intrinsics, truth.cam_from_enu,
                                         full.calibration.intrinsics, full.calibration.cam_from_enu);
  printf("  frame error vs truth: chosen %s %.4f px, full %.4f px\n",
         fit.chosen_params.ToString().c_str(), chosen_px, full_px);
  EXPECT_LE(chosen_px, full_px * 1.05);
}

TEST(CameraFit, ModelChoiceKeepsTermsTheLensHas) {
  // A lens with strong k2 and decentring (p1, p2 ~ 2e-3: ~2 px at the corners): every term is
  // many sigma and must stay.
  SyntheticSpec spec = WideSpec();
  spec.truth.k1 = -0.12;
  spec.truth.k2 = 0.05;
  spec.truth.p1 = 2e-3;
  spec.truth.p2 = -1.5e-3;
  SyntheticTruth truth;
  const CalibrationProblem problem = MakeProblem(spec, 22, &truth);
  const CameraFit fit = FitCamera(problem, PlaneCorrection{});
  ASSERT_TRUE(fit.calibration.summary.success) << fit.calibration.summary.BriefReport();
  ASSERT_TRUE(fit.distortion_tested);
  const IntrinsicsParamSet solved = fit.calibration.summary.solved;
  EXPECT_GE(solved.radial_terms, 2) << fit.model_choice;
  EXPECT_TRUE(solved.tangential) << fit.model_choice;
  EXPECT_LT(PixelToSkyRmsPx(truth.intrinsics, truth.cam_from_enu, fit.calibration.intrinsics,
                            fit.calibration.cam_from_enu),
            0.05);
}

TEST(CameraFit, GivenParameterSetIsNotNarrowed) {
  SyntheticSpec spec = WideSpec();
  spec.truth.k1 = -0.12;
  SyntheticTruth truth;
  const CalibrationProblem problem = MakeProblem(spec, 23, &truth);
  CameraFitOptions options;
  options.calibration.auto_params = false;
  options.calibration.params = IntrinsicsParamSet::Parse("f,pp,k1,k2,k3");
  const CameraFit fit = FitCamera(problem, PlaneCorrection{}, options);
  ASSERT_TRUE(fit.calibration.summary.success);
  EXPECT_FALSE(fit.distortion_tested);
  EXPECT_EQ(fit.calibration.summary.solved.radial_terms, 3);
}

// ---- The refraction scale of an assumed weather ----
// A camera at 25 deg elevation under a real weather that the standard atmosphere misses by
// more than it usually does (a cold high: 1030 hPa, -15 C at sea level, 13.5 % more refraction
// than ISA's 1013 hPa, 15 C); the solve knows the site and the time only.
struct AssumedWeatherCase {
  ObservedFrame truth_frame;
  ObservedFrame assumed_frame;
  Intrinsics truth;
  Eigen::Quaterniond cam_from_enu;
  std::vector<Star> stars;
  CalibrationProblem problem;  // directions from the assumed frame
  std::vector<Eigen::Vector3d> rates;
};

Star StarAt(const RaDec& radec, double epoch_jyear) {
  Star s;
  s.ra_rad = radec.ra_rad;
  s.dec_rad = radec.dec_rad;
  s.epoch_jyear = epoch_jyear;
  return s;
}

AssumedWeatherCase MakeAssumedWeatherCase(double el_deg, uint64_t seed) {
  const Site site = BeijingSite();
  Weather real;
  real.pressure_hpa = 1030;
  real.temperature_c = -15;
  real.relative_humidity = 0.3;
  const UtcTime time = PaperTime();
  AssumedWeatherCase c{ObservedFrame(site, time, real), ObservedFrame(site, time, StandardAtmosphere(0)),
                       Intrinsics::FromNominal(135.0, 6.5, 4608, 3702), Eigen::Quaterniond::Identity(),
                       {}, {}, {}};
  c.truth.k1 = 0.05;
  c.cam_from_enu = CamFromEnuFromMount({200 * kDegToRad, el_deg * kDegToRad, 10 * kDegToRad});
  Weather more = c.assumed_frame.weather();
  more.pressure_hpa *= 1.1;
  const ObservedFrame assumed_more(site, time, more);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> gauss(0, 0.05);
  while (c.problem.stars.size() < 200) {
    const Eigen::Vector2d uv(3 + u01(rng) * 4600, 3 + u01(rng) * 3694);
    const Star star = StarAt(TrueRaDecAt(c.truth_frame, c.truth, c.cam_from_enu, uv), c.truth_frame.epoch_jyear());
    CalibrationStar cs;
    cs.dir_in_enu = c.assumed_frame.ObservedDirInEnu(star);
    cs.uv_px = uv + Eigen::Vector2d(gauss(rng), gauss(rng));
    c.problem.stars.push_back(cs);
    c.rates.push_back((assumed_more.ObservedDirInEnu(star) - cs.dir_in_enu) / 0.1);
    c.stars.push_back(star);
  }
  c.problem.cam_from_enu = c.cam_from_enu;
  c.problem.intrinsics = Intrinsics::FromNominal(135.0, 6.5, 4608, 3702);
  c.problem.pixel_um = 6.5;
  return c;
}

// RMS over a 21 x 21 grid of |model pixel - pixel|: each pixel's true ICRS direction through
// the model's frame (`model_frame`: the weather the fit used) and camera.
double AssumedGridErrorRmsPx(const AssumedWeatherCase& c, const ObservedFrame& model_frame,
                             const CalibrationResult& fit) {
  double sum = 0;
  int n = 0;
  for (int iv = 0; iv <= 20; ++iv) {
    for (int iu = 0; iu <= 20; ++iu) {
      const Eigen::Vector2d uv(-0.5 + 4608.0 * iu / 20, -0.5 + 3702.0 * iv / 20);
      const Star star = StarAt(TrueRaDecAt(c.truth_frame, c.truth, c.cam_from_enu, uv), c.truth_frame.epoch_jyear());
      const Eigen::Vector2d model = fit.intrinsics.ImgFromCam(fit.cam_from_enu * model_frame.ObservedDirInEnu(star));
      sum += (model - uv).squaredNorm();
      ++n;
    }
  }
  return std::sqrt(sum / n);
}

TEST(CameraFit, StandardAtmosphereMatchesThePublishedTable) {
  // ISO 2533 / ICAO standard atmosphere (published tables, by geometric height): 1013.25 hPa
  // and 15.0 C at 0 m, 898.76 hPa and 8.5 C at 1000 m, 795.01 hPa and 2.0 C at 2000 m,
  // 701.21 hPa and -4.5 C at 3000 m.
  struct Row {
    double h_m, p_hpa, t_c;
  };
  for (const Row& r : {Row{0, 1013.25, 15.0}, Row{1000, 898.76, 8.5}, Row{2000, 795.01, 2.0},
                       Row{3000, 701.21, -4.5}}) {
    const Weather w = StandardAtmosphere(r.h_m);
    EXPECT_NEAR(w.pressure_hpa, r.p_hpa, 0.02) << r.h_m;
    EXPECT_NEAR(w.temperature_c, r.t_c, 0.01) << r.h_m;
  }
}

TEST(CameraFit, RefractionScaleOfAnAssumedWeatherIsFittedAtLowElevation) {
  // At 25 deg elevation on a 12.7 x 10.2 deg field the stars measure the refraction scale: the
  // fit must find the real weather's (truth: ERFA's refraction constant A at the two weathers)
  // within 3 sigma, and bring the model to <= 0.02 px of the truth over the frame (issue 21's
  // target from the header alone), where no refraction or the standard atmosphere alone are
  // visibly off. At 60 deg the field says less; the estimate must still be honest.
  struct Case {
    double el_deg, max_fitted_px;
  };
  for (const Case& k : {Case{25.0, 0.02}, Case{60.0, 0.02}}) {
    SCOPED_TRACE(k.el_deg);
    const AssumedWeatherCase c = MakeAssumedWeatherCase(k.el_deg, 31);
    const double true_scale = c.truth_frame.refraction_a_rad() / c.assumed_frame.refraction_a_rad();
    // No refraction at all (the old default without weather).
    CalibrationProblem none = c.problem;
    const Site site = c.truth_frame.site();
    const ObservedFrame vacuum(site, c.truth_frame.time(), Weather{});
    for (size_t i = 0; i < c.stars.size(); ++i) none.stars[i].dir_in_enu = vacuum.ObservedDirInEnu(c.stars[i]);
    const CameraFit fit_none = FitCamera(none, PlaneCorrection{});
    // The standard atmosphere, scale held at 1.
    const CameraFit fit_standard = FitCamera(c.problem, PlaneCorrection{});
    ASSERT_TRUE(fit_none.calibration.summary.success);
    ASSERT_TRUE(fit_standard.calibration.summary.success);
    // The scale fitted, then the frame at that scale, as a solve does (solve/refine.cc).
    const RefractionScaleFit scale = FitRefractionScale(c.problem, c.rates, fit_standard.calibration,
                                                        CalibrateOptions{}, kStandardAtmosphereSigma);
    ASSERT_TRUE(scale.measured) << scale.message;
    Weather used = c.assumed_frame.weather();
    used.pressure_hpa *= scale.scale;
    const ObservedFrame used_frame(site, c.truth_frame.time(), used);
    CalibrationProblem refit = c.problem;
    for (size_t i = 0; i < c.stars.size(); ++i) refit.stars[i].dir_in_enu = used_frame.ObservedDirInEnu(c.stars[i]);
    CameraFitOptions options;
    options.refraction_rates = &c.rates;
    options.refraction_scale_sigma = scale.sigma;
    const CameraFit fit_scaled = FitCamera(refit, PlaneCorrection{}, options);
    ASSERT_TRUE(fit_scaled.calibration.summary.success);
    const double none_px = AssumedGridErrorRmsPx(c, vacuum, fit_none.calibration);
    const double standard_px = AssumedGridErrorRmsPx(c, c.assumed_frame, fit_standard.calibration);
    const double scaled_px = AssumedGridErrorRmsPx(c, used_frame, fit_scaled.calibration);
    printf("  el %.0f: true scale %.4f, fitted %.4f +- %.4f (stars alone %.4f +- %.4f); grid error "
           "vs truth: no refraction %.4f px, standard atmosphere %.4f px, fitted scale %.4f px\n",
           k.el_deg, true_scale, scale.scale, scale.sigma, scale.data_scale, scale.data_sigma, none_px,
           standard_px, scaled_px);
    EXPECT_LT(std::abs(scale.scale - true_scale), 3.0 * scale.sigma);
    EXPECT_LT(scaled_px, k.max_fitted_px);
    EXPECT_LE(scaled_px, standard_px * 1.05);
    // The reported covariance carries the scale's uncertainty.
    EXPECT_NE(fit_scaled.calibration.summary.covariance_message.find("refraction scale"), std::string::npos)
        << fit_scaled.calibration.summary.covariance_message;
  }
}

}  // namespace
}  // namespace skyreg
