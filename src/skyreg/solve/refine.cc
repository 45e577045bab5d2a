// Stages 4-5 of a solve (stages.h): re-match every detection against the catalogue predicted
// through the current camera, fit the camera (calibrate/camera_fit.h), and the attitude.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "skyreg/calibrate/calibrate.h"
#include "skyreg/calibrate/camera_fit.h"
#include "skyreg/calibrate/projection_choice.h"
#include "skyreg/solve/solve.h"

namespace skyreg {
namespace {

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
  problem.cam_from_enu = current.cam_from_world;
  problem.intrinsics = current.intrinsics;
  problem.frame = frame;
  problem.pixel_um = pixel_um;
  // Unit weights: detection's formal position sigmas are far too small for saturated and
  // blended stars (their centroid errors are systematic), and a few such stars would then
  // dominate the fit; the calibration scales its covariance by chi2 / dof instead.
  const bool all_sigmas = false;
  const Eigen::Quaterniond world_from_cam = current.cam_from_world.conjugate();
  for (const CatalogMatch& m : matches) {
    const DetectedStar& d = detection.stars[m.detection_index];
    const PredictedStar& p = map.stars[m.predicted_index];
    CalibrationStar star;
    star.uv_px = Eigen::Vector2d(d.u_px, d.v_px);
    star.sigma_px = all_sigmas ? d.position_sigma_px : 0.0;
    star.dir_in_enu = (world_from_cam * p.dir_in_cam).normalized();  // world directions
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


// The region identification's camera holds, grown out to the frame (issue 20 section 2). The
// identification's camera is a pinhole with a focal scale; on a wide lens it is right near the
// principal point only (a 3.5 mm meteor lens moves its corners by 370 px), and one re-match
// over the whole frame then pairs the outer stars with their neighbours, the fit takes those
// for distortion and settles in a wrong minimum (k1 -0.29, k2 0.33 for the true -0.2, 0.02).
// So: the radius that holds 90 % of the identified stars; the stars predicted inside it
// matched at the refined gate and fitted (the distortion terms chosen by the stars, camera_fit.h);
// the radius grown by kGrowth and again, until it holds the whole frame. A frame whose
// identified stars spread as far as its detections (the 90 % radius of the identified stars
// at least 1 / kGrowth of the detections': every field a pinhole holds) is not touched.
void GrowFromCentre(const ObservedField& field,
                    const SkyFrame& world,
                    const Catalog& catalog,
                    const SolveOptions& options,
                    const PredictedMapOptions& fine_options,
                    double* gate_px,
                    SolveResult* result) {
  constexpr double kGrowth = 1.3;
  constexpr double kHeldFraction = 0.9;
  const DetectionResult& detection = *field.detection;
  const Intrinsics& start = result->intrinsics;
  const Eigen::Vector2d centre(start.cx, start.cy);
  double frame_radius = 0;
  for (double u : {-0.5, start.width - 0.5}) {
    for (double v : {-0.5, start.height - 0.5}) {
      frame_radius = std::max(frame_radius, (Eigen::Vector2d(u, v) - centre).norm());
    }
  }
  std::vector<double> radii;
  for (const IdentifyMatch& m : result->identification.matches) {
    radii.push_back((m.predicted_uv_px - centre).norm());
  }
  if (radii.size() < 10) return;
  std::sort(radii.begin(), radii.end());
  double radius = radii[static_cast<size_t>(kHeldFraction * (radii.size() - 1))];
  // Against the same quantile of the usable detections' radii: identified stars spread as the
  // detections (every field a pinhole holds) leave the solve as it was.
  std::vector<double> detected;
  for (size_t i = 0; i < detection.stars.size(); ++i) {
    if (field.usable[i]) {
      detected.push_back((Eigen::Vector2d(detection.stars[i].u_px, detection.stars[i].v_px) - centre).norm());
    }
  }
  if (detected.size() < 10) return;
  std::sort(detected.begin(), detected.end());
  const double detected_radius = detected[static_cast<size_t>(kHeldFraction * (detected.size() - 1))];
  if (radius >= detected_radius / kGrowth) return;
  // The reference magnitude limit as the rounds take it (only for frames that grow: it costs
  // a predicted map).
  PredictedMapOptions map_options = fine_options;
  if (!std::isfinite(map_options.mag_max)) {
    int usable = 0;
    for (char u : field.usable) usable += u;
    const PredictedMap first = PredictStarMap(catalog, world, result->intrinsics, result->cam_from_world, map_options);
    map_options.mag_max = ReferenceMagLimit(first, usable, 2.0 * options.reference_density_factor);
  }
  CameraFitOptions fit_options;
  fit_options.calibration = options.calibration;
  // The terms by the calibration's automatic rule (the field and the star count) at each step;
  // the BIC choice (five held fits) only when the automatic set is not a lens's there.
  fit_options.choose_distortion = false;
  while (radius < frame_radius) {
    radius = std::min(frame_radius, radius * kGrowth);
    PredictedMap map = PredictStarMap(catalog, world, result->intrinsics, result->cam_from_world, map_options);
    std::vector<PredictedStar> inside;
    for (const PredictedStar& p : map.stars) {
      if ((p.uv_px - centre).norm() <= radius) inside.push_back(p);
    }
    map.stars = std::move(inside);
    const std::vector<CatalogMatch> matches = MatchToPrediction(detection, field.usable, map, *gate_px);
    if (matches.size() < 10) return;
    CalibrationProblem problem = MakeCalibrationProblem(detection, map, matches, *result, world.observed(),
                                                        result->hints.pixel_um.value_or(0.0));
    problem.directions_in_icrs = !world.horizontal();
    CameraFit fit = FitCamera(problem, result->plane_correction, fit_options);
    if (fit.calibration.summary.success && !ImplausibleDistortion(fit.calibration.intrinsics).empty()) {
      CameraFitOptions choose = fit_options;
      choose.choose_distortion = true;
      fit = FitCamera(problem, result->plane_correction, choose);
    }
    if (!fit.calibration.summary.success || !ImplausibleDistortion(fit.calibration.intrinsics).empty()) return;
    result->plane_correction = fit.plane_correction;
    result->intrinsics = fit.calibration.intrinsics;
    result->cam_from_world = fit.calibration.cam_from_enu;
    *gate_px = std::max(options.refined_gate_px, 5.0 * fit.calibration.summary.rms_residual_px);
  }
}

// The refraction scale of an assumed weather (solve.h RefractionEstimate), fitted to the final
// matches after the rounds: the scale from three held fits (camera_fit.h FitRefractionScale),
// then the frame with the weather it gives, the directions from it (ERFA, not the linear
// model), and one last FitCamera whose covariance carries the scale's uncertainty. *world
// becomes that frame; result->hints.weather the weather used.
void FitAssumedRefraction(const DetectionResult& detection,
                          const PredictedMap& map,
                          const std::vector<CatalogMatch>& matches,
                          const Catalog& catalog,
                          CameraFitOptions fit_options,
                          SkyFrame* world,
                          SolveResult* result) {
  RefractionEstimate& estimate = result->refraction;
  const ObservedFrame& frame = *world->observed();
  // The refraction rates: d direction / d scale, from ERFA at 1.1 x the pressure.
  constexpr double kRateStep = 0.1;
  Weather more = frame.weather();
  more.pressure_hpa *= 1.0 + kRateStep;
  const ObservedFrame frame_more(frame.site(), frame.time(), more, frame.earth_orientation());
  CalibrationProblem problem = MakeCalibrationProblem(detection, map, matches, *result, &frame,
                                                      result->hints.pixel_um.value_or(0.0));
  std::vector<Star> stars;
  std::vector<Eigen::Vector3d> rates;
  for (const CatalogMatch& m : matches) {
    stars.push_back(catalog[map.stars[m.predicted_index].catalog_index]);
  }
  for (size_t i = 0; i < stars.size(); ++i) {
    problem.stars[i].dir_in_enu = frame.ObservedDirInEnu(stars[i]);
    rates.push_back((frame_more.ObservedDirInEnu(stars[i]) - problem.stars[i].dir_in_enu) / kRateStep);
  }
  const RefractionScaleFit fit =
      FitRefractionScale(problem, rates, result->calibration, fit_options.calibration, estimate.scale_sigma);
  if (!fit.measured) {
    estimate.message = "refraction scale not fitted: " + fit.message;
    return;
  }
  estimate.stars_scale = fit.data_scale;
  estimate.stars_sigma = fit.data_sigma;
  Weather used = frame.weather();
  used.pressure_hpa *= fit.scale;
  const ObservedFrame frame_used(frame.site(), frame.time(), used, frame.earth_orientation());
  for (size_t i = 0; i < stars.size(); ++i) problem.stars[i].dir_in_enu = frame_used.ObservedDirInEnu(stars[i]);
  problem.frame = &frame_used;
  // The whole fit again at the scale, the model choice included (a refraction scale that is
  // off looks like radial distortion to it), with the scale's uncertainty in the covariance.
  fit_options.refraction_rates = &rates;
  fit_options.refraction_scale_sigma = fit.sigma;
  CameraFit fitted = FitCamera(problem, result->plane_correction, fit_options);
  if (!fitted.calibration.summary.success) {
    estimate.message = "refraction scale not used: the calibration at scale " +
                       std::to_string(fit.scale) + " failed";
    return;
  }
  estimate.scale_fitted = true;
  estimate.scale = fit.scale;
  estimate.scale_sigma = fit.sigma;
  result->intrinsics = fitted.calibration.intrinsics;
  result->cam_from_world = fitted.calibration.cam_from_enu;
  result->calibration = std::move(fitted.calibration);
  result->hints.weather = used;
  *world = SkyFrame(frame_used);
}

}  // namespace

void RefineSolution(const ObservedField& field,
                    SkyFrame* world_ptr,
                    const Catalog& catalog,
                    const SolveOptions& options,
                    SolveResult* result) {
  const DetectionResult& detection = *field.detection;
  const SolveHints& hints = result->hints;
  const SkyFrame& world = *world_ptr;
  PredictedMapOptions fine_options;
  fine_options.margin_deg = 0.01;
  fine_options.mag_max = options.reference_mag_max;
  std::vector<CatalogMatch> matches;
  PredictedMap fine_map;
  double gate_px = std::max(options.rematch_gate_px, 5.0 * result->identification.rms_residual_px);
  int rounds = options.calibrate ? 2 : 1;
  // The calibration options; after the first fit the distortion terms may be narrowed to those
  // the stars support (FitCamera's model choice), and later fits keep that choice.
  CameraFitOptions fit_options;
  fit_options.calibration = options.calibration;
  CalibrationResult fullest;  // the first round's fullest fit when its model choice narrowed
  std::string model_choice;
  if (options.calibrate) GrowFromCentre(field, world, catalog, options, fine_options, &gate_px, result);
  for (int round = 0; round < rounds; ++round) {
    fine_map = PredictStarMap(catalog, world, result->intrinsics, result->cam_from_world, fine_options);
    if (!std::isfinite(options.reference_mag_max)) {
      // The limit from the first refined map, kept for the later rounds. Twice the
      // verification's factor: the re-match's 1.5-3 px gate is hardly diluted, and at 1x it
      // lost 1-5 genuine faint matches on the real frames (tetra3: 122 -> 117 of 139).
      if (round == 0) {
        int usable = 0;
        for (char u : field.usable) usable += u;
        fine_options.mag_max = ReferenceMagLimit(fine_map, usable, 2.0 * options.reference_density_factor);
      }
      LimitPredictedMap(fine_options.mag_max, &fine_map);
    }
    std::vector<CatalogMatch> round_matches = MatchToPrediction(detection, field.usable, fine_map, gate_px);
    if (round > 0 && SameMatches(round_matches, matches)) break;
    matches = std::move(round_matches);
    if (!options.calibrate) break;
    CalibrationProblem problem = MakeCalibrationProblem(detection, fine_map, matches, *result,
                                                        world.observed(), hints.pixel_um.value_or(0.0));
    problem.directions_in_icrs = !world.horizontal();
    // The whole fit (calibrate/camera_fit.h): calibration, the distortion model choice in the
    // first round, the plane-correction turns of an ICRS world.
    CameraFit fit;
    std::string projection_choice;
    if (round == 0 && IsFisheye(result->intrinsics.projection) && !hints.projection) {
      // A fisheye nobody named (hinted_source.cc took equisolid to identify it): its projection
      // chosen by the stars (calibrate/projection_choice.h), among the fisheye projections.
      ProjectionChoiceOptions choice_options;
      choice_options.fit = fit_options;
      choice_options.candidates = {Projection::kEquidistant, Projection::kEquisolid,
                                   Projection::kStereographic, Projection::kOrthographic};
      ProjectionChoice choice = FitCameraChoosingProjection(problem, result->plane_correction, choice_options);
      projection_choice = choice.explanation;
      fit = std::move(choice.fit);
    } else {
      fit = FitCamera(problem, result->plane_correction, fit_options);
    }
    if (!fit.distortion_tested && fit_options.calibration.auto_params && fit.calibration.summary.success &&
        !ImplausibleDistortion(fit.calibration.intrinsics).empty()) {
      // The set the first round kept on its fewer matches is not a lens's on these (a meteor
      // lens's k3 folded in the corners, where there are no stars): choose again, the sets
      // that are not a lens's excluded (camera_fit.h ChooseSupportedDistortion).
      CameraFitOptions again = fit_options;
      again.choose_distortion = true;
      fit = FitCamera(problem, result->plane_correction, again);
      // The matches were made through the implausible model: one more round through this one.
      if (round == rounds - 1) ++rounds;
    }
    CalibrationResult calibration = std::move(fit.calibration);
    result->plane_correction = fit.plane_correction;
    if (fit.distortion_tested) {
      fit_options.choose_distortion = false;
      model_choice = fit.model_choice;
      if (fit.distortion_narrowed) {
        fit_options.calibration.auto_params = false;
        fit_options.calibration.params = fit.chosen_params;
        fullest = std::move(fit.fullest);
        fit_options.earlier_fullest = &fullest;
      }
    } else if (calibration.summary.success && !model_choice.empty()) {
      calibration.summary.param_choice += "; " + model_choice;
    }
    if (!projection_choice.empty()) {
      model_choice = projection_choice + (model_choice.empty() ? "" : "; " + model_choice);
      if (calibration.summary.success) calibration.summary.param_choice += "; " + projection_choice;
    }
    if (!calibration.summary.success) {
      result->calibration = std::move(calibration);
      result->calibrated = false;
      break;
    }
    result->intrinsics = calibration.intrinsics;
    result->cam_from_world = calibration.cam_from_enu;
    result->calibration = std::move(calibration);
    result->calibrated = true;
    gate_px = std::max(options.refined_gate_px, 5.0 * result->calibration.summary.rms_residual_px);
  }

  if (result->calibrated && result->refraction.assumed && world.horizontal() &&
      world.observed()->weather().RefractionOn()) {
    // As the first round's fit: the parameters automatic when they were, the model chosen again.
    CameraFitOptions first_options;
    first_options.calibration = options.calibration;
    FitAssumedRefraction(detection, fine_map, matches, catalog, first_options, world_ptr, result);
  }

  // The identified stars through the final camera.
  double sum_sq = 0;
  int n_used = 0;
  result->stars.clear();
  for (size_t k = 0; k < matches.size(); ++k) {
    const CatalogMatch& m = matches[k];
    const PredictedStar& p = fine_map.stars[m.predicted_index];
    SolvedStar s;
    if (result->calibrated) {
      const CalibrationStarResidual& r = result->calibration.residuals[k];
      s = MakeSolvedStar(detection, m.detection_index, p, r.predicted_uv_px);
      s.outlier = !r.used;
      for (const CalibrationOutlier& o : result->calibration.outliers) {
        if (o.star_index == static_cast<int>(k)) s.outlier_reason = o.reason;
      }
      // What detection knew about the centroid, the usual cause (a clipped core is centred on
      // its plateau, a deblended peak shares its light with a neighbour).
      if (s.outlier) {
        if (s.detection_flags & kDetectSaturated) s.outlier_reason += "; detection: saturated core";
        if (s.detection_flags & kDetectBlended) s.outlier_reason += "; detection: deblended from a neighbour";
      }
    } else {
      s = MakeSolvedStar(detection, m.detection_index, p, p.uv_px);
    }
    if (!s.outlier) {
      sum_sq += s.residual_px * s.residual_px;
      ++n_used;
    }
    result->stars.push_back(std::move(s));
  }
  result->summary.identified = n_used;
  result->summary.reference_in_image = static_cast<int>(fine_map.summary.in_image);
  result->summary.rms_residual_px = n_used == 0 ? 0 : std::sqrt(sum_sq / n_used);
}

void FinishAttitude(const SkyFrame& world, SolveResult* result) {
  const Eigen::Vector3d boresight_in_world =
      result->cam_from_world.conjugate() * Eigen::Vector3d::UnitZ();
  const RaDec ra_dec = world.ToIcrs(boresight_in_world);
  result->boresight_ra_rad = ra_dec.ra_rad;
  result->boresight_dec_rad = ra_dec.dec_rad;
  result->has_horizontal = world.horizontal();
  if (!world.horizontal()) {
    result->cam_from_icrs = result->cam_from_world;
    return;
  }
  result->cam_from_enu = result->cam_from_world;
  const AzEl az_el = AzElFromEnu(boresight_in_world);
  result->boresight_az_rad = az_el.az_rad;
  result->boresight_el_rad = az_el.el_rad;
  if (result->calibrated && result->calibration.has_cam_from_icrs) {
    result->cam_from_icrs = result->calibration.cam_from_icrs;
    return;
  }
  const LocalRotation local = world.observed()->EnuFromIcrsRotationNear(
      ra_dec.ra_rad, ra_dec.dec_rad, result->intrinsics.HalfDiagonalFovRad());
  result->cam_from_icrs =
      (result->cam_from_enu * Eigen::Quaterniond(local.enu_from_icrs)).normalized();
}

}  // namespace skyreg
