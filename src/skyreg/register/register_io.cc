// skyreg/register/register_io.cc: registration.json and the output files (register_io.h).
#include "skyreg/register/register_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "skyreg/calibrate/wcs.h"
#include "skyreg/image/image_io.h"
#include "skyreg/image/preview.h"
#include "skyreg/solve/solve_json.h"
#include "skyreg/util/error.h"
#include "skyreg/util/json_fields.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using nlohmann::json;

json Number(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json EstimateJson(const Estimate& e) {
  return {{"value", Number(e.value)}, {"sigma", Number(e.sigma)}};
}

json Vector3Json(const Eigen::Vector3d& v) { return {Number(v[0]), Number(v[1]), Number(v[2])}; }

json Vector2Json(const Eigen::Vector2d& v) { return {Number(v[0]), Number(v[1])}; }

json MountJson(const MountPointing& m) {
  return {{"az_deg", m.az_rad * kRadToDeg},
          {"el_deg", m.el_rad * kRadToDeg},
          {"roll_deg", m.roll_rad * kRadToDeg}};
}

json IntrinsicsJson(const Intrinsics& k, double pixel_um) {
  return {{"width_px", k.width},
          {"height_px", k.height},
          {"fx_px", k.fx},
          {"fy_px", k.fy},
          {"cx_px", k.cx},
          {"cy_px", k.cy},
          {"k1", k.k1},
          {"k2", k.k2},
          {"k3", k.k3},
          {"p1", k.p1},
          {"p2", k.p2},
          {"projection", ProjectionName(k.projection)},
          {"parity", k.Parity()},
          {"focal_mm", std::abs(k.fx) * pixel_um / 1000.0},
          {"pixel_scale_arcsec", k.PixelScaleRad() * kRadToArcsec}};
}

std::string PairStem(const Rig& rig, const CameraPair& pair) {
  return RigPairStem(rig, pair.camera_i, pair.camera_j, pair.exposure);  // unique (rig.h)
}

// The file names of a pair's outputs (RegistrationOutputNames lists them for every pair).
std::string ResidualsName(const Rig& rig, std::string_view ci, std::string_view cj, std::string_view exposure) {
  return "residuals_" + RigPairStem(rig, ci, cj, exposure) + ".png";
}
std::string DenseMapStem(const Rig& rig, const std::string& ci, const std::string& cj, const std::string& exposure) {
  return "map_" + ci + "_from_" + cj + (rig.IsSingleExposure() ? "" : "_" + exposure);
}

// Every file of the registration is written atomically (util/paths.h).
void WriteText(const std::filesystem::path& path, const std::string& text) {
  WriteFileAtomically(path, text);
}

const OverlayColor kPalette[] = {
    kOverlayGreen, kOverlayCyan, kOverlayYellow, kOverlayMagenta, kOverlayRed};

// Gnomonic plot of every registered view's field, centred on the first exposure's mount.
void WriteFootprints(const RegistrationResult& result, const std::filesystem::path& path) {
  const RegisteredView* first = nullptr;
  for (const RegisteredView& v : result.views) {
    if (v.solved && first == nullptr) first = &v;
  }
  if (first == nullptr) return;
  Eigen::Quaterniond plot_from_enu = first->model.cam_from_enu;
  if (!result.exposures.empty() && result.exposures[0].registered) {
    plot_from_enu = result.exposures[0].mount_from_enu;
  }
  struct Outline {
    std::vector<Eigen::Vector2d> points;  // tangent-plane coordinates (x/z, y/z)
    Eigen::Vector2d centre;
    std::string label;
    int camera = 0;
  };
  std::vector<Outline> outlines;
  double extent = 0;
  for (const RegisteredView& v : result.views) {
    if (!v.solved) continue;
    const Intrinsics& k = v.model.intrinsics;
    Outline o;
    o.camera = v.camera_index;
    o.label = v.camera + (v.exposure.empty() ? "" : " / " + v.exposure);
    const Eigen::Quaterniond plot_from_cam = plot_from_enu * v.model.cam_from_enu.conjugate();
    auto project = [&](double u, double vv, Eigen::Vector2d* out) {
      const Eigen::Vector3d ray = k.CamFromImg(Eigen::Vector2d(u, vv));
      if (!ray.allFinite()) return false;
      const Eigen::Vector3d p = plot_from_cam * ray;
      if (p.z() <= 0) return false;
      *out = p.head<2>() / p.z();
      return true;
    };
    const int n = 32;
    for (int side = 0; side < 4; ++side) {
      for (int s = 0; s < n; ++s) {
        const double t = static_cast<double>(s) / n;
        const double u0 = -0.5, u1 = k.width - 0.5, v0 = -0.5, v1 = k.height - 0.5;
        double u = 0, vv = 0;
        switch (side) {
          case 0:
            u = u0 + t * (u1 - u0), vv = v0;
            break;
          case 1:
            u = u1, vv = v0 + t * (v1 - v0);
            break;
          case 2:
            u = u1 - t * (u1 - u0), vv = v1;
            break;
          default:
            u = u0, vv = v1 - t * (v1 - v0);
            break;
        }
        Eigen::Vector2d p;
        if (project(u, vv, &p)) o.points.push_back(p);
      }
    }
    if (!project(k.cx, k.cy, &o.centre)) continue;
    for (const Eigen::Vector2d& p : o.points) extent = std::max(extent, p.cwiseAbs().maxCoeff());
    outlines.push_back(std::move(o));
  }
  if (outlines.empty() || !(extent > 0)) return;
  const int size = 1000;
  const double scale = 0.45 * size / extent;  // tangent-plane units -> canvas pixels
  Overlay overlay(Raster8(size, size, 1));
  auto canvas = [&](const Eigen::Vector2d& p) {
    return Eigen::Vector2d(size / 2.0 + scale * p.x(), size / 2.0 + scale * p.y());
  };
  for (const Outline& o : outlines) {
    const OverlayColor color = kPalette[o.camera % 5];
    for (size_t s = 0; s < o.points.size(); ++s) {
      const Eigen::Vector2d a = canvas(o.points[s]);
      const Eigen::Vector2d b = canvas(o.points[(s + 1) % o.points.size()]);
      overlay.Line(a.x(), a.y(), b.x(), b.y(), color, 2.0);
    }
    const Eigen::Vector2d c = canvas(o.centre);
    overlay.Cross(c.x(), c.y(), 6, color, 1.5);
    overlay.Label(c.x() + 8, c.y() - 8, o.label, color, 14.0);
  }
  char caption[160];
  std::snprintf(caption,
                sizeof(caption),
                "gnomonic, centred on the mount boresight; up = image up of the mount frame; "
                "full width %.2f deg",
                2.0 * std::atan(size / 2.0 / scale) * kRadToDeg);
  overlay.Label(10, size - 12, caption, kOverlayYellow, 13.0);
  overlay.WritePng(path);
}

// Residual vectors of a pair in camera i's frame (the paper's Fig. 8 d).
void WritePairResiduals(const RegistrationResult& result,
                        const CameraPair& pair,
                        const std::filesystem::path& path) {
  const Intrinsics& k = result.views[pair.view_i].model.intrinsics;
  const double shrink = std::min(1.0, 1200.0 / std::max(k.width, k.height));
  const int w = std::max(1, static_cast<int>(std::lround(k.width * shrink)));
  const int h = std::max(1, static_cast<int>(std::lround(k.height * shrink)));
  Overlay overlay(Raster8(w, h + 40, 1));
  overlay.Line(0, 0, w - 1, 0, kOverlayCyan, 1.0);
  overlay.Line(w - 1, 0, w - 1, h - 1, kOverlayCyan, 1.0);
  overlay.Line(w - 1, h - 1, 0, h - 1, kOverlayCyan, 1.0);
  overlay.Line(0, h - 1, 0, 0, kOverlayCyan, 1.0);
  // Magnify so that the largest residual is ~ 60 canvas pixels (at least 10x).
  const double magnification =
      std::max(10.0, pair.max_px > 0 ? 60.0 / (pair.max_px * shrink) : 10.0);
  for (const PairStar& s : pair.stars) {
    const double u = s.uv_i_px.x() * shrink, v = s.uv_i_px.y() * shrink;
    const Eigen::Vector2d tip = Eigen::Vector2d(u, v) + magnification * shrink * s.residual_px;
    overlay.Circle(u, v, 3.0, kOverlayGreen, 1.0);
    overlay.Line(u, v, tip.x(), tip.y(), kOverlayMagenta, 1.5);
  }
  // Scale bar: 0.1 px of residual.
  const double bar = 0.1 * magnification * shrink;
  overlay.Line(10, h + 12, 10 + bar, h + 12, kOverlayMagenta, 2.0);
  char caption[200];
  std::snprintf(caption,
                sizeof(caption),
                "%s <- %s: %zu stars, rms %.3f px/axis, max %.3f px; bar = 0.1 px (x%.0f)",
                pair.camera_i.c_str(),
                pair.camera_j.c_str(),
                pair.stars.size(),
                pair.rms_px,
                pair.max_px,
                magnification);
  overlay.Label(20 + bar, h + 17, caption, kOverlayYellow, 13.0);
  overlay.WritePng(path);
}

}  // namespace

std::string ViewStem(const Rig& rig, const RegisteredView& view) {
  return RigViewStem(rig, view.camera, view.exposure);  // unique per rig (rig.h)
}

nlohmann::json RegistrationToJson(const RegistrationResult& result, const Rig& rig) {
  const RegistrationSummary& s = result.summary;
  json doc{{"format", "skyreg-registration"},
           {"version", 1},
           {"rig", rig.source_name},
           {"reference_camera", rig.cameras.at(result.reference_camera).name},
           {"summary",
            {{"success", s.success},
             {"message", s.message},
             {"views", s.views},
             {"solved", s.solved},
             {"joint_stars", s.joint_stars},
             {"joint_outliers", s.joint_outliers},
             {"joint_rms_px", s.joint_rms_px},
             {"joint_unit_weight_sigma", Number(s.joint_unit_weight_sigma)},
             {"joint_termination", s.joint_termination},
             {"covariance_ok", s.covariance_ok},
             {"covariance_message", s.covariance_message},
             {"brief", s.BriefReport()}}},
           {"timings_ms",
            {{"read", result.timings.read_ms},
             {"solve", result.timings.solve_ms},
             {"joint", result.timings.joint_ms},
             {"pairs", result.timings.pairs_ms},
             {"total", result.timings.total_ms}}}};
  json views = json::array();
  for (const RegisteredView& v : result.views) {
    const std::string stem = ViewStem(rig, v);
    json jv{{"camera", v.camera},
            {"exposure", v.exposure},
            {"image", v.image_path},
            {"solved", v.solved},
            {"reason", v.solve.summary.reason},
            {"seeded", v.seeded},
            {"pointing_tolerance_deg", v.pointing_tolerance_deg},
            {"identified", v.solve.summary.identified},
            {"solve_rms_px", v.solve.summary.rms_residual_px},
            {"solve_ms", v.solve.timings.total_ms},
            {"solution_json", stem + ".solve.json"}};
    if (v.solved) {
      const Eigen::Vector3d axis = v.model.cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ();
      const AzEl az_el = AzElFromEnu(axis);
      const EquatorialPointing eq = EquatorialFromCamFromIcrs(v.cam_from_icrs);
      jv["wcs"] = stem + ".wcs";
      jv["joint_stars"] = v.joint_stars;
      jv["joint_rms_px"] = v.joint_rms_px;
      jv["intrinsics"] = IntrinsicsJson(v.model.intrinsics, rig.cameras[v.camera_index].pixel_um);
      jv["cam_from_enu"] = QuaternionToJson(v.model.cam_from_enu);
      jv["cam_from_icrs"] = QuaternionToJson(v.cam_from_icrs);
      jv["boresight"] = {{"az_deg", az_el.az_rad * kRadToDeg},
                         {"el_deg", az_el.el_rad * kRadToDeg},
                         {"ra_deg", eq.ra_rad * kRadToDeg},
                         {"dec_deg", eq.dec_rad * kRadToDeg}};
    }
    views.push_back(std::move(jv));
  }
  doc["views"] = std::move(views);
  json cameras = json::array();
  for (const RegisteredCamera& c : result.cameras) {
    const double pixel_um = rig.Camera(c.name).pixel_um;
    json jc{{"name", c.name},
            {"registered", c.registered},
            {"gauge", c.gauge},
            {"nominal_mount_offset_deg", c.nominal_offset_deg}};
    if (c.registered) {
      jc["solved_params"] = c.solved_params;
      jc["intrinsics"] = IntrinsicsJson(c.intrinsics, pixel_um);
      jc["estimates"] = {{"focal_mm", EstimateJson(c.focal_mm)},
                         {"fx_px", EstimateJson(c.fx_px)},
                         {"fy_px", EstimateJson(c.fy_px)},
                         {"cx_px", EstimateJson(c.cx_px)},
                         {"cy_px", EstimateJson(c.cy_px)},
                         {"k1", EstimateJson(c.k1)},
                         {"k2", EstimateJson(c.k2)},
                         {"k3", EstimateJson(c.k3)},
                         {"p1", EstimateJson(c.p1)},
                         {"p2", EstimateJson(c.p2)}};
      jc["cam_from_mount"] = QuaternionToJson(c.cam_from_mount);
      jc["mount_offset"] = {{"pan_deg", Number(c.pan_deg.value)},
                            {"pan_sigma_arcsec", Number(c.pan_deg.sigma * 3600)},
                            {"tilt_deg", Number(c.tilt_deg.value)},
                            {"tilt_sigma_arcsec", Number(c.tilt_deg.sigma * 3600)},
                            {"roll_deg", Number(c.roll_deg.value)},
                            {"roll_sigma_arcsec", Number(c.roll_deg.sigma * 3600)}};
      const Eigen::Vector3d sigma =
          c.cam_from_mount_covariance.diagonal().cwiseSqrt() * kRadToArcsec;
      jc["cam_from_mount_rotation_sigma_arcsec"] = Vector3Json(sigma);
    }
    cameras.push_back(std::move(jc));
  }
  doc["cameras"] = std::move(cameras);
  json exposures = json::array();
  for (const RegisteredExposure& e : result.exposures) {
    json je{{"name", e.name}, {"registered", e.registered}};
    if (e.registered) {
      je["mount_from_enu"] = QuaternionToJson(e.mount_from_enu);
      je["solved_mount"] = MountJson(e.solved_mount);
      je["mount_rotation_sigma_arcsec"] =
          Vector3Json(e.mount_from_enu_covariance.diagonal().cwiseSqrt() * kRadToArcsec);
      if (e.has_reported) {
        je["reported_mount"] = MountJson(e.reported_mount);
        je["pointing_error_arcsec"] = {{"az_on_sky", e.az_error_arcsec},
                                       {"az", e.az_error_raw_arcsec},
                                       {"el", e.el_error_arcsec},
                                       {"roll", e.roll_error_arcsec},
                                       {"total", e.total_error_arcsec}};
      }
    }
    exposures.push_back(std::move(je));
  }
  doc["exposures"] = std::move(exposures);
  json pairs = json::array();
  for (const CameraPair& p : result.pairs) {
    json h = json::array();
    for (int r = 0; r < 3; ++r)
      h.push_back(
          {p.homography_i_from_j(r, 0), p.homography_i_from_j(r, 1), p.homography_i_from_j(r, 2)});
    json stars = json::array();
    for (const PairStar& s : p.stars) {
      stars.push_back({{"id", s.id},
                       {"uv_i_px", Vector2Json(s.uv_i_px)},
                       {"uv_j_px", Vector2Json(s.uv_j_px)},
                       {"mapped_i_px", Vector2Json(s.mapped_i_px)},
                       {"residual_px", Vector2Json(s.residual_px)}});
    }
    pairs.push_back({{"camera_i", p.camera_i},
                     {"camera_j", p.camera_j},
                     {"exposure", p.exposure},
                     {"cam_i_from_cam_j", QuaternionToJson(p.cam_i_from_cam_j)},
                     {"rotation_arcsec", Vector3Json(p.rotation_arcsec)},
                     {"rotation_sigma_arcsec", Vector3Json(p.rotation_sigma_arcsec)},
                     {"rotation_angle_deg", p.rotation_angle_deg},
                     {"image_i_from_image_j", QuaternionToJson(p.image_i_from_image_j)},
                     {"image_rotation_arcsec", Vector3Json(p.image_rotation_arcsec)},
                     {"homography_i_from_j", h},
                     {"has_distortion", p.has_distortion},
                     {"homography_max_error_px", p.homography_max_error_px},
                     {"common_stars", p.stars.size()},
                     {"rms_px", p.rms_px},
                     {"rms_norm_px", p.rms_norm_px},
                     {"max_px", p.max_px},
                     {"overlap",
                      {{"fraction_j_in_i", p.overlap.fraction_j_in_i},
                       {"fraction_i_in_j", p.overlap.fraction_i_in_j},
                       {"gap_deg", p.overlap.gap_deg},
                       {"boresight_separation_deg", p.overlap.boresight_separation_deg}}},
                     {"residuals_png", "residuals_" + PairStem(rig, p) + ".png"},
                     {"stars", std::move(stars)}});
  }
  doc["pairs"] = std::move(pairs);
  return doc;
}

std::vector<std::string> RegistrationOutputNames(const Rig& rig, const RegistrationOutputOptions& options) {
  std::vector<std::string> names = {"registration.json"};
  for (const RigExposure& exposure : rig.exposures) {
    for (const RigCamera& camera : rig.cameras) {
      const std::string stem = RigViewStem(rig, camera.name, exposure.name);
      if (options.solutions) names.push_back(stem + ".solve.json");
      if (options.wcs) names.push_back(stem + ".wcs");
    }
  }
  if (options.pngs) names.push_back("footprints.png");
  for (const RigExposure& exposure : rig.exposures) {
    for (const RigCamera& ci : rig.cameras) {
      for (const RigCamera& cj : rig.cameras) {
        if (&ci == &cj) continue;
        if (options.pngs) names.push_back(ResidualsName(rig, ci.name, cj.name, exposure.name));
        if (options.dense_map_step_px > 0) {
          const std::string stem = DenseMapStem(rig, ci.name, cj.name, exposure.name);
          names.push_back(stem + "_u.fits");
          names.push_back(stem + "_v.fits");
        }
      }
    }
  }
  return names;
}

std::vector<std::filesystem::path> WriteRegistration(const RegistrationResult& result,
                                                     const Rig& rig,
                                                     const std::filesystem::path& out_dir,
                                                     const RegistrationOutputOptions& options) {
  std::filesystem::create_directories(out_dir);
  std::vector<std::filesystem::path> written;
  const std::filesystem::path json_path = out_dir / "registration.json";
  WriteText(json_path, DumpJson(RegistrationToJson(result, rig), 2) + "\n");
  written.push_back(json_path);
  for (const RegisteredView& v : result.views) {
    const std::string stem = ViewStem(rig, v);
    if (options.solutions) {
      const std::filesystem::path p = out_dir / (stem + ".solve.json");
      WriteText(p, DumpJson(SolveResultToJson(v.solve, v.image_path), 2) + "\n");
      written.push_back(p);
    }
    if (options.wcs && v.solved) {
      const RigExposure& exposure = rig.exposures.at(v.exposure_index);
      const ObservedFrame frame(
          SiteOf(rig), UtcOf(exposure), WeatherOf(rig), EarthOrientationOf(rig));
      const WcsSolution wcs = FitTanSip(v.model.intrinsics, v.model.cam_from_enu, frame);
      const std::filesystem::path p = out_dir / (stem + ".wcs");
      WriteWcsHeader(p.string(), wcs);
      written.push_back(p);
    }
  }
  if (options.pngs) {
    const std::filesystem::path p = out_dir / "footprints.png";
    WriteFootprints(result, p);
    if (std::filesystem::exists(p)) written.push_back(p);
    for (const CameraPair& pair : result.pairs) {
      const std::filesystem::path rp = out_dir / ResidualsName(rig, pair.camera_i, pair.camera_j, pair.exposure);
      WritePairResiduals(result, pair, rp);
      written.push_back(rp);
    }
  }
  if (options.dense_map_step_px > 0) {
    for (const CameraPair& pair : result.pairs) {
      const RegisteredView& vi = result.views[pair.view_i];
      const RegisteredView& vj = result.views[pair.view_j];
      const SampledPixelMap map = SamplePixelMap(vi.model, vj.model, options.dense_map_step_px);
      Image u(map.columns, map.rows), v(map.columns, map.rows);
      for (int b = 0; b < map.rows; ++b) {
        for (int a = 0; a < map.columns; ++a) {
          const Eigen::Vector2d& p = map.uv_i[static_cast<size_t>(b) * map.columns + a];
          u.at(a, b) = static_cast<float>(p.x());
          v.at(a, b) = static_cast<float>(p.y());
        }
      }
      const std::vector<FitsCard> cards = {
          {"MAPSTEP", static_cast<long long>(map.step_px), "sample step in camera j pixels"},
          {"CAMI", pair.camera_i, "values are pixels of this camera (0-based)"},
          {"CAMJ", pair.camera_j, "samples are pixels of this camera"}};
      const std::string stem = DenseMapStem(rig, pair.camera_i, pair.camera_j, pair.exposure);
      WriteFitsF32(out_dir / (stem + "_u.fits"), u, cards);
      WriteFitsF32(out_dir / (stem + "_v.fits"), v, cards);
      written.push_back(out_dir / (stem + "_u.fits"));
      written.push_back(out_dir / (stem + "_v.fits"));
    }
  }
  return written;
}

namespace {

Intrinsics IntrinsicsFromRegistrationJson(const json& j, const RigCamera& camera,
                                          const std::string& what) {
  Intrinsics k;
  k.width = JsonNeedInt(j, "width_px", what);
  k.height = JsonNeedInt(j, "height_px", what);
  SKYREG_REQUIRE(k.width == camera.width && k.height == camera.height,
                 what << ": " << k.width << " x " << k.height << " px, but the rig's camera \""
                      << camera.name << "\" is " << camera.width << " x " << camera.height
                      << " px (a registration of another rig?)");
  IntrinsicParamsFromJson(j, what, &k);
  k.Check();
  return k;
}

}  // namespace

const RegisteredViewRecord* RegistrationRecord::View(int camera_index, int exposure_index) const {
  for (const RegisteredViewRecord& v : views) {
    if (v.camera_index == camera_index && v.exposure_index == exposure_index) return &v;
  }
  return nullptr;
}

RegistrationRecord RegistrationFromJson(const json& doc, const Rig& rig, const std::string& what) {
  SKYREG_REQUIRE(doc.is_object(), what << ": a registration must be a JSON object");
  SKYREG_REQUIRE(JsonOptString(doc, "format") == "skyreg-registration",
                 what << ": \"format\" must be \"skyreg-registration\" (is this a registration.json?)");
  SKYREG_REQUIRE(JsonNeedInt(doc, "version", what) == 1,
                 what << ": version " << JsonExcerpt(doc.at("version")) << " is not 1");
  RegistrationRecord record;
  record.rig = JsonOptString(doc, "rig");
  record.reference_camera = JsonNeedString(doc, "reference_camera", what);
  const json& summary = JsonNeed(doc, "summary", what);
  record.success = JsonNeedBool(summary, "success", what + " summary");
  record.message = JsonOptString(summary, "message");
  const json& views = JsonNeed(doc, "views", what);
  SKYREG_REQUIRE(views.is_array(), what << ": \"views\" must be an array");
  for (size_t i = 0; i < views.size(); ++i) {
    const json& jv = views[i];
    const std::string where = what + " views[" + std::to_string(i) + "]";
    RegisteredViewRecord v;
    v.camera = JsonNeedString(jv, "camera", where);
    v.exposure = JsonOptString(jv, "exposure");
    for (size_t c = 0; c < rig.cameras.size(); ++c) {
      if (rig.cameras[c].name == v.camera) v.camera_index = static_cast<int>(c);
    }
    SKYREG_REQUIRE(v.camera_index >= 0, where << ": camera \"" << v.camera << "\" is not in the rig "
                                              << rig.source_name << " (a registration of another rig?)");
    if (v.exposure.empty()) {
      SKYREG_REQUIRE(rig.exposures.size() == 1,
                     where << ": no exposure named, but the rig has " << rig.exposures.size());
      v.exposure_index = 0;
    } else {
      for (size_t e = 0; e < rig.exposures.size(); ++e) {
        if (rig.exposures[e].name == v.exposure) v.exposure_index = static_cast<int>(e);
      }
      SKYREG_REQUIRE(v.exposure_index >= 0, where << ": exposure \"" << v.exposure
                                                  << "\" is not in the rig " << rig.source_name);
    }
    SKYREG_REQUIRE(record.View(v.camera_index, v.exposure_index) == nullptr,
                   where << ": camera \"" << v.camera << "\" exposure \"" << v.exposure
                         << "\" listed twice");
    v.image_path = JsonOptString(jv, "image");
    v.solved = JsonNeedBool(jv, "solved", where);
    v.reason = JsonOptString(jv, "reason");
    if (v.solved) {
      v.model.intrinsics = IntrinsicsFromRegistrationJson(
          JsonNeed(jv, "intrinsics", where), rig.cameras[v.camera_index], where + " intrinsics");
      v.model.cam_from_enu = QuaternionFromJson(JsonNeed(jv, "cam_from_enu", where), where + " cam_from_enu");
      v.cam_from_icrs = QuaternionFromJson(JsonNeed(jv, "cam_from_icrs", where), where + " cam_from_icrs");
      v.joint_stars = JsonNeedInt(jv, "joint_stars", where);
      v.joint_rms_px = JsonNeedNumber(jv, "joint_rms_px", where);
    }
    record.views.push_back(std::move(v));
  }
  bool reference_in_rig = false;
  for (const RigCamera& c : rig.cameras) reference_in_rig |= c.name == record.reference_camera;
  SKYREG_REQUIRE(reference_in_rig, what << ": reference camera \"" << record.reference_camera
                                        << "\" is not in the rig " << rig.source_name);
  return record;
}

RegistrationRecord ReadRegistrationFile(const std::filesystem::path& path, const Rig& rig) {
  std::ifstream in(path, std::ios::binary);
  SKYREG_REQUIRE(in.good(), path.string() << ": cannot open the registration file");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const json doc = ParseJson(text, path.string());
  return RegistrationFromJson(doc, rig, path.string());
}

}  // namespace skyreg
