#include "skyreg/solve/solve_json.h"

#include <cmath>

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
  }
  j["timings_ms"] = {{"detect", r.timings.detect_ms},
                     {"predict", r.timings.predict_ms},
                     {"identify", r.timings.identify_ms},
                     {"calibrate", r.timings.calibrate_ms},
                     {"total", r.timings.total_ms}};
  return j;
}

}  // namespace skyreg
