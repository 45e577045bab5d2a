#include "skyreg/rig/rig.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "skyreg/util/paths.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using nlohmann::json;
using ::testing::HasSubstr;

std::filesystem::path TestData(const std::string& name) {
  return std::filesystem::path(SKYREG_SOURCE_DIR) / "src/skyreg/rig/testdata" / name;
}

// A small valid document in the exposures form, to be broken one key at a time.
json BaseDocument() {
  return json::parse(R"({
    "site": {"lon_deg": 10.0, "lat_deg": 50.0, "height_m": 100.0},
    "exposures": [
      {"name": "a", "time": "2020-01-01T20:00:00Z", "mount": {"az_deg": 90, "el_deg": 0}},
      {"name": "b", "time": "2020-01-01T20:05:00Z", "mount": {"az_deg": 91, "el_deg": 1}}
    ],
    "cameras": [
      {"name": "c0", "width": 100, "height": 80, "focal_mm": 50, "pixel_um": 5},
      {"name": "c1", "width": 100, "height": 80, "focal_mm": 50, "pixel_um": 5,
       "images": {"a": "c1_a.fits"}}
    ]
  })");
}

// Parses `document` as "rig.json" and returns the InputError message ("" if none).
std::string ErrorOf(const json& document) {
  try {
    ParseRig(document, "rig.json");
  } catch (const InputError& error) {
    return error.what();
  }
  return "";
}

TEST(Rig, ExampleFileParses) {
  const Rig rig = ReadRigFile(TestData("example_rig.json"));
  EXPECT_DOUBLE_EQ(rig.site.lon_deg, 116.4075);
  EXPECT_DOUBLE_EQ(rig.site.lat_deg, 39.904);
  EXPECT_DOUBLE_EQ(rig.site.height_m, 50.0);
  ASSERT_TRUE(rig.weather.has_value());
  EXPECT_DOUBLE_EQ(rig.weather->pressure_hpa, 1013.0);
  EXPECT_DOUBLE_EQ(rig.weather->temperature_c, -5.0);
  ASSERT_TRUE(rig.dut1_s.has_value());
  EXPECT_DOUBLE_EQ(*rig.dut1_s, -0.42);
  ASSERT_EQ(rig.exposures.size(), 2u);
  EXPECT_FALSE(rig.IsSingleExposure());
  const RigExposure& e1 = rig.Exposure("e1");
  EXPECT_EQ(e1.time_utc, "2016-12-20T14:15:00Z");
  ASSERT_TRUE(e1.mount.has_value());
  EXPECT_TRUE(e1.mount->IsHorizontal());
  EXPECT_DOUBLE_EQ(e1.mount->az_deg, 146.3578);
  EXPECT_DOUBLE_EQ(e1.mount->roll_deg, -24.3);
  ASSERT_EQ(rig.cameras.size(), 3u);

  const RigCamera& canon = rig.Camera("canon_400mm");
  const Intrinsics nominal = canon.NominalIntrinsics();
  EXPECT_DOUBLE_EQ(nominal.fx, 400.0 / 6.5 * 1000.0);  // fx_px = focal_mm / pixel_um * 1000
  EXPECT_DOUBLE_EQ(nominal.cx, 2303.5);                // (4608 - 1) / 2
  EXPECT_EQ(rig.ImagePath(canon, e1), TestData("images/canon_e1.fits"));

  const RigCamera& wide = rig.Camera("wide_85mm");
  const Intrinsics wide_nominal = wide.NominalIntrinsics();
  EXPECT_DOUBLE_EQ(wide_nominal.fx, -85.0 / 3.9 * 1000.0);  // parity -1: fx < 0
  EXPECT_DOUBLE_EQ(wide_nominal.fy, 85.0 / 3.9 * 1000.0);
  EXPECT_DOUBLE_EQ(wide_nominal.cx, 3012.0);
  EXPECT_DOUBLE_EQ(wide_nominal.k1, -0.05);
  EXPECT_DOUBLE_EQ(wide_nominal.k2, 0.01);
  EXPECT_DOUBLE_EQ(wide_nominal.p1, 0.0);
  EXPECT_FALSE(rig.ImagePath(wide, rig.Exposure("e2")).has_value());
  ASSERT_TRUE(wide.mount_offset_deg.has_value());
  EXPECT_DOUBLE_EQ(wide.Offset().tilt_rad, -0.25 * kDegToRad);

  const RigCamera& guide = rig.Camera("guide_cam");
  ASSERT_TRUE(guide.pointing.has_value());
  EXPECT_FALSE(guide.pointing->IsHorizontal());
  EXPECT_TRUE(guide.images.empty());
  EXPECT_TRUE(rig.simulation.is_null());
  EXPECT_THROW(rig.Camera("nope"), InputError);
}

TEST(Rig, TooManyCamerasIsAnInputErrorNamingTheLimit) {
  // The example rig with its first camera repeated past kMaxRigCameras (docs/limits.md).
  nlohmann::json document = nlohmann::json::parse(ReadFileToString(TestData("example_rig.json")));
  const nlohmann::json first = document["cameras"][0];
  document["cameras"] = nlohmann::json::array();
  for (size_t i = 0; i <= kMaxRigCameras; ++i) {
    nlohmann::json camera = first;
    camera["name"] = "cam" + std::to_string(i);
    document["cameras"].push_back(camera);
  }
  try {
    ParseRig(document, "big.json");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("at most 4096"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("big.json"), std::string::npos) << e.what();
  }
}

TEST(Rig, SingleExposureFormParses) {
  const Rig rig = ReadRigFile(TestData("example_single.json"));
  EXPECT_TRUE(rig.IsSingleExposure());
  EXPECT_FALSE(rig.weather.has_value());  // no weather: refraction off
  EXPECT_FALSE(rig.dut1_s.has_value());
  EXPECT_EQ(rig.exposures[0].time_utc, "2016-12-20T14:15:00Z");
  EXPECT_EQ(rig.ImagePath(rig.cameras[0], rig.exposures[0]), TestData("orion.fits"));
}

TEST(Rig, RoundTripThroughJsonAndFile) {
  for (const char* name : {"example_rig.json", "example_single.json"}) {
    const Rig rig = ReadRigFile(TestData(name));
    Rig again = ParseRig(RigToJson(rig), rig.source_name, rig.base_dir);
    EXPECT_EQ(again, rig) << name;
    // Through a file: numbers are written in shortest round-trip form, so nothing drifts.
    const std::filesystem::path dir = std::filesystem::path(SKYREG_BINARY_DIR) / "rig_test_tmp";
    std::filesystem::create_directories(dir);
    const std::filesystem::path path = dir / name;
    WriteRigFile(path, rig);
    Rig from_file = ReadRigFile(path);
    from_file.source_name = rig.source_name;
    from_file.base_dir = rig.base_dir;
    EXPECT_EQ(from_file, rig) << name;
    EXPECT_EQ(RigToJson(from_file), RigToJson(rig)) << name;  // writing is stable
  }
}

TEST(Rig, SimulationIsPassedThroughUntouched) {
  json document = BaseDocument();
  document["simulation"] = json::parse(R"({"seed": 3, "anything": [1, {"x": "y"}]})");
  const Rig rig = ParseRig(document, "rig.json");
  EXPECT_EQ(rig.simulation, document["simulation"]);
  EXPECT_EQ(RigToJson(rig)["simulation"], document["simulation"]);
  document["simulation"] = 3;
  EXPECT_THAT(ErrorOf(document), HasSubstr("rig.json: simulation: expected an object"));
}

TEST(Rig, ErrorsNameTheKeyPath) {
  EXPECT_EQ(ErrorOf(BaseDocument()), "");
  {
    json d = BaseDocument();
    d["cameras"][1].erase("focal_mm");
    EXPECT_EQ(ErrorOf(d), "rig.json: cameras[1].focal_mm: required key missing");
  }
  {
    json d = BaseDocument();
    d["cameras"][0]["focal_lenght"] = 50;
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: cameras[0].focal_lenght: unknown key"));
  }
  {
    json d = BaseDocument();
    d["cameras"][0]["width"] = "100";
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: cameras[0].width: expected an integer"));
  }
  {
    json d = BaseDocument();
    d["cameras"][0]["width"] = 100.5;
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: cameras[0].width: expected an integer"));
  }
  {
    json d = BaseDocument();
    d["site"].erase("lat_deg");
    EXPECT_EQ(ErrorOf(d), "rig.json: site.lat_deg: required key missing");
  }
  {
    json d = BaseDocument();
    d["site"]["lat_deg"] = 91;
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: site.lat_deg: expected a value in [-90, 90]"));
  }
  {
    json d = BaseDocument();
    d["exposures"][1]["mount"]["el_deg"] = "high";
    EXPECT_THAT(ErrorOf(d),
                HasSubstr("rig.json: exposures[1].mount.el_deg: expected a number, "
                          "got string"));
  }
  {
    json d = BaseDocument();
    d["exposures"][0]["mount"]["dec_deg"] = 3;  // mixes horizontal and equatorial keys
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: exposures[0].mount: expected either"));
  }
  {
    json d = BaseDocument();
    d["exposures"][0]["time"] = "2020-01-01 20:00";
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: exposures[0].time: expected an ISO 8601 UTC"));
  }
  {
    json d = BaseDocument();
    d["exposures"][0]["time"] = "2020-13-01T20:00:00Z";  // the right form, but month 13
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: exposures[0].time: expected an ISO 8601 UTC"));
  }
  {
    json d = BaseDocument();
    d["exposures"][1]["name"] = "a";
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: exposures[1].name: duplicate exposure name"));
  }
  {
    json d = BaseDocument();
    d["cameras"][1]["name"] = "c0";
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: cameras[1].name: duplicate camera name"));
  }
  {
    json d = BaseDocument();
    d["cameras"][1]["images"]["z"] = "x.fits";
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: cameras[1].images.z: no exposure named \"z\""));
  }
  {
    json d = BaseDocument();
    d["cameras"][0]["image"] = "x.fits";  // two exposures: which one?
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: cameras[0].image: a single image is ambiguous"));
  }
  {
    json d = BaseDocument();
    d["cameras"][0]["mount_offset_deg"] = {1, 2};
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: cameras[0].mount_offset_deg: expected 3 angles"));
  }
  {
    json d = BaseDocument();
    d["cameras"][0]["mount_offset_deg"] = {1, 2, "3"};
    EXPECT_THAT(ErrorOf(d),
                HasSubstr("rig.json: cameras[0].mount_offset_deg[2]: expected a "
                          "number"));
  }
  {
    json d = BaseDocument();
    d["cameras"][0]["mount_offset_deg"] = {0, 0, 0};
    d["cameras"][0]["pointing"] = {{"az_deg", 1}, {"el_deg", 2}};
    EXPECT_THAT(ErrorOf(d),
                HasSubstr("rig.json: cameras[0]: give either mount_offset_deg or "
                          "pointing"));
  }
  {
    json d = BaseDocument();
    d["cameras"][0]["parity"] = 0;
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: cameras[0].parity: expected 1 or -1"));
  }
  {
    json d = BaseDocument();
    d["exposures"][1].erase("mount");  // c0 then has no nominal pointing in exposure b
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: cameras[0]: no nominal pointing"));
  }
  {
    json d = BaseDocument();
    d["time"] = "2020-01-01T20:00:00Z";
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: time: not allowed together with exposures"));
  }
  {
    json d = BaseDocument();
    d.erase("exposures");  // single form then needs `time`
    EXPECT_EQ(ErrorOf(d), "rig.json: time: required key missing");
  }
  {
    json d = BaseDocument();
    d.erase("cameras");
    EXPECT_EQ(ErrorOf(d), "rig.json: cameras: required key missing");
  }
  {
    json d = BaseDocument();
    d["weather"] = {{"temperature_c", 5}};
    EXPECT_EQ(ErrorOf(d), "rig.json: weather.pressure_hpa: required key missing");
  }
  {
    json d = BaseDocument();
    d["colour"] = "red";
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: colour: unknown key"));
  }
  {
    json d = BaseDocument();
    d["skyreg_rig_version"] = 2;
    EXPECT_THAT(ErrorOf(d), HasSubstr("rig.json: skyreg_rig_version: unsupported version 2"));
  }
}

// Names become file names (docs/rig-file.md "Names"): nothing outside --out, no collisions.
TEST(Rig, NamesThatAreNotSafeFileNamesAreRefused) {
  for (const char* bad : {"../../x", "/abs/x", "a/b", ".hidden", "..", "-rf", "a b", "caf\xc3\xa9",
                          "tab\there"}) {
    json d = BaseDocument();
    d["cameras"][0]["name"] = bad;
    EXPECT_THAT(ErrorOf(d), HasSubstr("cameras[0].name")) << bad;
    d = BaseDocument();
    d["exposures"][1]["name"] = bad;
    EXPECT_THAT(ErrorOf(d), HasSubstr("exposures[1].name")) << bad;
  }
  json d = BaseDocument();
  d["cameras"][0]["name"] = std::string(kMaxRigNameLength + 1, 'x');
  EXPECT_THAT(ErrorOf(d), HasSubstr("1..64 characters"));
  d["cameras"][0]["name"] = std::string(kMaxRigNameLength, 'x');
  EXPECT_EQ(ErrorOf(d), "");
  d["cameras"][0]["name"] = "Canon_400mm-2.b";
  EXPECT_EQ(ErrorOf(d), "");
}

TEST(Rig, NamesThatWouldShareAFileAreRefused) {
  // View stems: camera "a_b" in exposure "c" and camera "a" in exposure "b_c" -> a_b_c.
  json d = BaseDocument();
  d["exposures"][0]["name"] = "c";
  d["exposures"][1]["name"] = "b_c";
  d["cameras"][0]["name"] = "a_b";
  d["cameras"][1]["name"] = "a";
  d["cameras"][1]["images"] = json::object();
  EXPECT_THAT(ErrorOf(d), HasSubstr("would write the same files (\"a_b_c.wcs\")"));
  // Pair stems: (a_b, c) and (a, b_c) in exposure "a" -> residuals_a_b_c_a.png.
  d = BaseDocument();
  const json first = d["cameras"][0];
  d["cameras"] = json::array();
  for (const char* name : {"a_b", "c", "a", "b_c"}) {
    json camera = first;
    camera["name"] = name;
    d["cameras"].push_back(camera);
  }
  const std::string error = ErrorOf(d);
  EXPECT_THAT(error, HasSubstr("residuals_a_b_c_a.png")) << error;
  // "a" and "a_x" alone do not collide.
  d["cameras"].erase(3);
  d["cameras"][1]["name"] = "a_x";
  EXPECT_EQ(ErrorOf(d), "");
}

TEST(Rig, BadJsonNamesTheFile) {
  const std::filesystem::path dir = std::filesystem::path(SKYREG_BINARY_DIR) / "rig_test_tmp";
  std::filesystem::create_directories(dir);
  const std::filesystem::path path = dir / "broken.json";
  {
    std::FILE* file = std::fopen(path.c_str(), "w");
    ASSERT_NE(file, nullptr);
    std::fputs("{\"site\": ", file);
    std::fclose(file);
  }
  try {
    ReadRigFile(path);
    FAIL() << "no exception";
  } catch (const InputError& error) {
    EXPECT_THAT(error.what(), HasSubstr(path.string() + ": not valid JSON"));
  }
  EXPECT_THROW(ReadRigFile(dir / "does_not_exist.json"), InputError);
}

TEST(Rig, ConvertsToSkyTypes) {
  const Rig rig = ReadRigFile(TestData("example_rig.json"));
  const Site site = SiteOf(rig);
  EXPECT_DOUBLE_EQ(site.lon_rad, 116.4075 * kDegToRad);
  EXPECT_DOUBLE_EQ(site.lat_rad, 39.904 * kDegToRad);
  EXPECT_DOUBLE_EQ(site.height_m, 50.0);
  EXPECT_DOUBLE_EQ(WeatherOf(rig).pressure_hpa, 1013.0);
  EXPECT_DOUBLE_EQ(EarthOrientationOf(rig).dut1_s, -0.42);
  // 2016-12-20T14:15:00Z is JD 2457743.09375: 2017-01-01 00:00 is JD 2457754.5, so
  // 2016-12-20 00:00 is 2457742.5, and 14:15 is 0.59375 d later.
  const UtcTime utc = UtcOf(rig.Exposure("e1"));
  EXPECT_NEAR(utc.jd1_utc + utc.jd2_utc, 2457743.09375, 1e-9);  // 1e-9 d = 86 us
  const Rig single = ReadRigFile(TestData("example_single.json"));
  EXPECT_EQ(WeatherOf(single).pressure_hpa, 0.0);  // no weather: refraction off
  EXPECT_EQ(EarthOrientationOf(single).dut1_s, 0.0);
}

TEST(Rig, NominalAttitudeComposesMountAndOffset) {
  // Mount at az 90, el 0, roll 0 (exposure a). A pan offset of 0.5 deg turns the boresight
  // toward image-right = increasing azimuth: the camera points at az 90.5, el 0 (pointing.h:
  // exact at elevation 0).
  json d = BaseDocument();
  d["cameras"][0]["mount_offset_deg"] = {0.5, 0.0, 0.0};
  d["cameras"][1]["pointing"] = {{"ra_deg", 30.0}, {"dec_deg", 10.0}, {"roll_deg", 5.0}};
  const Rig rig = ParseRig(d, "rig.json");
  const RigAttitude a = rig.NominalAttitude(rig.cameras[0], rig.Exposure("a"));
  EXPECT_EQ(a.frame, RigPointing::Frame::kHorizontal);
  const Eigen::Vector3d boresight = a.cam_from_frame.inverse() * Eigen::Vector3d::UnitZ();
  // ENU direction of az 90.5, el 0: (sin A, cos A, 0).
  const Eigen::Vector3d expected(std::sin(90.5 * kDegToRad), std::cos(90.5 * kDegToRad), 0.0);
  EXPECT_LT((boresight - expected).norm(), 1e-15);  // a few rounding steps of unit vectors
  // The absolute pointing ignores the mount.
  const RigAttitude b = rig.NominalAttitude(rig.cameras[1], rig.Exposure("b"));
  EXPECT_EQ(b.frame, RigPointing::Frame::kEquatorial);
  EXPECT_LT(RotationAngleBetween(
                b.cam_from_frame,
                CamFromIcrsFromEquatorial({30.0 * kDegToRad, 10.0 * kDegToRad, 5.0 * kDegToRad})),
            1e-15);
}

}  // namespace
}  // namespace skyreg
