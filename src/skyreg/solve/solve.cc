#include "skyreg/solve/solve.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include <Eigen/QR>

#include "skyreg/camera/pointing.h"
#include "skyreg/solve/blind_source.h"
#include "skyreg/solve/solve_options_table.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {

void SolveOptions::Check() const {
  detection.Check();
  // Every option of the table against its range (solve_options_table.h), then what relates two.
  for (const SolveOptionField& f : SolveOptionTable()) CheckOptionValue(f, f.get(*this), f.name);
  SKYREG_REQUIRE(fov_max_deg == 0 || fov_min_deg <= fov_max_deg,
                 "field-of-view range must be 0 <= min <= max <= 180 deg (0 = the index's), got "
                     << fov_min_deg << ".." << fov_max_deg);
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

bool HintsAllowHintedSolve(const SolveHints& hints) {
  const bool horizontal = hints.site.has_value() && hints.time.has_value();
  const bool pointing = hints.equatorial.has_value() || (hints.mount.has_value() && horizontal);
  return pointing && hints.focal_mm.has_value() && *hints.focal_mm > 0 &&
         hints.pixel_um.has_value() && *hints.pixel_um > 0;
}

void RequireCompleteHints(const SolveHints& hints) {
  SKYREG_REQUIRE(hints.mount.has_value() || hints.equatorial.has_value(),
                 "no pointing: give --pointing-azel AZ,EL,ROLL or --pointing-radec RA,DEC,ROLL "
                 "(FITS OBJCTAZ/OBJCTALT and OBJCTRA/OBJCTDEC absent), or solve blind (--blind)");
  if (hints.mount && !hints.equatorial) {
    SKYREG_REQUIRE(hints.site.has_value(),
                   "an az/el pointing needs the site: give --site LON,LAT,H (FITS "
                   "SITELONG/SITELAT/SITEELEV absent), or an RA/Dec pointing");
    SKYREG_REQUIRE(hints.time.has_value(),
                   "an az/el pointing needs the time: give --time ISO (FITS DATE-OBS absent), or "
                   "an RA/Dec pointing");
  }
  SKYREG_REQUIRE(hints.focal_mm.has_value() && *hints.focal_mm > 0,
                 "no focal length: give --focal-mm F (FITS FOCALLEN absent), or solve blind "
                 "(--blind)");
  SKYREG_REQUIRE(hints.pixel_um.has_value() && *hints.pixel_um > 0,
                 "no pixel size: give --pixel-um P (FITS XPIXSZ absent), or solve blind (--blind)");
}

Eigen::Quaterniond NominalCamFromEnu(const SolveHints& hints, const ObservedFrame& frame) {
  return NominalCamFromWorld(hints, SkyFrame(frame));
}

Eigen::Quaterniond NominalCamFromWorld(const SolveHints& hints, const SkyFrame& world) {
  if (world.horizontal() && hints.mount) return CamFromEnuFromMount(*hints.mount);
  SKYREG_REQUIRE(hints.equatorial.has_value(),
                 "an az/el pointing needs the site and the time (give --site and --time)");
  const Eigen::Quaterniond cam_from_icrs = CamFromIcrsFromEquatorial(*hints.equatorial);
  if (!world.horizontal()) return cam_from_icrs;
  const LocalRotation local = world.observed()->EnuFromIcrsRotationNear(
      hints.equatorial->ra_rad, hints.equatorial->dec_rad, 2.0 * kDegToRad);
  const Eigen::Quaterniond enu_from_icrs(local.enu_from_icrs);
  return (cam_from_icrs * enu_from_icrs.conjugate()).normalized();
}

double ReferenceMagLimit(const PredictedMap& map, int n_detected, double factor) {
  const double inf = std::numeric_limits<double>::infinity();
  if (!(factor > 0) || n_detected <= 0) return inf;
  std::vector<double> mags;
  for (const PredictedStar& p : map.stars) {
    if (p.in_image) mags.push_back(p.mag);
  }
  const size_t keep = static_cast<size_t>(std::ceil(factor * n_detected));
  if (mags.size() <= keep) return inf;
  std::nth_element(mags.begin(), mags.begin() + (keep - 1), mags.end());
  return mags[keep - 1];
}

void LimitPredictedMap(double mag_max, PredictedMap* map) {
  if (!std::isfinite(mag_max)) return;
  std::vector<PredictedStar> kept;
  size_t in_image = 0;
  for (PredictedStar& p : map->stars) {
    if (p.mag > mag_max) continue;
    in_image += p.in_image;
    kept.push_back(std::move(p));
  }
  map->stars = std::move(kept);
  map->summary.kept = map->stars.size();
  map->summary.in_image = in_image;
}

SkyFrame ChooseWorld(const SolveHints& hints) {
  if (hints.site && hints.time) {
    return SkyFrame(ObservedFrame(*hints.site, *hints.time, hints.weather, hints.earth_orientation));
  }
  return SkyFrame::Icrs(hints.time ? JulianEpochTt(*hints.time)
                                   : std::numeric_limits<double>::quiet_NaN());
}

ObservedField SelectObservedField(const DetectionResult& detection,
                                  int width,
                                  int height,
                                  const SolveOptions& options) {
  ObservedField field;
  field.detection = &detection;
  field.width = width;
  field.height = height;
  field.usable.assign(detection.stars.size(), 0);
  for (size_t i = 0; i < detection.stars.size(); ++i) {
    const DetectedStar& d = detection.stars[i];
    field.usable[i] = (d.flags & options.exclude_flags) == 0;
    if (!field.usable[i]) continue;
    if (options.max_observed_stars > 0 &&
        static_cast<int>(field.observed.size()) >= options.max_observed_stars) {
      continue;
    }
    field.observed.push_back(ObservedStar{Eigen::Vector2d(d.u_px, d.v_px), d.flux_adu});
    field.observed_to_detection.push_back(static_cast<int>(i));
  }
  return field;
}

FirstSolution HintedQuadSource::FindFirstSolution(const CandidateInput& in) {
  RequireCompleteHints(in.hints);
  const SolveOptions& options = in.options;
  FirstSolution first;
  Stopwatch stage;
  first.has_nominal = true;
  first.nominal_intrinsics =
      Intrinsics::FromNominal(*in.hints.focal_mm, *in.hints.pixel_um, in.field.width, in.field.height);
  first.nominal_cam_from_world = NominalCamFromWorld(in.hints, in.world);
  const double half_diagonal_rad = first.nominal_intrinsics.HalfDiagonalFovRad();
  PredictedMapOptions map_options;
  map_options.margin_deg = options.pointing_tolerance_deg +
                           options.focal_tolerance * half_diagonal_rad * kRadToDeg + 0.05;
  map_options.mag_max = options.reference_mag_max;
  first.reference = PredictStarMap(in.catalog, in.world, first.nominal_intrinsics,
                                   first.nominal_cam_from_world, map_options);
  if (!std::isfinite(options.reference_mag_max)) {
    LimitPredictedMap(ReferenceMagLimit(first.reference, static_cast<int>(in.field.observed.size()),
                                        options.reference_density_factor),
                      &first.reference);
  }
  first.predict_ms = stage.ElapsedMs();
  if (first.reference.stars.size() < 4) {
    first.reason = "only " + std::to_string(first.reference.stars.size()) +
                   " catalogue stars in the predicted field (wrong pointing or catalogue too "
                   "shallow?)";
    return first;
  }
  std::vector<ReferenceStar> reference;
  reference.reserve(first.reference.stars.size());
  for (size_t i = 0; i < first.reference.stars.size(); ++i) {
    const PredictedStar& p = first.reference.stars[i];
    reference.push_back(ReferenceStar{p.uv_px, p.dir_in_cam, static_cast<int>(i), p.mag});
  }
  const Intrinsics& nominal = first.nominal_intrinsics;
  const NominalCamera camera{nominal.fx, nominal.fy, nominal.cx, nominal.cy, in.field.width,
                             in.field.height};
  stage.Restart();
  IdentifyOptions identify_options = options.identify;
  identify_options.pointing_tolerance_rad = options.pointing_tolerance_deg * kDegToRad;
  identify_options.focal_tolerance = options.focal_tolerance;
  identify_options.parity = options.parity;
  first.identification = IdentifyStars(in.field.observed, reference, camera, identify_options);
  first.identify_ms = stage.ElapsedMs();
  const IdentifyResult& id = first.identification;
  if (!id.identified) {
    first.reason = id.summary.reason;
    return first;
  }
  const Eigen::Quaterniond ref_cam_from_obs_cam(id.ref_cam_from_obs_cam);
  first.identified = true;
  first.reason = "identified";
  first.cam_from_world = (ref_cam_from_obs_cam.conjugate() * first.nominal_cam_from_world).normalized();
  first.intrinsics = nominal;
  first.intrinsics.fx = id.parity * id.scale * nominal.fx;
  first.intrinsics.fy = id.scale * nominal.fy;
  first.rms_residual_px = id.rms_residual_px;
  first.log_odds = id.final_pass.log_odds;
  first.n_matched = static_cast<int>(id.matches.size());
  return first;
}

std::unique_ptr<CandidateSource> DefaultCandidateSource(const SolveHints& hints,
                                                        const SolveOptions& options,
                                                        const Catalog& catalog) {
  if (options.mode == SolveMode::kHinted) {
    RequireCompleteHints(hints);
    return std::make_unique<HintedQuadSource>();
  }
  if (options.mode == SolveMode::kAuto && HintsAllowHintedSolve(hints)) {
    return std::make_unique<HintedQuadSource>();
  }
  // An az/el pointing without a site or time is a user's mistake, not a reason to go blind.
  if (options.mode == SolveMode::kAuto && hints.mount && !hints.equatorial &&
      !(hints.site && hints.time)) {
    RequireCompleteHints(hints);
  }
  return std::make_unique<BlindIndexSource>(DefaultIndexForThread(catalog));
}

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


// The problem's stars' directions with `correction` applied in the camera frame of
// cam_from_world (raw_dirs: their uncorrected world directions).
void ApplyPlaneCorrection(const PlaneCorrection& correction,
                          const Eigen::Quaterniond& cam_from_world,
                          const std::vector<Eigen::Vector3d>& raw_dirs,
                          CalibrationProblem* problem) {
  const Eigen::Quaterniond world_from_cam = cam_from_world.conjugate();
  for (size_t i = 0; i < raw_dirs.size(); ++i) {
    const Eigen::Vector3d d = cam_from_world * raw_dirs[i];
    const Eigen::Vector2d xy = correction.Apply(Eigen::Vector2d(d.x() / d.z(), d.y() / d.z()));
    problem->stars[i].dir_in_enu = (world_from_cam * Eigen::Vector3d(xy.x(), xy.y(), 1.0)).normalized();
  }
}

// Least squares update of the plane correction that takes the calibrated model's star
// positions to the measured ones (tangent-plane coordinates of the camera frame). Unknowns:
// the traceless symmetric stretch [[e1, e2], [e2, -e1]] (the isotropic scale is the focal
// length's, the antisymmetric part the roll's) and, with >= 60 stars and no tangential terms in
// the camera (whose p1, p2 with a tilt span every quadratic field), four second-order terms:
// the six coefficients less the two a camera tilt t = (a, b) gives (t + (a x^2 + b x y,
// a x y + b y^2), which the attitude and principal point fit), i.e. q1 (x^2, -x y),
// q2 (x y, -y^2), q3 (y^2 in x), q4 (x^2 in y).
// The step is the correction's part of one joint Gauss-Newton step in pixels with the
// calibration's own free parameters (the attitude's three angles and the solved intrinsics,
// linearised by forward differences) except the principal point, which the calibration holds
// with its prior (left free here, it trades with the quadratic terms through the distortion's
// gradient and the turns diverge). Fitted alone, the correction would take up a part of what
// the camera's terms fit, hand it back at the next calibration, and converge at about 0.5 a
// turn on a 10 deg field (orion_belt: 0.25, 0.08, 0.04, 0.02 ... px, 16 calibrations); jointly
// the second turn moves it by 0.001 px. Returns false when nothing was fitted.
bool UpdatePlaneCorrection(const CalibrationProblem& problem,
                           const CalibrationResult& c,
                           PlaneCorrection* correction,
                           double* change) {
  std::vector<int> stars;  // the used stars in front of the camera
  std::vector<Eigen::Vector2d> model;  // their tangent-plane positions under `c`
  for (const CalibrationStarResidual& r : c.residuals) {
    if (!r.used) continue;
    const Eigen::Vector3d q = c.cam_from_enu * problem.stars[r.star_index].dir_in_enu;
    if (!(q.z() > 0)) continue;
    stars.push_back(r.star_index);
    model.emplace_back(q.x() / q.z(), q.y() / q.z());
  }
  const int n = static_cast<int>(stars.size());
  if (n < 10) return false;
  IntrinsicsParamSet free_set = c.summary.solved;
  free_set.principal_point = false;
  const bool second_order = n >= 60 && !free_set.tangential;
  const int own = second_order ? 6 : 2;
  const int unknowns = own + 3 + free_set.NumFree();
  // The displacement of a tangent-plane point under the correction's unknowns `e`.
  auto displacement = [&](const Eigen::Vector2d& p, const Eigen::VectorXd& e) {
    const double x = p.x(), y = p.y();
    Eigen::Vector2d d(e(0) * x + e(1) * y, e(1) * x - e(0) * y);
    if (second_order) {
      d.x() += e(2) * x * x + e(3) * x * y + e(4) * y * y;
      d.y() += -e(2) * x * y - e(3) * y * y + e(5) * x * x;
    }
    return d;
  };
  // Predicted pixels of the stars for a camera, a turn of its attitude and correction
  // unknowns `e` applied to the model's tangent-plane points.
  auto predict = [&](const Intrinsics& k, const Eigen::Quaterniond& turn, const Eigen::VectorXd& e) {
    Eigen::VectorXd uv(2 * n);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d q = turn * c.cam_from_enu * problem.stars[stars[i]].dir_in_enu;
      const Eigen::Vector2d t = Eigen::Vector2d(q.x() / q.z(), q.y() / q.z()) + displacement(model[i], e);
      uv.segment<2>(2 * i) = k.ImgFromCam(Eigen::Vector3d(t.x(), t.y(), 1.0));
    }
    return uv;
  };
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(own);
  const Eigen::Quaterniond none = Eigen::Quaterniond::Identity();
  const Eigen::VectorXd base = predict(c.intrinsics, none, zero);
  Eigen::VectorXd target(2 * n);
  for (int i = 0; i < n; ++i) target.segment<2>(2 * i) = problem.stars[stars[i]].uv_px - base.segment<2>(2 * i);
  Eigen::MatrixXd design(2 * n, unknowns);
  for (int j = 0; j < own; ++j) {
    constexpr double kStep = 1e-7;  // tangent-plane units
    Eigen::VectorXd e = zero;
    e(j) = kStep;
    design.col(j) = (predict(c.intrinsics, none, e) - base) / kStep;
  }
  for (int axis = 0; axis < 3; ++axis) {
    constexpr double kAngleStep = 1e-7;  // rad
    const Eigen::Quaterniond turn(Eigen::AngleAxisd(kAngleStep, Eigen::Vector3d::Unit(axis)));
    design.col(own + axis) = (predict(c.intrinsics, turn, zero) - base) / kAngleStep;
  }
  std::vector<double> reduced(free_set.NumFree());
  free_set.Reduce(c.intrinsics, reduced.data());
  for (int p = 0; p < free_set.NumFree(); ++p) {
    std::vector<double> moved = reduced;
    const double h = 1e-6 * std::max(1.0, std::abs(reduced[p]));
    moved[p] += h;
    design.col(own + 3 + p) = (predict(free_set.Apply(moved.data(), c.intrinsics), none, zero) - base) / h;
  }
  if (!design.allFinite() || !target.allFinite()) return false;
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(design);
  if (qr.rank() < unknowns) return false;
  const Eigen::VectorXd e = qr.solve(target);
  PlaneCorrection step;
  step.linear << 1 + e(0), e(1), e(1), 1 - e(0);
  if (second_order) {
    // Rows: the x and y displacements; columns: x^2, x y, y^2.
    step.quadratic << e(2), e(3), e(4), e(5), -e(2), -e(3);
  }
  // Compose: new(p) = step(old(p)); to first order in the small terms the quadratic parts add.
  PlaneCorrection composed;
  composed.linear = step.linear * correction->linear;
  composed.quadratic = correction->quadratic + step.quadratic;
  *correction = composed;
  double worst = 0;
  for (const Eigen::Vector2d& p : model) worst = std::max(worst, (step.Apply(p) - p).norm());
  *change = worst;
  return true;
}

// The stars `fit` used, as a problem of their own (raw_dirs, when given, gets their
// uncorrected world directions from `all_raw_dirs`).
CalibrationProblem InliersOf(const CalibrationProblem& problem,
                             const CalibrationResult& fit,
                             const std::vector<Eigen::Vector3d>* all_raw_dirs = nullptr,
                             std::vector<Eigen::Vector3d>* raw_dirs = nullptr) {
  CalibrationProblem inliers = problem;
  inliers.stars.clear();
  if (raw_dirs != nullptr) raw_dirs->clear();
  for (const CalibrationStarResidual& r : fit.residuals) {
    if (!r.used) continue;
    inliers.stars.push_back(problem.stars[r.star_index]);
    if (raw_dirs != nullptr) raw_dirs->push_back((*all_raw_dirs)[r.star_index]);
  }
  return inliers;
}

// Starts `problem` from `fit`'s attitude and intrinsics, except the principal point, which
// stays the problem's (it is the centre of the principal-point prior).
void WarmStart(const CalibrationResult& fit, CalibrationProblem* problem) {
  const double cx = problem->intrinsics.cx, cy = problem->intrinsics.cy;
  problem->intrinsics = fit.intrinsics;
  problem->intrinsics.cx = cx;
  problem->intrinsics.cy = cy;
  problem->cam_from_enu = fit.cam_from_enu;
}

// Options for a fit to a held inlier set with the parameter set `params`: one plain solve, no
// rejection, no covariance (the intermediate fits of the model choice and of the plane
// correction; the result a caller reports always comes from a full Calibrate).
CalibrateOptions HeldFitOptions(const CalibrateOptions& options, const IntrinsicsParamSet& params) {
  CalibrateOptions o = options;
  o.auto_params = false;
  o.params = params;
  o.max_rejection_rounds = 0;
  o.max_rejection_stars = 0;
  o.compute_covariance = false;
  return o;
}

// The distortion terms the stars support (issue 11 section 5: a model that runs away where
// there are no stars). Candidates are the calibration's solved set and the nested sets that
// drop, in the calibration's own order of weakness, k3, then p1/p2, then k2, then k1; each is
// fitted to the same problem (dropped terms zero) and scored by the Bayesian information
// criterion over the stars the fullest fit used: BIC = RSS / s^2 + m ln(N), RSS the sum of
// squared residuals of those stars under the candidate, s^2 the fullest fit's per-axis
// variance (its chi^2 / dof), m the number of solved intrinsics and N = 2 x stars. The lowest
// BIC wins: a term stays when it lowers the RSS by more than ln(N) unit variances (about a
// 2.2-sigma coefficient at N = 140), so a coefficient the stars determine only weakly, whose
// polynomial would grow unchecked beyond the outermost star, is left out. Returns false when
// the solved set is kept (its explanation appended to *calibration's parameter choice); else
// *chosen is the better set and *chosen_fit its fit to *calibration's inliers, held (the
// caller's last full calibration reports it).
bool ChooseSupportedDistortion(const CalibrationProblem& problem,
                               const CalibrateOptions& options,
                               CalibrationResult* calibration,
                               IntrinsicsParamSet* chosen,
                               std::string* explanation,
                               CalibrationResult* chosen_fit) {
  const IntrinsicsParamSet full = calibration->summary.solved;
  if (full.radial_terms == 0 && !full.tangential) return false;
  // Every candidate is fitted to the fullest fit's inliers, held (no rejection of its own), so
  // the sets are compared on the same stars.
  const CalibrationProblem inliers = InliersOf(problem, *calibration);
  const int n_obs = 2 * static_cast<int>(inliers.stars.size());
  const int dof = calibration->summary.dof;
  if (dof <= 0 || inliers.stars.size() < 10) return false;
  double full_rss = 0;
  for (const CalibrationStarResidual& r : calibration->residuals) {
    if (r.used) full_rss += r.residual_px.squaredNorm();
  }
  const double variance = full_rss / dof;
  if (!(variance > 0)) return false;
  auto bic = [&](double rss, const IntrinsicsParamSet& set) {
    return rss / variance + set.NumFree() * std::log(static_cast<double>(n_obs));
  };
  std::ostringstream why;
  why.setf(std::ios::fixed);
  why.precision(1);
  double best_bic = bic(full_rss, full);
  why << "distortion by BIC: " << full.ToString() << " " << best_bic;
  IntrinsicsParamSet candidate = full;
  bool changed = false;
  while (candidate.radial_terms > 0 || candidate.tangential) {
    if (candidate.radial_terms == 3) {
      candidate.radial_terms = 2;
    } else if (candidate.tangential) {
      candidate.tangential = false;
    } else {
      --candidate.radial_terms;
    }
    CalibrationProblem reduced = inliers;
    WarmStart(*calibration, &reduced);
    if (candidate.radial_terms < 3) reduced.intrinsics.k3 = 0;
    if (candidate.radial_terms < 2) reduced.intrinsics.k2 = 0;
    if (candidate.radial_terms < 1) reduced.intrinsics.k1 = 0;
    if (!candidate.tangential) reduced.intrinsics.p1 = reduced.intrinsics.p2 = 0;
    CalibrationResult c = Calibrate(reduced, HeldFitOptions(options, candidate));
    if (!c.summary.success || c.summary.n_used != static_cast<int>(reduced.stars.size())) break;
    double rss = 0;
    for (const CalibrationStarResidual& r : c.residuals) rss += r.residual_px.squaredNorm();
    const double b = bic(rss, c.summary.solved);
    why << ", " << candidate.ToString() << " " << b;
    if (b < best_bic) {
      best_bic = b;
      *chosen = candidate;
      *chosen_fit = std::move(c);
      changed = true;
    }
  }
  if (!changed) {
    why << ": kept " << full.ToString();
    *explanation = why.str();
    calibration->summary.param_choice += "; " + *explanation;
    return false;
  }
  why << ": chose " << chosen->ToString();
  *explanation = why.str();
  return true;
}

}  // namespace

void RefineSolution(const ObservedField& field,
                    const SkyFrame& world,
                    const Catalog& catalog,
                    const SolveOptions& options,
                    SolveResult* result) {
  const DetectionResult& detection = *field.detection;
  const SolveHints& hints = result->hints;
  PredictedMapOptions fine_options;
  fine_options.margin_deg = 0.01;
  fine_options.mag_max = options.reference_mag_max;
  std::vector<CatalogMatch> matches;
  PredictedMap fine_map;
  double gate_px = std::max(options.rematch_gate_px, 5.0 * result->identification.rms_residual_px);
  const int rounds = options.calibrate ? 2 : 1;
  // The calibration options; after the first fit the distortion terms may be narrowed to those
  // the stars support (ChooseSupportedDistortion), and later fits keep that choice.
  CalibrateOptions calibrate_options = options.calibration;
  std::string model_choice;
  bool model_tested = false;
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
    CalibrationResult calibration;
    // An ICRS world leaves differential refraction and aberration to the model: their first
    // order is a traceless symmetric stretch of the tangent plane (the isotropic part is the
    // focal length's, the antisymmetric part the roll's), fitted here in turns with the
    // calibration until it stops changing (a stretch of 1e-4 moves a 2000 px corner 0.2 px).
    // The turns after the first full calibration fit its inliers, held (one plain solve each);
    // when the correction moved, a last full calibration (rejection, covariance) follows with it.
    const int affine_rounds = world.horizontal() ? 1 : 5;
    std::vector<Eigen::Vector3d> raw_dirs;
    for (const CalibrationStar& cs : problem.stars) raw_dirs.push_back(cs.dir_in_enu);
    if (!world.horizontal()) {
      ApplyPlaneCorrection(result->plane_correction, problem.cam_from_enu, raw_dirs, &problem);
    }
    calibration = Calibrate(problem, calibrate_options);
    // A narrower distortion model chosen here is fitted held below and reported by the last
    // full calibration.
    bool refit = false;
    CalibrationResult chosen_fit;
    if (calibration.summary.success && calibrate_options.auto_params && !model_tested) {
      model_tested = true;
      IntrinsicsParamSet chosen;
      if (ChooseSupportedDistortion(problem, calibrate_options, &calibration, &chosen,
                                    &model_choice, &chosen_fit)) {
        calibrate_options.auto_params = false;
        calibrate_options.params = chosen;
        refit = true;
      }
    } else if (calibration.summary.success && !model_choice.empty()) {
      calibration.summary.param_choice += "; " + model_choice;
    }
    if (calibration.summary.success && (refit || !world.horizontal())) {
      std::vector<Eigen::Vector3d> held_raw;
      CalibrationProblem held = InliersOf(problem, calibration, &raw_dirs, &held_raw);
      CalibrationResult fit;
      const CalibrationProblem* fitted_problem = &problem;
      const CalibrationResult* last = &calibration;
      if (refit) {
        fit = std::move(chosen_fit);
        fitted_problem = &held;
        last = &fit;
      }
      for (int a = 1; a < affine_rounds; ++a) {
        double change = 0;
        if (!UpdatePlaneCorrection(*fitted_problem, *last, &result->plane_correction, &change)) break;
        if (change * std::abs(last->intrinsics.fx) < 2e-3) break;  // < 0.002 px anywhere
        WarmStart(*last, &held);
        const IntrinsicsParamSet solved = last->summary.solved;
        ApplyPlaneCorrection(result->plane_correction, held.cam_from_enu, held_raw, &held);
        fit = Calibrate(held, HeldFitOptions(calibrate_options, solved));
        refit = true;
        if (!fit.summary.success) break;
        fitted_problem = &held;
        last = &fit;
      }
      if (refit) {
        WarmStart(*last, &problem);
        if (!world.horizontal()) {
          ApplyPlaneCorrection(result->plane_correction, problem.cam_from_enu, raw_dirs, &problem);
        }
        calibration = Calibrate(problem, calibrate_options);
        if (calibration.summary.success) calibration.summary.param_choice += "; " + model_choice;
      }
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

SolveResult SolveDetections(const DetectionResult& detection,
                            int width,
                            int height,
                            const SolveHints& hints,
                            const Catalog& catalog,
                            const SolveOptions& options,
                            CandidateSource* source) {
  Stopwatch total;
  options.Check();
  std::unique_ptr<CandidateSource> default_source;
  if (source == nullptr) {
    default_source = DefaultCandidateSource(hints, options, catalog);
    source = default_source.get();
  }
  SolveResult result;
  result.hints = hints;
  result.method = std::string(source->name());
  result.detection = detection;
  result.timings.detect_ms = detection.summary.time_total_ms;
  result.summary.detected = static_cast<int>(detection.stars.size());
  auto finish = [&](std::string reason) {
    result.summary.reason = std::move(reason);
    result.timings.total_ms = total.ElapsedMs() + result.timings.detect_ms;
    return result;
  };

  // 1-2. The observed field and the world.
  const ObservedField field = SelectObservedField(result.detection, width, height, options);
  const SkyFrame world = ChooseWorld(hints);
  result.world_frame = std::string(world.name());
  if (world.horizontal()) {
    result.warnings = world.observed()->warnings();
  } else if (hints.time) {
    result.warnings = TimeScaleWarnings(*hints.time);
  }
  result.summary.used = static_cast<int>(field.observed.size());
  if (field.observed.size() < 4) {
    return finish(field.observed.empty()
                      ? "no stars detected" + (detection.summary.message.empty()
                                                   ? std::string()
                                                   : ": " + detection.summary.message)
                      : "only " + std::to_string(field.observed.size()) +
                            " usable stars detected (at least 4 are needed)");
  }

  // 3. The first camera.
  FirstSolution first = source->FindFirstSolution(CandidateInput{field, hints, world, catalog, options});
  result.has_nominal = first.has_nominal;
  result.nominal_intrinsics = first.nominal_intrinsics;
  result.nominal_cam_from_world = first.nominal_cam_from_world;
  result.reference = std::move(first.reference);
  result.identification = std::move(first.identification);
  result.timings.predict_ms = first.predict_ms;
  result.timings.identify_ms = first.identify_ms;
  result.summary.reference = static_cast<int>(result.reference.stars.size());
  result.summary.reference_in_image = static_cast<int>(result.reference.summary.in_image);
  if (!first.identified) return finish(first.reason);
  result.cam_from_world = first.cam_from_world;
  result.intrinsics = first.intrinsics;
  if (result.identification.rms_residual_px == 0) {
    result.identification.rms_residual_px = first.rms_residual_px;
  }

  // 4-5. Refinement and the attitude.
  Stopwatch stage;
  RefineSolution(field, world, catalog, options, &result);
  if (result.calibrated) {
    result.predicted_error =
        PredictedPixelSigmas(result.calibration, CentreAndCornerPixels(width, height));
  }
  result.timings.calibrate_ms = stage.ElapsedMs();
  FinishAttitude(world, &result);
  std::sort(result.stars.begin(), result.stars.end(), [](const SolvedStar& a, const SolvedStar& b) {
    return a.detection_index < b.detection_index;
  });
  result.solved = true;
  result.summary.solved = true;
  return finish("solved");
}

SolveResult SolveImage(const Image& image,
                       const SolveHints& hints,
                       const Catalog& catalog,
                       const SolveOptions& options,
                       CandidateSource* source) {
  options.Check();
  std::unique_ptr<CandidateSource> default_source;
  if (source == nullptr) {
    default_source = DefaultCandidateSource(hints, options, catalog);
    source = default_source.get();
  }
  const DetectionResult detection = DetectStars(image, options.detection);
  return SolveDetections(detection, image.width, image.height, hints, catalog, options, source);
}

}  // namespace skyreg
