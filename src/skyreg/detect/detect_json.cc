#include "skyreg/detect/detect_json.h"

#include <utility>

#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {

const char* CentroidMethodName(CentroidMethod method) {
  switch (method) {
    case CentroidMethod::kWindowed: return "windowed";
    case CentroidMethod::kGaussianFit: return "fit";
    case CentroidMethod::kAuto: return "auto";
  }
  return "auto";
}

CentroidMethod ParseCentroidMethod(const std::string& name) {
  for (CentroidMethod m :
       {CentroidMethod::kWindowed, CentroidMethod::kGaussianFit, CentroidMethod::kAuto}) {
    if (name == CentroidMethodName(m)) return m;
  }
  throw InputError("centroid method must be windowed, fit or auto, got '" + name + "'");
}

nlohmann::json ImageCircleToJson(const DetectionResult& result) {
  if (result.image_circle) {
    const ImageCircle& c = *result.image_circle;
    return {{"found", true}, {"cx_px", c.cx_px}, {"cy_px", c.cy_px}, {"radius_px", c.radius_px},
            {"rms_px", c.rms_px}, {"points", c.n_points}, {"coverage_deg", c.coverage_deg},
            {"dark_adu", c.dark_adu}, {"sky_adu", c.sky_adu}};
  }
  if (!result.image_circle_why_not.empty()) {
    return {{"found", false}, {"why_not", result.image_circle_why_not}};
  }
  return nullptr;
}

std::vector<std::string> DetectionFlagNames(uint32_t flags) {
  static const std::pair<DetectionFlag, const char*> kNames[] = {
      {kDetectSaturated, "saturated"}, {kDetectBlended, "blended"},
      {kDetectEdge, "edge"},           {kDetectTooSharp, "too_sharp"},
      {kDetectFitFailed, "fit_failed"}, {kDetectExtended, "extended"},
      {kDetectMasked, "masked"}, {kDetectOutsideCircle, "outside_circle"}};
  std::vector<std::string> names;
  for (const auto& [bit, name] : kNames) {
    if (flags & bit) names.push_back(name);
  }
  return names;
}

DetectionResult ReportedStars(const DetectionResult& all, const DetectionOptions& options) {
  DetectionResult result;
  result.summary = all.summary;
  result.image_circle = all.image_circle;
  result.image_circle_why_not = all.image_circle_why_not;
  for (const DetectedStar& star : all.stars) {
    const bool rejected = star.Rejected();
    if (rejected && !options.keep_rejected) continue;
    if (options.max_stars > 0 && static_cast<int>(result.stars.size()) >= options.max_stars) break;
    result.stars.push_back(star);
  }
  result.summary.stars = static_cast<int>(result.stars.size());
  if (result.stars.empty() && result.summary.message.empty()) {
    result.summary.message = "every candidate was rejected (too sharp, extended or on blank pixels)";
  }
  return result;
}

nlohmann::json DetectionToJson(const std::string& image_path, const DetectionOptions& options,
                               const DetectionResult& result) {
  const DetectionSummary& s = result.summary;
  nlohmann::json j;
  j["schema"] = "skyreg.detect/1";
  j["image"] = image_path;
  j["width_px"] = s.width;
  j["height_px"] = s.height;
  j["options"] = {{"threshold_sigma", options.threshold_sigma},
                  {"min_area_px", options.min_area_px},
                  {"psf_fwhm_px", options.psf_fwhm_px},
                  {"centroid", CentroidMethodName(options.centroid)},
                  {"saturation_adu", options.saturation_adu},
                  {"gain_e_per_adu", options.gain_e_per_adu},
                  {"keep_rejected", options.keep_rejected}};
  j["summary"] = {{"stars", s.stars},
                  {"background_adu", s.background_adu},
                  {"noise_adu", s.noise_adu},
                  {"filter_noise_scale", s.filter_noise_scale},
                  {"column_pattern_rms_adu", s.column_pattern_rms_adu},
                  {"column_pattern_removed", s.column_pattern_removed},
                  {"psf_fwhm_px", s.psf_fwhm_px},
                  {"psf_fwhm_estimated", s.psf_fwhm_estimated},
                  {"saturation_adu", s.saturation_adu},
                  {"regions", s.regions},
                  {"candidates", s.candidates},
                  {"rejected_small", s.rejected_small},
                  {"rejected_sharp", s.rejected_sharp},
                  {"rejected_masked", s.rejected_masked},
                  {"rejected_outside_circle", s.rejected_outside_circle},
                  {"rejected_extended", s.rejected_extended},
                  {"blended", s.blended},
                  {"saturated", s.saturated},
                  {"threads", s.threads},
                  {"time_ms", s.time_total_ms},
                  {"message", s.message}};
  if (nlohmann::json circle = ImageCircleToJson(result); !circle.is_null()) j["image_circle"] = circle;
  nlohmann::json stars = nlohmann::json::array();
  for (const DetectedStar& star : result.stars) {
    stars.push_back({{"u_px", star.u_px},
                     {"v_px", star.v_px},
                     {"position_sigma_px", star.position_sigma_px},
                     {"flux_adu", star.flux_adu},
                     {"flux_sigma_adu", star.flux_sigma_adu},
                     {"peak_adu", star.peak_adu},
                     {"background_adu", star.background_adu},
                     {"snr", star.snr},
                     {"detection_sigma", star.detection_sigma},
                     {"fwhm_px", star.fwhm_px},
                     {"ellipticity", star.ellipticity},
                     {"theta_deg", star.theta_rad * kRadToDeg},
                     {"area_px", star.area_px},
                     {"flags", DetectionFlagNames(star.flags)}});
  }
  j["stars"] = std::move(stars);
  return j;
}

}  // namespace skyreg
