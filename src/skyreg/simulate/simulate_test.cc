// Tests of the predicted star map and the rig simulator. Ground truth:
//  - pixel positions from astropy (testdata/astropy_pixels.py, written from the text of
//    docs/conventions.md), never from skyreg's own sky or camera code;
//  - the definition of a centroid (first moment) for the rendered intensities;
//  - byte comparison for determinism.
#include "skyreg/simulate/simulate_rig.h"

#include <optional>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "eval/testing/test_util.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

namespace skyreg::simulate {
namespace {

using nlohmann::json;

using testing::DefaultCatalog;

Rig ScenarioAsRig(const std::string& name, const json& simulation_patch = json::object()) {
  json document = ScenarioRig(name);
  document["simulation"].merge_patch(simulation_patch);
  return ParseRig(document, "scenario " + name);
}

// A crop of the paper's set-up: a 400 mm camera, 1200 x 1000 px of 6.5 um (1.1 x 0.9 deg)
// around Alnilam, with a mounting offset, an off-centre principal point and distortion, so the
// 0.01 px comparison tests 0.03 arcsec.
json PaperCropRig() {
  return json{
      {"site", {{"lon_deg", 116.4075}, {"lat_deg", 39.904}, {"height_m", 50.0}}},
      {"weather", {{"pressure_hpa", 1020.0}, {"temperature_c", -5.0}, {"relative_humidity", 0.3}, {"wavelength_um", 0.55}}},
      {"dut1_s", 0.0},
      {"time", "2016-12-07T15:09:29Z"},
      {"mount", {{"az_deg", 146.3578}, {"el_deg", 43.5525}, {"roll_deg", -24.3}}},
      {"cameras", json::array({{{"name", "crop"}, {"width", 1200}, {"height", 1000}, {"focal_mm", 400.0}, {"pixel_um", 6.5}}})},
      {"simulation",
       {{"seed", 3},
        {"cameras", {{"crop", {{"focal_mm", 393.02}, {"cx_px", 611.5}, {"cy_px", 488.25},
                               {"distortion", {{"k1", 0.8}, {"p1", 1e-3}}},
                               {"mount_offset_deg", {0.12, -0.08, 0.25}}}}}}}}};
}

// Runs the astropy script on the catalogue stars (and companions) of each image.
// Returns false (with the message) when astropy is unavailable.
bool AstropyPixels(const std::vector<const SimulatedImage*>& images, const Rig& rig,
                   json* answer, std::string* why) {
  json request{{"jobs", json::array()}};
  for (const SimulatedImage* image : images) {
    const json& t = image->truth;
    json job{{"site", {{"lon_deg", rig.site.lon_deg}, {"lat_deg", rig.site.lat_deg}, {"height_m", rig.site.height_m}}},
             {"weather", {{"pressure_hpa", rig.weather->pressure_hpa}, {"temperature_c", rig.weather->temperature_c},
                          {"relative_humidity", rig.weather->relative_humidity}, {"wavelength_um", rig.weather->wavelength_um}}},
             {"time_utc", t["exposure"]["time_utc"]},
             {"dut1_s", rig.dut1_s.value_or(0.0)},
             {"mount", t["mount_true"]},
             {"mount_offset_deg", t["camera"]["mount_offset_deg"]},
             {"camera", t["camera"]},
             {"stars", json::array()}};
    const auto& simulation = rig.simulation;
    for (const TruthStar& s : image->stars) {
      std::optional<Star> star;
      json entry;
      if (!s.companion) {
        star = DefaultCatalog()[s.star.catalog_index];
      } else {
        // The companion's primary, looked up by id; its spec from the rig (one companion).
        if (auto found = DefaultCatalog().Find(s.primary_id)) star = DefaultCatalog()[*found];
        const json& spec = simulation["companions"][0];
        entry["companion"] = {{"separation_arcsec", spec["separation_arcsec"]},
                              {"position_angle_deg", spec["position_angle_deg"]}};
      }
      entry.update({{"ra_deg", star->ra_rad * kRadToDeg}, {"dec_deg", star->dec_rad * kRadToDeg},
                    {"pmra_masyr", star->pmra_masyr}, {"pmdec_masyr", star->pmdec_masyr},
                    {"parallax_mas", star->parallax_mas}, {"rv_kms", star->rv_kms},
                    {"epoch_jyear", star->epoch_jyear}});
      job["stars"].push_back(entry);
    }
    request["jobs"].push_back(job);
  }
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("skyreg_sim_astropy_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  WriteFileAtomically(dir / "request.json", request.dump());
  const std::string command = std::string("/usr/bin/python3 ") + SKYREG_SOURCE_DIR +
                              "/src/skyreg/simulate/testdata/astropy_pixels.py " +
                              (dir / "request.json").string() + " " + (dir / "answer.json").string() +
                              " > " + (dir / "log.txt").string() + " 2>&1";
  const int status = std::system(command.c_str());
  if (!std::filesystem::exists("/usr/bin/python3") || (WIFEXITED(status) && WEXITSTATUS(status) == 3)) {
    *why = "astropy unavailable: " + (std::filesystem::exists(dir / "log.txt") ? ReadFileToString(dir / "log.txt") : "");
    return false;
  }
  EXPECT_EQ(status, 0) << ReadFileToString(dir / "log.txt");
  if (status != 0) return false;
  *answer = json::parse(ReadFileToString(dir / "answer.json"));
  std::filesystem::remove_all(dir);
  return true;
}

void ExpectTruthMatchesAstropy(const Rig& rig, size_t min_stars) {
  const SimulationResult result = SimulateRig(rig, DefaultCatalog());
  std::vector<const SimulatedImage*> images;
  for (const SimulatedImage& image : result.images) images.push_back(&image);
  json answer;
  std::string why;
  if (!AstropyPixels(images, rig, &answer, &why)) {
    if (!why.empty()) GTEST_SKIP() << why;
    return;
  }
  size_t compared = 0, companions = 0;
  double worst = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    for (size_t k = 0; k < images[i]->stars.size(); ++k) {
      const TruthStar& s = images[i]->stars[k];
      const json& a = answer["jobs"][i][k];
      const double du = s.star.uv_px.x() - a["u_px"].get<double>();
      const double dv = s.star.uv_px.y() - a["v_px"].get<double>();
      worst = std::max(worst, std::hypot(du, dv));
      // 0.01 px: the bound; ERFA and astropy agree to ~1 mas here, and the camera
      // formulas are exact, so anything above it is a convention or model error.
      EXPECT_LT(std::hypot(du, dv), 0.01) << rig.source_name << " image " << images[i]->stem
                                          << " star " << s.star.id << " du " << du << " dv " << dv;
      ++compared;
      companions += s.companion;
    }
  }
  EXPECT_GE(compared, min_stars);
  std::cout << rig.source_name << ": " << compared << " stars (" << companions
            << " companions) against astropy, worst " << worst << " px\n";
}

TEST(SimulateTruth, PaperCropMatchesAstropy) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  ExpectTruthMatchesAstropy(ParseRig(PaperCropRig(), "paper-crop"), 3);
}

TEST(SimulateTruth, SmallTestScenarioMatchesAstropy) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  // Two exposures, 50 mm with k1 = -0.03, refraction, one injected companion.
  ExpectTruthMatchesAstropy(ScenarioAsRig("small-test"), 400);
}

TEST(SimulateTruth, NoiseFreeCentroidsLandOnTruth) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Rig rig = ScenarioAsRig(
      "small-test", {{"image", {{"psf", "gaussian"}, {"noise", false}, {"quantize", false}, {"sky_e_per_px_s", 0},
                                {"bias_adu", 0}, {"hot_pixel_fraction", 0}, {"full_well_e", 1e12},
                                {"read_noise_e", 0}}}});
  const SimulationResult result = SimulateRig(rig, DefaultCatalog());
  const SimulatedImage& image = result.images[0];
  const Image& pixels = image.render.image;
  const int half = 12;  // +-12 px = 6 FWHM: the Gaussian beyond holds < 1e-20 of the flux
  size_t checked = 0;
  for (size_t i = 0; i < image.stars.size(); ++i) {
    const TruthStar& s = image.stars[i];
    const double u0 = s.star.uv_px.x(), v0 = s.star.uv_px.y();
    if (u0 < half + 1 || v0 < half + 1 || u0 > pixels.width - half - 2 || v0 > pixels.height - half - 2) continue;
    // Isolated: no other star within 3 window half-widths, whatever its brightness.
    bool isolated = true;
    for (size_t j = 0; j < image.stars.size() && isolated; ++j) {
      if (j != i && (image.stars[j].star.uv_px - s.star.uv_px).norm() < 3 * half) isolated = false;
    }
    if (!isolated) continue;
    const int uc = static_cast<int>(std::lround(u0)), vc = static_cast<int>(std::lround(v0));
    double sum = 0, su = 0, sv = 0;
    for (int v = vc - half; v <= vc + half; ++v) {
      for (int u = uc - half; u <= uc + half; ++u) {
        const double f = pixels.at(u, v);
        sum += f;
        su += f * u;
        sv += f * v;
      }
    }
    // 0.001 px: the bound. Float pixels (7 digits) and the exact erf integration
    // leave ~1e-6 px.
    EXPECT_NEAR(su / sum, u0, 1e-3) << s.star.id;
    EXPECT_NEAR(sv / sum, v0, 1e-3) << s.star.id;
    EXPECT_NEAR(sum, s.render.flux_e, 1e-4 * s.render.flux_e) << s.star.id;  // gain 1, no bias
    ++checked;
  }
  EXPECT_GE(checked, 20u);  // 25 isolated stars in e1 of small-test
}

TEST(SimulateRig, SameSeedSameBytesDifferentSeedDifferentNoise) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Rig rig = ScenarioAsRig("small-test");
  const SimulationResult a = SimulateRig(rig, DefaultCatalog());
  const SimulationResult b = SimulateRig(rig, DefaultCatalog());
  SimulateOptions other;
  other.seed = 8;
  const SimulationResult c = SimulateRig(rig, DefaultCatalog(), other);
  ASSERT_EQ(a.images.size(), 2u);
  for (size_t i = 0; i < a.images.size(); ++i) {
    const auto& pa = a.images[i].render.image.pixels;
    const auto& pb = b.images[i].render.image.pixels;
    const auto& pc = c.images[i].render.image.pixels;
    EXPECT_EQ(std::memcmp(pa.data(), pb.data(), pa.size() * sizeof(float)), 0);
    EXPECT_EQ(a.images[i].truth.dump(), b.images[i].truth.dump());
    size_t differing = 0;
    for (size_t k = 0; k < pa.size(); ++k) differing += pa[k] != pc[k];
    EXPECT_GT(differing, pa.size() / 2);  // sky 40 e- + read noise: most pixels change
  }
  EXPECT_EQ(RigToJson(a.user_rig).dump(), RigToJson(b.user_rig).dump());
  EXPECT_NE(RigToJson(a.user_rig).dump(), RigToJson(c.user_rig).dump());  // new mount error
}

TEST(SimulateRig, UserRigHasReportedPointingWithinErrorModel) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Rig rig = ScenarioAsRig("paper-orion", {{"image", {{"noise", false}}}});
  const SimulationResult result = SimulateRig(rig, DefaultCatalog());
  ASSERT_EQ(result.images.size(), 3u);
  EXPECT_TRUE(result.user_rig.simulation.is_null());
  const RigPointing& reported = *result.user_rig.exposures[0].mount;
  const RigPointing& truth = *rig.exposures[0].mount;
  // max_abs_deg 0.05 per axis in the preset.
  EXPECT_LE(std::abs(reported.az_deg - truth.az_deg), 0.05 + 1e-12);
  EXPECT_LE(std::abs(reported.el_deg - truth.el_deg), 0.05 + 1e-12);
  EXPECT_LE(std::abs(reported.roll_deg - truth.roll_deg), 0.05 + 1e-12);
  EXPECT_NE(reported.az_deg, truth.az_deg);
  // The user rig keeps the nominal cameras (400 mm) and round-trips through the rig reader.
  EXPECT_EQ(result.user_rig.cameras[0].focal_mm, 400.0);
  const Rig reread = ParseRig(RigToJson(result.user_rig), "user rig");
  EXPECT_EQ(reread.cameras.size(), 3u);
  EXPECT_EQ(reread.cameras[0].images.at(""), "cam_a.fits");
  // The truth carries the true focal length, and the true mount pointing.
  EXPECT_DOUBLE_EQ(result.images[0].truth["camera"]["focal_mm"].get<double>(), 393.02);
  EXPECT_DOUBLE_EQ(result.images[0].truth["mount_true"]["az_deg"].get<double>(), 146.3578);
  // Alnilam is near the centre of cam_a (the time was chosen for it; the offsets are small).
  bool found = false;
  for (const TruthStar& s : result.images[0].stars) {
    if (s.star.name == "Alnilam") {
      found = true;
      EXPECT_LT(std::abs(s.star.uv_px.x() - 2303.5), 150);  // refraction ~1 arcmin = 18 px
      EXPECT_LT(std::abs(s.star.uv_px.y() - 1850.5), 150);
      EXPECT_TRUE(s.render.saturated);  // V 1.7 at zero point 18.5, 2 s: ~1e7 e-
    }
  }
  EXPECT_TRUE(found);
}

TEST(SimulateRig, WritesFitsWithCaptureHeader) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  const Rig rig = ScenarioAsRig("small-test");
  const SimulationResult result = SimulateRig(rig, DefaultCatalog());
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("skyreg_sim_out_" + std::to_string(::getpid()));
  const auto written = WriteSimulation(result, dir);
  EXPECT_EQ(written.size(), 2u * 3 + 2);
  const FitsHeader header = ReadFitsHeader(dir / "small_e1.fits");
  for (const char* key : {"DATE-OBS", "EXPTIME", "SITELAT", "SITELONG", "SITEELEV", "FOCALLEN", "XPIXSZ",
                          "YPIXSZ", "OBJCTAZ", "OBJCTALT", "OBJCTROL", "OBJCTRA", "OBJCTDEC", "BZERO"}) {
    EXPECT_TRUE(header.Has(key)) << key;
  }
  EXPECT_DOUBLE_EQ(*header.GetDouble("BZERO"), 32768);
  EXPECT_DOUBLE_EQ(*header.GetDouble("FOCALLEN"), 50.0);  // nominal, not the true 50.4
  EXPECT_NEAR(*header.GetDouble("OBJCTAZ"), result.user_rig.exposures[0].mount->az_deg, 1e-9);
  EXPECT_EQ(*header.GetString("DATE-OBS"), "2016-12-07T15:09:29");
  const Rig user = ReadRigFile(dir / "rig.json");
  EXPECT_TRUE(std::filesystem::exists(*user.ImagePath(user.cameras[0], user.exposures[1])));
  const json truth = json::parse(ReadFileToString(dir / "small_e2.truth.json"));
  EXPECT_EQ(truth["stars"].size(), result.images[1].stars.size());
  std::filesystem::remove_all(dir);
}

TEST(SimulationConfig, RejectsUnknownKeysAndBadValues) {
  EXPECT_THROW(ParseSimulationConfig(json{{"sede", 1}}, "r.json"), InputError);
  EXPECT_THROW(ParseSimulationConfig(json{{"image", {{"fwhm_px", -1}}}}, "r.json"), InputError);
  EXPECT_THROW(ParseSimulationConfig(json{{"image", {{"psf", "airy"}}}}, "r.json"), InputError);
  EXPECT_THROW(ParseSimulationConfig(json{{"mount_error", {{"sigma_deg", {1, 2}}}}}, "r.json"), InputError);
  EXPECT_THROW(ParseSimulationConfig(json{{"companions", {{{"separation_arcsec", 5}}}}}, "r.json"), InputError);
  try {
    ParseSimulationConfig(json{{"cameras", {{"a", {{"focal", 1}}}}}}, "r.json");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("r.json: simulation.cameras.a.focal: unknown key"), std::string::npos)
        << e.what();
  }
  const SimulationConfig ok = ParseSimulationConfig(ScenarioRig("paper-orion")["simulation"], "paper");
  EXPECT_DOUBLE_EQ(*ok.cameras.at("cam_a").focal_mm, 393.02);
  EXPECT_EQ(ok.ImageModelFor("cam_a").psf, PsfType::kMoffat);
}

TEST(SimulationConfig, HorizonIsLinearInAzimuthAndWrapsAt360) {
  const SimulationConfig c =
      ParseSimulationConfig(json{{"horizon", {{10.0, 5.0}, {100.0, 20.0}, {300.0, 8.0}}}}, "r.json");
  // Expected values by hand from the three points: linear between them, and from (300, 8) to
  // (10 + 360, 5) across north. 1e-12: a few roundings of numbers below 400.
  EXPECT_NEAR(c.HorizonElevationDeg(10.0), 5.0, 1e-12);
  EXPECT_NEAR(c.HorizonElevationDeg(55.0), 12.5, 1e-12);
  EXPECT_NEAR(c.HorizonElevationDeg(100.0), 20.0, 1e-12);
  EXPECT_NEAR(c.HorizonElevationDeg(200.0), 14.0, 1e-12);
  EXPECT_NEAR(c.HorizonElevationDeg(300.0), 8.0, 1e-12);
  EXPECT_NEAR(c.HorizonElevationDeg(335.0), 6.5, 1e-12);   // after the last point
  EXPECT_NEAR(c.HorizonElevationDeg(3.0), 5.3, 1e-12);     // before the first: 363 on the wrap
  EXPECT_NEAR(c.HorizonElevationDeg(-25.0), 6.5, 1e-12);   // = 335
  EXPECT_NEAR(c.HorizonElevationDeg(415.0), 12.5, 1e-12);  // = 55
  EXPECT_EQ(SimulationConfig{}.HorizonElevationDeg(123.0), 0.0);  // no profile: flat
}

TEST(SimulationConfig, RigWithUnknownCameraIsAnError) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  EXPECT_THROW(SimulateRig(ScenarioAsRig("small-test", {{"cameras", {{"nope", {{"focal_mm", 50}}}}}}), DefaultCatalog()),
               InputError);
}

TEST(Scenarios, AllParseAsRigs) {
  for (const ScenarioInfo& info : ListScenarios()) {
    const Rig rig = ParseRig(ScenarioRig(info.name), info.name);
    EXPECT_NO_THROW(ParseSimulationConfig(rig.simulation, info.name)) << info.name;
  }
  EXPECT_THROW(ScenarioRig("nope"), InputError);
}

}  // namespace
}  // namespace skyreg::simulate
