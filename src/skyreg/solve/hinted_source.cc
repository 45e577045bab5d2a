// The paper's candidate source (stages.h stage 3): the reference map predicted with the nominal
// camera at the reported pointing, quadrilaterals, SVD, chance test (identify/).
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "skyreg/camera/pointing.h"
#include "skyreg/solve/solve.h"
#include "skyreg/solve/sub_image.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {

// A window of the hinted search allows this fraction of the field's half diagonal of pointing
// error (the quads identified a 0.85 x 0.64 deg field at 0.5 deg, 0.95 of its half diagonal,
// and failed at 1 deg).
constexpr double kWindowToleranceOfHalfDiagonal = 0.6;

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
    std::string why_absent = "FITS DATE-OBS absent";
    for (const std::string& w : hints.warnings) {
      if (w.find("TIMESYS") != std::string::npos) why_absent = w;  // the header's time unusable
    }
    SKYREG_REQUIRE(hints.time.has_value(), "an az/el pointing needs the time: give --time ISO ("
                                               << why_absent << "), or an RA/Dec pointing");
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
  return CamFromWorldFromIcrs(world,
                              CamFromIcrsFromEquatorial(*hints.equatorial),
                              hints.equatorial->ra_rad,
                              hints.equatorial->dec_rad,
                              2.0 * kDegToRad);
}

namespace {

// The camera identify/ found from `nominal`: its focal lengths times the scale found, fx's sign
// the parity found, nothing else changed (a pinhole's distortion terms, a fisheye's projection).
Intrinsics IdentifiedCamera(const Intrinsics& nominal, const IdentifyResult& id) {
  Intrinsics found = nominal;
  found.fx = id.parity * id.scale * nominal.fx;
  found.fy = id.scale * nominal.fy;
  return found;
}

// A fisheye's hinted identification (issue 20 section 2), a sub-image of the frame (sub_image.h):
// the quads, the rotation and the matching of identify/ are perspective, and over a fisheye's
// field the image is far from one (a gnomonic map does not even reach 90 deg). Near the axis it
// nearly is: the observed stars within kVirtualHalfFieldRad of the nominal axis (through the
// nominal fisheye's CamFromImg) and the predicted ones there (their nominal-camera directions)
// are put on a virtual pinhole of the same focal length and principal point, and identified
// there. The result is carried back to the caller's stars and the fisheye image through the
// identified cameras (the focal scale found applies to the fisheye's focal length); the
// solve's refinement then grows the fit outwards to the image circle (refine.cc GrowFromCentre).
constexpr double kVirtualHalfFieldRad = 50.0 * kDegToRad;

IdentifyResult IdentifyThroughVirtualPinhole(const std::vector<ObservedStar>& observed,
                                             const PredictedMap& map,
                                             const Intrinsics& nominal,
                                             const IdentifyOptions& options) {
  const double f = std::abs(nominal.fy);
  const double half_px = f * std::tan(kVirtualHalfFieldRad);
  const int size = 2 * static_cast<int>(std::ceil(half_px)) + 1;
  const NominalCamera virtual_camera{f, f, 0.5 * (size - 1), 0.5 * (size - 1), size, size};
  auto to_virtual = [&](const Eigen::Vector3d& dir) {
    return Eigen::Vector2d(virtual_camera.fx_px * dir.x() / dir.z() + virtual_camera.cx_px,
                           virtual_camera.fy_px * dir.y() / dir.z() + virtual_camera.cy_px);
  };
  const double cos_limit = std::cos(kVirtualHalfFieldRad);
  SubImage sub;
  std::vector<ObservedStar> near_obs;
  for (size_t i = 0; i < observed.size(); ++i) {
    const Eigen::Vector3d d = nominal.CamFromImg(observed[i].uv_px).normalized();
    if (!d.allFinite() || d.z() < cos_limit) continue;
    near_obs.push_back(ObservedStar{to_virtual(d), observed[i].flux});
    sub.observed_in_frame.push_back(static_cast<int>(i));
  }
  // The reference stars out to the field plus the pointing tolerance (the true axis may be
  // that far from the nominal one).
  const double cos_ref = std::cos(std::min(0.5 * kPi - 0.05, kVirtualHalfFieldRad + options.pointing_tolerance_rad));
  std::vector<ReferenceStar> near_ref;
  for (size_t i = 0; i < map.stars.size(); ++i) {
    const Eigen::Vector3d d = map.stars[i].dir_in_cam.normalized();
    if (d.z() < cos_ref) continue;
    near_ref.push_back(ReferenceStar{to_virtual(d), d, static_cast<int>(i), map.stars[i].mag});
    sub.reference_in_frame.push_back(static_cast<int>(i));
  }
  IdentifyResult id = IdentifyStars(near_obs, near_ref, virtual_camera, options);
  if (!id.identified) {
    id.summary.reason += " (fisheye: identified on a virtual pinhole of the stars within " +
                         std::to_string(static_cast<int>(kVirtualHalfFieldRad * kRadToDeg)) +
                         " deg of the nominal axis)";
    return id;
  }
  // A virtual pixel's ray through the identified virtual pinhole, then the fisheye image's
  // pixel of that ray through the identified fisheye.
  Intrinsics virtual_pinhole;
  virtual_pinhole.width = virtual_pinhole.height = size;
  virtual_pinhole.fx = virtual_pinhole.fy = f;
  virtual_pinhole.cx = virtual_pinhole.cy = 0.5 * (size - 1);
  const Intrinsics virtual_found = IdentifiedCamera(virtual_pinhole, id);
  const Intrinsics found = IdentifiedCamera(nominal, id);
  MapIdentificationToFrame(sub, observed, [&](const Eigen::Vector2d& uv) {
    return found.ImgFromCam(virtual_found.CamFromImg(uv));
  }, &id);
  return id;
}

// One identification with the nominal camera at the attitude `cam_from_world` (the hint's, or
// a window of it), allowing `tolerance_deg` of pointing error and requiring `log_odds_bump`
// more evidence than the options' threshold (the look-elsewhere cost of several windows).
void IdentifyAt(const CandidateInput& in, const Eigen::Quaterniond& cam_from_world, double tolerance_deg,
                double log_odds_bump, FirstSolution* first) {
  const SolveOptions& options = in.options;
  const Intrinsics& nominal = first->nominal_intrinsics;
  Stopwatch stage;
  const double half_diagonal_rad = nominal.HalfDiagonalFovRad();
  PredictedMapOptions map_options;
  map_options.margin_deg = tolerance_deg + options.focal_tolerance * half_diagonal_rad * kRadToDeg + 0.05;
  map_options.mag_max = options.reference_mag_max;
  if (std::isfinite(options.reference_mag_max)) {
    first->reference = PredictStarMap(in.catalog, in.world, nominal, cam_from_world, map_options);
  } else {
    // The whole catalogue's map limited to the reference density, from trial maps (stages.h).
    WholeCatalogueMagLimit(
        in.catalog.Info().mag_max,
        [&](double mag_max) {
          map_options.mag_max = mag_max;
          return PredictStarMap(in.catalog, in.world, nominal, cam_from_world, map_options);
        },
        static_cast<int>(in.field.observed.size()), options.reference_density_factor, &first->reference);
  }
  first->predict_ms += stage.ElapsedMs();
  if (first->reference.stars.size() < 4) {
    first->reason = "only " + std::to_string(first->reference.stars.size()) +
                    " catalogue stars in the predicted field (wrong pointing or catalogue too "
                    "shallow?)";
    return;
  }
  stage.Restart();
  IdentifyOptions identify_options = options.identify;
  identify_options.pointing_tolerance_rad = tolerance_deg * kDegToRad;
  identify_options.focal_tolerance = options.focal_tolerance;
  identify_options.parity = options.parity;
  identify_options.log_odds_threshold += log_odds_bump;
  if (IsFisheye(nominal.projection)) {
    first->identification = IdentifyThroughVirtualPinhole(in.field.observed, first->reference, nominal,
                                                          identify_options);
  } else {
    std::vector<ReferenceStar> reference;
    reference.reserve(first->reference.stars.size());
    for (size_t i = 0; i < first->reference.stars.size(); ++i) {
      const PredictedStar& p = first->reference.stars[i];
      reference.push_back(ReferenceStar{p.uv_px, p.dir_in_cam, static_cast<int>(i), p.mag});
    }
    const NominalCamera camera{nominal.fx, nominal.fy, nominal.cx, nominal.cy, in.field.width,
                               in.field.height};
    first->identification = IdentifyStars(in.field.observed, reference, camera, identify_options);
  }
  first->identify_ms += stage.ElapsedMs();
  const IdentifyResult& id = first->identification;
  if (!id.identified) {
    first->reason = id.summary.reason;
    return;
  }
  const Eigen::Quaterniond ref_cam_from_obs_cam(id.ref_cam_from_obs_cam);
  first->identified = true;
  first->reason = "identified";
  first->cam_from_world = (ref_cam_from_obs_cam.conjugate() * cam_from_world).normalized();
  first->intrinsics = IdentifiedCamera(nominal, id);
  first->distortion_fitted = false;  // a pinhole with a focal scale: the nominal's terms, none fitted
  first->rms_residual_px = id.rms_residual_px;
  first->log_odds = id.final_pass.log_odds;
  first->n_matched = static_cast<int>(id.matches.size());
}

// The first solution with the nominal camera of `projection`: the reference map, then the
// quads (perspective) or the virtual pinhole (a fisheye).
//
// A pointing tolerance much larger than the field (a 0.85 deg field with the default 1 deg)
// predicts a reference map many fields wide whose brightest stars, the ones the quads are made
// of, mostly lie outside the image: the quads then find nothing (tried: 1,591 hypotheses, none
// verified, where a 0.5 deg tolerance identifies 35 of 37 stars). Where the first attempt fails
// so, the tolerance's disc is searched in windows: attitudes offset from the hint on a square
// grid, spiralling out, each allowing the window's own tolerance (a fraction of the field) and
// needing ln(windows) more log-odds, the look-elsewhere cost of the extra tries.
FirstSolution IdentifyWithProjection(const CandidateInput& in, Projection projection) {
  const SolveOptions& options = in.options;
  FirstSolution first;
  first.has_nominal = true;
  first.nominal_intrinsics =
      Intrinsics::FromNominal(*in.hints.focal_mm, *in.hints.pixel_um, in.field.width, in.field.height);
  first.nominal_intrinsics.projection = projection;
  ApplyImageCircle(in.field, &first.nominal_intrinsics);
  first.nominal_cam_from_world = NominalCamFromWorld(in.hints, in.world);
  IdentifyAt(in, first.nominal_cam_from_world, options.pointing_tolerance_deg, 0.0, &first);
  const double window_deg = kWindowToleranceOfHalfDiagonal * first.nominal_intrinsics.HalfDiagonalFovRad() * kRadToDeg;
  if (first.identified || IsFisheye(projection) || options.pointing_tolerance_deg <= 1.5 * window_deg) {
    return first;
  }
  // The windows: grid spacing 1.3 window tolerances (discs of that radius cover the plane at a
  // spacing up to sqrt(2) of it), offsets within the tolerance plus half a spacing, nearest
  // the hint first.
  const double spacing_deg = 1.3 * window_deg;
  const double reach_deg = options.pointing_tolerance_deg + 0.5 * spacing_deg;
  const int n = static_cast<int>(std::ceil(reach_deg / spacing_deg));
  std::vector<Eigen::Vector2d> offsets;
  for (int i = -n; i <= n; ++i) {
    for (int j = -n; j <= n; ++j) {
      const Eigen::Vector2d o(i * spacing_deg, j * spacing_deg);
      if (o.norm() <= reach_deg) offsets.push_back(o);  // the hint itself first, at the window's tolerance
    }
  }
  std::stable_sort(offsets.begin(), offsets.end(),
                   [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.norm() < b.norm(); });
  const double bump = std::log(static_cast<double>(offsets.size() + 1));
  const std::string first_reason = first.reason;
  for (const Eigen::Vector2d& o : offsets) {
    // The camera turned by the offset about its own y (x offset) and x (y offset) axes.
    const Eigen::Quaterniond turn = Eigen::AngleAxisd(o.x() * kDegToRad, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(-o.y() * kDegToRad, Eigen::Vector3d::UnitX());
    // A fresh solution with the nominal camera and the time spent so far (IdentifyAt fills
    // the rest), not a copy of `first` with its reference map.
    FirstSolution window;
    window.has_nominal = true;
    window.nominal_intrinsics = first.nominal_intrinsics;
    window.nominal_cam_from_world = first.nominal_cam_from_world;
    window.predict_ms = first.predict_ms;
    window.identify_ms = first.identify_ms;
    IdentifyAt(in, (turn * first.nominal_cam_from_world).normalized(), window_deg, bump, &window);
    if (window.identified) return window;
    first.predict_ms = window.predict_ms;
    first.identify_ms = window.identify_ms;
  }
  std::ostringstream why;
  why.setf(std::ios::fixed);
  why.precision(2);
  why << first_reason << "; nor in " << offsets.size() << " windows of the pointing tolerance (each "
      << window_deg << " deg, log-odds threshold + " << bump << ")";
  first.reason = why.str();
  return first;
}

}  // namespace

FirstSolution HintedQuadSource::FindFirstSolution(const CandidateInput& in) {
  RequireCompleteHints(in.hints);
  if (in.hints.projection) return IdentifyWithProjection(in, *in.hints.projection);
  FirstSolution first = IdentifyWithProjection(in, Projection::kPerspective);
  // No projection given and the perspective identification failed on a lens this wide: a
  // fisheye is likelier than not (an all-sky camera's 1.7 mm lens gives a pinhole half diagonal
  // of 64 deg, a full-frame 15 mm fisheye 55, a 3.5 mm meteor lens, which perspective holds,
  // 42). Near the axis the fisheye projections agree (r = f theta to first order), so the
  // identification takes equisolid, and the refinement chooses the projection by the stars
  // (refine.cc, calibrate/projection_choice.h).
  if (first.identified || first.nominal_intrinsics.HalfDiagonalFovRad() < kWideLensHalfDiagonalRad) return first;
  FirstSolution fisheye = IdentifyWithProjection(in, Projection::kEquisolid);
  fisheye.predict_ms += first.predict_ms;
  fisheye.identify_ms += first.identify_ms;
  if (!fisheye.identified) {
    first.reason += "; as a fisheye (no --projection given; equisolid tried since the lens is "
                    "wider than 45 deg): " + fisheye.reason;
    return first;
  }
  return fisheye;
}

}  // namespace skyreg
