// skyreg/night/night_io.cc: night.json and the night's files (night_io.h).
#include "skyreg/night/night_io.h"

#include <cmath>

#include "skyreg/camera/pointing.h"
#include "skyreg/image/image_io.h"
#include "skyreg/register/register_io.h"
#include "skyreg/solve/solve_json.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

nlohmann::json ZonesToJson(const std::vector<NightZone>& zones) {
  nlohmann::json out = nlohmann::json::array();
  for (const NightZone& z : zones) {
    out.push_back({{"name", z.name},
                   {"low", z.low},
                   {"high", z.high},
                   {"stars", z.stars},
                   {"rms_px", z.rms_px},
                   {"median_px", z.median_px},
                   {"max_px", z.max_px}});
  }
  return out;
}

}  // namespace

nlohmann::json NightToJson(const NightResult& result) {
  const nlohmann::json registration = RegistrationToJson(result.registration, result.rig);
  nlohmann::json doc;
  doc["format"] = "skyreg-night";
  doc["version"] = 1;
  doc["attitude"] = NightAttitudeName(result.attitude);
  doc["summary"] = {{"success", result.success},
                    {"message", result.message},
                    {"frames", result.frames},
                    {"solved", result.solved},
                    {"joint_stars", result.registration.summary.joint_stars},
                    {"joint_outliers", result.registration.summary.joint_outliers},
                    {"joint_rms_px", result.registration.summary.joint_rms_px},
                    {"joint_unit_weight_sigma", result.registration.summary.joint_unit_weight_sigma},
                    {"covariance_ok", result.registration.summary.covariance_ok},
                    {"covariance_message", result.registration.summary.covariance_message},
                    {"brief", result.BriefReport()}};
  doc["camera"] = registration.contains("cameras") && !registration["cameras"].empty()
                      ? registration["cameras"][0]
                      : nlohmann::json(nullptr);
  if (!result.registration.cameras.empty() && result.registration.cameras[0].registered) {
    const RegisteredCamera& camera = result.registration.cameras[0];
    nlohmann::json matrix = nlohmann::json::array();
    for (Eigen::Index i = 0; i < camera.intrinsics_covariance.rows(); ++i) {
      nlohmann::json row = nlohmann::json::array();
      for (Eigen::Index j = 0; j < camera.intrinsics_covariance.cols(); ++j) {
        const double v = camera.intrinsics_covariance(i, j);
        row.push_back(std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr));
      }
      matrix.push_back(row);
    }
    doc["camera_covariance"] = {{"slots", camera.intrinsics_slots}, {"matrix", matrix}};
  }
  nlohmann::json frames = nlohmann::json::array();
  for (size_t k = 0; k < result.frame_reports.size(); ++k) {
    const NightFrameReport& r = result.frame_reports[k];
    nlohmann::json f = {{"name", r.name},
                        {"image", r.image_path},
                        {"solved", r.solved},
                        {"reason", r.reason},
                        {"seeded", r.seeded},
                        {"identified", r.identified},
                        {"solve_rms_px", r.solve_rms_px},
                        {"joint_stars", r.joint_stars},
                        {"joint_rms_px", r.joint_rms_px}};
    if (const CameraModel* m = result.FrameModel(k); m != nullptr && result.success) {
      f["cam_from_enu"] = QuaternionToJson(m->cam_from_enu);
      const MountPointing p = MountFromCamFromEnu(m->cam_from_enu);
      f["boresight"] = {{"az_deg", p.az_rad * kRadToDeg},
                        {"el_deg", p.el_rad * kRadToDeg},
                        {"roll_deg", p.roll_rad * kRadToDeg}};
    }
    frames.push_back(f);
  }
  doc["frames"] = frames;
  doc["attitudes"] = registration.value("exposures", nlohmann::json::array());
  doc["radial_zones"] = ZonesToJson(result.radial_zones);
  doc["elevation_zones"] = ZonesToJson(result.elevation_zones);
  return doc;
}

nlohmann::json SkyObstructionToJson(const SkyObstruction& o) {
  nlohmann::json j = {{"learned", o.learned}, {"message", o.message}};
  if (o.learned) {
    j["cell_px"] = o.cell_px;
    j["cells"] = {o.cells_x, o.cells_y};
    j["limit_mag"] = o.limit_mag;
    j["predicted"] = o.predicted;
    j["identified"] = o.identified;
    j["cells_judged"] = o.cells_judged;
    j["cells_obstructed"] = o.cells_obstructed;
    j["cells_filled"] = o.cells_filled;
    j["cells_below_horizon"] = o.cells_below_horizon;
    j["masked_fraction"] = o.mask.MaskedFraction();
  }
  return j;
}

std::vector<std::string> NightOutputNames(const std::vector<NightFrame>& frames, bool learn_mask) {
  // The night's rig as its files are named (night.cc NightRig): one camera, one exposure per frame.
  Rig rig;
  RigCamera camera;
  camera.name = kNightCameraName;
  rig.cameras.push_back(camera);
  for (size_t k = 0; k < frames.size(); ++k) {
    RigExposure exposure;
    exposure.name = NightFrameName(frames[k], k);
    rig.exposures.push_back(exposure);
  }
  std::vector<std::string> names = {"night.json"};
  if (learn_mask) names.push_back("sky_mask.png");
  for (std::string& name : RegistrationOutputNames(rig)) names.push_back(std::move(name));
  return names;
}

void AddNightFileRoles(const std::vector<NightFrame>& frames, const std::filesystem::path& out_dir,
                       bool learn_mask, const std::string& out_what, FileRoles& roles) {
  for (size_t k = 0; k < frames.size(); ++k) {
    if (!frames[k].image_path.empty()) {
      roles.AddInput(frames[k].image_path, "image of frame " + NightFrameName(frames[k], k));
    }
  }
  roles.AddOutputsIn(out_dir, NightOutputNames(frames, learn_mask), out_what);
}

std::vector<std::filesystem::path> WriteNight(const NightResult& result,
                                              const std::filesystem::path& out_dir,
                                              const SkyObstruction* obstruction) {
  std::filesystem::create_directories(out_dir);
  const std::filesystem::path json_path = out_dir / "night.json";
  nlohmann::json doc = NightToJson(result);
  std::vector<std::filesystem::path> written = {json_path};
  if (obstruction != nullptr) {
    const SkyObstruction& o = *obstruction;
    nlohmann::json& j = doc["sky_obstruction"];
    j = SkyObstructionToJson(o);
    if (o.learned) {
      const std::filesystem::path png = out_dir / "sky_mask.png";
      Raster8 raster(o.mask.width, o.mask.height, 1);
      for (size_t i = 0; i < o.mask.sky.size(); ++i) raster.data[i] = o.mask.sky[i] ? 255 : 0;
      WritePng8(png, raster);
      j["mask"] = "sky_mask.png";
      written.push_back(png);
    }
  }
  WriteFileAtomically(json_path, DumpJson(doc, 2) + "\n");
  for (const auto& p : WriteRegistration(result.registration, result.rig, out_dir)) written.push_back(p);
  return written;
}

}  // namespace skyreg
