#include "skyreg/solve/solve.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {

void SolveOptions::Check() const {
  detection.Check();
  SKYREG_REQUIRE(std::isfinite(pointing_tolerance_deg) && pointing_tolerance_deg > 0 &&
                     pointing_tolerance_deg <= 30,
                 "pointing tolerance must be in (0, 30] deg, got " << pointing_tolerance_deg);
  SKYREG_REQUIRE(std::isfinite(focal_tolerance) && focal_tolerance >= 0 && focal_tolerance < 0.5,
                 "focal tolerance must be in [0, 0.5), got " << focal_tolerance);
  SKYREG_REQUIRE(parity == 0 || parity == 1 || parity == -1,
                 "parity must be 0 (solve it), 1 or -1, got " << parity);
  SKYREG_REQUIRE(max_observed_stars >= 0, "max_observed_stars must be >= 0");
}

std::string SolveSummary::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  if (solved) {
    os << "solved: " << identified << " of " << detected << " detected stars identified ("
       << reference_in_image << " catalogue stars in the image), rms " << rms_residual_px
       << " px";
  } else {
    os << "not solved: " << reason;
  }
  return os.str();
}

void RequireCompleteHints(const SolveHints& hints) {
  SKYREG_REQUIRE(hints.site.has_value(),
                 "no site: give --site LON,LAT,H (FITS SITELONG/SITELAT/SITEELEV absent)");
  SKYREG_REQUIRE(hints.time.has_value(), "no time: give --time ISO (FITS DATE-OBS absent)");
  SKYREG_REQUIRE(hints.mount.has_value() || hints.equatorial.has_value(),
                 "no pointing: give --pointing-azel AZ,EL,ROLL or --pointing-radec RA,DEC,ROLL "
                 "(FITS OBJCTAZ/OBJCTALT and OBJCTRA/OBJCTDEC absent)");
  SKYREG_REQUIRE(hints.focal_mm.has_value() && *hints.focal_mm > 0,
                 "no focal length: give --focal-mm F (FITS FOCALLEN absent)");
  SKYREG_REQUIRE(hints.pixel_um.has_value() && *hints.pixel_um > 0,
                 "no pixel size: give --pixel-um P (FITS XPIXSZ absent)");
}

Eigen::Quaterniond NominalCamFromEnu(const SolveHints& hints, const ObservedFrame& frame) {
  if (hints.mount) return CamFromEnuFromMount(*hints.mount);
  SKYREG_CHECK(hints.equatorial.has_value(), "no pointing");
  const Eigen::Quaterniond cam_from_icrs = CamFromIcrsFromEquatorial(*hints.equatorial);
  const LocalRotation local = frame.EnuFromIcrsRotationNear(
      hints.equatorial->ra_rad, hints.equatorial->dec_rad, 2.0 * kDegToRad);
  const Eigen::Quaterniond enu_from_icrs(local.enu_from_icrs);
  return (cam_from_icrs * enu_from_icrs.conjugate()).normalized();
}

namespace {

// Boresight and cam_from_icrs of a solved attitude.
void FillSkyAttitude(const ObservedFrame& frame, double field_radius_rad, SolveResult* result) {
  const Eigen::Vector3d boresight_in_enu = result->cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ();
  const AzEl az_el = AzElFromEnu(boresight_in_enu);
  result->boresight_az_rad = az_el.az_rad;
  result->boresight_el_rad = az_el.el_rad;
  const RaDec ra_dec = frame.ObservedToIcrs(az_el.az_rad, az_el.el_rad);
  result->boresight_ra_rad = ra_dec.ra_rad;
  result->boresight_dec_rad = ra_dec.dec_rad;
  const LocalRotation local =
      frame.EnuFromIcrsRotationNear(ra_dec.ra_rad, ra_dec.dec_rad, field_radius_rad);
  result->cam_from_icrs =
      (result->cam_from_enu * Eigen::Quaterniond(local.enu_from_icrs)).normalized();
}

}  // namespace

SolveResult SolveDetections(const DetectionResult& detection,
                            int width,
                            int height,
                            const SolveHints& hints,
                            const Catalog& catalog,
                            const SolveOptions& options) {
  Stopwatch total;
  options.Check();
  RequireCompleteHints(hints);
  SolveResult result;
  result.hints = hints;
  result.detection = detection;
  result.timings.detect_ms = detection.summary.time_total_ms;
  result.summary.detected = static_cast<int>(detection.stars.size());

  // 1. Nominal camera and the predicted star map.
  Stopwatch stage;
  result.nominal_intrinsics = Intrinsics::FromNominal(*hints.focal_mm, *hints.pixel_um, width, height);
  const ObservedFrame frame(*hints.site, *hints.time, hints.weather, hints.earth_orientation);
  result.nominal_cam_from_enu = NominalCamFromEnu(hints, frame);
  const double half_diagonal_rad = result.nominal_intrinsics.HalfDiagonalFovRad();
  simulate::PredictedMapOptions map_options;
  map_options.margin_deg = options.pointing_tolerance_deg +
                           options.focal_tolerance * half_diagonal_rad * kRadToDeg + 0.05;
  map_options.mag_max = options.reference_mag_max;
  result.reference = simulate::PredictStarMap(catalog, frame, result.nominal_intrinsics,
                                              result.nominal_cam_from_enu, map_options);
  result.timings.predict_ms = stage.ElapsedMs();
  result.summary.reference = static_cast<int>(result.reference.stars.size());
  result.summary.reference_in_image = static_cast<int>(result.reference.summary.in_image);

  // 2. Identification inputs.
  std::vector<ObservedStar> observed;
  std::vector<int> observed_to_detection;
  for (size_t i = 0; i < detection.stars.size(); ++i) {
    const DetectedStar& d = detection.stars[i];
    if ((d.flags & options.exclude_flags) != 0) continue;
    if (options.max_observed_stars > 0 &&
        static_cast<int>(observed.size()) >= options.max_observed_stars) {
      break;
    }
    observed.push_back(ObservedStar{Eigen::Vector2d(d.u_px, d.v_px), d.flux_adu});
    observed_to_detection.push_back(static_cast<int>(i));
  }
  result.summary.used = static_cast<int>(observed.size());
  std::vector<ReferenceStar> reference;
  reference.reserve(result.reference.stars.size());
  for (size_t i = 0; i < result.reference.stars.size(); ++i) {
    const simulate::PredictedStar& p = result.reference.stars[i];
    reference.push_back(ReferenceStar{p.uv_px, p.dir_in_cam, static_cast<int>(i), p.mag});
  }
  const Intrinsics& nominal = result.nominal_intrinsics;
  NominalCamera camera{nominal.fx, nominal.fy, nominal.cx, nominal.cy, width, height};

  if (observed.size() < 4) {
    result.summary.reason = observed.empty()
                                ? "no stars detected" + (detection.summary.message.empty()
                                                             ? std::string()
                                                             : ": " + detection.summary.message)
                                : "only " + std::to_string(observed.size()) +
                                      " usable stars detected (at least 4 are needed)";
    result.timings.total_ms = total.ElapsedMs() + result.timings.detect_ms;
    return result;
  }
  if (reference.size() < 4) {
    result.summary.reason = "only " + std::to_string(reference.size()) +
                            " catalogue stars in the predicted field (wrong pointing or "
                            "catalogue too shallow?)";
    result.timings.total_ms = total.ElapsedMs() + result.timings.detect_ms;
    return result;
  }

  // 3. Identify.
  stage.Restart();
  IdentifyOptions identify_options = options.identify;
  identify_options.pointing_tolerance_rad = options.pointing_tolerance_deg * kDegToRad;
  identify_options.focal_tolerance = options.focal_tolerance;
  identify_options.parity = options.parity;
  result.identification = IdentifyStars(observed, reference, camera, identify_options);
  result.timings.identify_ms = stage.ElapsedMs();
  if (!result.identification.identified) {
    result.summary.reason = result.identification.summary.reason;
    result.timings.total_ms = total.ElapsedMs() + result.timings.detect_ms;
    return result;
  }

  // 4. The first camera solution from the identification.
  const IdentifyResult& id = result.identification;
  const Eigen::Quaterniond ref_cam_from_obs_cam(id.ref_cam_from_obs_cam);
  result.cam_from_enu = (ref_cam_from_obs_cam.conjugate() * result.nominal_cam_from_enu).normalized();
  result.intrinsics = nominal;
  result.intrinsics.fx = id.parity * id.scale * nominal.fx;
  result.intrinsics.fy = id.scale * nominal.fy;
  FillSkyAttitude(frame, half_diagonal_rad, &result);

  double sum_sq = 0;
  for (const IdentifyMatch& m : id.matches) {
    const simulate::PredictedStar& p = result.reference.stars[m.reference_index];
    const int det_index = observed_to_detection[m.observed_index];
    const DetectedStar& d = detection.stars[det_index];
    SolvedStar s;
    s.detection_index = det_index;
    s.catalog_index = p.catalog_index;
    s.id = p.id;
    s.name = p.name;
    s.mag = p.mag;
    s.measured_uv_px = Eigen::Vector2d(d.u_px, d.v_px);
    const Eigen::Vector3d dir_in_enu = result.nominal_cam_from_enu.conjugate() * p.dir_in_cam;
    s.predicted_uv_px = result.intrinsics.ImgFromCam(result.cam_from_enu * dir_in_enu);
    s.residual_px = (s.predicted_uv_px - s.measured_uv_px).norm();
    s.detection_flags = d.flags;
    sum_sq += s.residual_px * s.residual_px;
    result.stars.push_back(std::move(s));
  }
  std::sort(result.stars.begin(), result.stars.end(),
            [](const SolvedStar& a, const SolvedStar& b) { return a.detection_index < b.detection_index; });
  result.solved = true;
  result.summary.solved = true;
  result.summary.reason = "solved";
  result.summary.identified = static_cast<int>(result.stars.size());
  result.summary.rms_residual_px =
      result.stars.empty() ? 0 : std::sqrt(sum_sq / static_cast<double>(result.stars.size()));
  result.timings.total_ms = total.ElapsedMs() + result.timings.detect_ms;
  return result;
}

SolveResult SolveImage(const Image& image,
                       const SolveHints& hints,
                       const Catalog& catalog,
                       const SolveOptions& options) {
  options.Check();
  RequireCompleteHints(hints);
  const DetectionResult detection = DetectStars(image, options.detection);
  return SolveDetections(detection, image.width, image.height, hints, catalog, options);
}

}  // namespace skyreg
