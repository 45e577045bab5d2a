#include "skyreg/solve/solve_json.h"

#include "skyreg/camera/pointing.h"
#include "skyreg/sky/time.h"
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
                      {"pixel_scale_arcsec", k.PixelScaleRad() * kRadToArcsec}};
  if (pixel_um > 0) j["focal_mm"] = std::abs(k.fx) * pixel_um / 1000.0;
  return j;
}

nlohmann::json VerificationToJson(const IdentifyVerification& v) {
  return {{"n_tested", v.n_tested},
          {"n_matched", v.n_matched},
          {"gate_px", v.gate_px},
          {"n_reference_in_image", v.n_reference_in_image},
          {"n_expected_by_chance", v.n_expected_by_chance},
          {"log_odds", v.log_odds}};
}

}  // namespace

nlohmann::json SolveResultToJson(const SolveResult& r, const std::string& image_path) {
  nlohmann::json j;
  j["image"] = image_path;
  j["solved"] = r.solved;
  j["reason"] = r.summary.reason;
  j["summary"] = r.summary.BriefReport();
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
  hints["pressure_hpa"] = r.hints.weather.pressure_hpa;
  hints["temperature_c"] = r.hints.weather.temperature_c;
  j["hints"] = hints;
  const double pixel_um = r.hints.pixel_um.value_or(0.0);
  j["nominal_camera"] = IntrinsicsToJson(r.nominal_intrinsics, pixel_um);

  j["detection"] = {{"stars", r.summary.detected},
                    {"used_for_identification", r.summary.used},
                    {"background_adu", r.detection.summary.background_adu},
                    {"noise_adu", r.detection.summary.noise_adu},
                    {"psf_fwhm_px", r.detection.summary.psf_fwhm_px}};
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
    j["camera"] = camera;
    const MountPointing mount = MountFromCamFromEnu(r.cam_from_enu);
    const EquatorialPointing eq = EquatorialFromCamFromIcrs(r.cam_from_icrs);
    j["attitude"] = {{"cam_from_enu", QuaternionToJson(r.cam_from_enu)},
                     {"cam_from_icrs", QuaternionToJson(r.cam_from_icrs)},
                     {"az_deg", mount.az_rad * kRadToDeg},
                     {"el_deg", mount.el_rad * kRadToDeg},
                     {"roll_deg", mount.roll_rad * kRadToDeg},
                     {"ra_deg", eq.ra_rad * kRadToDeg},
                     {"dec_deg", eq.dec_rad * kRadToDeg},
                     {"equatorial_roll_deg", eq.roll_rad * kRadToDeg}};
    if (r.hints.mount) {
      const Eigen::Quaterniond reported = CamFromEnuFromMount(*r.hints.mount);
      j["attitude"]["pointing_error_deg"] = RotationAngleBetween(reported, r.cam_from_enu) * kRadToDeg;
    }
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
                       {"flags", s.detection_flags}});
    }
    j["stars"] = stars;
    j["rms_residual_px"] = r.summary.rms_residual_px;
  }
  j["timings_ms"] = {{"detect", r.timings.detect_ms},
                     {"predict", r.timings.predict_ms},
                     {"identify", r.timings.identify_ms},
                     {"calibrate", r.timings.calibrate_ms},
                     {"total", r.timings.total_ms}};
  return j;
}

}  // namespace skyreg
