// The joint rig fit on synthetic solved rigs (register_synthetic.h: known truth, no rendering):
// covariance honesty, the registration.json document against the truth, and the rig input
// rules of issue 15 (cameras skipping exposures, image sizes that disagree with the rig).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <string>
#include <unistd.h>

#include <filesystem>

#include "eval/testing/register_synthetic.h"
#include "eval/testing/test_util.h"
#include "skyreg/image/image_io.h"
#include "skyreg/register/register.h"
#include "skyreg/register/register_io.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using register_synthetic::MakeSyntheticRig;
using register_synthetic::SyntheticRig;
using register_synthetic::SyntheticRigSpec;

// Camera-frame rotation vector rot with truth = exp(rot) * estimate.
Eigen::Vector3d RotationError(const Eigen::Quaterniond& truth, const Eigen::Quaterniond& est) {
  const Eigen::AngleAxisd delta((truth * est.conjugate()).normalized());
  double angle = delta.angle();
  if (angle > kPi) angle -= kTwoPi;
  return angle * delta.axis();
}

// Band as calibrate_honesty_test: the RMS of n unit normal z-scores has a standard deviation
// of about 1 / sqrt(2 n); with n >= 400 (200 rigs x 2 or 3 cameras) that is <= 0.035, so
// [0.9, 1.1] is about +-2.8 of those (fixed seeds: deterministic). Sigmas 20 % too large give
// 0.83, 20 % too small 1.2; the test checks that this run would have caught either.
constexpr double kLow = 0.9;
constexpr double kHigh = 1.1;

class ZScores {
 public:
  void Add(const std::string& name, double error, double sigma) {
    ASSERT_TRUE(std::isfinite(sigma) && sigma > 0) << name << " sigma " << sigma;
    auto& [sum, count] = sums_[name];
    sum += (error / sigma) * (error / sigma);
    ++count;
  }
  void ExpectHonest() const {
    for (const auto& [name, entry] : sums_) {
      const double rms = std::sqrt(entry.first / entry.second);
      printf("  joint z-score RMS %-6s %.3f over %d\n", name.c_str(), rms, entry.second);
      EXPECT_GE(rms, kLow) << name << " over " << entry.second;
      EXPECT_LE(rms, kHigh) << name << " over " << entry.second;
      EXPECT_LT(rms / 1.2, kLow) << name;
      EXPECT_GT(rms * 1.2, kHigh) << name;
    }
  }

 private:
  std::map<std::string, std::pair<double, int>> sums_;
};

TEST(JointFit, CovarianceIsHonest) {
  // 200 synthetic three-camera rigs: mounting offsets off the nominal ones by ~0.05 deg,
  // principal points drawn from the prior's own Gaussian, k1 ~ 0.05, 60 stars per camera with
  // 0.1 px noise the fit is not told (unit weights, covariance scaled by chi2 / dof).
  constexpr int kRigs = 200;
  ZScores z;
  for (int trial = 0; trial < kRigs; ++trial) {
    SyntheticRigSpec spec;
    spec.seed = 100 + trial;
    const SyntheticRig s = MakeSyntheticRig(spec);
    RegisterOptions options;
    const RegistrationResult r = RegisterSolved(s.rig, s.views, s.catalog, options);
    ASSERT_TRUE(r.summary.success) << r.summary.message;
    ASSERT_TRUE(r.summary.covariance_ok) << r.summary.covariance_message;
    for (int c = 0; c < spec.n_cameras; ++c) {
      const RegisteredCamera& cam = r.cameras[c];
      ASSERT_TRUE(cam.registered);
      const Intrinsics& t = s.true_intrinsics[c];
      z.Add("fx", cam.fx_px.value - t.fx, cam.fx_px.sigma);
      z.Add("cx", cam.cx_px.value - t.cx, cam.cx_px.sigma);
      z.Add("cy", cam.cy_px.value - t.cy, cam.cy_px.sigma);
      z.Add("k1", cam.k1.value - t.k1, cam.k1.sigma);
      if (cam.gauge) continue;
      const Eigen::Vector3d rot = RotationError(s.true_cam_from_mount[c], cam.cam_from_mount);
      const char* names[3] = {"rot_x", "rot_y", "rot_z"};
      for (int a = 0; a < 3; ++a)
        z.Add(names[a], rot[a], std::sqrt(cam.cam_from_mount_covariance(a, a)));
    }
    // The pair sigmas: each component of the reported rotation vector of cam_i_from_cam_j
    // against the true one's (what rotation_sigma_arcsec is the sigma of).
    for (const CameraPair& pair : r.pairs) {
      const Eigen::AngleAxisd truth(s.true_cam_from_enu[pair.view_i] *
                                    s.true_cam_from_enu[pair.view_j].conjugate());
      const Eigen::Vector3d error =
          pair.rotation_arcsec - truth.axis() * truth.angle() * kRadToArcsec;
      const char* names[3] = {"pair_x", "pair_y", "pair_z"};
      for (int a = 0; a < 3; ++a) z.Add(names[a], error[a], pair.rotation_sigma_arcsec[a]);
    }
  }
  z.ExpectHonest();
}

TEST(JointFit, RegistrationJsonMatchesTruth) {
  SyntheticRigSpec spec;
  spec.n_cameras = 4;
  spec.params = "f,pp";  // no distortion: the homography is the exact mapping
  spec.seed = 7;
  const SyntheticRig s = MakeSyntheticRig(spec);
  const RegistrationResult r = RegisterSolved(s.rig, s.views, s.catalog);
  ASSERT_TRUE(r.summary.success);
  const nlohmann::json doc = RegistrationToJson(r, s.rig);
  EXPECT_EQ(doc.at("format"), "skyreg-registration");
  EXPECT_EQ(doc.at("version"), 1);
  EXPECT_EQ(doc.at("reference_camera"), "cam0");
  const auto& summary = doc.at("summary");
  EXPECT_EQ(summary.at("views"), 4);
  EXPECT_EQ(summary.at("solved"), 4);
  EXPECT_EQ(summary.at("joint_stars").get<int>() + summary.at("joint_outliers").get<int>(),
            4 * spec.stars_per_camera);
  // 0.1 px noise per axis: the joint RMS is that minus the fitted share (dof / n ~ 0.9).
  EXPECT_NEAR(summary.at("joint_rms_px").get<double>(), 0.1, 0.02);
  EXPECT_TRUE(summary.at("covariance_ok").get<bool>());
  for (const char* key : {"read", "solve", "joint", "pairs", "total"})
    EXPECT_TRUE(doc.at("timings_ms").contains(key)) << key;

  // Views: the JSON's camera model (cam_from_enu and intrinsics read back from the document)
  // against the truth. In a 7 deg field the optical axis is only as good as the principal point
  // (prior sigma 16 px = 330 arcsec), but the ray through the image centre is fixed by the stars
  // (0.1 px noise over 60 stars: ~0.3 arcsec; 3 arcsec allows 10 sigma).
  ASSERT_EQ(doc.at("views").size(), 4u);
  for (int c = 0; c < 4; ++c) {
    const auto& v = doc.at("views")[c];
    EXPECT_EQ(v.at("camera"), "cam" + std::to_string(c));
    EXPECT_TRUE(v.at("solved").get<bool>());
    const auto& q = v.at("cam_from_enu");
    const Eigen::Quaterniond cam_from_enu(q.at("w"), q.at("x"), q.at("y"), q.at("z"));
    const auto& k = v.at("intrinsics");
    Intrinsics read = s.true_intrinsics[c];
    read.fx = k.at("fx_px");
    read.fy = k.at("fy_px");
    read.cx = k.at("cx_px");
    read.cy = k.at("cy_px");
    const Eigen::Vector2d centre(0.5 * (spec.width - 1), 0.5 * (spec.height - 1));
    const Eigen::Vector3d ray = cam_from_enu.conjugate() * read.CamFromImg(centre);
    const Eigen::Vector3d truth =
        s.true_cam_from_enu[c].conjugate() * s.true_intrinsics[c].CamFromImg(centre);
    EXPECT_LT(std::atan2(ray.cross(truth).norm(), ray.dot(truth)) * kRadToArcsec, 3.0) << c;
    // The boresight entry is the optical axis of that model.
    const AzEl axis = AzElFromEnu(cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ());
    EXPECT_NEAR(v.at("boresight").at("el_deg").get<double>(), axis.el_rad * kRadToDeg, 1e-9);
  }
  // Cameras: focal estimate against the truth within 4 of its own sigma; the gauge has no
  // mounting sigma.
  ASSERT_EQ(doc.at("cameras").size(), 4u);
  for (int c = 0; c < 4; ++c) {
    const auto& jc = doc.at("cameras")[c];
    EXPECT_EQ(jc.at("gauge").get<bool>(), c == 0);
    EXPECT_EQ(jc.at("solved_params"), "f,pp");
    const auto& fx = jc.at("estimates").at("fx_px");
    EXPECT_NEAR(fx.at("value").get<double>(), s.true_intrinsics[c].fx,
                4 * fx.at("sigma").get<double>());
    EXPECT_EQ(jc.at("estimates").at("k1").at("sigma").get<double>(), 0.0);  // held fixed
    const auto& sigma = jc.at("cam_from_mount_rotation_sigma_arcsec");
    if (c == 0) {
      EXPECT_EQ(sigma[2].get<double>(), 0.0);
    } else {
      EXPECT_GT(sigma[2].get<double>(), 0.0);
    }
  }
  // Pairs: 4 cameras on a 2 x 2 grid 5 deg apart, fields 7.3 x 5.5 deg: all 6 pairs (<= 8
  // cameras: kAuto analyses all); the rotation angle against the truth; the homography applied
  // to a camera-j pixel against the true mapping (no distortion: exact up to the fit's error,
  // a few tenths of a pixel from the principal-point trade-off at most).
  ASSERT_EQ(doc.at("pairs").size(), 6u);
  for (const auto& p : doc.at("pairs")) {
    const int i = std::stoi(p.at("camera_i").get<std::string>().substr(3));
    const int j = std::stoi(p.at("camera_j").get<std::string>().substr(3));
    ASSERT_LT(i, j);
    const Eigen::Quaterniond truth =
        s.true_cam_from_enu[i] * s.true_cam_from_enu[j].conjugate();
    // The camera-frame rotation is pp-degenerate (its sigma says so); the rotation between the
    // IMAGE frames is not: their boresights are as good as the centre rays above, their roll as
    // the cameras' roll (60 stars of 0.1 px at ~400 px from the centre: ~7 arcsec, the pair's
    // rotation_sigma_arcsec z). Against the truth's within 4 of that sigma + 1 arcsec.
    const auto& rs = p.at("rotation_sigma_arcsec");
    const auto& qi = p.at("image_i_from_image_j");
    const Eigen::Quaterniond image_i_from_image_j(qi.at("w"), qi.at("x"), qi.at("y"), qi.at("z"));
    const Eigen::Quaterniond image_truth =
        ImageFrameFromEnu(CameraModel{s.true_intrinsics[i], s.true_cam_from_enu[i]}) *
        ImageFrameFromEnu(CameraModel{s.true_intrinsics[j], s.true_cam_from_enu[j]}).conjugate();
    EXPECT_LT(RotationAngleBetween(image_i_from_image_j, image_truth) * kRadToArcsec,
              4 * rs[2].get<double>() + 1.0)
        << i << "," << j;
    EXPECT_NEAR(p.at("rotation_angle_deg").get<double>(),
                Eigen::AngleAxisd(truth).angle() * kRadToDeg,
                4 * std::hypot(rs[0].get<double>(), rs[1].get<double>(), rs[2].get<double>()) / 3600)
        << i << "," << j;
    EXPECT_FALSE(p.at("has_distortion").get<bool>());
    Eigen::Matrix3d h;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) h(a, b) = p.at("homography_i_from_j")[a][b].get<double>();
    EXPECT_DOUBLE_EQ(h(2, 2), 1.0);
    const Eigen::Vector2d uv_j(spec.width / 2.0, spec.height / 2.0);
    const Eigen::Vector3d ray = s.true_cam_from_enu[i] * (s.true_cam_from_enu[j].conjugate() *
                                                           s.true_intrinsics[j].CamFromImg(uv_j));
    if (ray.z() > 0) {
      const Eigen::Vector2d truth_i = s.true_intrinsics[i].ImgFromCam(ray);
      const Eigen::Vector3d m = h * Eigen::Vector3d(uv_j.x(), uv_j.y(), 1.0);
      EXPECT_LT((m.hnormalized() - truth_i).norm(), 1.0) << i << "," << j;
    }
    EXPECT_TRUE(p.at("overlap").contains("fraction_j_in_i"));
    EXPECT_EQ(p.at("common_stars").get<size_t>(), p.at("stars").size());
  }
}

// The cameras of the analysed pairs, as rig indices.
std::set<std::pair<int, int>> PairIndices(const SyntheticRig& s, const RegistrationResult& r) {
  std::map<std::string, int> index;
  for (size_t c = 0; c < s.rig.cameras.size(); ++c) index[s.rig.cameras[c].name] = static_cast<int>(c);
  std::set<std::pair<int, int>> out;
  for (const CameraPair& p : r.pairs) {
    const int i = index.at(p.camera_i), j = index.at(p.camera_j);
    out.insert({std::min(i, j), std::max(i, j)});
  }
  return out;
}

TEST(JointFit, LargeRigAnalysesOnlyOverlappingPairs) {
  SyntheticRigSpec spec;
  spec.n_cameras = 16;  // 4 x 4 grid 5 deg apart, fields 7.3 x 5.5 deg (half-diagonal 4.6 deg)
  spec.stars_per_camera = 30;
  const SyntheticRig s = MakeSyntheticRig(spec);
  const RegistrationResult r = RegisterSolved(s.rig, s.views, s.catalog);
  ASSERT_TRUE(r.summary.success);
  ASSERT_TRUE(r.summary.covariance_ok) << r.summary.covariance_message;
  for (const CameraPair& pair : r.pairs) {
    EXPECT_TRUE(std::isfinite(pair.rotation_sigma_arcsec.z())) << pair.camera_i << pair.camera_j;
  }
  // Fields overlap when the boresights are closer than 9.2 deg: grid neighbours (5 deg) and
  // diagonals (7.1 deg), 42 of the 120 pairs. Each camera is analysed with the reference
  // (camera 0) when they overlap and with its 4 nearest overlapping cameras: every pair of grid
  // neighbours (nobody has more than 4), no pair farther apart than a diagonal, and at most
  // 16 x 5 pairs.
  const std::set<std::pair<int, int>> pairs = PairIndices(s, r);
  EXPECT_LE(pairs.size(), 42u);
  EXPECT_LE(pairs.size(), 16u * 5u);
  for (int i = 0; i < 16; ++i) {
    for (int j = i + 1; j < 16; ++j) {
      const int di = std::abs(i / 4 - j / 4), dj = std::abs(i % 4 - j % 4);
      if (di + dj == 1) {
        EXPECT_TRUE(pairs.count({i, j})) << i << "-" << j << " (grid neighbours)";
      }
      if (std::max(di, dj) > 1) {
        EXPECT_FALSE(pairs.count({i, j})) << i << "-" << j;
      }
    }
  }
  EXPECT_TRUE(pairs.count({0, 5}));  // the reference's diagonal neighbour
  RegisterOptions all;
  all.pairs = RegisterOptions::PairSelection::kAll;
  EXPECT_EQ(RegisterSolved(s.rig, s.views, s.catalog, all).pairs.size(), 120u);
}

TEST(JointFit, CamerasThatAllSeeTheSameStarsGiveLinearlyManyPairs) {
  // Issue 25: 100 cameras on one field analysed all 4,950 pairs (110 s, 2.4 GB, 4,950 residual
  // plots). Forty coincident cameras: each is paired with the reference and at most its 4
  // nearest, so between 39 and 40 x 5 pairs, every camera in one, and all pairs with kAll.
  SyntheticRigSpec spec;
  spec.n_cameras = 40;
  spec.spacing_deg = 0;
  spec.stars_per_camera = 30;
  const SyntheticRig s = MakeSyntheticRig(spec);
  const RegistrationResult r = RegisterSolved(s.rig, s.views, s.catalog);
  ASSERT_TRUE(r.summary.success) << r.summary.message;
  const std::set<std::pair<int, int>> pairs = PairIndices(s, r);
  EXPECT_GE(pairs.size(), 39u);
  EXPECT_LE(pairs.size(), 40u * 5u);
  std::set<int> seen;
  for (const auto& [i, j] : pairs) {
    seen.insert(i);
    seen.insert(j);
  }
  EXPECT_EQ(seen.size(), 40u);
  for (int c = 1; c < 40; ++c) EXPECT_TRUE(pairs.count({0, c})) << c;
  RegisterOptions all;
  all.pairs = RegisterOptions::PairSelection::kAll;
  all.joint = false;  // only the pair selection is compared
  EXPECT_EQ(RegisterSolved(s.rig, s.views, s.catalog, all).pairs.size(), 40u * 39u / 2);
}

Rig TwoExposureRig(bool cam1_skips, const std::filesystem::path& base_dir = {}) {
  nlohmann::json cam0 = {{"name", "cam0"},      {"width", 64},  {"height", 48},
                         {"focal_mm", 50.0},    {"pixel_um", 5.0},
                         {"images", {{"e1", "a1.fits"}, {"e2", "a2.fits"}}}};
  nlohmann::json cam1 = cam0;
  cam1["name"] = "cam1";
  cam1["images"] = cam1_skips ? nlohmann::json{{"e1", "b1.fits"}}
                              : nlohmann::json{{"e1", "b1.fits"}, {"e2", "b2.fits"}};
  const nlohmann::json doc = {
      {"site", {{"lon_deg", 116.4075}, {"lat_deg", 39.904}, {"height_m", 50.0}}},
      {"exposures",
       {{{"name", "e1"}, {"time", "2016-12-20T14:15:00Z"},
         {"mount", {{"az_deg", 146.0}, {"el_deg", 45.0}, {"roll_deg", 0.0}}}},
        {{"name", "e2"}, {"time", "2016-12-20T14:25:00Z"},
         {"mount", {{"az_deg", 148.0}, {"el_deg", 44.0}, {"roll_deg", 0.0}}}}}},
      {"cameras", {cam0, cam1}}};
  return ParseRig(doc, "two-exposure.json", base_dir);
}

TEST(RegisterInput, ReadRigImagesSkipsMissingExposuresAndChecksSizes) {
  const testing::TempDir temp("joint-test");  // removed even when an assertion returns early
  const std::filesystem::path& dir = temp.path();
  for (const char* name : {"a1.fits", "a2.fits", "b1.fits"}) WriteFitsF32(dir / name, Image(64, 48));
  const std::vector<Image> images = ReadRigImages(TwoExposureRig(true, dir));
  ASSERT_EQ(images.size(), 4u);  // exposure-major: e1 cam0, e1 cam1, e2 cam0, e2 cam1
  EXPECT_FALSE(images[2].empty());
  EXPECT_TRUE(images[3].empty());  // cam1 skips e2
  WriteFitsF32(dir / "b1.fits", Image(48, 64));  // rotated: the sizes disagree
  try {
    ReadRigImages(TwoExposureRig(true, dir));
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("cam1"), std::string::npos) << message;
    EXPECT_NE(message.find("b1.fits"), std::string::npos) << message;
    EXPECT_NE(message.find("48 x 64"), std::string::npos) << message;
  }
}

TEST(RegisterInput, CameraSkippingAnExposureIsAccepted) {
  // rig-file.md: "cameras may skip exposures". Blank images solve nothing, but the rig must be
  // accepted and the skipped view reported as such (not an InputError).
  const Rig rig = TwoExposureRig(true);
  std::vector<Image> images = {Image(64, 48, 100.f), Image(64, 48, 100.f), Image(64, 48, 100.f),
                               Image()};
  const Catalog empty_catalog;
  RegistrationResult r;
  ASSERT_NO_THROW(r = RegisterImages(rig, images, empty_catalog));
  ASSERT_EQ(r.views.size(), 4u);
  const RegisteredView* skipped = r.View(1, 1);
  ASSERT_NE(skipped, nullptr);
  EXPECT_FALSE(skipped->solved);
  EXPECT_NE(skipped->solve.summary.reason.find("no image"), std::string::npos)
      << skipped->solve.summary.reason;
}

TEST(RegisterInput, ImageSizeDisagreeingWithRigIsAnInputError) {
  const Rig rig = TwoExposureRig(false);
  std::vector<Image> images = {Image(64, 48), Image(64, 48), Image(64, 48), Image(65, 48)};
  const Catalog empty_catalog;
  try {
    RegisterImages(rig, images, empty_catalog);
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    const std::string message = error.what();
    // Names the camera, the file and both sizes.
    EXPECT_NE(message.find("cam1"), std::string::npos) << message;
    EXPECT_NE(message.find("b2.fits"), std::string::npos) << message;
    EXPECT_NE(message.find("65 x 48"), std::string::npos) << message;
    EXPECT_NE(message.find("width 64, height 48"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace skyreg
