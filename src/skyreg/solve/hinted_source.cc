// The paper's candidate source (stages.h stage 3): the reference map predicted with the nominal
// camera at the reported pointing, quadrilaterals, SVD, chance test (identify/).
#include <cmath>
#include <string>
#include <vector>

#include "skyreg/camera/pointing.h"
#include "skyreg/solve/solve.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {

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
  const Eigen::Quaterniond cam_from_icrs = CamFromIcrsFromEquatorial(*hints.equatorial);
  if (!world.horizontal()) return cam_from_icrs;
  const LocalRotation local = world.observed()->EnuFromIcrsRotationNear(
      hints.equatorial->ra_rad, hints.equatorial->dec_rad, 2.0 * kDegToRad);
  const Eigen::Quaterniond enu_from_icrs(local.enu_from_icrs);
  return (cam_from_icrs * enu_from_icrs.conjugate()).normalized();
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

}  // namespace skyreg
