// Registration of simulated rigs against the simulator's truth (true cam_from_enu, true
// intrinsics, true star pixels, true mount pointing): never against the code under test.
#include "skyreg/register/register.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>

#include "eval/testing/test_util.h"
#include "skyreg/register/register_io.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using testing::DefaultCatalog;

Eigen::Quaterniond QuaternionFrom(const nlohmann::json& q) {
  return Eigen::Quaterniond(q.at("w").get<double>(),
                            q.at("x").get<double>(),
                            q.at("y").get<double>(),
                            q.at("z").get<double>());
}

Eigen::Vector3d RotationVectorArcsec(const Eigen::Quaterniond& q) {
  const Eigen::AngleAxisd aa(q.normalized());
  return aa.axis() * aa.angle() * kRadToArcsec;
}

// The true camera of a simulated image.
CameraModel TrueCamera(const simulate::SimulatedImage& image) {
  CameraModel m;
  m.intrinsics = image.true_intrinsics;
  m.cam_from_enu = image.true_cam_from_enu;
  return m;
}

std::vector<Image> ImagesOf(const simulate::SimulationResult& sim) {
  std::vector<Image> images;
  for (const simulate::SimulatedImage& image : sim.images) images.push_back(image.render.image);
  return images;
}

// The paper's experiment: three 400 mm cameras on one mount, the user rig with nominal
// (zero) mounting offsets; the truth has offsets up to 0.3 deg.
TEST(RegisterImages, PaperOrionMatchesTruth) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Rig input = ParseRig(simulate::ScenarioRig("paper-orion"), "paper-orion");
  const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog());
  ASSERT_EQ(sim.images.size(), 3u);
  const RegistrationResult result = RegisterImages(sim.user_rig, ImagesOf(sim), DefaultCatalog());
  ASSERT_TRUE(result.summary.success) << result.summary.message;
  ASSERT_EQ(result.summary.solved, 3);
  std::cout << result.summary.BriefReport() << "\n";
  // The seeded cameras used the tighter pointing prior.
  EXPECT_FALSE(result.views[0].seeded);
  EXPECT_TRUE(result.views[1].seeded);
  EXPECT_TRUE(result.views[2].seeded);
  ASSERT_EQ(result.pairs.size(), 3u);
  for (int c = 0; c < 3; ++c) {
    const nlohmann::json& tc = sim.images[c].truth.at("camera");
    const RegisteredCamera& cam = result.cameras[c];
    const Eigen::Quaterniond true_q =
        QuaternionFrom(sim.images[c].truth.at("attitude").at("cam_from_enu"));
    std::cout
        << "camera " << cam.name << " cx " << cam.cx_px.value << " +- " << cam.cx_px.sigma
        << " (true " << tc.at("cx_px") << ") cy " << cam.cy_px.value << " +- " << cam.cy_px.sigma
        << " (true " << tc.at("cy_px") << ") focal " << cam.focal_mm.value << " +- "
        << cam.focal_mm.sigma << " (true " << tc.at("focal_mm") << ") k1 " << cam.k1.value << " +- "
        << cam.k1.sigma << " solve cx " << result.views[c].solve.intrinsics.cx << " cy "
        << result.views[c].solve.intrinsics.cy << " att err joint "
        << RotationVectorArcsec(result.views[c].model.cam_from_enu * true_q.conjugate()).transpose()
        << " solve "
        << RotationVectorArcsec(result.views[c].solve.cam_from_enu * true_q.conjugate()).transpose()
        << "\n";
  }
  for (const CameraPair& pair : result.pairs) {
    const simulate::SimulatedImage& ti = sim.images[pair.view_i];
    const simulate::SimulatedImage& tj = sim.images[pair.view_j];
    // Relative rotation against the truth's cam_from_enu of both cameras.
    const Eigen::Quaterniond true_i = QuaternionFrom(ti.truth.at("attitude").at("cam_from_enu"));
    const Eigen::Quaterniond true_j = QuaternionFrom(tj.truth.at("attitude").at("cam_from_enu"));
    const Eigen::Quaterniond true_ij = true_i * true_j.conjugate();
    const Eigen::Vector3d error = RotationVectorArcsec(pair.cam_i_from_cam_j * true_ij.conjugate());
    std::cout << pair.camera_i << "<-" << pair.camera_j << ": " << pair.stars.size()
              << " common stars, rms " << pair.rms_px << " px/axis (" << pair.rms_norm_px
              << " px |r|), max " << pair.max_px << " px; rotation error vs truth ["
              << error.transpose() << "] arcsec, sigma [" << pair.rotation_sigma_arcsec.transpose()
              << "] arcsec\n";
    ASSERT_GT(pair.stars.size(), 50u);
    // Issue 7 target: inter-camera re-projection RMS <= 0.15 px (per axis, as calibrate
    // reports RMS; both cameras' centroid noise is in it).
    EXPECT_LE(pair.rms_px, 0.15);
    // Issue 7 target: relative rotation within 0.5 arcsec of the truth per axis. NOT reached
    // for the tilt axes x, y: in a 3.5 x 5 deg field the principal point and the tilt are
    // nearly degenerate (register.h), the data fix cx, cy to ~2 px (~10 arcsec of tilt), and
    // the joint covariance says so. So the test asks what the covariance promises: every axis
    // within 4 sigma (+0.1 arcsec for the unmodelled centroid systematics), and the roll, which
    // the field does determine, within 1 arcsec (measured 0.18 - 0.52 arcsec, sigma 0.19).
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(std::abs(error[a]), 4 * pair.rotation_sigma_arcsec[a] + 0.1) << "axis " << a;
    }
    EXPECT_LE(std::abs(error[2]), 1.0);
    // The rotation between the IMAGE frames (anchored on the image centre, not on the
    // principal point) against the same construction on the true cameras: the 0.5 arcsec of
    // issue 7 per axis (measured below 0.1 arcsec for the tilt axes; roll as above).
    const Eigen::Quaterniond true_image_ij =
        ImageFrameFromEnu(TrueCamera(ti)) * ImageFrameFromEnu(TrueCamera(tj)).conjugate();
    const Eigen::Vector3d image_error =
        RotationVectorArcsec(pair.image_i_from_image_j * true_image_ij.conjugate());
    std::cout << "  image-frame rotation error vs truth [" << image_error.transpose()
              << "] arcsec\n";
    for (int a = 0; a < 3; ++a) EXPECT_LE(std::abs(image_error[a]), 0.5) << "image axis " << a;
    // The mapping itself, free of centroid noise: the TRUE pixels of every star rendered in
    // both images, mapped j -> i with the solution, land on their TRUE pixels in i. The
    // principal point / tilt trade-off does not affect the mapping, so this is tight:
    // 0.05 px is ~1/5 of the centroid noise the fit averaged over ~150 stars.
    std::map<std::string, Eigen::Vector2d> true_in_i;
    for (const simulate::TruthStar& s : ti.stars) {
      if (!s.companion && s.star.in_image) true_in_i[s.star.id] = s.star.uv_px;
    }
    double worst = 0;
    int n = 0;
    for (const simulate::TruthStar& s : tj.stars) {
      if (s.companion || !s.star.in_image) continue;
      auto it = true_in_i.find(s.star.id);
      if (it == true_in_i.end()) continue;
      const Eigen::Vector2d mapped =
          MapPixel(result.views[pair.view_i].model, result.views[pair.view_j].model, s.star.uv_px);
      worst = std::max(worst, (mapped - it->second).norm());
      ++n;
    }
    std::cout << "  true-pixel mapping: " << n << " stars, worst " << worst << " px\n";
    EXPECT_GT(n, 50);
    EXPECT_LT(worst, 0.05);
  }
  // Mounting offsets of cam_b and cam_c relative to cam_a (the gauge, true offset 0): the
  // truth is [0.12, -0.08, 0.25] and [-0.10, 0.09, -0.30] deg. Within 4 sigma + 1 arcsec
  // (the sigma is the joint covariance's; the 1 arcsec covers its own uncertainty).
  for (int c = 1; c < 3; ++c) {
    const nlohmann::json& offset = sim.images[c].truth.at("camera").at("mount_offset_deg");
    const RegisteredCamera& cam = result.cameras[c];
    const Estimate* est[3] = {&cam.pan_deg, &cam.tilt_deg, &cam.roll_deg};
    for (int a = 0; a < 3; ++a) {
      const double truth = offset[a].get<double>();
      EXPECT_NEAR(est[a]->value, truth, 4 * est[a]->sigma + 1.0 / 3600)
          << cam.name << " axis " << a << " sigma " << est[a]->sigma * 3600 << " arcsec";
    }
  }
  // Mount pointing error: solved mount (= cam_a's frame) against the truth's mount pointing.
  const nlohmann::json& mount_true = sim.images[0].truth.at("mount_true");
  const RegisteredExposure& ex = result.exposures[0];
  ASSERT_TRUE(ex.has_reported);
  const MountPointing truth{mount_true.at("az_deg").get<double>() * kDegToRad,
                            mount_true.at("el_deg").get<double>() * kDegToRad,
                            mount_true.at("roll_deg").get<double>() * kDegToRad};
  // The solved mount is cam_a's attitude (offset 0 is its truth too), with cam_a's
  // principal-point / tilt trade-off in it: within 4 sigma of its covariance (+2 arcsec).
  const double mount_sigma_arcsec = std::sqrt(ex.mount_from_enu_covariance.trace()) * kRadToArcsec;
  const double mount_error_arcsec =
      RotationAngleBetween(ex.mount_from_enu, CamFromEnuFromMount(truth)) * kRadToArcsec;
  std::cout << "mount: solved vs truth " << mount_error_arcsec << " arcsec (sigma "
            << mount_sigma_arcsec << "), reported error " << ex.total_error_arcsec << " arcsec\n";
  EXPECT_LT(mount_error_arcsec, 4 * mount_sigma_arcsec + 2.0);
  // The reported error (up to 0.05 deg per axis in the simulation) is recovered as well.
  const double true_error_arcsec =
      RotationAngleBetween(CamFromEnuFromMount(truth), CamFromEnuFromMount(ex.reported_mount)) *
      kRadToArcsec;
  EXPECT_NEAR(ex.total_error_arcsec, true_error_arcsec, 4 * mount_sigma_arcsec + 2.0);

  // The output files are written and registration.json names every pair.
  const testing::TempDir temp("register-test");
  const std::filesystem::path out = temp / "out";
  WriteRegistration(result, sim.user_rig, out);
  EXPECT_TRUE(std::filesystem::exists(out / "registration.json"));
  EXPECT_TRUE(std::filesystem::exists(out / "footprints.png"));
  EXPECT_TRUE(std::filesystem::exists(out / "cam_b.wcs"));
  const nlohmann::json doc = RegistrationToJson(result, sim.user_rig);
  EXPECT_EQ(doc.at("pairs").size(), 3u);
}

// Two exposures of one camera (small-test): the joint problem has a mount attitude per
// exposure; the mount pointing error of each exposure against the truth.
// The same rig when the principal points are known (a lab calibration, given in the rig with
// principal_point_sigma_px): then the camera frames themselves are fixed, and the relative
// rotation of the camera frames meets issue 7's 0.5 arcsec per axis against the truth.
TEST(RegisterImages, PaperOrionKnownPrincipalPointsGiveCameraFrameRotations) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Rig input = ParseRig(simulate::ScenarioRig("paper-orion"), "paper-orion");
  const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog());
  Rig rig = sim.user_rig;
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    const nlohmann::json& tc = sim.images[c].truth.at("camera");
    rig.cameras[c].cx_px = tc.at("cx_px").get<double>();
    rig.cameras[c].cy_px = tc.at("cy_px").get<double>();
    rig.cameras[c].principal_point_sigma_px = 0.05;
  }
  const RegistrationResult result = RegisterImages(rig, ImagesOf(sim), DefaultCatalog());
  ASSERT_TRUE(result.summary.success) << result.summary.message;
  ASSERT_EQ(result.pairs.size(), 3u);
  for (const CameraPair& pair : result.pairs) {
    const Eigen::Quaterniond true_ij =
        QuaternionFrom(sim.images[pair.view_i].truth.at("attitude").at("cam_from_enu")) *
        QuaternionFrom(sim.images[pair.view_j].truth.at("attitude").at("cam_from_enu")).conjugate();
    const Eigen::Vector3d error = RotationVectorArcsec(pair.cam_i_from_cam_j * true_ij.conjugate());
    std::cout << pair.camera_i << "<-" << pair.camera_j << " (known principal points): rotation "
              << "error vs truth [" << error.transpose() << "] arcsec, sigma ["
              << pair.rotation_sigma_arcsec.transpose() << "] arcsec\n";
    for (int a = 0; a < 3; ++a) EXPECT_LE(std::abs(error[a]), 0.5) << "axis " << a;
    EXPECT_LE(pair.rms_px, 0.15);
  }
}

TEST(RegisterImages, TwoExposuresGiveMountErrors) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Rig input = ParseRig(simulate::ScenarioRig("small-test"), "small-test");
  const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog());
  ASSERT_EQ(sim.images.size(), 2u);
  const RegistrationResult result = RegisterImages(sim.user_rig, ImagesOf(sim), DefaultCatalog());
  ASSERT_TRUE(result.summary.success) << result.summary.message;
  ASSERT_EQ(result.summary.solved, 2);
  EXPECT_TRUE(result.pairs.empty());  // one camera: no pairs
  std::vector<Eigen::Quaterniond> true_mount;
  for (int e = 0; e < 2; ++e) {
    const RegisteredExposure& ex = result.exposures[e];
    ASSERT_TRUE(ex.registered && ex.has_reported);
    const nlohmann::json& t = sim.images[e].truth;
    const MountPointing truth{t.at("mount_true").at("az_deg").get<double>() * kDegToRad,
                              t.at("mount_true").at("el_deg").get<double>() * kDegToRad,
                              t.at("mount_true").at("roll_deg").get<double>() * kDegToRad};
    true_mount.push_back(CamFromEnuFromMount(truth));
    const double true_error_arcsec =
        RotationAngleBetween(true_mount.back(), CamFromEnuFromMount(ex.reported_mount)) *
        kRadToArcsec;
    const double solved_vs_truth =
        RotationAngleBetween(ex.mount_from_enu, true_mount.back()) * kRadToArcsec;
    const double sigma_arcsec = std::sqrt(ex.mount_from_enu_covariance.trace()) * kRadToArcsec;
    std::cout << "exposure " << ex.name << ": reported error " << ex.total_error_arcsec
              << " arcsec (truth " << true_error_arcsec << "), solved vs truth " << solved_vs_truth
              << " arcsec (sigma " << sigma_arcsec << ")\n";
    // The solved mount is the camera's attitude, whose tilt trades against its principal
    // point (the true one is 2.5 px = 95 arcsec off the nominal centre): within 4 sigma of
    // the joint covariance (+5 arcsec, a sixth of the 32 arcsec pixel).
    EXPECT_LT(solved_vs_truth, 4 * sigma_arcsec + 5.0);
    EXPECT_NEAR(ex.total_error_arcsec, true_error_arcsec, 4 * sigma_arcsec + 5.0);
  }
  // The mount's MOTION between the exposures is free of that trade-off (the same camera, the
  // same principal point): within 5 arcsec of the true motion (0.15 px; the attitude of
  // each frame is good to ~0.05 px x 32 arcsec over ~50 stars).
  const Eigen::Quaterniond solved_motion =
      result.exposures[1].mount_from_enu * result.exposures[0].mount_from_enu.conjugate();
  const Eigen::Quaterniond true_motion = true_mount[1] * true_mount[0].conjugate();
  const double motion_error = RotationAngleBetween(solved_motion, true_motion) * kRadToArcsec;
  std::cout << "mount motion error " << motion_error << " arcsec\n";
  EXPECT_LT(motion_error, 5.0);
}

// Two small cameras, two exposures (the mount moved): the joint problem has one mount attitude
// per exposure and one cam_from_mount per camera, so cam2's mounting offset comes out of both
// exposures with its uncertainty. The rig says [1.0, -0.5, 0] deg; the truth is
// [1.05, -0.47, 0.3] deg.
nlohmann::json TwoCameraTwoExposureRig() {
  nlohmann::json cameras = nlohmann::json::array(
      {{{"name", "cam1"}, {"width", 640}, {"height", 480}, {"focal_mm", 50.0}, {"pixel_um", 9.0}},
       {{"name", "cam2"},
        {"width", 640},
        {"height", 480},
        {"focal_mm", 50.0},
        {"pixel_um", 9.0},
        {"mount_offset_deg", {1.0, -0.5, 0.0}}}});
  return {{"skyreg_rig_version", 1},
          {"site", {{"lon_deg", 116.4075}, {"lat_deg", 39.904}, {"height_m", 50.0}}},
          {"weather",
           {{"pressure_hpa", 1010.0},
            {"temperature_c", 0.0},
            {"relative_humidity", 0.4},
            {"wavelength_um", 0.55}}},
          {"exposures",
           nlohmann::json::array(
               {{{"name", "e1"},
                 {"time", "2016-12-07T15:09:29Z"},
                 {"mount", {{"az_deg", 146.3578}, {"el_deg", 43.5525}, {"roll_deg", -24.3}}}},
                {{"name", "e2"},
                 {"time", "2016-12-07T15:12:29Z"},
                 {"mount", {{"az_deg", 147.9}, {"el_deg", 44.6}, {"roll_deg", -23.0}}}}})},
          {"cameras", cameras},
          {"simulation",
           {{"seed", 5},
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
              {"full_well_e", 60000.0}}},
            {"cameras",
             {{"cam1", {{"focal_mm", 50.3}, {"cx_px", 320.9}, {"cy_px", 238.7}}},
              {"cam2",
               {{"focal_mm", 49.8},
                {"cx_px", 318.6},
                {"cy_px", 240.2},
                {"mount_offset_deg", {1.05, -0.47, 0.3}}}}}}}}};
}

TEST(RegisterImages, MountingOffsetFromTwoExposures) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Rig input = ParseRig(TwoCameraTwoExposureRig(), "two-camera-rig");
  const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog());
  ASSERT_EQ(sim.images.size(), 4u);
  const std::vector<Image> images = ImagesOf(sim);
  const RegistrationResult joint = RegisterImages(sim.user_rig, images, DefaultCatalog());
  ASSERT_EQ(joint.summary.solved, 4) << joint.summary.message;
  ASSERT_EQ(joint.pairs.size(), 2u);  // one per exposure
  const RegisteredCamera& cam2 = joint.cameras[1];
  ASSERT_TRUE(cam2.registered && !cam2.gauge);
  const Estimate* est[3] = {&cam2.pan_deg, &cam2.tilt_deg, &cam2.roll_deg};
  const double truth[3] = {1.05, -0.47, 0.3};
  for (int a = 0; a < 3; ++a) {
    std::cout << "cam2 offset axis " << a << ": " << est[a]->value << " deg +- "
              << est[a]->sigma * 3600 << " arcsec (truth " << truth[a] << ")\n";
    // The covariance's promise (4 sigma), +2 arcsec (1/16 px) for unmodelled systematics.
    EXPECT_NEAR(est[a]->value, truth[a], 4 * est[a]->sigma + 2.0 / 3600) << "axis " << a;
  }
  // The same cam_i_from_cam_j in both exposures (one cam_from_mount per camera), and each
  // exposure's mapping reproduces the true star pixels of the other camera.
  EXPECT_LT(RotationAngleBetween(joint.pairs[0].cam_i_from_cam_j, joint.pairs[1].cam_i_from_cam_j) *
                kRadToArcsec,
            1e-6);
  for (const CameraPair& pair : joint.pairs) {
    std::cout << "pair " << pair.exposure << ": " << pair.stars.size() << " common stars, rms "
              << pair.rms_px << " px, overlap " << pair.overlap.fraction_j_in_i << "\n";
    EXPECT_GT(pair.stars.size(), 10u);
    // 37 arcsec pixels, centroid noise ~0.03 px per camera: 0.1 px is ~2.5 x the expected RMS.
    EXPECT_LT(pair.rms_px, 0.1);
    EXPECT_GT(pair.overlap.fraction_j_in_i, 0.7);  // 1 deg of an 8.2 deg wide field is shifted out
  }
  // Without the joint problem each exposure's pair has its own rotation, with the sigma of the
  // two independent calibrations; the truth is within 4 sigma of it.
  RegisterOptions independent;
  independent.joint = false;
  const RegistrationResult own =
      RegisterImages(sim.user_rig, images, DefaultCatalog(), independent);
  ASSERT_EQ(own.pairs.size(), 2u);
  for (const CameraPair& pair : own.pairs) {
    const Eigen::Quaterniond true_i =
        QuaternionFrom(sim.images[pair.view_i].truth.at("attitude").at("cam_from_enu"));
    const Eigen::Quaterniond true_j =
        QuaternionFrom(sim.images[pair.view_j].truth.at("attitude").at("cam_from_enu"));
    const Eigen::Vector3d error =
        RotationVectorArcsec(pair.cam_i_from_cam_j * (true_i * true_j.conjugate()).conjugate());
    for (int a = 0; a < 3; ++a) {
      ASSERT_TRUE(std::isfinite(pair.rotation_sigma_arcsec[a]));
      EXPECT_LE(std::abs(error[a]), 4 * pair.rotation_sigma_arcsec[a] + 2.0) << "axis " << a;
    }
  }
}

// registration.json read back (what `skyreg stack --registration` and batch workers use): every
// view's registered camera comes back bit for bit (JSON numbers are written with 17 digits),
// and a document of another rig or another format is refused with a message naming the key.
TEST(RegistrationJson, ReadsBackTheRegisteredCameras) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Rig input = ParseRig(simulate::ScenarioRig("small-test"), "small-test");
  const simulate::SimulationResult sim = simulate::SimulateRig(input, DefaultCatalog());
  const RegistrationResult result = RegisterImages(sim.user_rig, ImagesOf(sim), DefaultCatalog());
  ASSERT_TRUE(result.summary.success) << result.summary.message;
  const nlohmann::json doc = RegistrationToJson(result, sim.user_rig);
  const RegistrationRecord record = RegistrationFromJson(doc, sim.user_rig, "test");
  EXPECT_TRUE(record.success);
  EXPECT_EQ(record.reference_camera, "small");
  ASSERT_EQ(record.views.size(), result.views.size());
  for (size_t k = 0; k < result.views.size(); ++k) {
    const RegisteredView& v = result.views[k];
    const RegisteredViewRecord* r = record.View(v.camera_index, v.exposure_index);
    ASSERT_NE(r, nullptr);
    EXPECT_EQ(r->camera, v.camera);
    EXPECT_EQ(r->exposure, v.exposure);
    ASSERT_EQ(r->solved, v.solved);
    const Intrinsics& a = r->model.intrinsics;
    const Intrinsics& b = v.model.intrinsics;
    EXPECT_EQ(a.fx, b.fx);
    EXPECT_EQ(a.fy, b.fy);
    EXPECT_EQ(a.cx, b.cx);
    EXPECT_EQ(a.cy, b.cy);
    EXPECT_EQ(a.k1, b.k1);
    EXPECT_EQ(a.k2, b.k2);
    EXPECT_EQ(a.p1, b.p1);
    EXPECT_EQ(a.p2, b.p2);
    EXPECT_EQ(r->model.cam_from_enu.coeffs(), v.model.cam_from_enu.coeffs());
  }
  // Refused: another rig (a camera it does not have; another image size), another format.
  Rig other = sim.user_rig;
  other.cameras[0].name = "elsewhere";
  EXPECT_THROW(RegistrationFromJson(doc, other, "test"), InputError);
  Rig resized = sim.user_rig;
  resized.cameras[0].width += 2;
  try {
    RegistrationFromJson(doc, resized, "test");
    ADD_FAILURE() << "a registration of other image sizes was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("another rig"), std::string::npos) << e.what();
  }
  nlohmann::json wrong = doc;
  wrong["format"] = "skyreg-solve";
  EXPECT_THROW(RegistrationFromJson(wrong, sim.user_rig, "test"), InputError);
  nlohmann::json missing = doc;
  missing["views"][0].erase("cam_from_enu");
  try {
    RegistrationFromJson(missing, sim.user_rig, "test");
    ADD_FAILURE() << "a view without cam_from_enu was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cam_from_enu"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace skyreg
