#include "skyreg/solve/solve.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <unordered_map>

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

// One detection matched to one predicted catalogue star.
struct CatalogMatch {
  int detection_index = -1;
  int predicted_index = -1;
  double distance_px = 0;
};

bool SameMatches(const std::vector<CatalogMatch>& a, const std::vector<CatalogMatch>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].detection_index != b[i].detection_index ||
        a[i].predicted_index != b[i].predicted_index) {
      return false;
    }
  }
  return true;
}

// Mutual nearest neighbours within gate_px between usable detections and the predicted stars
// inside the image, sorted by detection index. A bucket grid of gate-sized cells keeps it
// linear in the number of stars.
std::vector<CatalogMatch> MatchToPrediction(const DetectionResult& detection,
                                            const std::vector<char>& usable,
                                            const PredictedMap& map,
                                            double gate_px) {
  const double cell = std::max(gate_px, 1.0);
  auto key = [cell](double u, double v) {
    return (static_cast<int64_t>(std::floor(u / cell)) << 32) ^
           static_cast<int64_t>(static_cast<uint32_t>(static_cast<int32_t>(std::floor(v / cell))));
  };
  std::unordered_map<int64_t, std::vector<int>> buckets;
  for (size_t j = 0; j < map.stars.size(); ++j) {
    const Eigen::Vector2d& uv = map.stars[j].uv_px;
    if (!std::isfinite(uv.x()) || !std::isfinite(uv.y())) continue;
    buckets[key(uv.x(), uv.y())].push_back(static_cast<int>(j));
  }
  std::vector<CatalogMatch> nearest(detection.stars.size());
  std::unordered_map<int, int> best_detection_for_star;  // predicted -> index into nearest
  for (size_t i = 0; i < detection.stars.size(); ++i) {
    if (!usable[i]) continue;
    const double u = detection.stars[i].u_px, v = detection.stars[i].v_px;
    CatalogMatch best{static_cast<int>(i), -1, gate_px};
    for (int du = -1; du <= 1; ++du) {
      for (int dv = -1; dv <= 1; ++dv) {
        auto it = buckets.find(key(u + du * cell, v + dv * cell));
        if (it == buckets.end()) continue;
        for (int j : it->second) {
          const double d = std::hypot(map.stars[j].uv_px.x() - u, map.stars[j].uv_px.y() - v);
          if (d < best.distance_px) best = CatalogMatch{static_cast<int>(i), j, d};
        }
      }
    }
    if (best.predicted_index < 0) continue;
    nearest[i] = best;
    auto [it, inserted] = best_detection_for_star.try_emplace(best.predicted_index, static_cast<int>(i));
    if (!inserted && nearest[it->second].distance_px > best.distance_px) it->second = static_cast<int>(i);
  }
  std::vector<CatalogMatch> out;
  for (const auto& [star, det] : best_detection_for_star) out.push_back(nearest[det]);
  std::sort(out.begin(), out.end(), [](const CatalogMatch& a, const CatalogMatch& b) {
    return a.detection_index < b.detection_index;
  });
  return out;
}

CalibrationProblem MakeCalibrationProblem(const DetectionResult& detection,
                                          const PredictedMap& map,
                                          const std::vector<CatalogMatch>& matches,
                                          const SolveResult& current,
                                          const ObservedFrame* frame,
                                          double pixel_um) {
  CalibrationProblem problem;
  problem.cam_from_enu = current.cam_from_enu;
  problem.intrinsics = current.intrinsics;
  problem.frame = frame;
  problem.pixel_um = pixel_um;
  // Unit weights: detection's formal position sigmas are far too small for saturated and
  // blended stars (their centroid errors are systematic), and a few such stars would then
  // dominate the fit; the calibration scales its covariance by chi2 / dof instead.
  const bool all_sigmas = false;
  const Eigen::Quaterniond enu_from_cam = current.cam_from_enu.conjugate();
  for (const CatalogMatch& m : matches) {
    const DetectedStar& d = detection.stars[m.detection_index];
    const PredictedStar& p = map.stars[m.predicted_index];
    CalibrationStar star;
    star.uv_px = Eigen::Vector2d(d.u_px, d.v_px);
    star.sigma_px = all_sigmas ? d.position_sigma_px : 0.0;
    star.dir_in_enu = (enu_from_cam * p.dir_in_cam).normalized();
    star.observed_index = m.detection_index;
    star.catalog_index = static_cast<int>(p.catalog_index);
    star.label = p.name.empty() ? p.id : p.name;
    problem.stars.push_back(std::move(star));
  }
  return problem;
}

SolvedStar MakeSolvedStar(const DetectionResult& detection,
                          int detection_index,
                          const PredictedStar& p,
                          const Eigen::Vector2d& predicted_uv_px) {
  const DetectedStar& d = detection.stars[detection_index];
  SolvedStar s;
  s.detection_index = detection_index;
  s.catalog_index = p.catalog_index;
  s.id = p.id;
  s.name = p.name;
  s.mag = p.mag;
  s.measured_uv_px = Eigen::Vector2d(d.u_px, d.v_px);
  s.predicted_uv_px = predicted_uv_px;
  s.residual_px = (s.predicted_uv_px - s.measured_uv_px).norm();
  s.detection_flags = d.flags;
  return s;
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
  PredictedMapOptions map_options;
  map_options.margin_deg = options.pointing_tolerance_deg +
                           options.focal_tolerance * half_diagonal_rad * kRadToDeg + 0.05;
  map_options.mag_max = options.reference_mag_max;
  result.reference = PredictStarMap(catalog, frame, result.nominal_intrinsics,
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
    const PredictedStar& p = result.reference.stars[i];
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

  // 5. Re-match against the catalogue through this camera, calibrate, and once more.
  std::vector<char> usable(detection.stars.size(), 0);
  for (size_t i = 0; i < detection.stars.size(); ++i) {
    usable[i] = (detection.stars[i].flags & options.exclude_flags) == 0;
  }
  PredictedMapOptions fine_options;
  fine_options.margin_deg = 0.01;
  fine_options.mag_max = options.reference_mag_max;
  std::vector<CatalogMatch> matches;
  PredictedMap fine_map;
  if (options.calibrate) {
    stage.Restart();
    double gate_px = std::max(options.rematch_gate_px, 5.0 * id.rms_residual_px);
    for (int round = 0; round < 2; ++round) {
      fine_map = PredictStarMap(catalog, frame, result.intrinsics, result.cam_from_enu,
                                          fine_options);
      std::vector<CatalogMatch> round_matches =
          MatchToPrediction(detection, usable, fine_map, gate_px);
      if (round > 0 && SameMatches(round_matches, matches)) break;
      matches = std::move(round_matches);
      CalibrationProblem problem = MakeCalibrationProblem(detection, fine_map, matches, result,
                                                          &frame, hints.pixel_um.value_or(0.0));
      CalibrationResult calibration = Calibrate(problem, options.calibration);
      if (!calibration.summary.success) {
        result.calibration = std::move(calibration);
        result.calibrated = false;
        break;
      }
      result.intrinsics = calibration.intrinsics;
      result.cam_from_enu = calibration.cam_from_enu;
      result.calibration = std::move(calibration);
      result.calibrated = true;
      gate_px = std::max(options.refined_gate_px,
                         5.0 * result.calibration.summary.rms_residual_px);
    }
    result.timings.calibrate_ms = stage.ElapsedMs();
  }
  FillSkyAttitude(frame, half_diagonal_rad, &result);
  if (result.calibrated && result.calibration.has_cam_from_icrs) {
    result.cam_from_icrs = result.calibration.cam_from_icrs;
  }

  // 6. The identified stars through the final camera.
  double sum_sq = 0;
  int n_used = 0;
  if (result.calibrated) {
    for (size_t k = 0; k < matches.size(); ++k) {
      const CatalogMatch& m = matches[k];
      const PredictedStar& p = fine_map.stars[m.predicted_index];
      const CalibrationStarResidual& r = result.calibration.residuals[k];
      SolvedStar s = MakeSolvedStar(detection, m.detection_index, p, r.predicted_uv_px);
      s.outlier = !r.used;
      for (const CalibrationOutlier& o : result.calibration.outliers) {
        if (o.star_index == static_cast<int>(k)) s.outlier_reason = o.reason;
      }
      // What detection knew about the centroid, the usual cause (a clipped core is centred on
      // its plateau, a deblended peak shares its light with a neighbour).
      if (s.outlier) {
        if (s.detection_flags & kDetectSaturated) s.outlier_reason += "; detection: saturated core";
        if (s.detection_flags & kDetectBlended) s.outlier_reason += "; detection: deblended from a neighbour";
      }
      if (!s.outlier) {
        sum_sq += s.residual_px * s.residual_px;
        ++n_used;
      }
      result.stars.push_back(std::move(s));
    }
  } else {
    for (const IdentifyMatch& m : id.matches) {
      const PredictedStar& p = result.reference.stars[m.reference_index];
      const Eigen::Vector3d dir_in_enu = result.nominal_cam_from_enu.conjugate() * p.dir_in_cam;
      SolvedStar s = MakeSolvedStar(detection, observed_to_detection[m.observed_index], p,
                                    result.intrinsics.ImgFromCam(result.cam_from_enu * dir_in_enu));
      sum_sq += s.residual_px * s.residual_px;
      ++n_used;
      result.stars.push_back(std::move(s));
    }
  }
  std::sort(result.stars.begin(), result.stars.end(), [](const SolvedStar& a, const SolvedStar& b) {
    return a.detection_index < b.detection_index;
  });
  result.solved = true;
  result.summary.solved = true;
  result.summary.reason = "solved";
  result.summary.identified = n_used;
  result.summary.rms_residual_px = n_used == 0 ? 0 : std::sqrt(sum_sq / n_used);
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
