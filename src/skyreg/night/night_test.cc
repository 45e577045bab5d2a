// Tests of night/night.h against the simulator's truth: N frames of one fixed camera at times
// spread over a night, rendered by the simulator (one rig, N exposures, one TRUE attitude),
// calibrated jointly, the joint model compared with the true camera on a grid, zone by zone.
#include "skyreg/night/night.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "eval/testing/test_util.h"
#include "skyreg/night/night_io.h"
#include "skyreg/night/sky_obstruction.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/sky/observed.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using nlohmann::json;
using testing::DefaultCatalog;
using testing::DefaultCatalogAbsentMessage;
using testing::HaveDefaultCatalog;
using testing::RotationAngleRad;

// The scenario's camera (fixed: the rig's mount is the TRUE pointing of every exposure) over n
// exposures spread evenly from 19:30 to 03:30 UTC (the astronomical night of 2021-03-15 at the
// scenarios' site, 47 N 10 E). `shrink` divides the frame's pixel counts (and multiplies the
// pixel pitch: the same field) for speed.
json NightRig(const char* scenario, int n, int shrink = 1) {
  json rig = simulate::ScenarioRig(scenario);
  const json mount = rig["mount"];
  rig.erase("mount");
  rig.erase("time");
  json exposures = json::array();
  for (int k = 0; k < n; ++k) {
    const int minutes = n == 1 ? 0 : k * 480 / (n - 1);  // 19:30 + 0 .. 8 h
    const int total = 19 * 60 + 30 + minutes;
    const int day = total >= 24 * 60 ? 16 : 15;
    char time[40];
    std::snprintf(time, sizeof time, "2021-03-%02dT%02d:%02d:00Z", day, (total / 60) % 24, total % 60);
    exposures.push_back({{"name", "t" + std::to_string(k)}, {"time", time}, {"mount", mount}});
  }
  rig["exposures"] = exposures;
  if (shrink > 1) {
    json& camera = rig["cameras"][0];
    camera["width"] = camera["width"].get<int>() / shrink;
    camera["height"] = camera["height"].get<int>() / shrink;
    camera["pixel_um"] = camera["pixel_um"].get<double>() * shrink;
    if (camera.contains("image_circle_px")) camera["image_circle_px"] = camera["image_circle_px"].get<double>() / shrink;
    for (auto& [name, truth] : rig["simulation"]["cameras"].items()) {
      for (const char* key : {"cx_px", "cy_px"}) {
        if (truth.contains(key)) truth[key] = (truth[key].get<double>() + 0.5) / shrink - 0.5;
      }
      if (truth.contains("image_circle_px")) truth["image_circle_px"] = truth["image_circle_px"].get<double>() / shrink;
    }
  }
  return rig;
}

struct Night {
  simulate::SimulationResult sim;
  std::vector<NightFrame> frames;  // every exposure, hints as the user rig gives them
};

Night SimulateNight(const char* scenario, int n, int shrink = 1) {
  Night night;
  night.sim = simulate::SimulateRig(ParseRig(NightRig(scenario, n, shrink), scenario), DefaultCatalog());
  const Rig& user = night.sim.user_rig;
  for (size_t e = 0; e < night.sim.images.size(); ++e) {
    NightFrame f;
    f.name = user.exposures[e].name;
    f.image = night.sim.images[e].render.image;
    f.hints = HintsFromRig(user, user.cameras[0], user.exposures[e]);
    night.frames.push_back(std::move(f));
  }
  return night;
}

// The joint model of frame 0 against the true camera on a 64 x 64 grid of the frame: at each
// grid pixel above 5 deg elevation (through the true camera), the distance between that pixel
// and where the model puts the direction the true camera sees there; RMS by radial zone (the
// fraction of the true camera's usable radius: image circle or farthest corner, as night.h).
struct ZoneErrors {
  std::vector<double> rms_px = std::vector<double>(4, 0.0);
  std::vector<int> points = std::vector<int>(4, 0);
  double all_rms_px = 0;
};

ZoneErrors ModelVsTruth(const CameraModel& model, const simulate::SimulatedImage& image) {
  const Intrinsics& truth = image.true_intrinsics;
  double radius = 0;
  for (const double u : {-0.5, truth.width - 0.5}) {
    for (const double v : {-0.5, truth.height - 0.5}) radius = std::max(radius, std::hypot(u - truth.cx, v - truth.cy));
  }
  if (truth.image_circle_px > 0) radius = std::min(radius, truth.image_circle_px);
  ZoneErrors out;
  std::vector<double> sum_sq(4, 0.0);
  double all = 0;
  int all_n = 0;
  constexpr int kGrid = 64;
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const Eigen::Vector2d uv((i + 0.5) * truth.width / kGrid - 0.5, (j + 0.5) * truth.height / kGrid - 0.5);
      if (!truth.IsInImage(uv)) continue;
      const Eigen::Vector3d dir_in_enu = image.true_cam_from_enu.conjugate() * truth.CamFromImg(uv);
      if (!dir_in_enu.allFinite() || AzElFromEnu(dir_in_enu).el_rad < 5.0 * kDegToRad) continue;
      const Eigen::Vector2d p = model.intrinsics.ImgFromCam(model.cam_from_enu * dir_in_enu);
      const double d = p.allFinite() ? (p - uv).norm() : 1e9;
      const double fraction = std::hypot(uv.x() - truth.cx, uv.y() - truth.cy) / radius;
      const int z = std::min(3, static_cast<int>(fraction * 4));
      sum_sq[z] += d * d;
      ++out.points[z];
      all += d * d;
      ++all_n;
    }
  }
  for (int z = 0; z < 4; ++z) out.rms_px[z] = out.points[z] > 0 ? std::sqrt(sum_sq[z] / out.points[z]) : NAN;
  out.all_rms_px = all_n > 0 ? std::sqrt(all / all_n) : NAN;
  return out;
}

std::vector<NightFrame> FirstFrames(const Night& night, size_t n) {
  return std::vector<NightFrame>(night.frames.begin(), night.frames.begin() + static_cast<long>(n));
}

// The fixed-station case on a meteor camera (88 x 56 deg, k1 -0.2 k2 0.02, at 45 deg
// elevation, 1920 x 1080; halved to 960 x 540 the solve of one frame misses the distortion,
// f,pp instead of f,pp,k1,k2, 28 px off: a solver matter, not the night's): 4 frames over the
// night tied to one attitude against frame 0 alone. The joint model must be better than one
// frame's at the edge (the outer quarter of the radius; measured 0.00118 -> 0.00055 px with the 4 frames) and
// within 0.01 px RMS of the truth above 5 deg (issue 20: meteor <= 0.02 px), with more edge
// stars and a smaller focal sigma. Tied: every frame has the same attitude, equal to the truth
// within 10 arcsec.
TEST(CalibrateNight, TiedNightBeatsOneFrameAtTheEdgeAgainstTheTruth) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << DefaultCatalogAbsentMessage();
  const Night night = SimulateNight("meteor", 4);
  ASSERT_EQ(night.frames.size(), 4u);
  const simulate::SimulatedImage& truth0 = night.sim.images[0];
  for (const simulate::SimulatedImage& image : night.sim.images) {
    ASSERT_LT(RotationAngleRad(image.true_cam_from_enu, truth0.true_cam_from_enu), 1e-12);  // fixed
  }
  NightOptions options;
  options.attitude = NightAttitude::kTied;
  const NightResult one = CalibrateNight(FirstFrames(night, 1), DefaultCatalog(), options);
  const NightResult four = CalibrateNight(night.frames, DefaultCatalog(), options);
  ASSERT_TRUE(one.success) << one.message;
  ASSERT_TRUE(four.success) << four.message;
  // Every frame solves (the one at 00:50 UTC was refused at 11 px RMS as "a wrong camera model"
  // until solve/refine.cc's ConsensusOfVerifiedPairs); the later ones seeded, one attitude.
  EXPECT_EQ(four.solved, 4);
  for (size_t k = 0; k < 4; ++k) {
    const NightFrameReport& r = four.frame_reports[k];
    std::printf("frame %zu: %s, %d identified, solve rms %.4f px\n", k, r.reason.c_str(), r.identified, r.solve_rms_px);
    if (k > 0 && r.solved) {
      EXPECT_TRUE(r.seeded) << k;
    }
    if (!r.solved) {
      EXPECT_EQ(r.reason.rfind("not solved, because ", 0), 0u) << r.reason;
      continue;
    }
    ASSERT_NE(four.FrameModel(k), nullptr);
    EXPECT_LT(RotationAngleRad(four.FrameModel(k)->cam_from_enu, four.FrameModel(0)->cam_from_enu), 1e-12);
  }
  EXPECT_LT(RotationAngleRad(four.FrameModel(0)->cam_from_enu, truth0.true_cam_from_enu) * kRadToArcsec, 10.0);
  const ZoneErrors e1 = ModelVsTruth(*one.FrameModel(0), truth0);
  const ZoneErrors e4 = ModelVsTruth(*four.FrameModel(0), truth0);
  for (int z = 0; z < 4; ++z) {
    std::printf("zone %d: N=1 %.5f px, N=4 tied %.5f px (%d points)\n", z, e1.rms_px[z], e4.rms_px[z], e1.points[z]);
    EXPECT_GT(e1.points[z], 50) << z;
  }
  std::printf("all above 5 deg: N=1 %.5f px, N=4 tied %.5f px; stars %d vs %d; edge zone stars %d vs %d\n",
              e1.all_rms_px, e4.all_rms_px, one.registration.summary.joint_stars,
              four.registration.summary.joint_stars, one.radial_zones[3].stars, four.radial_zones[3].stars);
  EXPECT_LT(e4.rms_px[3], e1.rms_px[3]);
  EXPECT_LE(e4.all_rms_px, 0.01);
  EXPECT_GT(four.radial_zones[3].stars, 2 * one.radial_zones[3].stars);
  const RegisteredCamera& model = four.registration.cameras[0];
  ASSERT_EQ(model.intrinsics_covariance.rows(), static_cast<Eigen::Index>(model.intrinsics_slots.size()));
  ASSERT_GE(model.intrinsics_slots.size(), 5u);  // f, cx, cy, k1, k2
  EXPECT_EQ(model.intrinsics_slots[0], "f_px");
  EXPECT_DOUBLE_EQ(std::sqrt(model.intrinsics_covariance(0, 0)), model.fx_px.sigma);
  EXPECT_GT(four.registration.cameras[0].fx_px.sigma, 0);
  EXPECT_LT(four.registration.cameras[0].fx_px.sigma, one.registration.cameras[0].fx_px.sigma);
}

// The sky mask a night teaches (sky_obstruction.h) against the simulator's landscape: an
// all-sky camera (halved to 1024 x 1024) over 12 frames of a night, with a wall of trees 25 deg
// high from azimuth 60 to 150 (the simulator's `horizon` profile: stars behind it are not
// rendered, its pixels are dark). Judged against the truth, cell by cell through the true
// camera: most cells well behind the trees are learned obstructed, none well above them is,
// and the open horizon at the same elevations (extinction and vignetting lower it too) is not
// taken for trees; a frame solved with the learned mask keeps its stars.
TEST(SkyObstruction, ANightLearnsTheTreesAndNotTheOpenHorizon) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << DefaultCatalogAbsentMessage();
  json rig = NightRig("allsky", 12, 2);
  rig["simulation"]["horizon"] = json::array({json::array({0, 0}), json::array({50, 0}), json::array({60, 25}),
                                              json::array({150, 25}), json::array({160, 0})});
  const simulate::SimulationConfig config = simulate::ParseSimulationConfig(rig["simulation"], "test");
  Night night;
  night.sim = simulate::SimulateRig(ParseRig(rig, "allsky-trees"), DefaultCatalog());
  for (size_t e = 0; e < night.sim.images.size(); ++e) {
    NightFrame f;
    f.name = night.sim.user_rig.exposures[e].name;
    f.image = night.sim.images[e].render.image;
    f.hints = HintsFromRig(night.sim.user_rig, night.sim.user_rig.cameras[0], night.sim.user_rig.exposures[e]);
    night.frames.push_back(std::move(f));
  }
  const NightResult result = CalibrateNight(night.frames, DefaultCatalog());
  ASSERT_TRUE(result.success) << result.message;
  const SkyObstruction learned = LearnSkyObstruction(result, DefaultCatalog());
  ASSERT_TRUE(learned.learned) << learned.message;
  std::printf("%s\n", learned.message.c_str());
  // Each cell's centre through the true camera: its elevation and the trees' there.
  const simulate::SimulatedImage& truth = night.sim.images[0];
  const Eigen::Matrix3d enu_from_cam = truth.true_cam_from_enu.conjugate().toRotationMatrix();
  int behind = 0, behind_found = 0, above = 0, above_found = 0, open = 0, open_found = 0;
  for (int cy = 0; cy < learned.cells_y; ++cy) {
    for (int cx = 0; cx < learned.cells_x; ++cx) {
      const Eigen::Vector2d centre((cx + 0.5) * learned.cell_px - 0.5, (cy + 0.5) * learned.cell_px - 0.5);
      if (centre.x() > truth.true_intrinsics.width - 1 || centre.y() > truth.true_intrinsics.height - 1) continue;
      if (!truth.true_intrinsics.IsInImage(centre)) continue;
      const Eigen::Vector3d enu = (enu_from_cam * truth.true_intrinsics.CamFromImg(centre)).normalized();
      if (!enu.allFinite()) continue;
      const double el = std::asin(enu.z()) * kRadToDeg;
      const double az = std::atan2(enu.x(), enu.y()) * kRadToDeg;
      const double trees = config.HorizonElevationDeg(az);
      const bool masked = learned.mask.sky[static_cast<size_t>(std::lround(centre.y())) * learned.mask.width +
                                           static_cast<size_t>(std::lround(centre.x()))] == 0;
      if (el > 3 && el < trees - 6) {  // well behind the trees
        ++behind;
        behind_found += masked;
      } else if (el > trees + 8) {  // well above any obstacle
        if (masked) {
          const size_t c = static_cast<size_t>(cy) * learned.cells_x + cx;
          std::printf("masked above the trees: cell %d,%d el %.1f az %.1f predicted %d identified %d state %d\n", cx,
                      cy, el, az, learned.cell_predicted[c], learned.cell_identified[c], learned.cell_state[c]);
        }
        ++above;
        above_found += masked;
        if (el < 25 && trees <= 0) {  // the open horizon at the trees' elevations
          ++open;
          open_found += masked;
        }
      }
    }
  }
  std::printf("cells behind the trees masked %d of %d; above them %d of %d; open horizon (el 8-25) %d of %d\n",
              behind_found, behind, above_found, above, open_found, open);
  ASSERT_GT(behind, 20);
  ASSERT_GT(open, 50);
  EXPECT_GE(behind_found, 0.7 * behind);
  EXPECT_LE(above_found, 0.01 * above);
  EXPECT_LE(open_found, 0.05 * open);
  // Frame 0 solved with the learned mask: as many stars (the masked part holds none).
  SolveOptions solve;
  const SolveResult plain = SolveImage(night.frames[0].image, night.frames[0].hints, DefaultCatalog(), solve);
  Image masked = night.frames[0].image;
  ApplySkyMask(learned.mask, &masked);
  const SolveResult with_mask = SolveImage(masked, night.frames[0].hints, DefaultCatalog(), solve);
  ASSERT_TRUE(plain.solved && with_mask.solved) << with_mask.summary.reason;
  std::printf("frame 0: %d stars identified, %d with the learned mask\n", plain.summary.identified,
              with_mask.summary.identified);
  EXPECT_GE(with_mask.summary.identified, 0.97 * plain.summary.identified);
}

// Free attitudes: frame 2's camera bumped by 0.3 deg (the simulator renders it so); the free
// night gives every frame its own attitude (frame 2's within 10 arcsec of its truth), the tied
// one cannot hold the bump: its one attitude is the three frames' compromise, weighted by their
// stars (measured 0.157 deg from frame 2's truth, which has 1109 of the 2547 joint stars; 0.2 deg
// and more while frame 2's seeded solve identified only 618 of its 1125 detections).
TEST(CalibrateNight, FreeAttitudesFollowABumpedFrame) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << DefaultCatalogAbsentMessage();
  json rig = NightRig("meteor", 3);
  rig["exposures"][2]["mount"]["az_deg"] = rig["exposures"][2]["mount"]["az_deg"].get<double>() + 0.3;
  const simulate::SimulationResult sim = simulate::SimulateRig(ParseRig(rig, "bumped"), DefaultCatalog());
  std::vector<NightFrame> frames;
  for (size_t e = 0; e < sim.images.size(); ++e) {
    NightFrame f;
    f.image = sim.images[e].render.image;
    f.hints = HintsFromRig(sim.user_rig, sim.user_rig.cameras[0], sim.user_rig.exposures[e]);
    frames.push_back(std::move(f));
  }
  NightOptions options;
  options.attitude = NightAttitude::kFree;
  const NightResult free = CalibrateNight(frames, DefaultCatalog(), options);
  options.attitude = NightAttitude::kTied;
  const NightResult tied = CalibrateNight(frames, DefaultCatalog(), options);
  ASSERT_TRUE(free.success) << free.message;
  ASSERT_EQ(free.solved, 3);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_LT(RotationAngleRad(free.FrameModel(k)->cam_from_enu, sim.images[k].true_cam_from_enu) * kRadToArcsec, 10.0)
        << k;
  }
  std::printf("joint rms: free %.4f px over %d stars, tied %.4f px over %d\n", free.registration.summary.joint_rms_px,
              free.registration.summary.joint_stars, tied.registration.summary.joint_rms_px,
              tied.registration.summary.joint_stars);
  EXPECT_LT(free.registration.summary.joint_rms_px, 0.1);
  ASSERT_TRUE(tied.success) << tied.message;
  EXPECT_GT(RotationAngleRad(tied.FrameModel(2)->cam_from_enu, sim.images[2].true_cam_from_enu) * kRadToDeg, 0.1);
  EXPECT_GT(tied.registration.summary.joint_rms_px, 10 * free.registration.summary.joint_rms_px);
}

// Bad input: no frames, frames of different sizes, a frame without a time; a frame that does
// not solve (a blank image) is reported and left out, and the rest calibrates.
TEST(CalibrateNight, BadInputIsRefusedAndAnUnsolvedFrameIsLeftOut) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << DefaultCatalogAbsentMessage();
  EXPECT_THROW(
      {
        try {
          CalibrateNight({}, DefaultCatalog());
        } catch (const InputError& e) {
          EXPECT_NE(std::string(e.what()).find("no frames"), std::string::npos) << e.what();
          throw;
        }
      },
      InputError);
  const Night night = SimulateNight("meteor", 2);
  std::vector<NightFrame> frames = night.frames;
  frames[1].image = Image(100, 100, 0.0f);
  frames[1].image_path = "small.fits";
  try {
    CalibrateNight(frames, DefaultCatalog());
    ADD_FAILURE() << "frames of different sizes accepted";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("small.fits"), std::string::npos) << m;
    EXPECT_NE(m.find("100 x 100"), std::string::npos) << m;
  }
  frames = night.frames;
  frames[1].hints.time.reset();
  try {
    CalibrateNight(frames, DefaultCatalog());
    ADD_FAILURE() << "a frame without a time accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no time"), std::string::npos) << e.what();
  }
  frames = night.frames;
  frames[1].image = Image(frames[0].image.width, frames[0].image.height, 300.0f);  // no stars
  const NightResult result = CalibrateNight(frames, DefaultCatalog());
  ASSERT_TRUE(result.success) << result.message;
  EXPECT_EQ(result.solved, 1);
  EXPECT_FALSE(result.frame_reports[1].solved);
  EXPECT_EQ(result.frame_reports[1].reason.rfind("not solved, because ", 0), 0u) << result.frame_reports[1].reason;
  EXPECT_EQ(result.FrameModel(1), nullptr);
  const json doc = NightToJson(result);
  EXPECT_EQ(doc["frames"][1]["solved"], false);
  EXPECT_EQ(doc["summary"]["solved"], 1);
}

// The experiment of docs/night.md (not in the suite: minutes): the joint model against the
// truth by zone for N = 1, 2, 4, 8 frames, tied and free, on the three wide scenarios at full
// size. Run: build/src/skyreg/night/night_test --gtest_also_run_disabled_tests
//            --gtest_filter='*NightTable*'
TEST(CalibrateNight, DISABLED_NightTable) {
  if (!HaveDefaultCatalog()) GTEST_SKIP() << DefaultCatalogAbsentMessage();
  std::printf("| scenario | attitude | N | solved | stars | r 0-0.25 | r 0.25-0.5 | r 0.5-0.75 | r 0.75-1 | all > 5 deg | z fx, cx, cy |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const char* scenario : {"meteor", "fisheye-diagonal", "allsky"}) {
    const Night night = SimulateNight(scenario, 8);
    for (const NightAttitude attitude : {NightAttitude::kTied, NightAttitude::kFree}) {
      for (const size_t n : {1, 2, 4, 8}) {
        if (n == 1 && attitude == NightAttitude::kFree) continue;  // the same fit
        // N frames spread over the night: every (8 / N)-th.
        std::vector<NightFrame> frames;
        for (size_t k = 0; k < 8; k += 8 / n) frames.push_back(night.frames[k]);
        NightOptions options;
        options.attitude = attitude;
        const NightResult r = CalibrateNight(frames, DefaultCatalog(), options);
        if (!r.success) {
          std::printf("| %s | %s | %zu | %s |\n", scenario, NightAttitudeName(attitude), n, r.message.c_str());
          continue;
        }
        const ZoneErrors e = ModelVsTruth(*r.FrameModel(0), night.sim.images[0]);
        // (estimate - truth) / sigma of the joint covariance.
        const RegisteredCamera& c = r.registration.cameras[0];
        const Intrinsics& t = night.sim.images[0].true_intrinsics;
        std::printf("| %s | %s | %zu | %d | %d | %.5f | %.5f | %.5f | %.5f | %.5f | %.1f, %.1f, %.1f |\n", scenario,
                    NightAttitudeName(attitude), n, r.solved, r.registration.summary.joint_stars, e.rms_px[0],
                    e.rms_px[1], e.rms_px[2], e.rms_px[3], e.all_rms_px, (c.fx_px.value - t.fx) / c.fx_px.sigma,
                    (c.cx_px.value - t.cx) / c.cx_px.sigma, (c.cy_px.value - t.cy) / c.cy_px.sigma);
        std::fflush(stdout);
      }
    }
  }
}

}  // namespace
}  // namespace skyreg
