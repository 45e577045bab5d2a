#include "skyreg/solve/solve_json.h"

#include <algorithm>
#include <cmath>

#include "skyreg/camera/opencv_model.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/detect/detect_json.h"
#include "skyreg/sky/observed.h"
#include "skyreg/sky/time.h"
#include "skyreg/solve/solve_options_table.h"
#include "skyreg/util/error.h"
#include "skyreg/util/json_fields.h"
#include "skyreg/util/units.h"

namespace skyreg {

nlohmann::json QuaternionToJson(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0) q.coeffs() *= -1.0;  // one sign for the same rotation
  return {{"w", q.w()}, {"x", q.x()}, {"y", q.y()}, {"z", q.z()}};
}

namespace {

nlohmann::json IntrinsicsToJson(const Intrinsics& k, double pixel_um) {
  nlohmann::json j = {{"width", k.width},
                      {"height", k.height},
                      {"fx_px", k.fx},
                      {"fy_px", k.fy},
                      {"cx_px", k.cx},
                      {"cy_px", k.cy},
                      {"parity", k.Parity()},
                      {"k1", k.k1},
                      {"k2", k.k2},
                      {"k3", k.k3},
                      {"p1", k.p1},
                      {"p2", k.p2},
                      {"projection", ProjectionName(k.projection)},
                      {"pixel_scale_arcsec", k.PixelScaleRad() * kRadToArcsec}};
  if (k.image_circle_px > 0) j["image_circle_px"] = k.image_circle_px;
  if (pixel_um > 0) j["focal_mm"] = std::abs(k.fx) * pixel_um / 1000.0;
  return j;
}

nlohmann::json VerificationToJson(const IdentifyVerification& v) {
  return {{"n_tested", v.n_tested},
          {"n_matched", v.n_matched},
          {"gate_px", v.gate_px},
          {"n_reference_in_image", v.n_reference_in_image},
          {"n_expected_by_chance", v.n_expected_by_chance},
          {"log_odds", v.log_odds},
          {"tight_gate", v.tight_gate}};
}

nlohmann::json EstimateToJson(const Estimate& e, double scale = 1.0) {
  nlohmann::json j = {{"value", e.value * scale}, {"solved", e.solved}};
  j["sigma"] = std::isfinite(e.sigma) ? nlohmann::json(e.sigma * scale) : nlohmann::json(nullptr);
  return j;
}

nlohmann::json CalibrationToJson(const CalibrationResult& c) {
  const CalibrationSummary& s = c.summary;
  const CalibrationUncertainty& u = c.uncertainty;
  nlohmann::json fixed = nlohmann::json::array();
  for (const FixedParameter& f : s.fixed) fixed.push_back({{"name", f.name}, {"reason", f.reason}});
  nlohmann::json outliers = nlohmann::json::array();
  for (const CalibrationOutlier& o : c.outliers) {
    outliers.push_back({{"star_index", o.star_index}, {"residual_px", o.residual_px}, {"reason", o.reason}});
  }
  auto finite = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); };
  return {{"success", s.success},
          {"report", s.BriefReport()},
          {"message", s.message},
          {"termination", s.termination},
          {"iterations", s.iterations},
          {"rms_residual_px_per_axis", s.rms_residual_px},
          {"max_residual_px", s.max_residual_px},
          {"unit_weight_sigma", s.unit_weight_sigma},
          {"n_stars", s.n_stars},
          {"n_used", s.n_used},
          {"n_outliers", s.n_outliers},
          {"parameters", s.solved.ToString()},
          {"parameter_choice", s.param_choice},
          {"fixed", fixed},
          {"principal_point_prior_sigma_px", s.principal_point_prior ? finite(s.principal_point_prior_sigma_px) : nlohmann::json(nullptr)},
          {"covariance_ok", s.covariance_ok},
          {"covariance_message", s.covariance_message},
          {"outliers", outliers},
          {"estimates",
           {{"fx_px", EstimateToJson(u.fx_px)},
            {"fy_px", EstimateToJson(u.fy_px)},
            {"cx_px", EstimateToJson(u.cx_px)},
            {"cy_px", EstimateToJson(u.cy_px)},
            {"k1", EstimateToJson(u.k1)},
            {"k2", EstimateToJson(u.k2)},
            {"k3", EstimateToJson(u.k3)},
            {"p1", EstimateToJson(u.p1)},
            {"p2", EstimateToJson(u.p2)},
            {"focal_mm", EstimateToJson(u.focal_mm)},
            {"pixel_scale_u_arcsec", EstimateToJson(u.pixel_scale_u_arcsec)},
            {"pixel_scale_v_arcsec", EstimateToJson(u.pixel_scale_v_arcsec)},
            {"az_deg", EstimateToJson(u.az_rad, kRadToDeg)},
            {"el_deg", EstimateToJson(u.el_rad, kRadToDeg)},
            {"mount_roll_deg", EstimateToJson(u.mount_roll_rad, kRadToDeg)},
            {"ra_deg", EstimateToJson(u.ra_rad, kRadToDeg)},
            {"dec_deg", EstimateToJson(u.dec_rad, kRadToDeg)},
            {"equatorial_roll_deg", EstimateToJson(u.equatorial_roll_rad, kRadToDeg)},
            {"boresight_sigma_arcsec", finite(u.boresight_sigma_arcsec)},
            {"roll_sigma_arcsec", finite(u.roll_sigma_arcsec)}}}};
}

// A sky-frame solve's refraction (camera/plane_correction.h): the zenith it found and the
// scale of the sea-level standard atmosphere's refraction.
nlohmann::json SkyFrameRefractionJson(const SolveResult& r) {
  const PlaneCorrection& c = r.plane_correction;
  double a0 = 0, b0 = 0;
  RefractionConstants(StandardAtmosphere(0.0), &a0, &b0);
  const Eigen::Vector3d zenith_icrs = (r.cam_from_icrs.conjugate() * c.zenith).normalized();
  const RaDec zenith = RaDecFromIcrs(zenith_icrs);
  return {{"model", "fitted without a site: a zenith direction and a scale of the sea-level standard "
                    "atmosphere's refraction (ERFA's A tan z + B tan^3 z)"},
          {"scale", a0 > 0 ? c.refraction_a / a0 : 0.0},
          {"scale_sigma", c.refraction_scale_sigma},
          {"a_arcsec", c.refraction_a * kRadToArcsec},
          {"b_arcsec", c.refraction_b * kRadToArcsec},
          {"zenith_ra_deg", zenith.ra_rad * kRadToDeg},
          {"zenith_dec_deg", zenith.dec_rad * kRadToDeg},
          {"axis_elevation_deg", 90.0 - std::acos(std::clamp(c.zenith.z(), -1.0, 1.0)) * kRadToDeg}};
}

}  // namespace

nlohmann::json SolveResultToJson(const SolveResult& r, const std::string& image_path) {
  nlohmann::json j;
  j["image"] = image_path;
  j["solved"] = r.solved;
  j["reason"] = r.summary.reason;
  j["summary"] = r.summary.BriefReport();
  j["warnings"] = r.warnings;
  nlohmann::json hints;
  if (r.hints.site) {
    hints["site"] = {{"lon_deg", r.hints.site->lon_rad * kRadToDeg},
                     {"lat_deg", r.hints.site->lat_rad * kRadToDeg},
                     {"height_m", r.hints.site->height_m},
                     {"source", r.hints.site_source}};
  }
  if (r.hints.time) hints["time"] = {{"utc", FormatIsoUtc(*r.hints.time)}, {"source", r.hints.time_source}};
  if (r.hints.mount) {
    hints["pointing"] = {{"az_deg", r.hints.mount->az_rad * kRadToDeg},
                         {"el_deg", r.hints.mount->el_rad * kRadToDeg},
                         {"roll_deg", r.hints.mount->roll_rad * kRadToDeg},
                         {"source", r.hints.pointing_source}};
  } else if (r.hints.equatorial) {
    hints["pointing"] = {{"ra_deg", r.hints.equatorial->ra_rad * kRadToDeg},
                         {"dec_deg", r.hints.equatorial->dec_rad * kRadToDeg},
                         {"roll_deg", r.hints.equatorial->roll_rad * kRadToDeg},
                         {"source", r.hints.pointing_source}};
  }
  if (r.hints.focal_mm) hints["focal_mm"] = *r.hints.focal_mm;
  if (r.hints.pixel_um) hints["pixel_um"] = *r.hints.pixel_um;
  if (r.hints.projection) hints["projection"] = ProjectionName(*r.hints.projection);
  hints["pressure_hpa"] = r.hints.weather.pressure_hpa;
  hints["temperature_c"] = r.hints.weather.temperature_c;
  if (!r.hints.weather_source.empty()) hints["weather_source"] = r.hints.weather_source;
  j["hints"] = hints;
  if (r.world_frame == "enu") {
    const RefractionEstimate& e = r.refraction;
    nlohmann::json refraction = {{"weather_source", e.weather_source},
                                 {"assumed", e.assumed},
                                 {"pressure_hpa", r.hints.weather.pressure_hpa},
                                 {"temperature_c", r.hints.weather.temperature_c}};
    if (e.assumed) {
      refraction["scale"] = e.scale;
      refraction["scale_sigma"] = e.scale_sigma;
      refraction["scale_fitted"] = e.scale_fitted;
      refraction["stars_scale"] = e.stars_scale;
      refraction["stars_scale_sigma"] =
          std::isfinite(e.stars_sigma) ? nlohmann::json(e.stars_sigma) : nlohmann::json(nullptr);
      if (!e.message.empty()) refraction["message"] = e.message;
    }
    j["refraction"] = refraction;
  } else if (r.solved && r.plane_correction.HasRefraction()) {
    j["refraction"] = SkyFrameRefractionJson(r);
  }
  if (r.epoch.fitted || !r.epoch.message.empty()) {
    const EpochEstimate& e = r.epoch;
    nlohmann::json epoch = {{"source", "the identified stars' proper motions (no time given)"},
                            {"fitted", e.fitted},
                            {"jyear", e.jyear},
                            {"sigma_years", e.sigma_years},
                            {"catalogue_jyear", e.catalogue_jyear}};
    epoch["stars_sigma_years"] =
        std::isfinite(e.stars_sigma_years) ? nlohmann::json(e.stars_sigma_years) : nlohmann::json(nullptr);
    if (!e.message.empty()) epoch["message"] = e.message;
    j["epoch"] = epoch;
  }
  const double pixel_um = r.hints.pixel_um.value_or(0.0);
  j["method"] = r.method;
  j["world_frame"] = r.world_frame;
  if (r.has_nominal) j["nominal_camera"] = IntrinsicsToJson(r.nominal_intrinsics, pixel_um);

  j["detection"] = {{"stars", r.summary.detected},
                    {"used_for_identification", r.summary.used},
                    {"background_adu", r.detection.summary.background_adu},
                    {"noise_adu", r.detection.summary.noise_adu},
                    {"psf_fwhm_px", r.detection.summary.psf_fwhm_px}};
  if (nlohmann::json circle = ImageCircleToJson(r.detection); !circle.is_null()) {
    j["detection"]["image_circle"] = circle;
  }
  j["predicted_map"] = {{"stars", r.summary.reference},
                        {"in_image", r.summary.reference_in_image},
                        {"margin_px", r.reference.summary.margin_px}};
  const IdentifyResult& id = r.identification;
  nlohmann::json identification = {{"identified", id.identified},
                                   {"reason", id.summary.reason},
                                   {"report", id.summary.BriefReport()},
                                   {"hypotheses", id.summary.hypotheses},
                                   {"candidates", id.summary.candidates}};
  if (id.identified) {
    identification["parity"] = id.parity;
    identification["scale"] = id.scale;
    identification["first_pass"] = VerificationToJson(id.first_pass);
    identification["final_pass"] = VerificationToJson(id.final_pass);
    nlohmann::json quad = nlohmann::json::array();
    for (int k = 0; k < 4; ++k) {
      const int obs = id.quad.observed[k];
      const int ref = id.quad.reference[k];
      nlohmann::json v = {{"observed_index", obs}};
      if (ref >= 0 && ref < static_cast<int>(r.reference.stars.size())) {
        v["catalog_id"] = r.reference.stars[ref].id;
        v["predicted_u_px"] = r.reference.stars[ref].uv_px.x();
        v["predicted_v_px"] = r.reference.stars[ref].uv_px.y();
      }
      quad.push_back(v);
    }
    identification["quad"] = {{"vertices", quad},
                              {"score_eq22", id.quad.score},
                              {"observed_ratios", {id.quad.observed_ratio_main, id.quad.observed_ratio_other}},
                              {"reference_ratios", {id.quad.reference_ratio_main, id.quad.reference_ratio_other}}};
  } else {
    identification["best_rejected"] = {{"matched", id.summary.best_rejected_matched},
                                       {"expected_by_chance", id.summary.best_rejected_expected},
                                       {"log_odds", id.summary.best_rejected_log_odds}};
  }
  j["identification"] = identification;

  if (r.solved) {
    nlohmann::json camera = IntrinsicsToJson(r.intrinsics, pixel_um);
    if (!r.has_horizontal) {
      const PlaneCorrection& c = r.plane_correction;
      camera["plane_correction"] = {
          {"linear", {{c.linear(0, 0), c.linear(0, 1)}, {c.linear(1, 0), c.linear(1, 1)}}},
          {"quadratic",
           {{c.quadratic(0, 0), c.quadratic(0, 1), c.quadratic(0, 2)},
            {c.quadratic(1, 0), c.quadratic(1, 1), c.quadratic(1, 2)}}}};
      if (c.HasRefraction()) {
        camera["plane_correction"]["zenith_in_camera"] = {c.zenith.x(), c.zenith.y(), c.zenith.z()};
        camera["plane_correction"]["refraction_a_arcsec"] = c.refraction_a * kRadToArcsec;
        camera["plane_correction"]["refraction_b_arcsec"] = c.refraction_b * kRadToArcsec;
      }
    }
    const OpenCvModel cv = ToOpenCv(r.intrinsics);
    camera["opencv"] = {{"model", cv.model},
                        {"camera_matrix", {{cv.camera_matrix[0], cv.camera_matrix[1], cv.camera_matrix[2]},
                                           {cv.camera_matrix[3], cv.camera_matrix[4], cv.camera_matrix[5]},
                                           {cv.camera_matrix[6], cv.camera_matrix[7], cv.camera_matrix[8]}}},
                        {"dist_coeffs", cv.dist_coeffs},
                        {"exact", cv.exact},
                        {"max_error_px", cv.max_error_px}};
    if (cv.model == "fisheye") {
      camera["opencv"]["valid_to_deg"] = cv.valid_to_deg;
      camera["opencv"]["frame_max_deg"] = cv.frame_max_deg;
    }
    if (!cv.message.empty()) camera["opencv"]["message"] = cv.message;
    j["camera"] = camera;
    const EquatorialPointing eq = EquatorialFromCamFromIcrs(r.cam_from_icrs);
    nlohmann::json attitude = {{"cam_from_icrs", QuaternionToJson(r.cam_from_icrs)},
                               {"ra_deg", eq.ra_rad * kRadToDeg},
                               {"dec_deg", eq.dec_rad * kRadToDeg},
                               {"equatorial_roll_deg", eq.roll_rad * kRadToDeg}};
    if (r.has_horizontal) {
      const MountPointing mount = MountFromCamFromEnu(r.cam_from_enu);
      attitude["cam_from_enu"] = QuaternionToJson(r.cam_from_enu);
      attitude["az_deg"] = mount.az_rad * kRadToDeg;
      attitude["el_deg"] = mount.el_rad * kRadToDeg;
      attitude["roll_deg"] = mount.roll_rad * kRadToDeg;
      if (r.hints.mount) {
        const Eigen::Quaterniond reported = CamFromEnuFromMount(*r.hints.mount);
        attitude["pointing_error_deg"] = RotationAngleBetween(reported, r.cam_from_enu) * kRadToDeg;
      }
    }
    if (r.hints.equatorial) {
      const Eigen::Quaterniond reported = CamFromIcrsFromEquatorial(*r.hints.equatorial);
      attitude["equatorial_pointing_error_deg"] =
          RotationAngleBetween(reported, r.cam_from_icrs) * kRadToDeg;
    }
    j["attitude"] = attitude;
    nlohmann::json stars = nlohmann::json::array();
    for (const SolvedStar& s : r.stars) {
      stars.push_back({{"detection_index", s.detection_index},
                       {"catalog_id", s.id},
                       {"name", s.name},
                       {"mag", s.mag},
                       {"measured_u_px", s.measured_uv_px.x()},
                       {"measured_v_px", s.measured_uv_px.y()},
                       {"predicted_u_px", s.predicted_uv_px.x()},
                       {"predicted_v_px", s.predicted_uv_px.y()},
                       {"residual_px", s.residual_px},
                       {"flags", s.detection_flags},
                       {"outlier", s.outlier}});
      if (s.outlier) stars.back()["outlier_reason"] = s.outlier_reason;
    }
    j["stars"] = stars;
    j["rms_residual_px"] = r.summary.rms_residual_px;
    j["calibrated"] = r.calibrated;
    if (r.calibrated || !r.calibration.summary.message.empty()) {
      j["calibration"] = CalibrationToJson(r.calibration);
    }
    if (!r.predicted_error.empty()) {
      // Rounded to 1e-6 px (1e-10 px^2): a 1-sigma figure needs no more, and the calibration's
      // multi-threaded covariance differs between runs in its last bits, which a resumed batch
      // would otherwise see as a different line.
      auto px = [](double x) { return std::round(x * 1e6) / 1e6; };
      auto px2 = [](double x) { return std::round(x * 1e10) / 1e10; };
      nlohmann::json points = nlohmann::json::array();
      double corner_max = 0;
      for (const PixelSigma& p : r.predicted_error) {
        points.push_back({{"where", p.where},
                          {"u_px", p.uv_px.x()},
                          {"v_px", p.uv_px.y()},
                          {"sigma_px", px(p.sigma_px)},
                          {"sigma_u_px", px(p.sigma_u_px)},
                          {"sigma_v_px", px(p.sigma_v_px)},
                          {"covariance_px2",
                           {px2(p.covariance_px2(0, 0)), px2(p.covariance_px2(0, 1)),
                            px2(p.covariance_px2(1, 1))}}});
        if (p.where != "centre") corner_max = std::max(corner_max, p.sigma_px);
      }
      j["predicted_error"] = {{"points", points}, {"corner_max_sigma_px", px(corner_max)}};
    }
  }
  j["timings_ms"] = {{"detect", r.timings.detect_ms},
                     {"predict", r.timings.predict_ms},
                     {"identify", r.timings.identify_ms},
                     {"calibrate", r.timings.calibrate_ms},
                     {"total", r.timings.total_ms}};
  return j;
}

}  // namespace skyreg

namespace skyreg {

// The readers below use util/json_fields.h's typed reads (shared with register_io).
void IntrinsicParamsFromJson(const nlohmann::json& j, const std::string& what, Intrinsics* k) {
  k->fx = JsonNeedNumber(j, "fx_px", what);
  k->fy = JsonNeedNumber(j, "fy_px", what);
  k->cx = JsonNeedNumber(j, "cx_px", what);
  k->cy = JsonNeedNumber(j, "cy_px", what);
  k->k1 = JsonNeedNumber(j, "k1", what);
  k->k2 = JsonNeedNumber(j, "k2", what);
  k->k3 = JsonNeedNumber(j, "k3", what);
  k->p1 = JsonNeedNumber(j, "p1", what);
  k->p2 = JsonNeedNumber(j, "p2", what);
  // Optional (files written before the fisheye models have neither): perspective, no circle.
  const std::string projection = JsonOptString(j, "projection");
  k->projection = projection.empty() ? Projection::kPerspective
                                     : ParseProjection(projection, what + ": projection");
  k->image_circle_px = JsonOptNumber(j, "image_circle_px").value_or(0.0);
}

Eigen::Quaterniond QuaternionFromJson(const nlohmann::json& j, const std::string& what) {
  const Eigen::Quaterniond q(JsonNeedNumber(j, "w", what), JsonNeedNumber(j, "x", what),
                             JsonNeedNumber(j, "y", what), JsonNeedNumber(j, "z", what));
  SKYREG_REQUIRE(std::abs(q.norm() - 1.0) < 1e-6,
                 what << ": quaternion norm " << q.norm() << " is not 1");
  return q.normalized();
}

SolveRecord SolveRecordFromJson(const nlohmann::json& j, const std::string& what) {
  SKYREG_REQUIRE(j.is_object(), what << ": a solve document must be a JSON object");
  SolveRecord r;
  r.image = JsonOptString(j, "image");
  const nlohmann::json& solved = JsonNeed(j, "solved", what);
  SKYREG_REQUIRE(solved.is_boolean(), what << ": \"solved\" must be true or false");
  r.solved = solved.get<bool>();
  r.reason = JsonOptString(j, "reason");
  r.method = JsonOptString(j, "method");
  r.world_frame = JsonOptString(j, "world_frame");
  if (j.contains("detection")) r.detected = static_cast<int>(JsonNeedNumber(j["detection"], "stars", what));
  if (j.contains("timings_ms")) {
    r.total_ms = JsonOptNumber(j["timings_ms"], "total").value_or(0.0);
    r.file_total_ms = JsonOptNumber(j["timings_ms"], "file_total").value_or(0.0);
  }
  if (j.contains("hints") && j["hints"].is_object()) r.pixel_um = JsonOptNumber(j["hints"], "pixel_um");
  if (!r.solved) return r;
  const std::string cam_what = what + " camera";
  const nlohmann::json& cam = JsonNeed(j, "camera", what);
  Intrinsics& k = r.intrinsics;
  k.width = static_cast<int>(JsonNeedNumber(cam, "width", cam_what));
  k.height = static_cast<int>(JsonNeedNumber(cam, "height", cam_what));
  IntrinsicParamsFromJson(cam, cam_what, &k);
  r.focal_mm = JsonOptNumber(cam, "focal_mm");
  if (cam.contains("plane_correction")) {
    const nlohmann::json& pc = cam["plane_correction"];
    auto read = [&](const char* key, int cols, auto* m) {
      const nlohmann::json& a = JsonNeed(pc, key, cam_what + ".plane_correction");
      SKYREG_REQUIRE(a.is_array() && a.size() == 2, cam_what << ": plane_correction." << key << " must have 2 rows");
      for (int row = 0; row < 2; ++row) {
        SKYREG_REQUIRE(a[row].is_array() && static_cast<int>(a[row].size()) == cols,
                       cam_what << ": plane_correction." << key << " rows must have " << cols << " numbers");
        for (int col = 0; col < cols; ++col) {
          SKYREG_REQUIRE(a[row][col].is_number(), cam_what << ": plane_correction entries must be numbers");
          (*m)(row, col) = a[row][col].get<double>();
        }
      }
    };
    read("linear", 2, &r.plane_correction.linear);
    read("quadratic", 3, &r.plane_correction.quadratic);
    if (pc.contains("zenith_in_camera")) {
      const nlohmann::json& z = pc["zenith_in_camera"];
      SKYREG_REQUIRE(z.is_array() && z.size() == 3 && z[0].is_number() && z[1].is_number() && z[2].is_number(),
                     cam_what << ": plane_correction.zenith_in_camera must be 3 numbers");
      const Eigen::Vector3d zenith(z[0].get<double>(), z[1].get<double>(), z[2].get<double>());
      SKYREG_REQUIRE(std::abs(zenith.norm() - 1) < 1e-6,
                     cam_what << ": plane_correction.zenith_in_camera must be a unit vector");
      r.plane_correction.zenith = zenith;
      r.plane_correction.refraction_a =
          JsonNeedNumber(pc, "refraction_a_arcsec", cam_what + ".plane_correction") * kArcsecToRad;
      r.plane_correction.refraction_b =
          JsonNeedNumber(pc, "refraction_b_arcsec", cam_what + ".plane_correction") * kArcsecToRad;
    }
  }
  const std::string att_what = what + " attitude";
  const nlohmann::json& att = JsonNeed(j, "attitude", what);
  r.cam_from_icrs = QuaternionFromJson(JsonNeed(att, "cam_from_icrs", att_what), att_what + ".cam_from_icrs");
  r.ra_deg = JsonNeedNumber(att, "ra_deg", att_what);
  r.dec_deg = JsonNeedNumber(att, "dec_deg", att_what);
  if (att.contains("cam_from_enu")) {
    r.cam_from_enu = QuaternionFromJson(att["cam_from_enu"], att_what + ".cam_from_enu");
    r.az_deg = JsonOptNumber(att, "az_deg");
    r.el_deg = JsonOptNumber(att, "el_deg");
    r.roll_deg = JsonOptNumber(att, "roll_deg");
  }
  r.rms_residual_px = JsonNeedNumber(j, "rms_residual_px", what);
  r.calibrated = j.contains("calibrated") && j["calibrated"].is_boolean() && j["calibrated"].get<bool>();
  if (!j.contains("stars")) return r;  // a batch line without --stars
  const nlohmann::json& stars = j["stars"];
  SKYREG_REQUIRE(stars.is_array(), what << ": \"stars\" must be an array");
  for (size_t i = 0; i < stars.size(); ++i) {
    const nlohmann::json& s = stars[i];
    const std::string star_what = what + " stars[" + std::to_string(i) + "]";
    SolveRecordStar out;
    out.detection_index = static_cast<int>(JsonNeedNumber(s, "detection_index", star_what));
    out.catalog_id = JsonOptString(s, "catalog_id");
    out.name = JsonOptString(s, "name");
    out.mag = JsonNeedNumber(s, "mag", star_what);
    out.measured_uv_px = {JsonNeedNumber(s, "measured_u_px", star_what), JsonNeedNumber(s, "measured_v_px", star_what)};
    out.predicted_uv_px = {JsonNeedNumber(s, "predicted_u_px", star_what),
                           JsonNeedNumber(s, "predicted_v_px", star_what)};
    out.residual_px = JsonNeedNumber(s, "residual_px", star_what);
    out.outlier = s.contains("outlier") && s["outlier"].is_boolean() && s["outlier"].get<bool>();
    if (!out.outlier) ++r.identified;
    r.stars.push_back(std::move(out));
  }
  return r;
}

// Both directions come from the one options table (solve_options_table.h).
nlohmann::json SolveOptionsToJson(const SolveOptions& o) {
  nlohmann::json j = nlohmann::json::object();
  for (const SolveOptionField& f : SolveOptionTable()) j[f.name] = OptionValueToJson(f, f.get(o));
  return j;
}

SolveOptions SolveOptionsFromJson(const nlohmann::json& j, const std::string& what) {
  SKYREG_REQUIRE(j.is_object(), what << ": must be a JSON object");
  SolveOptions o;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const SolveOptionField* f = FindSolveOption(it.key());
    if (f == nullptr) {
      std::string known;
      for (const SolveOptionField& k : SolveOptionTable()) known += (known.empty() ? "" : ", ") + std::string(k.name);
      throw InputError(what + ": unknown key \"" + it.key().substr(0, 80) + "\"; known: " + known);
    }
    f->set(o, OptionValueFromJson(*f, it.value(), what + " \"" + it.key() + "\""));
  }
  o.Check();
  return o;
}

}  // namespace skyreg
