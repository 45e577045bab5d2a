#include "skyreg/simulate/scenarios.h"

#include <array>
#include <string>
#include <vector>

#include "skyreg/util/error.h"

namespace skyreg::simulate {
namespace {

using nlohmann::json;

// The paper's section 4: three 400 mm cameras on one alt-az mount, Orion from Beijing.
json PaperOrion() {
  json cameras = json::array();
  for (const char* name : {"cam_a", "cam_b", "cam_c"}) {
    cameras.push_back({{"name", name}, {"width", 4608}, {"height", 3702}, {"focal_mm", 400.0}, {"pixel_um", 6.5}});
  }
  return json{
      {"skyreg_rig_version", 1},
      {"description", "paper-orion: Zhang et al. 2017 section 4, three 400 mm cameras on one mount, Orion from Beijing"},
      {"site", {{"lon_deg", 116.4075}, {"lat_deg", 39.904}, {"height_m", 50.0}}},
      {"weather", {{"pressure_hpa", 1020.0}, {"temperature_c", -5.0}, {"relative_humidity", 0.3}, {"wavelength_um", 0.55}}},
      {"time", "2016-12-07T15:09:29Z"},
      {"mount", {{"az_deg", 146.3578}, {"el_deg", 43.5525}, {"roll_deg", -24.3}}},
      {"cameras", cameras},
      {"simulation",
       {{"seed", 2017},
        {"mount_error", {{"sigma_deg", {0.025, 0.025, 0.025}}, {"bias_deg", {0, 0, 0}}, {"max_abs_deg", 0.05}}},
        {"image",
         {{"psf", "moffat"}, {"fwhm_px", 2.4}, {"moffat_beta", 3.0}, {"zero_point_mag", 18.5},
          {"exposure_s", 2.0}, {"sky_e_per_px_s", 25.0}, {"read_noise_e", 3.0}, {"gain_e_per_adu", 1.0},
          {"bias_adu", 2048.0}, {"full_well_e", 60000.0}, {"hot_pixel_fraction", 2e-5},
          {"hot_pixel_e", 20000.0}, {"vignetting_corner_loss", 0.15}}},
        {"cameras",
         {{"cam_a", {{"focal_mm", 393.02}, {"cx_px", 2306.7}, {"cy_px", 1848.4}, {"mount_offset_deg", {0.0, 0.0, 0.0}}}},
          {"cam_b", {{"focal_mm", 396.55}, {"cx_px", 2301.2}, {"cy_px", 1853.9}, {"mount_offset_deg", {0.12, -0.08, 0.25}}}},
          {"cam_c", {{"focal_mm", 404.10}, {"cx_px", 2299.8}, {"cy_px", 1850.1}, {"mount_offset_deg", {-0.10, 0.09, -0.30}}}}}},
        {"companions",
         json::array({{{"primary_rank", 6}, {"camera", "cam_a"}, {"separation_arcsec", 25.0},
                       {"position_angle_deg", 60.0}, {"delta_mag", 1.5}}})}}}};
}

// One wide-field camera with strong barrel distortion the user does not know about.
json SingleWide() {
  return json{
      {"skyreg_rig_version", 1},
      {"description", "single-wide: one 35 mm camera (29 x 22 deg) with barrel distortion, central Europe"},
      {"site", {{"lon_deg", 10.0}, {"lat_deg", 47.0}, {"height_m", 800.0}}},
      {"weather", {{"pressure_hpa", 920.0}, {"temperature_c", 2.0}, {"relative_humidity", 0.6}, {"wavelength_um", 0.55}}},
      {"time", "2021-03-15T21:30:00Z"},
      {"mount", {{"az_deg", 200.0}, {"el_deg", 60.0}, {"roll_deg", 5.0}}},
      {"cameras", json::array({{{"name", "wide"}, {"width", 4000}, {"height", 3000}, {"focal_mm", 35.0}, {"pixel_um", 4.5}}})},
      {"simulation",
       {{"seed", 35},
        {"mount_error", {{"sigma_deg", {0.3, 0.3, 0.3}}, {"max_abs_deg", 0.8}}},
        {"image",
         {{"psf", "gaussian"}, {"fwhm_px", 1.8}, {"zero_point_mag", 14.5}, {"exposure_s", 5.0},
          {"sky_e_per_px_s", 30.0}, {"read_noise_e", 4.0}, {"gain_e_per_adu", 1.5}, {"bias_adu", 1024.0},
          {"full_well_e", 40000.0}, {"hot_pixel_fraction", 2e-5}, {"vignetting_corner_loss", 0.3}}},
        {"cameras",
         {{"wide", {{"focal_mm", 35.42}, {"cx_px", 2011.3}, {"cy_px", 1493.8},
                    {"distortion", {{"k1", -0.06}, {"k2", 0.012}, {"p1", 2e-4}, {"p2", -1e-4}}}}}}}}}};
}

// Four cameras tiling a field without overlap (SuperWASP-like).
json Mosaic() {
  json cameras = json::array();
  json truth = json::object();
  const double pan[4] = {-5.2, 5.2, -5.2, 5.2};
  const double tilt[4] = {3.5, 3.5, -3.5, -3.5};
  const double true_error[4][3] = {{0.04, -0.03, 0.3}, {-0.05, 0.02, -0.2}, {0.03, 0.05, 0.15}, {-0.02, -0.04, -0.35}};
  for (int i = 0; i < 4; ++i) {
    const std::string name = std::string("tile_") + "abcd"[i];
    cameras.push_back({{"name", name}, {"width", 6000}, {"height", 4000}, {"focal_mm", 135.0}, {"pixel_um", 3.76},
                       {"mount_offset_deg", {pan[i], tilt[i], 0.0}}});
    truth[name] = {{"focal_mm", 135.0 + 0.6 * (i - 1.5)},
                   {"mount_offset_deg", {pan[i] + true_error[i][0], tilt[i] + true_error[i][1], true_error[i][2]}},
                   {"distortion", {{"k1", -0.01}}}};
  }
  return json{
      {"skyreg_rig_version", 1},
      {"description", "mosaic: four 135 mm cameras (9.5 x 6.4 deg each) tiling 20 x 13.4 deg with gaps, Orion from Beijing"},
      {"site", {{"lon_deg", 116.4075}, {"lat_deg", 39.904}, {"height_m", 50.0}}},
      {"weather", {{"pressure_hpa", 1020.0}, {"temperature_c", -5.0}, {"relative_humidity", 0.3}, {"wavelength_um", 0.55}}},
      {"time", "2016-12-07T15:09:29Z"},
      {"mount", {{"az_deg", 146.3578}, {"el_deg", 43.5525}, {"roll_deg", -24.3}}},
      {"cameras", cameras},
      {"simulation",
       {{"seed", 4},
        {"mount_error", {{"sigma_deg", {0.05, 0.05, 0.05}}, {"max_abs_deg", 0.1}}},
        {"image",
         {{"psf", "gaussian"}, {"fwhm_px", 2.0}, {"zero_point_mag", 16.9}, {"exposure_s", 2.0},
          {"sky_e_per_px_s", 15.0}, {"read_noise_e", 3.0}, {"gain_e_per_adu", 1.0}, {"bias_adu", 1024.0},
          {"full_well_e", 50000.0}, {"vignetting_corner_loss", 0.2}}},
        {"cameras", truth}}}};
}

// Small and fast: for tests and smoke runs (two exposures, distortion, refraction, a companion).
json SmallTest() {
  return json{
      {"skyreg_rig_version", 1},
      {"description", "small-test: one 50 mm camera, 800 x 600 px of 9 um (8.2 x 6.2 deg), two exposures"},
      {"site", {{"lon_deg", 116.4075}, {"lat_deg", 39.904}, {"height_m", 50.0}}},
      {"weather", {{"pressure_hpa", 1010.0}, {"temperature_c", 0.0}, {"relative_humidity", 0.4}, {"wavelength_um", 0.55}}},
      {"exposures",
       json::array({{{"name", "e1"}, {"time", "2016-12-07T15:09:29Z"}, {"mount", {{"az_deg", 146.3578}, {"el_deg", 43.5525}, {"roll_deg", -24.3}}}},
                    {{"name", "e2"}, {"time", "2016-12-07T15:10:29Z"}, {"mount", {{"az_deg", 146.6}, {"el_deg", 43.68}, {"roll_deg", -24.3}}}}})},
      {"cameras", json::array({{{"name", "small"}, {"width", 800}, {"height", 600}, {"focal_mm", 50.0}, {"pixel_um", 9.0}}})},
      {"simulation",
       {{"seed", 7},
        {"mount_error", {{"sigma_deg", {0.05, 0.05, 0.05}}, {"max_abs_deg", 0.1}}},
        {"image",
         {{"psf", "moffat"}, {"fwhm_px", 2.0}, {"moffat_beta", 3.0}, {"zero_point_mag", 16.0},
          {"exposure_s", 2.0}, {"sky_e_per_px_s", 20.0}, {"read_noise_e", 4.0}, {"gain_e_per_adu", 1.0},
          {"bias_adu", 500.0}, {"full_well_e", 60000.0}, {"hot_pixel_fraction", 1e-4}}},
        {"cameras", {{"small", {{"focal_mm", 50.4}, {"cx_px", 401.7}, {"cy_px", 298.2}, {"distortion", {{"k1", -0.03}}}}}}},
        {"companions", json::array({{{"primary_rank", 2}, {"camera", "small"}, {"separation_arcsec", 150.0},
                                     {"position_angle_deg", 30.0}, {"delta_mag", 1.0}}})}}}};
}

// Detection stress: partial cloud, vignetting, hot pixels and close injected doubles.
json CloudyDoubles() {
  return json{
      {"skyreg_rig_version", 1},
      {"description", "cloudy-doubles: one 200 mm camera (5.1 x 3.4 deg), cloud over the right part, close doubles"},
      {"site", {{"lon_deg", 116.4075}, {"lat_deg", 39.904}, {"height_m", 50.0}}},
      {"weather", {{"pressure_hpa", 1020.0}, {"temperature_c", -5.0}, {"relative_humidity", 0.3}, {"wavelength_um", 0.55}}},
      {"time", "2016-12-07T15:09:29Z"},
      {"mount", {{"az_deg", 146.3578}, {"el_deg", 43.5525}, {"roll_deg", -24.3}}},
      {"cameras", json::array({{{"name", "cam200"}, {"width", 3000}, {"height", 2000}, {"focal_mm", 200.0}, {"pixel_um", 5.9}}})},
      {"simulation",
       {{"seed", 11},
        {"mount_error", {{"sigma_deg", {0.03, 0.03, 0.03}}, {"max_abs_deg", 0.05}}},
        {"image",
         {{"psf", "moffat"}, {"fwhm_px", 2.2}, {"moffat_beta", 2.8}, {"zero_point_mag", 17.5},
          {"exposure_s", 2.0}, {"sky_e_per_px_s", 40.0}, {"read_noise_e", 5.0}, {"gain_e_per_adu", 1.2},
          {"bias_adu", 1000.0}, {"full_well_e", 50000.0}, {"hot_pixel_fraction", 5e-5},
          {"vignetting_corner_loss", 0.2},
          {"cloud", {{"extinction_mag", 1.5}, {"direction_deg", 10.0}, {"offset_px", 500.0}, {"edge_width_px", 300.0}}}}},
        {"cameras", {{"cam200", {{"focal_mm", 198.7}, {"distortion", {{"k1", -0.02}}}}}}},
        {"companions",
         json::array({{{"primary_rank", 1}, {"camera", "cam200"}, {"separation_arcsec", 8.0}, {"position_angle_deg", 45.0}, {"delta_mag", 0.5}},
                      {{"primary_rank", 2}, {"camera", "cam200"}, {"separation_arcsec", 15.0}, {"position_angle_deg", 135.0}, {"delta_mag", 1.0}},
                      {{"primary_rank", 3}, {"camera", "cam200"}, {"separation_arcsec", 30.0}, {"position_angle_deg", 250.0}, {"delta_mag", 2.0}}})}}}};
}

// Issue 20's wide cameras: a night in central Europe (the single-wide site and time), the
// full sky model (refraction), ground below elevation 0 masked.
json WideSite(const char* description) {
  return json{
      {"skyreg_rig_version", 1},
      {"description", description},
      {"site", {{"lon_deg", 10.0}, {"lat_deg", 47.0}, {"height_m", 800.0}}},
      {"weather", {{"pressure_hpa", 920.0}, {"temperature_c", 2.0}, {"relative_humidity", 0.6}, {"wavelength_um", 0.55}}},
      {"time", "2021-03-15T21:30:00Z"}};
}

json WideImage() {
  return {{"psf", "gaussian"}, {"fwhm_px", 2.0}, {"zero_point_mag", 15.0}, {"exposure_s", 10.0},
          {"sky_e_per_px_s", 5.0}, {"read_noise_e", 3.0}, {"gain_e_per_adu", 1.0}, {"bias_adu", 256.0},
          {"full_well_e", 60000.0}, {"hot_pixel_fraction", 1e-5}};
}

// A circular equisolid all-sky camera at the zenith: f = 712 px (1.71 mm on 2.4 um pixels),
// the image circle (1000 px) holds 179.6 deg.
json AllSky() {
  json rig = WideSite("allsky: a 2048 x 2048 circular equisolid fisheye (1.7 mm, 180 deg) at the zenith");
  rig["mount"] = {{"az_deg", 0.0}, {"el_deg", 90.0}, {"roll_deg", 0.0}};
  rig["cameras"] = json::array({{{"name", "allsky"}, {"width", 2048}, {"height", 2048}, {"focal_mm", 1.7},
                                 {"pixel_um", 2.4}, {"projection", "equisolid"}, {"image_circle_px", 1000.0}}});
  rig["simulation"] = {{"seed", 20},
                       {"mag_max", 5.0},
                       {"ground", true},
                       {"mount_error", {{"sigma_deg", {1.0, 0.5, 1.0}}, {"max_abs_deg", 2.0}}},
                       {"image", WideImage()},
                       {"cameras", {{"allsky", {{"focal_mm", 1.7088}, {"cx_px", 1027.4}, {"cy_px", 1019.6},
                                                {"distortion", {{"k1", 0.012}}}}}}}};
  return rig;
}

// A 15 mm diagonal (full-frame) equisolid fisheye, 36 x 24 mm read out at 18 um pixels
// (2000 x 1333), 184 deg across the diagonal, at 35 deg elevation: the ground fills the bottom.
json FisheyeDiagonal() {
  json rig = WideSite("fisheye-diagonal: a 15 mm full-frame equisolid fisheye (184 deg diagonal) at 35 deg elevation");
  rig["mount"] = {{"az_deg", 180.0}, {"el_deg", 35.0}, {"roll_deg", 0.0}};
  rig["cameras"] = json::array({{{"name", "fisheye"}, {"width", 2000}, {"height", 1333}, {"focal_mm", 15.0},
                                 {"pixel_um", 18.0}, {"projection", "equisolid"}}});
  rig["simulation"] = {{"seed", 15},
                       {"mag_max", 5.5},
                       {"ground", true},
                       {"mount_error", {{"sigma_deg", {0.5, 0.5, 0.5}}, {"max_abs_deg", 1.0}}},
                       {"image", WideImage()},
                       {"cameras", {{"fisheye", {{"focal_mm", 15.08}, {"cx_px", 1002.2}, {"cy_px", 663.9},
                                                 {"distortion", {{"k1", 0.008}}}}}}}};
  return rig;
}

// A meteor-network camera: 1920 x 1080 of 2.9 um behind a 3.5 mm lens, 88 deg across, strong
// barrel distortion (k1 -0.2, k2 0.02: monotonic over the whole frame).
json Meteor() {
  json rig = WideSite("meteor: a 1920 x 1080 meteor camera, 88 x 56 deg, k1 = -0.2, at 45 deg elevation");
  rig["mount"] = {{"az_deg", 60.0}, {"el_deg", 45.0}, {"roll_deg", 0.0}};
  rig["cameras"] = json::array({{{"name", "meteor"}, {"width", 1920}, {"height", 1080}, {"focal_mm", 3.5},
                                 {"pixel_um", 2.9}}});
  rig["simulation"] = {{"seed", 88},
                       {"mag_max", 6.5},
                       {"ground", true},
                       {"mount_error", {{"sigma_deg", {0.5, 0.5, 0.5}}, {"max_abs_deg", 1.0}}},
                       {"image", WideImage()},
                       {"cameras", {{"meteor", {{"focal_mm", 3.47}, {"cx_px", 963.1}, {"cy_px", 537.4},
                                                {"distortion", {{"k1", -0.2}, {"k2", 0.02}}}}}}}};
  return rig;
}

// Issue 21 section 2: a machine-vision star tracker (Sony ICX285-like, 1392 x 1040 of 6.45 um,
// 8-bit output) behind an 85 mm lens, 6.0 x 4.5 deg: 15-25 stars brighter than V 7 among
// about 1,000 hot and warm pixels fixed on the sensor, column noise, strong vignetting. Three
// exposures drifting across Cygnus; no atmosphere (PRESSURE 0), so the test is identification.
// Exposures t1, t2, ... 10 s apart from 2024-08-10T22:00:00Z.
json StarTrackerRig(const char* description, double focal_mm, double true_focal_mm, int seed,
                    json image, const std::vector<std::array<double, 3>>& pointings) {
  json exposures = json::array();
  for (size_t i = 0; i < pointings.size(); ++i) {
    exposures.push_back({{"name", std::string("t") + char('1' + i)},
                         {"time", "2024-08-10T22:0" + std::to_string(i / 6) + ":" + std::to_string(i % 6) + "0Z"},
                         {"mount", {{"ra_deg", pointings[i][0]}, {"dec_deg", pointings[i][1]}, {"roll_deg", pointings[i][2]}}}});
  }
  return json{
      {"skyreg_rig_version", 1},
      {"description", description},
      {"site", {{"lon_deg", 10.0}, {"lat_deg", 47.0}, {"height_m", 800.0}}},
      {"exposures", exposures},
      {"cameras", json::array({{{"name", "tracker"}, {"width", 1392}, {"height", 1040}, {"focal_mm", focal_mm}, {"pixel_um", 6.45}}})},
      {"simulation",
       {{"seed", seed},
        {"mount_error", {{"sigma_deg", {0.5, 0.5, 1.0}}, {"max_abs_deg", 1.0}}},
        {"image", image},
        {"cameras", {{"tracker", {{"focal_mm", true_focal_mm}, {"cx_px", 701.3}, {"cy_px", 515.8}, {"distortion", {{"k1", -0.01}}}}}}}}}};
}

// 8-bit, 8 e-/ADU: the sky sits at ~20 ADU with 1.9 ADU of noise; a V 7 star peaks ~12 ADU above it.
json StarTrackerImage() {
  return {{"psf", "gaussian"}, {"fwhm_px", 1.5}, {"zero_point_mag", 16.0}, {"exposure_s", 0.1},
          {"sky_e_per_px_s", 800.0}, {"read_noise_e", 12.0}, {"gain_e_per_adu", 8.0}, {"bias_adu", 10.0},
          {"full_well_e", 18000.0}, {"adc_bits", 8}, {"hot_pixel_fraction", 2e-4}, {"hot_pixel_e", 1600.0},
          {"warm_pixel_fraction", 5e-4}, {"warm_pixel_e", 300.0}, {"column_noise_e", 12.0},
          {"vignetting_corner_loss", 0.35}};
}

json StarTracker() {
  return StarTrackerRig("star-tracker: a 1392 x 1040 8-bit machine-vision star tracker, 85 mm (6.0 x 4.5 deg), ~1000 hot and warm pixels, three exposures",
                        85.0, 85.6, 2021, StarTrackerImage(),
                        {{305.0, 40.0, 10.0}, {305.8, 40.3, 10.0}, {306.6, 40.6, 10.2}});
}

// Sparse fields: the star-tracker at six pointings far from the Milky Way, 4-9 stars brighter
// than V 7 in each (the few-star end: a frame needs 4 stars for a quad and more to verify it).
json StarTrackerSparse() {
  return StarTrackerRig("star-tracker-sparse: the star tracker at six high-latitude pointings with 4-9 stars brighter than V 7",
                        85.0, 85.6, 2022, StarTrackerImage(),
                        {{190.0, 28.0, 10.0}, {150.0, 55.0, 10.0}, {0.0, 20.0, 10.0},
                         {250.0, 40.0, 10.0}, {230.0, 10.0, 10.0}, {340.0, -20.0, 10.0}});
}

// The noisy wide variant: a 30 mm lens (17 x 12.7 deg), more read noise, twice the hot pixels.
json StarTrackerWide() {
  json image = StarTrackerImage();
  image["read_noise_e"] = 20.0;
  image["zero_point_mag"] = 15.6;
  image["hot_pixel_fraction"] = 4e-4;
  image["warm_pixel_fraction"] = 1e-3;
  image["column_noise_e"] = 16.0;
  return StarTrackerRig("star-tracker-wide: the star tracker behind a 30 mm lens (17 x 12.7 deg), noisier, ~2000 hot and warm pixels, three exposures",
                        30.0, 30.3, 1717, image,
                        {{290.0, 20.0, -5.0}, {291.5, 20.5, -5.0}, {293.0, 21.0, -4.8}});
}

struct Entry {
  const char* name;
  const char* summary;
  json (*make)();
};

const Entry kScenarios[] = {
    {"paper-orion", "the paper's section 4: three 400 mm cameras (true f 393.02/396.55/404.10 mm) on one mount, Orion from Beijing, 2016-12-07T15:09:29Z", PaperOrion},
    {"single-wide", "one 35 mm camera, 29 x 22 deg, strong barrel distortion unknown to the user, 0.3 deg mount error", SingleWide},
    {"mosaic", "four non-overlapping 135 mm cameras tiling 20 x 13 deg, nominal offsets known to ~0.05 deg", Mosaic},
    {"small-test", "one 800 x 600 px 50 mm camera, two exposures, distortion, refraction, one companion (fast; for tests)", SmallTest},
    {"cloudy-doubles", "one 200 mm camera, partial cloud, vignetting, hot pixels, three close injected doubles", CloudyDoubles},
    {"allsky", "a 2048 x 2048 circular equisolid all-sky camera at the zenith (image circle 1000 px, ground masked)", AllSky},
    {"fisheye-diagonal", "a 15 mm full-frame equisolid fisheye (184 deg diagonal, 2000 x 1333) at 35 deg elevation, ground in the frame", FisheyeDiagonal},
    {"star-tracker", "a 1392 x 1040 8-bit star tracker, 85 mm (6 x 4.5 deg), Cygnus, ~1000 hot and warm pixels, column noise, vignetting, three exposures", StarTracker},
    {"star-tracker-sparse", "the star tracker at six high-latitude pointings, 4-9 stars brighter than V 7 each (the few-star end)", StarTrackerSparse},
    {"star-tracker-wide", "the star tracker at 30 mm (17 x 12.7 deg), Aquila, noisier, ~2000 hot and warm pixels, three exposures", StarTrackerWide},
    {"meteor", "a 1920 x 1080 meteor camera, 88 deg across, k1 = -0.2 perspective, at 45 deg elevation", Meteor},
};

}  // namespace

std::vector<ScenarioInfo> ListScenarios() {
  std::vector<ScenarioInfo> out;
  for (const Entry& e : kScenarios) out.push_back({e.name, e.summary});
  return out;
}

nlohmann::json ScenarioRig(std::string_view name) {
  std::string names;
  for (const Entry& e : kScenarios) {
    if (name == e.name) return e.make();
    names += names.empty() ? "" : ", ";
    names += e.name;
  }
  SKYREG_REQUIRE(false, "unknown scenario \"" << name << "\"; known: " << names);
  return nullptr;
}

}  // namespace skyreg::simulate
