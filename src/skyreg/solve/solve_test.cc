// End-to-end solve on simulated frames: the simulator's truth is the reference.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "eval/testing/test_util.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/sky/observed.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/solve.h"
#include "skyreg/solve/solve_file.h"
#include "skyreg/solve/solve_json.h"
#include "skyreg/image/image_io.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using testing::DefaultCatalog;
using testing::HaveDefaultCatalog;

struct Score {
  int with_counterpart = 0;  // detections within 1.5 px of a rendered catalogue star
  int correct = 0;           // identified with that star's id
  int wrong = 0;             // identified with another id
};

// Scores identifications against the truth: a detection's true identity is the rendered star
// nearest to it within 1.5 px (the simulated FWHM is ~3 px, so a closer neighbour than that
// is a blend which we do not count).
Score ScoreAgainstTruth(const SolveResult& result, const simulate::SimulatedImage& truth) {
  Score score;
  std::map<int, const SolvedStar*> by_detection;
  for (const SolvedStar& s : result.stars) by_detection[s.detection_index] = &s;
  for (size_t i = 0; i < result.detection.stars.size(); ++i) {
    const DetectedStar& d = result.detection.stars[i];
    const simulate::TruthStar* nearest = nullptr;
    double best = 1.5;
    for (const simulate::TruthStar& t : truth.stars) {
      const double dist = std::hypot(t.star.uv_px.x() - d.u_px, t.star.uv_px.y() - d.v_px);
      if (dist < best) {
        best = dist;
        nearest = &t;
      }
    }
    auto it = by_detection.find(static_cast<int>(i));
    if (nearest == nullptr || nearest->companion) {
      if (it != by_detection.end()) ++score.wrong;  // matched a detection with no catalogue star
      continue;
    }
    ++score.with_counterpart;
    if (it == by_detection.end()) continue;
    if (it->second->id == nearest->star.id) {
      ++score.correct;
    } else {
      ++score.wrong;
    }
  }
  return score;
}

TEST(SolveImage, PaperOrionFramesAreIdentifiedAgainstTruth) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent (apt-get install kstars-data)";
  const Rig input = ParseRig(simulate::ScenarioRig("paper-orion"), "paper-orion");
  simulate::SimulateOptions sim_options;
  sim_options.seed = 7;
  const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog(), sim_options);
  ASSERT_FALSE(sim.images.empty());
  for (const simulate::SimulatedImage& image : sim.images) {
    const RigCamera& camera = sim.user_rig.Camera(image.camera);
    const RigExposure& exposure =
        image.exposure.empty() ? sim.user_rig.exposures[0] : sim.user_rig.Exposure(image.exposure);
    const SolveResult result =
        SolveImage(image.render.image, HintsFromRig(sim.user_rig, camera, exposure), DefaultCatalog());
    ASSERT_TRUE(result.solved) << image.camera << ": " << result.summary.reason;
    const Score score = ScoreAgainstTruth(result, image);
    ASSERT_GT(score.with_counterpart, 20) << image.camera;
    const double rate = static_cast<double>(score.correct) / score.with_counterpart;
    // Issue 5 targets: >= 99.5 % identified, false identifications <= 0.1 % (here: none).
    EXPECT_GE(rate, 0.995) << image.camera << ": " << score.correct << " of "
                           << score.with_counterpart;
    EXPECT_EQ(score.wrong, 0) << image.camera;
    // The solved camera against the truth. The pixel-to-sky mapping error at the identified
    // stars (solved prediction vs exact truth position): the issue-6 target is RMS <= 0.05 px
    // with 0.1 px centroid noise. (The attitude alone is not compared: in a 4 deg field the
    // principal point and the attitude are degenerate to ~10 px, which the calibration reports
    // in its sigmas; the mapping is what is determined.)
    ASSERT_TRUE(result.calibrated) << result.calibration.summary.BriefReport();
    std::map<std::string, const simulate::TruthStar*> truth_by_id;
    for (const simulate::TruthStar& t : image.stars) truth_by_id[t.star.id] = &t;
    double sum_sq = 0;
    int n = 0;
    for (const SolvedStar& s : result.stars) {
      auto it = truth_by_id.find(s.id);
      if (it == truth_by_id.end()) continue;
      sum_sq += (s.predicted_uv_px - it->second->star.uv_px).squaredNorm();
      ++n;
    }
    ASSERT_GT(n, 20);
    EXPECT_LT(std::sqrt(sum_sq / n), 0.05) << image.camera;
    // Focal length: issue 6 asks for <= 0.02 % (true 393.02 mm etc. from a 400 mm prior).
    const double true_focal_mm = image.truth.at("camera").at("focal_mm").get<double>();
    const double focal_mm = std::abs(result.intrinsics.fx) * camera.pixel_um / 1000.0;
    EXPECT_LT(std::abs(focal_mm / true_focal_mm - 1.0), 2e-4)
        << image.camera << ": " << focal_mm << " vs " << true_focal_mm;
  }
}

// The solution's own predicted pixel error (SolveResult::predicted_error, from the calibration
// covariance) against the simulator's truth over many small-test frames (20 seeds x 2
// exposures, 800 x 600 px, k1 distortion, ~280 stars, 0.03 px centroid noise). Per frame and
// point (centre, four corners) the actual error is where the TRUE camera puts the sky
// direction that the solved camera puts at that pixel, and z^2 = e^T Sigma^-1 e with Sigma the
// predicted 2x2 covariance. If the prediction is honest z^2 follows chi^2 with 2 degrees of
// freedom: mean 2, and P(z^2 < 2.30) = 68.3 %.
TEST(SolveImage, PredictedCornerErrorIsConsistentWithTheTruth) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  const Rig input = ParseRig(simulate::ScenarioRig("small-test"), "small-test");
  double sum_z2_corner = 0, sum_z2_centre = 0;
  int n_corner = 0, n_centre = 0, inside_corner = 0;
  double sum_sigma_corner = 0, sum_err2_corner = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    simulate::SimulateOptions sim_options;
    sim_options.seed = seed;
    const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog(), sim_options);
    for (const simulate::SimulatedImage& image : sim.images) {
      const RigCamera& camera = sim.user_rig.Camera(image.camera);
      const RigExposure& exposure = sim.user_rig.Exposure(image.exposure);
      const SolveResult r =
          SolveImage(image.render.image, HintsFromRig(sim.user_rig, camera, exposure), DefaultCatalog());
      ASSERT_TRUE(r.solved) << seed << " " << image.stem << ": " << r.summary.reason;
      ASSERT_EQ(r.world_frame, "enu");  // the truth's frame: directions compare directly
      ASSERT_EQ(r.predicted_error.size(), 5u) << r.calibration.summary.covariance_message;
      for (const PixelSigma& p : r.predicted_error) {
        const Eigen::Vector3d dir_in_enu = r.cam_from_world.conjugate() * r.intrinsics.CamFromImg(p.uv_px);
        const Eigen::Vector2d truth_uv = image.true_intrinsics.ImgFromCam(image.true_cam_from_enu * dir_in_enu);
        const Eigen::Vector2d e = truth_uv - p.uv_px;
        const double z2 = e.dot(p.covariance_px2.inverse() * e);
        if (p.where == "centre") {
          sum_z2_centre += z2;
          ++n_centre;
        } else {
          sum_z2_corner += z2;
          ++n_corner;
          inside_corner += z2 < 2.30;
          sum_sigma_corner += p.sigma_px;
          sum_err2_corner += e.squaredNorm();
        }
      }
    }
  }
  ASSERT_EQ(n_centre, 40);
  const double mean_z2_corner = sum_z2_corner / n_corner, mean_z2_centre = sum_z2_centre / n_centre;
  const double inside = static_cast<double>(inside_corner) / n_corner;
  std::printf("corner: mean z^2 %.2f, %.0f %% inside the 1-sigma ellipse, mean sigma %.4f px, "
              "rms error %.4f px (%d); centre: mean z^2 %.2f (%d)\n",
              mean_z2_corner, 100 * inside, sum_sigma_corner / n_corner,
              std::sqrt(sum_err2_corner / n_corner), n_corner, mean_z2_centre, n_centre);
  // Bands: 40 frames give 40 independent z^2 per point (the four corners of one frame are
  // correlated, so the corner mean has about the scatter of 40, not 160, draws: chi^2_2 has
  // sd 2, the mean of 40 sd 0.32). [1.0, 3.5] is -3 to +4.7 sd around 2: it fails for a sigma
  // that is too small by 1.3x (mean 3.4 and up) or too large by 1.4x (mean 1.0 and down);
  // the upper side is wider because centroid errors that the unit-weight scaling does not
  // capture (blends, undersampled PSF) can only add to the truth's error.
  EXPECT_GT(mean_z2_corner, 1.0);
  EXPECT_LT(mean_z2_corner, 3.5);
  EXPECT_GT(mean_z2_centre, 1.0);
  EXPECT_LT(mean_z2_centre, 3.5);
  // 68 % inside the 1-sigma ellipse if honest; binomial sd over ~40 effective draws 7 %, so
  // 0.45..0.92 is about -3..+3.4 sd. Measured 2026-12-17: corners mean z^2 2.17, 69 % inside,
  // centre 2.05 (before the distortion terms were chosen by BIC, k2 and p1, p2 free while the
  // truth has none made the corner sigma 1.2x conservative: 1.41, 84 %).
  EXPECT_GT(inside, 0.45);
  EXPECT_LT(inside, 0.92);
}

// A frame rendered with a real weather (a cold high the standard atmosphere misses by 14 %:
// 1030 hPa, -15 C at 50 m) by a 135 mm lens at 25 deg elevation, solved from the site and time
// with no weather: the solve assumes the standard atmosphere and fits the refraction scale
// (solve.h RefractionEstimate). Truth: each pixel's true ray (true camera) turned into ICRS
// with the REAL weather by ERFA; the model: that ICRS place through the weather the solve
// used and its camera. Issue 21's target from the header alone: <= 0.02 px over the frame.
TEST(SolveImage, AnAssumedWeatherGetsItsRefractionScaleFromTheStars) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  for (const double el_deg : {25.0, 85.0}) {
    SCOPED_TRACE(el_deg);
    const nlohmann::json doc = {
        {"skyreg_rig_version", 1},
        {"site", {{"lon_deg", 116.4075}, {"lat_deg", 39.904}, {"height_m", 50.0}}},
        {"weather", {{"pressure_hpa", 1030.0}, {"temperature_c", -15.0}, {"relative_humidity", 0.3}}},
        {"time", "2016-12-07T15:09:29Z"},
        {"mount", {{"az_deg", 200.0}, {"el_deg", el_deg}, {"roll_deg", 10.0}}},
        {"cameras", nlohmann::json::array({{{"name", "cam"}, {"width", 4608}, {"height", 3702},
                                            {"focal_mm", 135.0}, {"pixel_um", 6.5}}})},
        {"simulation",
         {{"seed", 100},
          {"mount_error", {{"sigma_deg", {0.02, 0.02, 0.02}}, {"max_abs_deg", 0.05}}},
          {"image", {{"psf", "moffat"}, {"fwhm_px", 2.4}, {"moffat_beta", 3.0}, {"zero_point_mag", 18.5},
                     {"exposure_s", 2.0}, {"sky_e_per_px_s", 25.0}, {"read_noise_e", 3.0},
                     {"gain_e_per_adu", 1.0}, {"bias_adu", 2048.0}, {"full_well_e", 60000.0}}},
          {"cameras", {{"cam", {{"focal_mm", 133.65}, {"cx_px", 2306.7}, {"cy_px", 1848.4},
                                {"distortion", {{"k1", 0.02}}}}}}}}}};
    const Rig input = ParseRig(doc, "assumed weather");
    const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog(), {});
    const simulate::SimulatedImage& image = sim.images.at(0);
    const RigCamera& camera = sim.user_rig.Camera(image.camera);
    const RigExposure& exposure = sim.user_rig.Exposure(image.exposure);
    const ObservedFrame truth_frame(SiteOf(sim.user_rig), UtcOf(exposure), WeatherOf(sim.user_rig));
    // Model pixel error against the truth over a 21 x 21 grid, rms: each grid pixel's true
    // astrometric place through `model_px` (the solution's pixel of an ICRS place).
    auto grid_rms_px = [&](const auto& model_px) {
      double sum = 0;
      for (int iv = 0; iv <= 20; ++iv) {
        for (int iu = 0; iu <= 20; ++iu) {
          const Eigen::Vector2d uv(4607.0 * iu / 20, 3701.0 * iv / 20);
          const AzEl az_el = AzElFromEnu(image.true_cam_from_enu.conjugate() * image.true_intrinsics.CamFromImg(uv));
          sum += (model_px(truth_frame.ObservedToIcrs(az_el.az_rad, az_el.el_rad)) - uv).squaredNorm();
        }
      }
      return std::sqrt(sum / 441);
    };
    // A horizontal solution: the place observed through the weather the solve used.
    auto grid_error_px = [&](const SolveResult& r) {
      const ObservedFrame used(SiteOf(sim.user_rig), UtcOf(exposure), r.hints.weather);
      return grid_rms_px([&](const RaDec& radec) {
        Star star;
        star.ra_rad = radec.ra_rad;
        star.dec_rad = radec.dec_rad;
        star.epoch_jyear = truth_frame.epoch_jyear();
        return r.intrinsics.ImgFromCam(r.cam_from_world * used.ObservedDirInEnu(star));
      });
    };
    SolveHints no_weather = HintsFromRig(sim.user_rig, camera, exposure);
    no_weather.weather = Weather{};
    no_weather.weather_source.clear();
    SolveHints refraction_off = no_weather;
    refraction_off.weather_source = "--pressure-hpa";  // given as 0
    const SolveResult r = SolveImage(image.render.image, no_weather, DefaultCatalog());
    const SolveResult off = SolveImage(image.render.image, refraction_off, DefaultCatalog());
    ASSERT_TRUE(r.solved) << r.summary.reason;
    ASSERT_TRUE(off.solved) << off.summary.reason;
    ASSERT_TRUE(r.refraction.assumed);
    ASSERT_TRUE(r.refraction.scale_fitted) << r.refraction.message;
    EXPECT_FALSE(off.refraction.assumed);
    const ObservedFrame assumed(SiteOf(sim.user_rig), UtcOf(exposure), r.refraction.assumed_weather);
    const double true_scale = truth_frame.refraction_a_rad() / assumed.refraction_a_rad();
    const double error_px = grid_error_px(r), off_px = grid_error_px(off);
    std::printf("el %.0f: scale truth %.4f, fitted %.4f +- %.4f; grid error vs truth %.4f px "
                "(refraction off %.4f px)\n",
                el_deg, true_scale, r.refraction.scale, r.refraction.scale_sigma, error_px, off_px);
    EXPECT_LT(std::abs(r.refraction.scale - true_scale), 3 * r.refraction.scale_sigma);
    EXPECT_LT(error_px, 0.02);
    if (el_deg < 30) {
      EXPECT_GT(off_px, 0.3);  // near the zenith refraction is nearly a scale
    }
    EXPECT_NEAR(r.hints.weather.pressure_hpa, r.refraction.scale * r.refraction.assumed_weather.pressure_hpa, 1e-9);
    // The same frame with no hint at all (issue 21 section 1: <= 0.03 px): the sky-frame solve
    // models refraction about a zenith it fits and the epoch from the proper motions; its model
    // (camera, attitude in ICRS, plane correction) against the truth over the grid.
    const SolveResult blind = SolveImage(image.render.image, SolveHints{}, DefaultCatalog());
    ASSERT_TRUE(blind.solved) << blind.summary.reason;
    ASSERT_EQ(blind.world_frame, "icrs");
    const double blind_px = grid_rms_px([&](const RaDec& radec) {
      const Eigen::Vector3d ray = blind.cam_from_icrs * IcrsFromRaDec(radec.ra_rad, radec.dec_rad);
      return blind.intrinsics.ImgFromCam(blind.plane_correction.ApplyToRay(ray));
    });
    std::printf("el %.0f, no hint: grid error vs truth %.4f px; %s; epoch %.2f +- %.2f\n", el_deg, blind_px,
                blind.calibration.summary.param_choice.c_str(), blind.epoch.jyear, blind.epoch.sigma_years);
    EXPECT_LT(blind_px, 0.03);
  }
}

// The automatic reference limit keeps the (factor x detections) brightest stars inside the
// image (counted by hand here), at least kMinReferenceStars, and none when the catalogue is
// shallower than that.
TEST(ReferenceMagLimit, KeepsAMultipleOfTheDetectedDensity) {
  PredictedMap map;
  for (int i = 0; i < 100; ++i) {
    PredictedStar p;
    p.mag = 2.0 + 0.07 * ((i * 37) % 100);  // 100 distinct magnitudes 2.00 .. 8.93, shuffled
    p.in_image = i % 4 != 0;                // 75 inside the image, 25 only in the margin
    map.stars.push_back(p);
  }
  const double limit = ReferenceMagLimit(map, 20, 2.0);
  int kept_in_image = 0;
  for (const PredictedStar& p : map.stars) kept_in_image += p.in_image && p.mag <= limit;
  EXPECT_EQ(kept_in_image, 40);
  LimitPredictedMap(limit, &map);
  EXPECT_EQ(map.summary.in_image, 40u);
  EXPECT_TRUE(std::isinf(ReferenceMagLimit(map, 20, 2.0)));  // 40 left: not more than 2 x 20
  EXPECT_TRUE(std::isinf(ReferenceMagLimit(map, 20, 0.0)));  // off
}

// A frame of few detections keeps at least kMinReferenceStars (30): 7 detections at factor 2
// would keep 14.
TEST(ReferenceMagLimit, KeepsAtLeastTheMinimumForFewDetections) {
  PredictedMap map;
  for (int i = 0; i < 100; ++i) {
    PredictedStar p;
    p.mag = 2.0 + 0.07 * ((i * 37) % 100);
    p.in_image = i % 4 != 0;  // 75 inside the image
    map.stars.push_back(p);
  }
  const double limit = ReferenceMagLimit(map, 7, 2.0);
  int kept_in_image = 0;
  for (const PredictedStar& p : map.stars) kept_in_image += p.in_image && p.mag <= limit;
  EXPECT_EQ(kept_in_image, 30);
  EXPECT_EQ(ReferenceKeep(7, 2.0), 30u);
  EXPECT_EQ(ReferenceKeep(40, 2.0), 80u);
}

TEST(SolveImage, MissingHintsNameTheHint) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  Image image(64, 64, 100.0f);
  // An az/el pointing needs a site and a time: named, not silently solved blind.
  SolveHints hints;
  hints.mount = MountPointing{146.3578 * kDegToRad, 43.5525 * kDegToRad, -24.3 * kDegToRad};
  hints.focal_mm = 400;
  hints.pixel_um = 6.5;
  try {
    SolveImage(image, hints, DefaultCatalog());
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--site"), std::string::npos) << e.what();
  }
  // A hinted solve demanded without a focal length names it.
  SolveHints radec;
  radec.equatorial = EquatorialPointing{84.0 * kDegToRad, -1.2 * kDegToRad, 0};
  SolveOptions hinted;
  hinted.mode = SolveMode::kHinted;
  try {
    SolveImage(image, radec, DefaultCatalog(), hinted);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--focal-mm"), std::string::npos) << e.what();
  }
}

TEST(SolveImage, BlankImageIsNotSolvedWithAReason) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  Image image(512, 512, 100.0f);
  SolveHints hints;
  hints.site = Site{116.4075 * kDegToRad, 39.904 * kDegToRad, 50};
  hints.time = ParseIsoUtc("2016-12-07T15:09:29Z");
  hints.mount = MountPointing{146.3578 * kDegToRad, 43.5525 * kDegToRad, -24.3 * kDegToRad};
  hints.focal_mm = 400;
  hints.pixel_um = 6.5;
  const SolveResult result = SolveImage(image, hints, DefaultCatalog());
  EXPECT_FALSE(result.solved);
  EXPECT_NE(result.summary.reason.find("stars"), std::string::npos) << result.summary.reason;
}

TEST(Hints, FitsHeaderKeywordsAreRead) {
  FitsHeader header({{"DATE-OBS", "2016-12-07T15:09:29", "", true},
                     {"SITELAT", "+39 54 14.4", "", true},
                     {"SITELONG", "116.4075", "", false},
                     {"SITEELEV", "50", "", false},
                     {"OBJCTAZ", "146.3578", "", false},
                     {"OBJCTALT", "43.5525", "", false},
                     {"OBJCTROL", "-24.3", "", false},
                     {"OBJCTRA", "05 36 12.81", "", true},
                     {"OBJCTDEC", "-01 12 06.9", "", true},
                     {"FOCALLEN", "400", "", false},
                     {"XPIXSZ", "6.5", "", false}});
  const SolveHints h = HintsFromFitsHeader(header, "x.fits");
  ASSERT_TRUE(h.site && h.time && h.mount && h.equatorial && h.focal_mm && h.pixel_um);
  // 39 54 14.4 = 39 + 54/60 + 14.4/3600 = 39.904 deg exactly.
  EXPECT_NEAR(h.site->lat_rad * kRadToDeg, 39.904, 1e-12);
  EXPECT_NEAR(h.mount->roll_rad * kRadToDeg, -24.3, 1e-12);
  // 05 36 12.81 h = (5 + 36/60 + 12.81/3600) * 15 = 84.053375 deg.
  EXPECT_NEAR(h.equatorial->ra_rad * kRadToDeg, 84.053375, 1e-9);
  // -01 12 06.9 = -(1 + 12/60 + 6.9/3600) = -1.20191666... deg.
  EXPECT_NEAR(h.equatorial->dec_rad * kRadToDeg, -(1 + 12 / 60.0 + 6.9 / 3600.0), 1e-12);
  EXPECT_EQ(*h.focal_mm, 400);
}

// TIMESYS names the scale of DATE-OBS / MJD-OBS. Truth: astropy.time, e.g.
// Time('2016-12-07T15:09:29', scale='tai').utc.isot = '2016-12-07T15:08:53.000';
// scale='tt' -> 15:08:20.816; GPS = TAI - 19 s: (Time(.., scale='tai') + 19 s).utc -> 15:09:12.000;
// Time('2017-01-01T00:00:36.5', scale='tai').utc = '2016-12-31T23:59:60.500' (the leap second);
// Time(57729.63158564815, format='mjd', scale='tt').utc = '2016-12-07T15:08:20.816'.
TEST(Hints, FitsTimesysIsHonoured) {
  auto utc = [](std::vector<FitsKeyword> keys) {
    const SolveHints h = HintsFromFitsHeader(FitsHeader(std::move(keys)), "x.fits");
    return h.time ? FormatIsoUtc(*h.time, 3) : std::string("none");
  };
  EXPECT_EQ(utc({{"DATE-OBS", "2016-12-07T15:09:29", "", true}}), "2016-12-07T15:09:29.000Z");
  EXPECT_EQ(utc({{"DATE-OBS", "2016-12-07T15:09:29", "", true}, {"TIMESYS", "UTC", "", true}}),
            "2016-12-07T15:09:29.000Z");
  EXPECT_EQ(utc({{"DATE-OBS", "2016-12-07T15:09:29", "", true}, {"TIMESYS", "TAI", "", true}}),
            "2016-12-07T15:08:53.000Z");
  EXPECT_EQ(utc({{"DATE-OBS", "2016-12-07T15:09:29", "", true}, {"TIMESYS", "TT", "", true}}),
            "2016-12-07T15:08:20.816Z");
  EXPECT_EQ(utc({{"DATE-OBS", "2016-12-07T15:09:29", "", true}, {"TIMESYS", "gps", "", true}}),
            "2016-12-07T15:09:12.000Z");
  EXPECT_EQ(utc({{"DATE-OBS", "2017-01-01T00:00:36.5", "", true}, {"TIMESYS", "TAI", "", true}}),
            "2016-12-31T23:59:60.500Z");
  EXPECT_EQ(utc({{"MJD-OBS", "57729.63158564815", "", false}, {"TIMESYS", "TT", "", true}}),
            "2016-12-07T15:08:20.816Z");
  EXPECT_EQ(utc({{"MJD-OBS", "57729.63158564815", "", false}}), "2016-12-07T15:09:29.000Z");
  // UT1 is taken with dUT1 = 0, and says so.
  const SolveHints ut1 = HintsFromFitsHeader(
      FitsHeader({{"DATE-OBS", "2016-12-07T15:09:29", "", true}, {"TIMESYS", "UT1", "", true}}),
      "x.fits");
  ASSERT_TRUE(ut1.time);
  EXPECT_EQ(FormatIsoUtc(*ut1.time, 3), "2016-12-07T15:09:29.000Z");
  EXPECT_EQ(ut1.warnings.size(), 1u);
  // An unknown scale: the time is not used, with a warning naming the keyword.
  const SolveHints local = HintsFromFitsHeader(
      FitsHeader({{"DATE-OBS", "2016-12-07T15:09:29", "", true}, {"TIMESYS", "LOCAL", "", true}}),
      "x.fits");
  EXPECT_FALSE(local.time);
  ASSERT_EQ(local.warnings.size(), 1u);
  EXPECT_NE(local.warnings[0].find("TIMESYS 'LOCAL'"), std::string::npos) << local.warnings[0];
  EXPECT_EQ(MergeHints(SolveHints(), local).warnings.size(), 1u);
}

TEST(Hints, MalformedKeywordIsAWarningNamingIt) {
  FitsHeader header({{"SITELAT", "north-ish", "", true}, {"SITELONG", "116", "", false}});
  const SolveHints h = HintsFromFitsHeader(header, "x.fits");
  EXPECT_FALSE(h.site);
  ASSERT_EQ(h.warnings.size(), 1u);
  EXPECT_NE(h.warnings[0].find("SITELAT = 'north-ish'"), std::string::npos) << h.warnings[0];
}

TEST(Hints, CommandLineWinsOverHeader) {
  SolveHints cli;
  cli.focal_mm = 393;
  cli.focal_source = "--focal-mm";
  SolveHints header;
  header.focal_mm = 400;
  header.pixel_um = 6.5;
  const SolveHints merged = MergeHints(cli, header);
  EXPECT_EQ(*merged.focal_mm, 393);
  EXPECT_EQ(*merged.pixel_um, 6.5);
}

// One paper-orion simulation shared by the sky-frame, blind and JSON tests (seed 7, as above).
const simulate::SimulationResult& PaperOrion() {
  static const simulate::SimulationResult sim = [] {
    const Rig input = ParseRig(simulate::ScenarioRig("paper-orion"), "paper-orion");
    simulate::SimulateOptions options;
    options.seed = 7;
    return simulate::SimulateRig(input, DefaultCatalog(), options);
  }();
  return sim;
}

SolveHints HintsOf(const simulate::SimulatedImage& image) {
  const simulate::SimulationResult& sim = PaperOrion();
  const RigCamera& camera = sim.user_rig.Camera(image.camera);
  const RigExposure& exposure =
      image.exposure.empty() ? sim.user_rig.exposures[0] : sim.user_rig.Exposure(image.exposure);
  return HintsFromRig(sim.user_rig, camera, exposure);
}

// RMS over the identified stars of (solved prediction - exact rendered position), pixels: the
// simulator's truth, independent of the world the solve used.
double MappingErrorVsTruthPx(const SolveResult& result, const simulate::SimulatedImage& image, int* n_out) {
  std::map<std::string, const simulate::TruthStar*> truth_by_id;
  for (const simulate::TruthStar& t : image.stars) truth_by_id[t.star.id] = &t;
  double sum_sq = 0;
  int n = 0;
  for (const SolvedStar& s : result.stars) {
    if (s.outlier) continue;
    auto it = truth_by_id.find(s.id);
    if (it == truth_by_id.end()) continue;
    sum_sq += (s.predicted_uv_px - it->second->star.uv_px).squaredNorm();
    ++n;
  }
  *n_out = n;
  return n == 0 ? 1e9 : std::sqrt(sum_sq / n);
}

TEST(SolveImage, SkyFrameSolveWithRaDecAndTimeButNoSiteIsAsGoodAsHinted) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  const simulate::SimulatedImage& image = PaperOrion().images.at(0);
  SolveHints hints = HintsOf(image);
  // The boresight 0.3 deg off the truth in RA/Dec, no site: an ICRS-world solve.
  const double ra = image.truth.at("attitude").at("camera_equatorial").at("ra_deg").get<double>();
  const double dec = image.truth.at("attitude").at("camera_equatorial").at("dec_deg").get<double>();
  hints.equatorial = EquatorialPointing{(ra + 0.25) * kDegToRad, (dec - 0.15) * kDegToRad, 1.5 * kDegToRad};
  hints.mount.reset();
  hints.site.reset();
  const SolveResult result = SolveImage(image.render.image, hints, DefaultCatalog());
  ASSERT_TRUE(result.solved) << result.summary.reason;
  EXPECT_EQ(result.world_frame, "icrs");
  EXPECT_FALSE(result.has_horizontal);
  const Score score = ScoreAgainstTruth(result, image);
  EXPECT_GE(static_cast<double>(score.correct) / score.with_counterpart, 0.98);
  EXPECT_EQ(score.wrong, 0);
  int n = 0;
  // Same target as the hinted solve (issue 6: 0.05 px with 0.1 px centroid noise): the plane
  // correction absorbs the differential refraction (elevation 43.6 deg, ~0.6 px across the
  // field without it) and aberration that an ICRS world does not model.
  EXPECT_LT(MappingErrorVsTruthPx(result, image, &n), 0.05);
  EXPECT_GT(n, 100);
  // The WCS of the ICRS solve: pixel -> sky against the truth's sky at the rendered stars.
  const WcsSolution wcs = FitSolutionWcs(result);
  EXPECT_TRUE(wcs.meets_tolerance) << wcs.message;
  EXPECT_TRUE(std::isnan(wcs.mjd_obs) == false);  // the time was known
}

TEST(SolveImage, BlindSolveWithoutAnyHintMatchesTheTruth) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  const simulate::SimulatedImage& image = PaperOrion().images.at(1);
  SolveHints none;  // no site, time, pointing, focal length or pixel size
  const SolveResult result = SolveImage(image.render.image, none, DefaultCatalog());
  ASSERT_TRUE(result.solved) << result.summary.reason;
  EXPECT_EQ(result.method, "blind-index");
  EXPECT_EQ(result.world_frame, "icrs");
  const Score score = ScoreAgainstTruth(result, image);
  EXPECT_GE(static_cast<double>(score.correct) / score.with_counterpart, 0.98);
  EXPECT_EQ(score.wrong, 0);
  int n = 0;
  // Without a time the catalogue's J2000 places are carried to the epoch the identified stars'
  // proper motions give (solve.h EpochEstimate); before, proper motion over the 16.9 years to
  // the exposure (tens of mas/yr, up to ~0.25 px here) stayed in the residuals and the mapping
  // was 0.1 px off the truth.
  const double mapping_px = MappingErrorVsTruthPx(result, image, &n);
  const double true_epoch = JulianEpochTt(*HintsOf(image).time);
  printf("  no hint: mapping vs truth %.4f px over %d stars; epoch %s %.2f +- %.2f (truth %.2f)%s\n", mapping_px, n,
         result.epoch.fitted ? "fitted" : "not fitted", result.epoch.jyear, result.epoch.sigma_years, true_epoch,
         result.epoch.message.c_str());
  EXPECT_LT(mapping_px, 0.03);
  EXPECT_GT(n, 100);
  ASSERT_TRUE(result.epoch.fitted) << result.epoch.message;
  EXPECT_LT(std::abs(result.epoch.jyear - true_epoch), 3 * result.epoch.sigma_years + 0.1);
  EXPECT_LT(result.epoch.sigma_years, 5.0);
  // With the time (but still no site, pointing or focal length) it is as good as hinted.
  SolveHints time_only;
  time_only.time = HintsOf(image).time;
  const SolveResult timed = SolveImage(image.render.image, time_only, DefaultCatalog());
  ASSERT_TRUE(timed.solved) << timed.summary.reason;
  EXPECT_LT(MappingErrorVsTruthPx(timed, image, &n), 0.05);
  // The true focal length (the truth's pixel size converts it).
  const double true_fx = std::abs(image.true_intrinsics.fx);
  EXPECT_LT(std::abs(std::abs(timed.intrinsics.fx) / true_fx - 1.0), 2e-3);
}

TEST(SolveJson, RecordReadsBackWhatTheDocumentSays) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  const simulate::SimulatedImage& image = PaperOrion().images.at(0);
  const SolveResult result = SolveImage(image.render.image, HintsOf(image), DefaultCatalog());
  ASSERT_TRUE(result.solved);
  // Through text, as a resumed batch reads it.
  const nlohmann::json doc = nlohmann::json::parse(SolveResultToJson(result, "cam_a.fits").dump());
  const SolveRecord r = SolveRecordFromJson(doc, "test");
  EXPECT_TRUE(r.solved);
  EXPECT_EQ(r.image, "cam_a.fits");
  EXPECT_EQ(r.method, "hinted-quads");
  EXPECT_EQ(r.world_frame, "enu");
  EXPECT_DOUBLE_EQ(r.intrinsics.fx, result.intrinsics.fx);
  EXPECT_DOUBLE_EQ(r.intrinsics.k1, result.intrinsics.k1);
  EXPECT_LT(RotationAngleBetween(r.cam_from_icrs, result.cam_from_icrs), 1e-12);
  ASSERT_TRUE(r.cam_from_enu.has_value());
  EXPECT_LT(RotationAngleBetween(*r.cam_from_enu, result.cam_from_enu), 1e-12);
  ASSERT_EQ(r.stars.size(), result.stars.size());
  EXPECT_EQ(r.identified, result.summary.identified);
  EXPECT_EQ(r.stars[3].catalog_id, result.stars[3].id);
  EXPECT_DOUBLE_EQ(r.stars[3].measured_uv_px.x(), result.stars[3].measured_uv_px.x());
  // A document with a missing key names it.
  nlohmann::json broken = doc;
  broken["camera"].erase("fx_px");
  try {
    SolveRecordFromJson(broken, "night.jsonl line 3");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fx_px"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("night.jsonl line 3"), std::string::npos) << e.what();
  }
}

TEST(SolveJson, OptionsRoundTripAndUnknownKeysAreRefused) {
  SolveOptions o;
  o.mode = SolveMode::kBlind;
  o.fov_min_deg = 2;
  o.fov_max_deg = 20;
  o.pointing_tolerance_deg = 3;
  o.parity = -1;
  o.detection.threshold_sigma = 7;
  o.calibrate = false;
  const SolveOptions back = SolveOptionsFromJson(nlohmann::json::parse(SolveOptionsToJson(o).dump()));
  EXPECT_EQ(back.mode, SolveMode::kBlind);
  EXPECT_EQ(back.fov_max_deg, 20);
  EXPECT_EQ(back.pointing_tolerance_deg, 3);
  EXPECT_EQ(back.parity, -1);
  EXPECT_EQ(back.detection.threshold_sigma, 7);
  EXPECT_FALSE(back.calibrate);
  EXPECT_TRUE(std::isinf(back.reference_mag_max));
  EXPECT_THROW(SolveOptionsFromJson(nlohmann::json{{"pointing_tolerence_deg", 2}}), InputError);
  EXPECT_THROW(SolveOptionsFromJson(nlohmann::json{{"parity", 3}}), InputError);
}

TEST(SolveFile, WritesTheOutputsAsked) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent";
  const simulate::SimulatedImage& image = PaperOrion().images.at(2);
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "skyreg_solve_file_test";
  std::filesystem::create_directories(dir);
  const std::filesystem::path fits = dir / "cam.fits";
  WriteFitsF32(fits, image.render.image);
  SolveFileOptions options;
  options.json_path = dir / "cam.json";
  options.wcs_path = dir / "cam.wcs";
  const SolveFileResult out = SolveFile(fits, HintsOf(image), DefaultCatalog(), options);
  ASSERT_TRUE(out.result.solved) << out.result.summary.reason;
  ASSERT_TRUE(out.has_wcs);
  EXPECT_TRUE(std::filesystem::exists(options.wcs_path));
  const SolveRecord r = SolveRecordFromJson(nlohmann::json::parse(ReadFileToString(options.json_path)));
  EXPECT_TRUE(r.solved);
  EXPECT_GT(r.file_total_ms, 0);
  EXPECT_EQ(r.image, fits.string());
  // Not solved (a blank image): the JSON says why and no WCS is written.
  const std::filesystem::path blank = dir / "blank.fits";
  WriteFitsF32(blank, Image(256, 256, 100.0f));
  SolveFileOptions blank_options = options;
  blank_options.json_path = dir / "blank.json";
  blank_options.wcs_path = dir / "blank.wcs";
  const SolveFileResult none = SolveFile(blank, HintsOf(image), DefaultCatalog(), blank_options);
  EXPECT_FALSE(none.result.solved);
  EXPECT_FALSE(std::filesystem::exists(blank_options.wcs_path));
  EXPECT_FALSE(SolveRecordFromJson(nlohmann::json::parse(ReadFileToString(blank_options.json_path))).solved);
  std::filesystem::remove_all(dir);
}

// The solved camera against the true one over a 48 x 48 grid of the frame: the pixel where the
// solution puts the direction the true camera sees at each grid pixel above 5 deg elevation
// (issue 20's figure); the RMS over those points, *worst the largest distance.
double ModelVsTruthAbove5Deg(const SolveResult& result, const simulate::SimulatedImage& image,
                             double* worst, int* points) {
  const Intrinsics& truth = image.true_intrinsics;
  double sum_sq = 0;
  *worst = 0;
  *points = 0;
  for (int j = 0; j < 48; ++j) {
    for (int i = 0; i < 48; ++i) {
      const Eigen::Vector2d uv((i + 0.5) * truth.width / 48.0 - 0.5, (j + 0.5) * truth.height / 48.0 - 0.5);
      if (!truth.IsInImage(uv)) continue;
      const Eigen::Vector3d dir_in_enu = image.true_cam_from_enu.conjugate() * truth.CamFromImg(uv);
      if (!dir_in_enu.allFinite() || AzElFromEnu(dir_in_enu).el_rad < 5.0 * kDegToRad) continue;
      const Eigen::Vector2d model = result.intrinsics.ImgFromCam(result.cam_from_world * dir_in_enu);
      const double d = model.allFinite() ? (model - uv).norm() : 1e9;
      sum_sq += d * d;
      *worst = std::max(*worst, d);
      ++*points;
    }
  }
  return std::sqrt(sum_sq / std::max(1, *points));
}

// A meteor camera (1920 x 1080, 3.5 mm, 88 x 56 deg, k1 -0.2, k2 0.02; issue 20's target frame)
// solved from its header hints: the identification's pinhole holds near the centre only, and
// the solve grows the fit out to the corners (refine.cc GrowFromCentre). Against the truth:
// every identification correct, and the solved camera within 0.02 px RMS of the true one above
// 5 deg elevation (issue 20: meteor <= 0.02 px). Before: "not solved" (the corners fold under
// the fitted k3), and with that fixed alone, 355 stars at 0.40 px (k1 -0.29, k2 0.33).
TEST(SolveImage, MeteorLensGrowsFromTheCentreToTheTrueDistortion) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent (apt-get install kstars-data)";
  const Rig input = ParseRig(simulate::ScenarioRig("meteor"), "meteor");
  const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog());
  ASSERT_EQ(sim.images.size(), 1u);
  const simulate::SimulatedImage& image = sim.images[0];
  const RigCamera& camera = sim.user_rig.Camera(image.camera);
  const SolveResult result = SolveImage(
      image.render.image, HintsFromRig(sim.user_rig, camera, sim.user_rig.exposures[0]), DefaultCatalog());
  ASSERT_TRUE(result.solved) << result.summary.reason;
  // At 172"/px close doubles are one image: an identification is right when a rendered star of
  // that id lies within 1.5 px of the detection (ScoreAgainstTruth takes the nearest only).
  const Score score = ScoreAgainstTruth(result, image);
  int wrong = 0;
  for (const SolvedStar& st : result.stars) {
    bool rendered_there = false;
    for (const simulate::TruthStar& t : image.stars) {
      rendered_there |= t.star.id == st.id && (t.star.uv_px - st.measured_uv_px).norm() < 1.5;
    }
    wrong += !rendered_there;
  }
  EXPECT_GE(score.correct, 0.98 * score.with_counterpart) << score.correct << " of " << score.with_counterpart;
  EXPECT_EQ(wrong, 0);
  double worst = 0;
  int points = 0;
  const double rms = ModelVsTruthAbove5Deg(result, image, &worst, &points);
  ASSERT_GT(points, 1500);
  std::cout << "meteor solve vs truth above 5 deg: " << rms << " px RMS, worst " << worst << " px, "
            << score.correct << " of " << score.with_counterpart << " identified\n";
  EXPECT_LE(rms, 0.02);
}

// Wide lenses at the hours of a night whose solve went wrong (issue 20; the frames of
// tools/night_rig.py's 8-frame night): the meteor camera at 2021-03-16T00:04:17Z and 01:12:51Z,
// where identification's pinhole, fitted over pairs of which half were chance (62 of 126 against
// the truth), was 13-25 px off over the whole frame and the solve ended at 11.5 px RMS with 770
// "identified" stars (refused since 0b8b7e6 as "a wrong camera model"); and the 15 mm diagonal
// fisheye at 2021-03-15T19:30Z (as at 22:55:42Z), whose perspective identification verifies,
// where the solve ended at 14.8 px RMS (refused), or, once the pairs were sorted, as a
// perspective camera holding 352 of 821 stars. Now (refine.cc ConsensusOfVerifiedPairs, and the projection
// chosen for a lens wider than kWideLensHalfDiagonalRad): each frame solved with the true
// projection, every identified star's true image within 1.5 px of its detection and its
// predicted pixel within a few thousandths of a pixel of the true one (the simulator's), and the
// camera within 0.01 px RMS of the truth over the frame above 5 deg (measured <= 0.0011 px).
TEST(SolveImage, WideLensesSolveAtTheHoursThatFailed) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent (apt-get install kstars-data)";
  struct Case {
    const char* scenario;
    std::vector<const char*> times;  // at most two
  };
  for (const Case& c : {Case{"meteor", {"2021-03-16T00:04:17Z", "2021-03-16T01:12:51Z"}},
                        Case{"fisheye-diagonal", {"2021-03-15T19:30:00Z"}}}) {
    nlohmann::json rig = simulate::ScenarioRig(c.scenario);
    const nlohmann::json mount = rig["mount"];
    rig.erase("mount");
    rig.erase("time");
    rig["exposures"] = nlohmann::json::array();
    for (size_t k = 0; k < c.times.size(); ++k) {
      const char* names[] = {"t0", "t1"};
      rig["exposures"].push_back({{"name", names[k]}, {"time", c.times[k]}, {"mount", mount}});
    }
    const simulate::SimulationResult sim = simulate::SimulateRig(ParseRig(rig, c.scenario), DefaultCatalog());
    ASSERT_EQ(sim.images.size(), c.times.size());
    for (size_t k = 0; k < sim.images.size(); ++k) {
      const simulate::SimulatedImage& image = sim.images[k];
      std::string what = c.scenario;
      what += " at ";
      what += c.times[k];
      const SolveHints hints =
          HintsFromRig(sim.user_rig, sim.user_rig.Camera(image.camera), sim.user_rig.exposures[k]);
      const SolveResult result = SolveImage(image.render.image, hints, DefaultCatalog());
      ASSERT_TRUE(result.solved) << what << ": " << result.summary.reason;
      EXPECT_EQ(result.intrinsics.projection, image.true_intrinsics.projection) << what;
      int used = 0, wrong = 0;
      double sum_sq = 0, worst_star = 0;
      for (const SolvedStar& st : result.stars) {
        if (st.outlier) continue;
        const simulate::TruthStar* rendered = nullptr;
        for (const simulate::TruthStar& t : image.stars) {
          if (t.star.id == st.id && (t.star.uv_px - st.measured_uv_px).norm() < 1.5) rendered = &t;
        }
        if (rendered == nullptr) {
          ++wrong;
          continue;
        }
        const double d = (st.predicted_uv_px - rendered->star.uv_px).norm();
        sum_sq += d * d;
        worst_star = std::max(worst_star, d);
        ++used;
      }
      const Score score = ScoreAgainstTruth(result, image);
      double worst = 0;
      int points = 0;
      const double rms = ModelVsTruthAbove5Deg(result, image, &worst, &points);
      const double star_rms = std::sqrt(sum_sq / std::max(1, used));
      std::cout << what << ": " << result.summary.BriefReport() << "; " << used
                << " stars' predicted pixels vs true: " << star_rms << " px RMS, worst " << worst_star
                << "; camera vs truth above 5 deg: " << rms << " px RMS, worst " << worst << " px over "
                << points << " points\n";
      EXPECT_EQ(wrong, 0) << what;
      EXPECT_GE(score.correct, 0.95 * score.with_counterpart) << what << ": " << score.correct << " of "
                                                             << score.with_counterpart;
      EXPECT_LE(star_rms, 0.005) << what;
      EXPECT_GT(points, 800) << what;
      EXPECT_LE(rms, 0.01) << what;
      EXPECT_LE(worst, 0.05) << what;
    }
  }
}

// Fisheyes from their hints (site, time, pointing and focal length, as a fixed station knows
// them), with and without the lens's projection: a circular equisolid all-sky camera at the
// zenith (2048 x 2048), the same camera as an equidistant lens (its circle clipped by the
// frame), and a 15 mm diagonal fisheye at 35 deg elevation with ground in the frame.
// Identification runs on a virtual pinhole of the stars within 50 deg of the axis
// (hinted_source.cc; without a projection hint, equisolid once the perspective identification
// fails on a lens wider than 45 deg), the solve grows the fit to the horizon and, when nobody
// named the projection, chooses it by the stars. Issue 20's target: <= 0.05 px RMS above 5 deg.
TEST(SolveImage, FisheyesFromTheirHintsMatchTheTruthToTheHorizon) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent (apt-get install kstars-data)";
  struct Case {
    const char* scenario;
    const char* projection;  // replaces the scenario's
    bool also_hinted;        // solve also with the projection hint (else only chosen)
  };
  for (const Case& c : {Case{"allsky", "equisolid", true}, Case{"allsky", "equidistant", false},
                        Case{"fisheye-diagonal", "equisolid", true}}) {
    auto rig = simulate::ScenarioRig(c.scenario);
    ASSERT_EQ(rig["cameras"][0]["projection"], "equisolid");
    rig["cameras"][0]["projection"] = c.projection;
    const Rig input = ParseRig(rig, c.scenario);
    const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog());
    ASSERT_EQ(sim.images.size(), 1u);
    const simulate::SimulatedImage& image = sim.images[0];
    const std::string name = std::string(c.scenario) + " " + c.projection;
    ASSERT_EQ(ProjectionName(image.true_intrinsics.projection), c.projection);
    const RigCamera& camera = sim.user_rig.Camera(image.camera);
    const SolveHints hints = HintsFromRig(sim.user_rig, camera, sim.user_rig.exposures[0]);
    ASSERT_TRUE(hints.projection.has_value()) << name;
    const SolveHints unnamed = [&] {
      SolveHints u = hints;
      u.projection.reset();
      return u;
    }();
    for (const SolveHints* h : {&hints, &unnamed}) {
      if (h->projection && !c.also_hinted) continue;
      const std::string what = name + (h->projection ? " (projection hinted)" : " (projection chosen)");
      const SolveResult result = SolveImage(image.render.image, *h, DefaultCatalog());
      ASSERT_TRUE(result.solved) << what << ": " << result.summary.reason;
      EXPECT_EQ(result.intrinsics.projection, image.true_intrinsics.projection) << what;
      double worst = 0;
      int points = 0;
      const double rms = ModelVsTruthAbove5Deg(result, image, &worst, &points);
      std::cout << what << " solve vs truth above 5 deg: " << rms << " px RMS, worst " << worst
                << " px over " << points << " points, " << result.stars.size() << " stars\n";
      EXPECT_GT(points, 800) << what;
      EXPECT_LE(rms, 0.05) << what;
    }
  }
}

// Fisheyes blind: only the site and the time (no pointing, no focal length, no projection). The
// whole frame finds nothing (no pinhole with k1 holds it); a central patch, where the lens is
// nearly perspective, is identified as an image of its own (blind_source.cc), and the fit grows
// out to the horizon with the projection chosen by the stars. Issue 20: blind solves of them.
TEST(SolveImage, FisheyesBlindFromACentralPatch) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << "KStars stars.dat absent (apt-get install kstars-data)";
  for (const char* scenario : {"allsky", "fisheye-diagonal"}) {
    const Rig input = ParseRig(simulate::ScenarioRig(scenario), scenario);
    const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog());
    ASSERT_EQ(sim.images.size(), 1u);
    const simulate::SimulatedImage& image = sim.images[0];
    const RigCamera& camera = sim.user_rig.Camera(image.camera);
    const SolveHints all = HintsFromRig(sim.user_rig, camera, sim.user_rig.exposures[0]);
    SolveHints hints;
    hints.site = all.site;
    hints.time = all.time;
    hints.weather = all.weather;
    hints.weather_source = all.weather_source;
    const SolveResult result = SolveImage(image.render.image, hints, DefaultCatalog());
    ASSERT_TRUE(result.solved) << scenario << ": " << result.summary.reason;
    EXPECT_EQ(result.method, "blind-index") << scenario;
    EXPECT_EQ(result.intrinsics.projection, image.true_intrinsics.projection) << scenario;
    double worst = 0;
    int points = 0;
    const double rms = ModelVsTruthAbove5Deg(result, image, &worst, &points);
    std::cout << scenario << " blind vs truth above 5 deg: " << rms << " px RMS, worst " << worst
              << " px over " << points << " points, " << result.stars.size() << " stars\n";
    EXPECT_GT(points, 800) << scenario;
    EXPECT_LE(rms, 0.05) << scenario;
    if (std::string(scenario) != "fisheye-diagonal") continue;
    // With the frame's field as a hint (degrees across its larger side, +-20 % about the true
    // one): the central patch searches the field the patch spans (blind_source.cc
    // PatchFovRange), not the frame's 120-170 deg, where it found nothing.
    const Intrinsics& truth = image.true_intrinsics;
    const Eigen::Vector3d left = truth.CamFromImg({-0.5, truth.cy});
    const Eigen::Vector3d right = truth.CamFromImg({truth.width - 0.5, truth.cy});
    const double fov_deg = std::acos(std::clamp(left.normalized().dot(right.normalized()), -1.0, 1.0)) * kRadToDeg;
    SolveOptions ranged;
    ranged.fov_min_deg = fov_deg / 1.2;
    ranged.fov_max_deg = std::min(179.0, fov_deg * 1.2);
    const SolveResult with_range = SolveImage(image.render.image, hints, DefaultCatalog(), ranged);
    ASSERT_TRUE(with_range.solved) << scenario << " with the field " << ranged.fov_min_deg << "-"
                                   << ranged.fov_max_deg << " deg: " << with_range.summary.reason;
    EXPECT_EQ(with_range.method, "blind-index");
    EXPECT_LE(ModelVsTruthAbove5Deg(with_range, image, &worst, &points), 0.05);
  }
}

}  // namespace
}  // namespace skyreg
