// The frames of an identification experiment: truth, reported hints, observed stars, solve.
#include "eval/experiment/experiment.h"

#include <algorithm>
#include <cmath>

#include "skyreg/camera/pointing.h"
#include "skyreg/predict/predicted_map.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/random.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/simulate/simulation_config.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg::experiment {
namespace {

using simulate::RandomSampler;

// Everything fixed over the frames: the scenario's rig restricted to one camera, its truth.
struct Setup {
  nlohmann::json rig_json;  // one camera, no simulator mount error
  Rig rig;
  const RigCamera* camera = nullptr;
  Intrinsics true_intrinsics;
  double true_focal_mm = 0;
  Eigen::Quaterniond true_cam_from_mount = Eigen::Quaterniond::Identity();
  MountPointing true_mount;
  ObservedFrame frame;
  std::optional<double> mag_max;
};

Setup MakeSetup(const ExperimentOptions& options) {
  nlohmann::json doc = options.rig.is_null() ? simulate::ScenarioRig(options.scenario) : options.rig;
  SKYREG_REQUIRE(doc.contains("mount") && doc.contains("time"),
                 "scenario " << options.scenario
                             << ": the experiment needs a single-exposure rig with a mount pointing");
  nlohmann::json cameras = nlohmann::json::array();
  for (const auto& c : doc.at("cameras")) {
    if (options.camera.empty() ? cameras.empty() : c.at("name") == options.camera) cameras.push_back(c);
  }
  SKYREG_REQUIRE(!cameras.empty(), "scenario " << options.scenario << " has no camera \"" << options.camera << "\"");
  const std::string name = cameras[0].at("name").get<std::string>();
  SKYREG_REQUIRE(!cameras[0].contains("pointing"), "camera " << name << " has its own pointing; the experiment needs a mount camera");
  doc["cameras"] = cameras;
  if (doc.contains("simulation")) {
    nlohmann::json& sim = doc["simulation"];
    sim.erase("mount_error");  // the experiment draws the reported pointing itself
    if (sim.contains("cameras")) {
      nlohmann::json kept = nlohmann::json::object();
      if (sim["cameras"].contains(name)) kept[name] = sim["cameras"][name];
      sim["cameras"] = kept;
    }
    if (sim.contains("companions")) {  // keep only companions of this camera or named stars
      nlohmann::json kept = nlohmann::json::array();
      for (const auto& c : sim["companions"]) {
        if (!c.contains("camera") || c["camera"] == name) kept.push_back(c);
      }
      sim["companions"] = kept;
    }
  }
  Rig rig = ParseRig(doc, options.scenario);
  const simulate::SimulationConfig config = simulate::ParseSimulationConfig(rig.simulation, options.scenario);
  const RigCamera truth = simulate::TrueRigCamera(rig.cameras[0], config);
  const RigExposure& exposure = rig.exposures[0];
  SKYREG_REQUIRE(exposure.mount && exposure.mount->IsHorizontal(),
                 "scenario " << options.scenario << ": the experiment needs a horizontal mount pointing");
  Setup s{doc,
          rig,
          nullptr,
          truth.NominalIntrinsics(),
          truth.focal_mm,
          truth.CamFromMount(),
          exposure.mount->ToMount(),
          ObservedFrame(SiteOf(rig), UtcOf(exposure), WeatherOf(rig), EarthOrientationOf(rig)),
          config.mag_max};
  return s;
}

// Truth stars inside the image through a camera.
PredictedMap TruthMap(const Setup& s, const Catalog& catalog, const Intrinsics& intrinsics,
                      const Eigen::Quaterniond& cam_from_enu) {
  PredictedMapOptions o;
  o.margin_deg = 0;
  if (s.mag_max) o.mag_max = *s.mag_max;
  PredictedMap map = PredictStarMap(catalog, s.frame, intrinsics, cam_from_enu, o);
  std::erase_if(map.stars, [](const PredictedStar& p) { return !p.in_image; });
  return map;
}

std::vector<std::pair<std::string, Eigen::Vector2d>> UvById(const PredictedMap& map) {
  std::vector<std::pair<std::string, Eigen::Vector2d>> out;
  out.reserve(map.stars.size());
  for (const PredictedStar& p : map.stars) out.emplace_back(p.id, p.uv_px);
  return out;
}

DetectedStar MakeDetection(double u, double v, double mag, double sigma_px) {
  DetectedStar d;
  d.u_px = u;
  d.v_px = v;
  d.position_sigma_px = sigma_px;
  d.flux_adu = std::pow(10.0, -0.4 * (mag - 20.0));
  d.flux_sigma_adu = d.flux_adu / 100.0;
  d.snr = 100.0;
  d.detection_sigma = 100.0;
  d.fwhm_px = 2.4;
  d.area_px = 9;
  return d;
}

void SortByFlux(DetectionResult* det, std::vector<std::string>* ids, std::vector<Eigen::Vector2d>* truth_uv,
                std::vector<double>* truth_mag) {
  std::vector<size_t> order(det->stars.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return det->stars[a].flux_adu > det->stars[b].flux_adu;
  });
  DetectionResult sorted;
  sorted.summary = det->summary;
  std::vector<std::string> sorted_ids;
  std::vector<Eigen::Vector2d> sorted_uv;
  std::vector<double> sorted_mag;
  for (size_t i : order) {
    sorted.stars.push_back(det->stars[i]);
    sorted_ids.push_back((*ids)[i]);
    sorted_uv.push_back((*truth_uv)[i]);
    sorted_mag.push_back((*truth_mag)[i]);
  }
  *det = std::move(sorted);
  *ids = std::move(sorted_ids);
  *truth_uv = std::move(sorted_uv);
  *truth_mag = std::move(sorted_mag);
}

// Renders the experiment's camera with image noise `seed` and detects it; each detection's
// truth is the rendered star within match_radius_px (a companion counts as none).
ObservedImage RenderAndDetect(const Setup& setup, const Catalog& catalog, const ExperimentOptions& options,
                            uint64_t seed) {
  ObservedImage o;
  Stopwatch clock;
  const Rig rig = ParseRig(setup.rig_json, options.scenario);
  simulate::SimulateOptions so;
  so.seed = seed;
  const simulate::SimulationResult sim = simulate::SimulateRig(rig, catalog, so);
  SKYREG_CHECK(sim.images.size() == 1, "one image expected");
  const simulate::SimulatedImage& image = sim.images[0];
  o.simulate_ms = clock.ElapsedMs();
  o.detection = DetectStars(image.render.image, options.solve.detection);
  for (const DetectedStar& d : o.detection.stars) {
    const simulate::TruthStar* nearest = nullptr;
    double best = options.match_radius_px;
    for (const simulate::TruthStar& t : image.stars) {
      const double dist = std::hypot(t.star.uv_px.x() - d.u_px, t.star.uv_px.y() - d.v_px);
      if (dist < best) {
        best = dist;
        nearest = &t;
      }
    }
    const bool counterpart = nearest != nullptr && !nearest->companion;
    o.truth_ids.push_back(counterpart ? nearest->star.id : "");
    o.truth_uv.push_back(counterpart ? nearest->star.uv_px : Eigen::Vector2d(d.u_px, d.v_px));
    o.truth_mag.push_back(counterpart ? nearest->star.mag : std::nan(""));
  }
  return o;
}

// Keeps the brightest `n` detections (detections are sorted by decreasing flux).
void KeepBrightest(int n, ObservedImage* o) {
  if (n <= 0 || static_cast<int>(o->detection.stars.size()) <= n) return;
  std::vector<size_t> order(o->detection.stars.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return o->detection.stars[a].flux_adu > o->detection.stars[b].flux_adu;
  });
  order.resize(n);
  std::sort(order.begin(), order.end());  // keep the detection order
  ObservedImage kept;
  kept.detection.summary = o->detection.summary;
  kept.simulate_ms = o->simulate_ms;
  for (size_t i : order) {
    kept.detection.stars.push_back(o->detection.stars[i]);
    kept.truth_ids.push_back(o->truth_ids[i]);
    kept.truth_uv.push_back(o->truth_uv[i]);
    kept.truth_mag.push_back(o->truth_mag[i]);
  }
  kept.detection.summary.stars = n;
  *o = std::move(kept);
}

// Whether the identifying quad's four observed stars are the catalogue stars it names. The
// quad's observed indices are into the list solve/ hands to identification: the detections
// without exclude_flags, at most max_observed_stars of them, in detection order.
bool QuadCorrect(const SolveResult& result, const std::vector<std::string>& truth_ids,
                 const SolveOptions& solve) {
  if (!result.identification.identified) return false;
  std::vector<int> observed_to_detection;
  for (size_t i = 0; i < result.detection.stars.size(); ++i) {
    if ((result.detection.stars[i].flags & solve.exclude_flags) != 0) continue;
    if (solve.max_observed_stars > 0 && static_cast<int>(observed_to_detection.size()) >= solve.max_observed_stars) break;
    observed_to_detection.push_back(static_cast<int>(i));
  }
  const IdentifyQuad& q = result.identification.quad;
  for (int k = 0; k < 4; ++k) {
    if (q.observed[k] < 0 || q.observed[k] >= static_cast<int>(observed_to_detection.size())) return false;
    if (q.reference[k] < 0 || q.reference[k] >= static_cast<int>(result.reference.stars.size())) return false;
    const std::string& truth = truth_ids[observed_to_detection[q.observed[k]]];
    if (truth.empty() || truth != result.reference.stars[q.reference[k]].id) return false;
  }
  return true;
}

}  // namespace

void ExperimentOptions::Check() const {
  SKYREG_REQUIRE(frames > 0, "--frames must be positive, got " << frames);
  SKYREG_REQUIRE(mount_error_deg >= 0 && mount_error_deg < 90, "--pointing-error-deg must be in [0, 90), got " << mount_error_deg);
  SKYREG_REQUIRE(focal_prior_step_mm >= 0, "--focal-prior-mm step must be positive");
  if (focal_prior_step_mm > 0) {
    SKYREG_REQUIRE(focal_prior_min_mm > 0 && focal_prior_max_mm >= focal_prior_min_mm,
                   "--focal-prior-mm A:B:STEP needs 0 < A <= B, got " << focal_prior_min_mm << ":" << focal_prior_max_mm);
  }
  SKYREG_REQUIRE(focal_error >= 0 && focal_error < 0.5, "--focal-error must be in [0, 0.5), got " << focal_error);
  for (double s : mount_sigma_deg) SKYREG_REQUIRE(s >= 0 && s < 30, "mount error sigma must be in [0, 30) deg, got " << s);
  SKYREG_REQUIRE(render_pool >= 0 && max_detections >= 0, "render_pool and max_detections must be >= 0");
  SKYREG_REQUIRE(!pool || !pool->empty(), "an image pool, when given, must not be empty");
  SKYREG_REQUIRE(centroid_sigma_px > 0, "--centroid-sigma-px must be positive, got " << centroid_sigma_px);
  SKYREG_REQUIRE(dropout_width_mag > 0 && detect_max > 0 && detect_max <= 1, "dropout model: width > 0 and 0 < detect_max <= 1");
  solve.Check();
}

std::vector<ObservedImage> RenderObservedImages(const ExperimentOptions& options, const Catalog& catalog,
                                                int count) {
  options.Check();
  const Setup setup = MakeSetup(options);
  std::vector<ObservedImage> out;
  for (int i = 0; i < count; ++i) {
    out.push_back(RenderAndDetect(setup, catalog, options,
                                  simulate::DeriveSeed(options.seed, kPoolStream + static_cast<uint64_t>(i))));
  }
  return out;
}

ExperimentReport RunIdentifyExperiment(const ExperimentOptions& options, const Catalog& catalog,
                                       const FrameCallback& on_frame) {
  options.Check();
  const Setup setup = MakeSetup(options);
  const RigCamera& camera = setup.rig.cameras[0];
  const Eigen::Quaterniond true_cam_from_enu =
      setup.true_cam_from_mount * CamFromEnuFromMount(setup.true_mount);
  // The truth map is the same for every frame (one site, time and camera).
  const PredictedMap truth_map = TruthMap(setup, catalog, setup.true_intrinsics, true_cam_from_enu);
  const auto truth_uv_by_id = UvById(truth_map);

  ExperimentReport report;
  report.options = options;
  report.camera = camera.name;
  // Pooled images (render_pool): rendered and detected once.
  std::vector<ObservedImage> own_pool;
  if (options.mode == FrameMode::kRender && !options.pool) {
    for (int i = 0; i < options.render_pool; ++i) {
      own_pool.push_back(RenderAndDetect(setup, catalog, options,
                                         simulate::DeriveSeed(options.seed, kPoolStream + static_cast<uint64_t>(i))));
    }
  }
  const std::vector<ObservedImage>& pool = options.pool ? *options.pool : own_pool;
  int grid_count = 1;
  if (options.focal_prior_step_mm > 0) {
    grid_count = 1 + static_cast<int>(std::floor((options.focal_prior_max_mm - options.focal_prior_min_mm) /
                                                     options.focal_prior_step_mm + 1e-9));
  }
  for (int k = 0; k < options.frames; ++k) {
    FrameOutcome f;
    f.index = k;
    f.seed = simulate::DeriveSeed(options.seed, static_cast<uint64_t>(k));
    f.focal_true_mm = setup.true_focal_mm;
    RandomSampler rng(f.seed);

    // Reported pointing and nominal focal length.
    MountPointing reported = setup.true_mount;
    const double e = options.mount_error_deg * kDegToRad;
    reported.az_rad += e * (2 * rng.Uniform() - 1);
    reported.el_rad += e * (2 * rng.Uniform() - 1);
    reported.roll_rad += e * (2 * rng.Uniform() - 1);
    // Gaussian part (drawn only when asked for, so runs without it keep their numbers).
    double* axes[3] = {&reported.az_rad, &reported.el_rad, &reported.roll_rad};
    for (int a = 0; a < 3; ++a) {
      if (options.mount_sigma_deg[a] > 0) *axes[a] += options.mount_sigma_deg[a] * kDegToRad * rng.Normal();
    }
    if (options.focal_prior_step_mm > 0) {
      f.focal_prior_mm = options.focal_prior_min_mm + (k % grid_count) * options.focal_prior_step_mm;
    } else if (options.focal_error_signed) {
      f.focal_prior_mm = setup.true_focal_mm * (1 + options.focal_error * (k % 2 == 0 ? 1 : -1));
    } else {
      f.focal_prior_mm = setup.true_focal_mm * (1 + options.focal_error * (2 * rng.Uniform() - 1));
    }
    const Eigen::Quaterniond nominal_cam_from_enu = camera.CamFromMount() * CamFromEnuFromMount(reported);
    f.pointing_error_deg = std::acos(std::clamp((nominal_cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ())
                                                    .dot(true_cam_from_enu.conjugate() * Eigen::Vector3d::UnitZ()),
                                                -1.0, 1.0)) * kRadToDeg;
    // The rig's hints, with this frame's reported pointing and focal-length prior.
    SolveHints hints = HintsFromRig(setup.rig, camera, setup.rig.exposures[0]);
    hints.mount = MountFromCamFromEnu(nominal_cam_from_enu);
    hints.equatorial.reset();
    hints.focal_mm = f.focal_prior_mm;

    // Observed stars with their truth.
    std::vector<std::string> truth_ids;       // per detection
    std::vector<Eigen::Vector2d> truth_uv;    // per detection (NaN-free only with a counterpart)
    SolveResult result;
    Stopwatch sim_clock;
    std::vector<double> truth_mag;            // per detection (render mode)
    if (options.mode == FrameMode::kRender) {
      ObservedImage fresh;
      const ObservedImage* obs = nullptr;
      if (pool.empty()) {
        fresh = RenderAndDetect(setup, catalog, options, f.seed);
        obs = &fresh;
      } else {
        obs = &pool[static_cast<size_t>(k) % pool.size()];
      }
      ObservedImage kept;
      if (options.max_detections > 0) {
        kept = *obs;
        KeepBrightest(options.max_detections, &kept);
        obs = &kept;
      }
      f.simulate_ms = pool.empty() ? obs->simulate_ms : 0.0;
      truth_ids = obs->truth_ids;
      truth_uv = obs->truth_uv;
      truth_mag = obs->truth_mag;
      result = SolveDetections(obs->detection, camera.width, camera.height, hints, catalog, options.solve);
    } else {
      DetectionResult det;
      det.summary.width = camera.width;
      det.summary.height = camera.height;
      const double sigma = options.centroid_sigma_px;
      int listed = 0;
      for (const PredictedStar& p : truth_map.stars) {
        const double p_detect =
            options.detect_max / (1 + std::exp((p.mag - options.dropout_mag50) / options.dropout_width_mag));
        if (rng.Uniform() >= p_detect) continue;
        ++listed;
        if (options.mode == FrameMode::kRandom) continue;
        const double u = p.uv_px.x() + sigma * rng.Normal();
        const double v = p.uv_px.y() + sigma * rng.Normal();
        det.stars.push_back(MakeDetection(u, v, p.mag, sigma));
        truth_ids.push_back(p.id);
        truth_uv.push_back(p.uv_px);
        truth_mag.push_back(p.mag);
      }
      if (options.mode == FrameMode::kRandom) {
        // As many random points as a real list would have, with the same magnitudes' fluxes.
        for (int i = 0; i < listed; ++i) {
          const double u = rng.Uniform() * camera.width - 0.5;
          const double v = rng.Uniform() * camera.height - 0.5;
          const double mag = truth_map.stars[std::min<size_t>(i, truth_map.stars.size() - 1)].mag;
          det.stars.push_back(MakeDetection(u, v, mag, sigma));
          truth_ids.push_back("");
          truth_uv.emplace_back(u, v);
          truth_mag.push_back(std::nan(""));
        }
      }
      SortByFlux(&det, &truth_ids, &truth_uv, &truth_mag);
      det.summary.stars = static_cast<int>(det.stars.size());
      f.simulate_ms = sim_clock.ElapsedMs();
      result = SolveDetections(det, camera.width, camera.height, hints, catalog, options.solve);
    }

    // Scoring.
    f.solved = result.solved;
    f.reason = result.summary.reason;
    f.timings = result.timings;
    f.score = ScoreIdentifications(truth_ids, result.stars);
    f.quad_correct = QuadCorrect(result, truth_ids, options.solve);
    for (double m : truth_mag) {
      if (std::isfinite(m)) f.faintest_mag = std::max(f.faintest_mag, m);
    }
    if (result.solved) {
      const PredictedMap solved_map = TruthMap(setup, catalog, result.intrinsics, result.cam_from_enu);
      f.mapping = CompareMaps(truth_uv_by_id, UvById(solved_map));
      // A solution whose map misses most truth stars, or maps any of them far off, is false.
      // Random positions have no true solution: any solution is false.
      f.false_frame = options.mode == FrameMode::kRandom || f.mapping.max_px > options.false_frame_px ||
                      f.mapping.stars < static_cast<int>(truth_uv_by_id.size()) / 2;
      f.calibrated = result.calibrated;
      if (result.calibrated) {
        f.focal_mm = result.calibration.uncertainty.focal_mm.value;
        f.focal_sigma_mm = result.calibration.uncertainty.focal_mm.sigma;
      } else {
        f.focal_mm = std::abs(result.intrinsics.fx) * camera.pixel_um / 1000.0;
      }
      double reproj_sq = 0, injected_sq = 0;
      for (const SolvedStar& s : result.stars) {
        if (s.outlier || truth_ids[s.detection_index].empty()) continue;
        reproj_sq += (s.measured_uv_px - s.predicted_uv_px).squaredNorm();
        f.reprojection_max_px = std::max(f.reprojection_max_px, (s.measured_uv_px - s.predicted_uv_px).norm());
        injected_sq += (s.measured_uv_px - truth_uv[s.detection_index]).squaredNorm();
        ++f.fit_stars;
      }
      if (f.fit_stars > 0) {
        f.reprojection_rms_px = std::sqrt(reproj_sq / f.fit_stars);
        f.injected_rms_px = std::sqrt(injected_sq / f.fit_stars);
      }
    }
    if (on_frame) on_frame(f);
    report.frames.push_back(std::move(f));
  }
  Aggregate(&report);
  return report;
}

}  // namespace skyreg::experiment
