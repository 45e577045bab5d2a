// skyreg/night/night.cc: a night of frames of one fixed camera: solve each, one joint model
// (register/'s joint fit), residuals zone by zone (night.h).
#include "skyreg/night/night.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <set>
#include <sstream>

#include "skyreg/sky/observed.h"
#include "skyreg/util/error.h"
#include "skyreg/util/median.h"
#include "skyreg/util/threads.h"
#include "skyreg/util/units.h"

namespace skyreg {

const char* NightAttitudeName(NightAttitude attitude) {
  return attitude == NightAttitude::kTied ? "tied" : "free";
}

NightAttitude ParseNightAttitude(const std::string& text, const std::string& what) {
  if (text == "tied") return NightAttitude::kTied;
  if (text == "free") return NightAttitude::kFree;
  SKYREG_REQUIRE(false, what << ": expected \"tied\" or \"free\", got \"" << text << "\"");
  return NightAttitude::kTied;
}

void NightOptions::Check() const {
  solve.Check();
  SKYREG_REQUIRE(std::isfinite(seeded_pointing_tolerance_deg) && seeded_pointing_tolerance_deg > 0 &&
                     seeded_pointing_tolerance_deg <= 30,
                 "seeded_pointing_tolerance_deg must be in (0, 30], got " << seeded_pointing_tolerance_deg);
  SKYREG_REQUIRE(principal_point_prior_fraction >= 0 && principal_point_prior_fraction < 1,
                 "principal_point_prior_fraction must be in [0, 1), got " << principal_point_prior_fraction);
  SKYREG_REQUIRE(outlier_threshold_sigma > 0, "outlier_threshold_sigma must be > 0");
  SKYREG_REQUIRE(min_outlier_residual_px >= 0, "min_outlier_residual_px must be >= 0");
  SKYREG_REQUIRE(max_rejection_rounds >= 0, "max_rejection_rounds must be >= 0");
  SKYREG_REQUIRE(num_threads >= 0, "num_threads must be >= 0");
}

const CameraModel* NightResult::FrameModel(size_t k) const {
  if (k >= registration.views.size() || !registration.views[k].solved) return nullptr;
  return &registration.views[k].model;
}

std::string NightResult::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(3);
  if (!success) return "not calibrated: " + message;
  os << message;
  if (!radial_zones.empty() && radial_zones.back().stars > 0) {
    os << "; edge zone (" << radial_zones.back().name << ") median " << radial_zones.back().median_px
       << " px over " << radial_zones.back().stars << " stars";
  }
  return os.str();
}

namespace {

// A solved frame is left out of the joint fit when its own solve's residual RMS exceeds both
// this many times the best frame's and the floor (real frames reach 0.3-0.5 px; simulated ones
// 0.01 px).
constexpr double kSolveRmsGateFactor = 10.0;
constexpr double kSolveRmsGateFloorPx = 0.3;

std::string FrameLabel(const NightFrame& frame, size_t k) {
  std::ostringstream os;
  os << "frame " << k << " \"" << frame.name << "\"";
  if (!frame.image_path.empty()) os << " (" << frame.image_path << ")";
  return os.str();
}

// Names, sizes, site and time of every frame; returns the frames with their names filled.
std::vector<NightFrame const*> CheckFrames(const std::vector<NightFrame>& frames,
                                           std::vector<std::string>* names) {
  SKYREG_REQUIRE(!frames.empty(), "night: no frames given (a night needs at least one frame)");
  SKYREG_REQUIRE(frames.size() <= kMaxRigViews,
                 "night: " << frames.size() << " frames, more than the limit " << kMaxRigViews);
  std::set<std::string> seen;
  std::vector<NightFrame const*> out;
  for (size_t k = 0; k < frames.size(); ++k) {
    const NightFrame& f = frames[k];
    std::string name = NightFrameName(f, k);
    CheckRigName(name, "night: frame " + std::to_string(k) + " name");
    SKYREG_REQUIRE(seen.insert(name).second, "night: frame name \"" << name << "\" given twice");
    names->push_back(name);
    NightFrame named_view = f;  // only for the label
    named_view.name = name;
    named_view.image = Image();
    const std::string label = FrameLabel(named_view, k);
    SKYREG_REQUIRE(!f.image.empty(), "night: " << label << ": empty image");
    SKYREG_REQUIRE(f.hints.time.has_value(),
                   "night: " << label << ": no time (each frame of a night needs its UTC time: "
                                         "the stars' motion across the field is the data)");
    SKYREG_REQUIRE(f.hints.site.has_value(), "night: " << label << ": no site (lon, lat, height)");
    CheckHintValues(f.hints, "night: " + label);
    const NightFrame& first = frames[0];
    SKYREG_REQUIRE(f.image.width == first.image.width && f.image.height == first.image.height,
                   "night: " << label << " is " << f.image.width << " x " << f.image.height
                             << " px but frame 0 is " << first.image.width << " x "
                             << first.image.height << " px: the frames of one camera have one size");
    const Site& a = *first.hints.site;
    const Site& b = *f.hints.site;
    constexpr double kSameSiteRad = 1e-7;  // ~0.6 m
    SKYREG_REQUIRE(std::abs(a.lon_rad - b.lon_rad) < kSameSiteRad &&
                       std::abs(a.lat_rad - b.lat_rad) < kSameSiteRad &&
                       std::abs(a.height_m - b.height_m) < 1.0,
                   "night: " << label << ": its site differs from frame 0's (a night is one fixed camera)");
    out.push_back(&f);
  }
  return out;
}

// The one-camera rig of the joint fit: one exposure per frame at its time, no image files.
Rig NightRig(const std::vector<NightFrame>& frames,
             const std::vector<std::string>& names,
             const std::vector<SolveResult>& solves,
             size_t best) {
  Rig rig;
  rig.source_name = "night";
  const NightFrame& first = frames[0];
  rig.site.lon_deg = first.hints.site->lon_rad * kRadToDeg;
  rig.site.lat_deg = first.hints.site->lat_rad * kRadToDeg;
  rig.site.height_m = first.hints.site->height_m;
  // The weather the best frame's solve used (as given, or the standard atmosphere with the
  // refraction scale its stars measured: solve.h RefractionEstimate), for every frame.
  const Weather weather =
      best < solves.size()
          ? solves[best].hints.weather
          : (first.hints.weather_source.empty() ? StandardAtmosphere(rig.site.height_m) : first.hints.weather);
  rig.weather = RigWeather{weather.pressure_hpa, weather.temperature_c, weather.relative_humidity,
                           weather.wavelength_um};
  rig.dut1_s = first.hints.earth_orientation.dut1_s;
  RigCamera camera;
  camera.name = kNightCameraName;
  camera.width = first.image.width;
  camera.height = first.image.height;
  camera.pixel_um = first.hints.pixel_um.value_or(1.0);
  camera.focal_mm = first.hints.focal_mm.value_or(1.0);
  if (best < solves.size()) {
    const Intrinsics& k = solves[best].intrinsics;
    camera.focal_mm = std::abs(k.fx) * camera.pixel_um / 1000.0;
    camera.projection = k.projection;
    if (k.image_circle_px > 0) camera.image_circle_px = k.image_circle_px;
  }
  for (size_t k = 0; k < frames.size(); ++k) {
    RigExposure e;
    e.name = names[k];
    e.time_utc = FormatIsoUtc(*frames[k].hints.time, 6);
    e.mount = RigPointing::Horizontal(0, 90, 0);  // unused: the solves give the attitudes
    rig.exposures.push_back(e);
  }
  rig.cameras.push_back(camera);
  return rig;
}

// The usable radius of the frame about the principal point: the image circle, or the farthest
// corner.
double UsableRadiusPx(const Intrinsics& k) {
  double r = 0;
  for (const double u : {-0.5, k.width - 0.5}) {
    for (const double v : {-0.5, k.height - 0.5}) r = std::max(r, std::hypot(u - k.cx, v - k.cy));
  }
  if (k.image_circle_px > 0) r = std::min(r, k.image_circle_px);
  return r;
}

NightZone MakeZone(std::string name, double low, double high, std::vector<double> residuals) {
  NightZone z;
  z.name = std::move(name);
  z.low = low;
  z.high = high;
  z.stars = static_cast<int>(residuals.size());
  double sum_sq = 0;
  for (const double r : residuals) {
    sum_sq += r * r;
    z.max_px = std::max(z.max_px, r);
  }
  z.rms_px = residuals.empty() ? 0 : std::sqrt(sum_sq / residuals.size());
  z.median_px = residuals.empty() ? 0 : Median(std::move(residuals));
  return z;
}

// Every star its frame's solve kept (the joint fit's own few outliers are among them: the
// medians are robust to them) through its frame's joint model, by zone.
void ZoneResiduals(const Rig& rig, const Catalog& catalog, NightResult* result) {
  const RegisteredCamera& camera = result->registration.cameras[0];
  const double radius = UsableRadiusPx(camera.intrinsics);
  constexpr double kRadial[] = {0, 0.25, 0.5, 0.75, 1.0};
  constexpr double kElevation[] = {-90, 5, 15, 30, 60, 90.0001};
  std::vector<std::vector<double>> by_radius(4), by_elevation(5);
  for (size_t k = 0; k < result->registration.views.size(); ++k) {
    const RegisteredView& v = result->registration.views[k];
    if (!v.solved) continue;
    const ObservedFrame frame(SiteOf(rig), UtcOf(rig.exposures[v.exposure_index]), WeatherOf(rig),
                              EarthOrientationOf(rig));
    for (const SolvedStar& s : v.solve.stars) {
      if (s.outlier) continue;
      const Eigen::Vector3d dir_in_enu = frame.ObservedDirInEnu(catalog[s.catalog_index]);
      const Eigen::Vector2d uv = v.model.intrinsics.ImgFromCam(v.model.cam_from_enu * dir_in_enu);
      if (!uv.allFinite()) continue;
      const double residual = (uv - s.measured_uv_px).norm();
      const double fraction =
          std::hypot(s.measured_uv_px.x() - v.model.intrinsics.cx,
                     s.measured_uv_px.y() - v.model.intrinsics.cy) / radius;
      for (int z = 0; z < 4; ++z) {
        if (fraction < kRadial[z + 1] || z == 3) {
          by_radius[z].push_back(residual);
          break;
        }
      }
      const double el_deg = AzElFromEnu(dir_in_enu).el_rad * kRadToDeg;
      for (int z = 0; z < 5; ++z) {
        if (el_deg < kElevation[z + 1]) {
          by_elevation[z].push_back(residual);
          break;
        }
      }
    }
  }
  auto fixed = [](double x, int decimals) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os.precision(decimals);
    os << x;
    return os.str();
  };
  for (int z = 0; z < 4; ++z) {
    result->radial_zones.push_back(MakeZone("r " + fixed(kRadial[z], 2) + "-" + fixed(kRadial[z + 1], 2),
                                            kRadial[z], kRadial[z + 1], std::move(by_radius[z])));
  }
  result->elevation_zones.push_back(MakeZone("el < 5", -90, 5, std::move(by_elevation[0])));
  for (int z = 1; z < 5; ++z) {
    result->elevation_zones.push_back(
        MakeZone("el " + fixed(kElevation[z], 0) + "-" + fixed(std::floor(kElevation[z + 1]), 0),
                 kElevation[z], std::floor(kElevation[z + 1]), std::move(by_elevation[z])));
  }
}

}  // namespace

std::string NightFrameName(const NightFrame& frame, size_t k) {
  return frame.name.empty() ? "frame" + std::to_string(k) : frame.name;
}

NightResult CalibrateNight(const std::vector<NightFrame>& frames,
                           const Catalog& catalog,
                           const NightOptions& options) {
  options.Check();
  std::vector<std::string> names;
  CheckFrames(frames, &names);
  const size_t n = frames.size();
  NightResult result;
  result.attitude = options.attitude;
  result.frames = static_cast<int>(n);

  // Solve: frames in order until one solves from its own hints, then the rest seeded by it.
  std::vector<SolveResult> solves(n);
  std::vector<char> seeded(n, 0);
  auto solve_own = [&](size_t k) {
    solves[k] = SolveImage(frames[k].image, frames[k].hints, catalog, options.solve);
  };
  size_t first = 0;
  for (; first < n; ++first) {
    solve_own(first);
    if (solves[first].solved) break;
  }
  if (first + 1 < n) {
    const size_t rest_begin = first + 1;
    const bool have_seed = first < n && solves[first].solved && solves[first].has_horizontal;
    std::vector<std::exception_ptr> errors(n);
    ParallelForEach(static_cast<int>(n - rest_begin), options.num_threads, [&](int i) {
      const size_t k = rest_begin + static_cast<size_t>(i);
      try {
        if (options.seed && have_seed) {
          SolveHints hints = frames[k].hints;
          hints.equatorial.reset();
          hints.mount = MountFromCamFromEnu(solves[first].cam_from_enu);
          hints.pointing_source = "seeded by " + names[first];
          if (!hints.focal_mm && hints.pixel_um) {
            hints.focal_mm = std::abs(solves[first].intrinsics.fx) * *hints.pixel_um / 1000.0;
            hints.focal_source = "seeded by " + names[first];
          }
          if (!hints.projection) {
            hints.projection = solves[first].intrinsics.projection;
            hints.projection_source = "seeded by " + names[first];
          }
          SolveOptions seeded_options = options.solve;
          seeded_options.pointing_tolerance_deg = options.seeded_pointing_tolerance_deg;
          solves[k] = SolveImage(frames[k].image, hints, catalog, seeded_options);
          seeded[k] = 1;
          if (solves[k].solved) return;
          if (!frames[k].hints.mount && !frames[k].hints.equatorial) return;
          seeded[k] = 0;
        }
        solve_own(k);
      } catch (...) {
        errors[k] = std::current_exception();
      }
    });
    for (const std::exception_ptr& e : errors) {
      if (e) std::rethrow_exception(e);
    }
  }

  // The joint fit on the one-camera rig: one exposure per frame. The gauge camera keeps its
  // nominal (identity) mounting: "the mount" is the camera, so each exposure's mount_from_enu is
  // the camera's cam_from_enu.
  // The joint intrinsics start from the solved frame whose own solve fits its stars best
  // (smallest residual RMS): a frame that solved with a model short of the lens (seen: a meteor
  // frame "solved" as f,pp at 11.5 px RMS where its neighbours reach 0.01 px with f,pp,k1,k2)
  // then still gives its identified stars to the joint fit, through the better model.
  size_t best = n;
  for (size_t k = 0; k < n; ++k) {
    if (solves[k].solved && solves[k].has_horizontal &&
        (best == n || solves[k].summary.rms_residual_px < solves[best].summary.rms_residual_px)) {
      best = k;
    }
  }
  // A frame whose own solve fits its stars far worse than the best one's is a model short of
  // the lens (identifications along it are not to be trusted at the edges): left out.
  if (best < n) {
    const double best_rms = solves[best].summary.rms_residual_px;
    const double gate_px = std::max(kSolveRmsGateFactor * best_rms, kSolveRmsGateFloorPx);
    for (size_t k = 0; k < n; ++k) {
      if (!solves[k].solved || k == best || solves[k].summary.rms_residual_px <= gate_px) continue;
      std::ostringstream why;
      why.setf(std::ios::fixed);
      why.precision(3);
      why << "its solve fits its stars at " << solves[k].summary.rms_residual_px << " px RMS, more than "
          << static_cast<int>(kSolveRmsGateFactor) << " x " << names[best] << "'s " << best_rms
          << " px (a model short of the lens): left out of the joint fit";
      solves[k].solved = false;
      solves[k].summary.reason = why.str();
    }
  }
  result.rig = NightRig(frames, names, solves, best);
  std::vector<RegisteredView> views(n);
  for (size_t k = 0; k < n; ++k) {
    RegisteredView& v = views[k];
    v.camera = kNightCameraName;
    v.exposure = names[k];
    v.camera_index = 0;
    v.exposure_index = static_cast<int>(k);
    v.image_path = frames[k].image_path;
    v.seeded = seeded[k];
    v.pointing_tolerance_deg =
        seeded[k] ? options.seeded_pointing_tolerance_deg : options.solve.pointing_tolerance_deg;
    v.solve = std::move(solves[k]);
    if (v.solve.solved && !v.solve.has_horizontal) {
      v.solve.solved = false;
      v.solve.summary.reason = "solved on the sky only (no horizontal frame): not usable for a night";
    }
  }
  RegisterOptions register_options;
  register_options.solve = options.solve;
  register_options.one_mount_attitude = options.attitude == NightAttitude::kTied;
  register_options.principal_point_prior_fraction = options.principal_point_prior_fraction;
  register_options.outlier_threshold_sigma = options.outlier_threshold_sigma;
  register_options.min_outlier_residual_px = options.min_outlier_residual_px;
  register_options.max_rejection_rounds = options.max_rejection_rounds;
  register_options.num_threads = std::max(1, options.num_threads);
  // RegisterSolved starts the joint intrinsics from the first solved view it meets, with the
  // parameter set (projection, distortion terms) that view's calibration chose: the best frame
  // goes first, and the views come back in frame order after.
  if (best < n) std::rotate(views.begin(), views.begin() + static_cast<long>(best),
                            views.begin() + static_cast<long>(best) + 1);
  result.registration = RegisterSolved(result.rig, std::move(views), catalog, register_options);
  std::stable_sort(result.registration.views.begin(), result.registration.views.end(),
                   [](const RegisteredView& a, const RegisteredView& b) {
                     return a.exposure_index < b.exposure_index;
                   });

  for (size_t k = 0; k < n; ++k) {
    const RegisteredView& v = result.registration.views[k];
    NightFrameReport r;
    r.name = names[k];
    r.image_path = frames[k].image_path;
    r.solved = v.solved;
    r.reason = v.solved ? "solved" : "not solved, because " + v.solve.summary.reason;
    r.seeded = v.seeded;
    r.identified = static_cast<int>(v.solve.stars.size());
    r.solve_rms_px = v.solve.summary.rms_residual_px;
    r.joint_stars = v.joint_stars;
    r.joint_rms_px = v.joint_rms_px;
    result.solved += v.solved;
    result.frame_reports.push_back(r);
  }
  const RegistrationSummary& rs = result.registration.summary;
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(3);
  if (!rs.success || !result.registration.cameras[0].registered) {
    os << "no joint model: " << rs.message;
    result.message = os.str();
    return result;
  }
  ZoneResiduals(result.rig, catalog, &result);
  result.success = true;
  os << "calibrated from " << result.solved << " of " << n << " frames (attitude "
     << NightAttitudeName(options.attitude) << "), joint rms " << rs.joint_rms_px << " px per axis over "
     << rs.joint_stars << " stars";
  result.message = os.str();
  return result;
}

std::vector<NightFrame> NightFramesFromRig(const Rig& rig) {
  SKYREG_REQUIRE(rig.cameras.size() == 1, rig.source_name << ": a night is one camera, the rig has "
                                                          << rig.cameras.size());
  const RigCamera& camera = rig.cameras[0];
  std::vector<NightFrame> frames;
  for (const RigExposure& exposure : rig.exposures) {
    const auto path = rig.ImagePath(camera, exposure);
    if (!path) continue;
    NightFrame f;
    f.name = exposure.name.empty() ? "frame0" : exposure.name;
    f.image_path = path->string();
    f.image = ReadRigImage(rig, camera, exposure);
    f.hints = HintsFromRig(rig, camera, exposure);
    frames.push_back(std::move(f));
  }
  return frames;
}

}  // namespace skyreg
