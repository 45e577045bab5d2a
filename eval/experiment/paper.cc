// The paper study (paper.h): Figs. 5-8 of Zhang et al. 2017 and the sweeps beyond them.
#include "eval/experiment/paper.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <sstream>

#include "eval/experiment/experiment.h"
#include "skyreg/image/preview.h"
#include "skyreg/register/pixel_map.h"
#include "skyreg/register/register.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/random.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/util/error.h"
#include "skyreg/util/median.h"
#include "skyreg/util/units.h"

namespace skyreg::experiment {
namespace {

using nlohmann::json;

constexpr double kTrueFocalMm = 393.02;  // paper-orion cam_a (the paper's calibrated value)
constexpr double kNominalFocalMm = 400.0;

// Seed streams of the parts (DeriveSeed(seed, stream)).
enum Stream : uint64_t {
  kFig5 = 5,
  kFig6 = 6,
  kPool = 7,
  kFig7 = 70,
  kFig8 = 8,
  kMount = 100,
  kFocal = 200,
  kCentroid = 300,
  kStars = 400,
  kDoubles = 500,
  kHot = 600,
  kCloud = 700,
  kDistortion = 800,
};

uint64_t Seed(uint64_t seed, uint64_t stream, uint64_t step = 0) {
  return simulate::DeriveSeed(seed, stream * 1000 + step);
}

// Estimated CPU seconds of the work units (only for the progress fraction).
constexpr double kRenderCost = 1.6;      // 17 Mpx render + detection + solve
constexpr double kWideRenderCost = 1.1;  // 12 Mpx single-wide frame
constexpr double kSolveCost = 0.03;      // solve of pooled detections
constexpr double kStarListCost = 0.02;

class Progress {
 public:
  Progress(double total, PaperProgressCallback callback) : total_(std::max(total, 1e-9)), callback_(std::move(callback)) {}
  void Advance(const std::string& part, const std::string& step, double cost) {
    done_ = std::min(total_, done_ + cost);
    if (callback_) callback_({part, step, done_ / total_});
  }
  FrameCallback PerFrame(const std::string& part, const std::string& step, double cost) {
    return [this, part, step, cost](const FrameOutcome&) { Advance(part, step, cost); };
  }

 private:
  double total_;
  double done_ = 0;
  PaperProgressCallback callback_;
};

std::string Command(const PaperOptions& o, const std::string& part) {
  std::ostringstream os;
  os << "skyreg experiment paper --out DIR --frames " << o.frames << " --seed " << o.seed << " --only " << part;
  return os.str();
}

// The study's base experiment: paper-orion cam_a, rendered.
ExperimentOptions BaseOptions() {
  ExperimentOptions o;
  o.scenario = "paper-orion";
  o.camera = "cam_a";
  o.mode = FrameMode::kRender;
  o.mount_error_deg = 0;
  return o;
}

// A sub-report of the frames for which `keep` holds.
ExperimentReport Subset(const ExperimentReport& r, const std::function<bool(const FrameOutcome&)>& keep) {
  ExperimentReport s;
  s.options = r.options;
  s.camera = r.camera;
  for (const FrameOutcome& f : r.frames) {
    if (keep(f)) s.frames.push_back(f);
  }
  Aggregate(&s);
  return s;
}

// numpy's median (util/median.h); 0 for no values.
double MedianOf(const std::vector<double>& v) { return Median(v, 0.0); }

json StepJson(double x, const ExperimentReport& r) {
  double stars = 0, faintest = 0;
  std::vector<double> solve_ms, detect_ms;
  for (const FrameOutcome& f : r.frames) {
    stars += f.score.detections;
    faintest += f.faintest_mag;
    solve_ms.push_back(f.timings.total_ms - f.timings.detect_ms);
    detect_ms.push_back(f.timings.detect_ms);
  }
  const double n = std::max<size_t>(1, r.frames.size());
  return json{{"x", x},
              {"frames", r.frames.size()},
              {"frames_solved", r.frames_solved},
              {"false_frames", r.frames_false},
              {"frame_identification_rate", r.frame_identification_rate},
              {"quad_identification_rate", r.quad_identification_rate},
              {"star_identification_rate", r.star_identification_rate},
              {"false_identification_fraction", r.false_identification_fraction},
              {"stars_with_counterpart", r.total.with_counterpart},
              {"stars_correct", r.total.correct},
              {"stars_wrong", r.total.wrong},
              {"mapping_rms_px", r.mapping_rms_px},
              {"mapping_max_px", r.mapping_max_px},
              {"focal_error_pct_rms", r.focal_error_pct_rms},
              {"median_time_ms", r.median_total_ms},
              {"median_solve_ms", MedianOf(solve_ms)},    // without detection
              {"median_detect_ms", MedianOf(detect_ms)},  // pooled: the pooled image's
              {"median_identify_ms", r.median_identify_ms},
              {"median_render_ms", r.median_simulate_ms},
              {"observed_stars_mean", stars / n},
              {"faintest_mag_mean", faintest / n}};
}

// A step is inside skyreg's envelope when >= 95 % of its frames are identified correctly and
// no frame is false.
bool StepOk(const json& step) {
  return step.at("frame_identification_rate").get<double>() >= 0.95 && step.at("false_frames").get<int>() == 0;
}

void SetEnvelope(json* sweep) {
  json end = nullptr, breaks = nullptr;
  for (const json& step : sweep->at("steps")) {
    if (!StepOk(step)) {
      breaks = step.at("x");
      break;
    }
    end = step.at("x");
  }
  (*sweep)["skyreg_envelope_end"] = end;
  (*sweep)["breaks_at"] = breaks;
}

nlohmann::json FrameListJson(const ExperimentReport& r) {
  json frames = json::array();
  for (const FrameOutcome& f : r.frames) {
    frames.push_back({{"solved", f.solved},
                      {"false_frame", f.false_frame},
                      {"pointing_error_deg", f.pointing_error_deg},
                      {"star_identification_rate",
                       f.score.with_counterpart > 0 ? double(f.score.correct) / f.score.with_counterpart : 0.0},
                      {"wrong", f.score.wrong},
                      {"quad_correct", f.quad_correct},
                      {"reprojection_rms_px", f.reprojection_rms_px},
                      {"reprojection_max_px", f.reprojection_max_px},
                      {"injected_rms_px", f.injected_rms_px},
                      {"mapping_rms_px", f.mapping.rms_px},
                      {"focal_mm", f.focal_mm},
                      {"time_ms", f.timings.total_ms}});
  }
  return frames;
}

// The paper-orion rig with only cam_a's companions replaced (and everything else kept).
json PaperRigWithCompanions(const json& companions) {
  json doc = simulate::ScenarioRig("paper-orion");
  doc["simulation"]["companions"] = companions;
  return doc;
}

double AngleArcsec(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return Eigen::AngleAxisd((a * b.conjugate()).normalized()).angle() * kRadToArcsec;
}

json Uv(const Eigen::Vector2d& uv) { return json::array({uv.x(), uv.y()}); }

// ------------------------------------------------------------------------------------------
// Fig. 5: a double star.
json RunFig5(const PaperOptions& o, const Catalog& catalog, Progress* progress) {
  constexpr int kRank = 12;  // the 12th brightest star of cam_a (bright, below saturation)
  constexpr double kSeparationArcsec = 5.0, kDeltaMag = 0.3;
  json doc = PaperRigWithCompanions(json::array({{{"primary_rank", kRank},
                                                  {"camera", "cam_a"},
                                                  {"separation_arcsec", kSeparationArcsec},
                                                  {"position_angle_deg", 60.0},
                                                  {"delta_mag", kDeltaMag}}}));
  doc["cameras"] = json::array({doc["cameras"][0]});
  doc["simulation"].erase("mount_error");
  doc["simulation"]["cameras"] = json{{"cam_a", doc["simulation"]["cameras"]["cam_a"]}};
  const Rig rig = ParseRig(doc, "paper-orion (fig5)");
  simulate::SimulateOptions so;
  so.seed = Seed(o.seed, kFig5);
  const simulate::SimulationResult sim = simulate::SimulateRig(rig, catalog, so);
  const simulate::SimulatedImage& image = sim.images[0];
  const SolveHints hints = HintsFromRig(sim.user_rig, sim.user_rig.cameras[0], sim.user_rig.exposures[0]);
  SolveOptions with;
  SolveOptions without = with;
  without.calibration.max_rejection_rounds = 0;
  const SolveResult a = SolveImage(image.render.image, hints, catalog, with);
  progress->Advance("fig5", "with rejection", kRenderCost);
  const SolveResult b = SolveImage(image.render.image, hints, catalog, without);
  progress->Advance("fig5", "without rejection", kRenderCost / 4);

  // The primary and its companion in the truth.
  Eigen::Vector2d primary_uv(NAN, NAN), companion_uv(NAN, NAN);
  std::string primary_id, primary_name;
  for (const simulate::TruthStar& t : image.stars) {
    if (t.companion) {
      companion_uv = t.star.uv_px;
      primary_id = t.primary_id;
    }
  }
  for (const simulate::TruthStar& t : image.stars) {
    if (!t.companion && t.star.id == primary_id) {
      primary_uv = t.star.uv_px;
      primary_name = t.star.name;
    }
  }
  // The detection of the blend: the one nearest the light-weighted centre of the pair.
  int double_detection = -1;
  double best = 3.0;  // px: the blend's centroid lies between the two stars (1.5 px apart)
  for (size_t i = 0; i < a.detection.stars.size(); ++i) {
    const DetectedStar& d = a.detection.stars[i];
    const double dist = (Eigen::Vector2d(d.u_px, d.v_px) - primary_uv).norm();
    if (dist < best) {
      best = dist;
      double_detection = static_cast<int>(i);
    }
  }
  std::map<int, const SolvedStar*> in_b;
  for (const SolvedStar& s : b.stars) in_b[s.detection_index] = &s;
  json stars = json::array();
  double moved_sq = 0, moved_max = 0, others_a_sq = 0, others_b_sq = 0;
  int others = 0;
  bool double_flagged = false, double_identified = false;
  double double_residual_a = NAN, double_residual_b = NAN;
  int other_outliers = 0;
  int rank_b = 0;  // rank of the double's residual among all stars without rejection (1 = largest)
  for (const SolvedStar& s : a.stars) {
    auto it = in_b.find(s.detection_index);
    if (it == in_b.end()) continue;
    const SolvedStar& t = *it->second;
    const bool is_double = s.detection_index == double_detection;
    const Eigen::Vector2d ra = s.measured_uv_px - s.predicted_uv_px;
    const Eigen::Vector2d rb = t.measured_uv_px - t.predicted_uv_px;
    stars.push_back({{"u_px", s.measured_uv_px.x()},
                     {"v_px", s.measured_uv_px.y()},
                     {"id", s.id},
                     {"name", s.name},
                     {"mag", s.mag},
                     {"double", is_double},
                     {"outlier", s.outlier},
                     {"outlier_reason", s.outlier_reason},
                     {"residual_with_px", Uv(ra)},
                     {"residual_without_px", Uv(rb)}});
    if (is_double) {
      double_identified = true;
      double_flagged = s.outlier;
      double_residual_a = ra.norm();
      double_residual_b = rb.norm();
      continue;
    }
    if (s.outlier) ++other_outliers;
    const double moved = (s.predicted_uv_px - t.predicted_uv_px).norm();
    moved_sq += moved * moved;
    moved_max = std::max(moved_max, moved);
    if (!s.outlier) {
      others_a_sq += ra.squaredNorm();
      others_b_sq += rb.squaredNorm();
      ++others;
    }
  }
  if (double_identified) {
    for (const SolvedStar& t : b.stars) {
      if ((t.measured_uv_px - t.predicted_uv_px).norm() >= double_residual_b) ++rank_b;
    }
  }
  const int n_all = static_cast<int>(stars.size()) - (double_identified ? 1 : 0);
  json j{{"command", Command(o, "fig5")},
         {"mode", "render"},
         {"companion",
          {{"primary_id", primary_id},
           {"primary_name", primary_name},
           {"primary_rank", kRank},
           {"separation_arcsec", kSeparationArcsec},
           {"delta_mag", kDeltaMag},
           {"primary_uv_px", Uv(primary_uv)},
           {"companion_uv_px", Uv(companion_uv)}}},
         {"solved_with", a.solved},
         {"solved_without", b.solved},
         {"double_identified", double_identified},
         {"double_flagged", double_flagged},
         {"double_residual_with_px", double_residual_a},
         {"double_residual_without_px", double_residual_b},
         {"double_residual_rank_without", rank_b},
         {"other_outliers_flagged", other_outliers},
         {"other_stars", n_all},
         {"others_moved_rms_px", n_all > 0 ? std::sqrt(moved_sq / n_all) : 0.0},
         {"others_moved_max_px", moved_max},
         {"others_residual_rms_with_px", others > 0 ? std::sqrt(others_a_sq / others) : 0.0},
         {"others_residual_rms_without_px", others > 0 ? std::sqrt(others_b_sq / others) : 0.0},
         {"focal_with_mm", a.calibration.uncertainty.focal_mm.value},
         {"focal_without_mm", b.calibration.uncertainty.focal_mm.value},
         {"width_px", image.render.image.width},
         {"height_px", image.render.image.height},
         {"stars", stars},
         {"paper", "the double star shows as an outlier; removing it leaves the others unchanged"}};
  return j;
}

// ------------------------------------------------------------------------------------------
// Fig. 6 and Fig. 7: the mount-error readings.
struct Reading {
  std::string name;
  std::string label;
  std::array<double, 3> sigma_deg;
};
const std::vector<Reading>& Readings() {
  static const std::vector<Reading> readings = {
      {"A", "reading A: sigma_az 0.0025 deg, sigma_el 0.05 deg (the printed numbers as standard deviations)",
       {0.0025, 0.05, 0}},
      {"B", "reading B: variances 0.0025 and 0.05 deg^2, sigma_az 0.05 deg, sigma_el 0.224 deg",
       {0.05, std::sqrt(0.05), 0}}};
  return readings;
}

json RunFig6(const PaperOptions& o, const PaperFrameCounts& n, const Catalog& catalog, Progress* progress) {
  json readings = json::array();
  for (size_t i = 0; i < Readings().size(); ++i) {
    const Reading& reading = Readings()[i];
    ExperimentOptions e = BaseOptions();
    e.frames = n.fig6;
    e.seed = Seed(o.seed, kFig6, i);
    e.mount_sigma_deg = reading.sigma_deg;
    const ExperimentReport r = RunIdentifyExperiment(e, catalog, progress->PerFrame("fig6", "reading " + reading.name, kRenderCost));
    int under_1px = 0;
    std::vector<double> rms;
    for (const FrameOutcome& f : r.frames) {
      if (f.solved && !f.false_frame && f.calibrated) {
        rms.push_back(f.reprojection_rms_px);
        if (f.reprojection_max_px < 1.0) ++under_1px;
      }
    }
    std::sort(rms.begin(), rms.end());
    double max_star = 0;
    for (const FrameOutcome& f : r.frames) max_star = std::max(max_star, f.reprojection_max_px);
    readings.push_back({{"name", reading.name},
                        {"label", reading.label},
                        {"sigma_deg", reading.sigma_deg},
                        {"summary", StepJson(0, r)},
                        {"frames_all_stars_under_1px", under_1px},
                        {"reprojection_rms_median_px", rms.empty() ? NAN : rms[rms.size() / 2]},
                        {"reprojection_rms_max_px", rms.empty() ? NAN : rms.back()},
                        {"reprojection_star_max_px", max_star},
                        {"reprojection_ratio", r.reprojection_ratio},
                        {"frame_list", FrameListJson(r)}});
  }
  return json{{"command", Command(o, "fig6")},
              {"mode", "render"},
              {"frames_per_reading", n.fig6},
              {"focal_prior", "the true focal length 393.02 mm (Fig. 7 adds the focal error)"},
              {"paper", "re-projection error < 1 px"},
              {"readings", readings}};
}

json RunFig7(const PaperOptions& o, const PaperFrameCounts& n, const Catalog& catalog,
             const std::shared_ptr<const std::vector<ObservedImage>>& pool, Progress* progress) {
  constexpr double kMin = 392.5, kMax = 407.5, kStep = 0.5;
  const int steps = static_cast<int>(std::lround((kMax - kMin) / kStep)) + 1;
  json conditions = json::array();
  std::vector<std::pair<std::string, std::array<double, 3>>> list = {{"no mount error", {0, 0, 0}}};
  for (const Reading& r : Readings()) list.push_back({"mount errors, reading " + r.name, r.sigma_deg});
  for (size_t c = 0; c < list.size(); ++c) {
    ExperimentOptions e = BaseOptions();
    e.frames = steps * n.solves;
    e.seed = Seed(o.seed, kFig7, c);
    e.pool = pool;
    e.mount_sigma_deg = list[c].second;
    e.focal_prior_min_mm = kMin;
    e.focal_prior_max_mm = kMax;
    e.focal_prior_step_mm = kStep;
    const ExperimentReport r = RunIdentifyExperiment(e, catalog, progress->PerFrame("fig7", list[c].first, kSolveCost));
    json step_list = json::array();
    double min_rate = 1, min_quad = 1, max_false = 0;
    for (int s = 0; s < steps; ++s) {
      const ExperimentReport sub = Subset(r, [&](const FrameOutcome& f) { return f.index % steps == s; });
      step_list.push_back(StepJson(kMin + s * kStep, sub));
      min_rate = std::min(min_rate, sub.star_identification_rate);
      min_quad = std::min(min_quad, sub.quad_identification_rate);
      max_false = std::max(max_false, sub.false_identification_fraction);
    }
    conditions.push_back({{"name", list[c].first},
                          {"sigma_deg", list[c].second},
                          {"min_star_identification_rate", min_rate},
                          {"min_quad_identification_rate", min_quad},
                          {"max_false_identification_fraction", max_false},
                          {"steps", step_list}});
  }
  return json{{"command", Command(o, "fig7")},
              {"mode", "render (pooled images: " + std::to_string(pool->size()) + " rendered frames, detected once)"},
              {"frames_per_step", n.solves},
              {"true_focal_mm", kTrueFocalMm},
              {"five_mm_error_prior_mm", 398.0},
              {"paper", "star identification > 97.4 % for a prior in [392.5, 407.5] mm; quadrilateral identification 100 %"},
              {"conditions", conditions}};
}

// ------------------------------------------------------------------------------------------
// Fig. 8: the three-camera registration.
DetectedStar ExactDetection(const PredictedStar& s) {
  DetectedStar d;
  d.u_px = s.uv_px.x();
  d.v_px = s.uv_px.y();
  d.position_sigma_px = 0.01;  // exact positions: a nominal sigma for the weights
  d.flux_adu = std::pow(10.0, -0.4 * (s.mag - 20.0));
  d.flux_sigma_adu = d.flux_adu / 100;
  d.snr = d.detection_sigma = 100;
  d.fwhm_px = 2.4;
  d.area_px = 9;
  return d;
}

json PairsJson(const RegistrationResult& reg, const simulate::SimulationResult& sim, bool with_residuals) {
  json pairs = json::array();
  for (const CameraPair& p : reg.pairs) {
    const simulate::SimulatedImage& ti = sim.images[p.view_i];
    const simulate::SimulatedImage& tj = sim.images[p.view_j];
    const Eigen::Quaterniond truth = ti.true_cam_from_enu * tj.true_cam_from_enu.conjugate();
    const Eigen::Quaterniond truth_image = ImageFrameFromEnu(CameraModel{ti.true_intrinsics, ti.true_cam_from_enu}) *
                                           ImageFrameFromEnu(CameraModel{tj.true_intrinsics, tj.true_cam_from_enu}).conjugate();
    json residuals = json::array();
    if (with_residuals) {
      for (const PairStar& s : p.stars) residuals.push_back(Uv(s.residual_px));
    }
    pairs.push_back({{"camera_i", p.camera_i},
                     {"camera_j", p.camera_j},
                     {"stars", p.stars.size()},
                     {"rms_px", p.rms_px},
                     {"rms_norm_px", p.rms_norm_px},
                     {"max_px", p.max_px},
                     {"rotation_angle_deg", p.rotation_angle_deg},
                     {"true_rotation_angle_deg", Eigen::AngleAxisd(truth).angle() * kRadToDeg},
                     {"rotation_error_arcsec", AngleArcsec(p.cam_i_from_cam_j, truth)},
                     {"rotation_sigma_arcsec", json::array({p.rotation_sigma_arcsec.x(), p.rotation_sigma_arcsec.y(), p.rotation_sigma_arcsec.z()})},
                     {"image_rotation_error_arcsec", AngleArcsec(p.image_i_from_image_j, truth_image)},
                     {"residuals_px", residuals}});
  }
  return pairs;
}

json RunFig8(const PaperOptions& o, const Catalog& catalog, Progress* progress) {
  const json doc = simulate::ScenarioRig("paper-orion");
  const Rig rig = ParseRig(doc, "paper-orion");
  simulate::SimulateOptions so;
  so.seed = Seed(o.seed, kFig8);
  const simulate::SimulationResult sim = simulate::SimulateRig(rig, catalog, so);
  std::vector<Image> images;
  for (const simulate::SimulatedImage& im : sim.images) images.push_back(im.render.image);
  const RegistrationResult reg = RegisterImages(sim.user_rig, images, catalog);
  progress->Advance("fig8", "rendered registration", 3 * kRenderCost);

  // The same rig without refraction, from exact centroids.
  json flat = doc;
  flat.erase("weather");
  const Rig flat_rig = ParseRig(flat, "paper-orion (no atmosphere)");
  const simulate::SimulationResult flat_sim = simulate::SimulateRig(flat_rig, catalog, so);
  std::vector<RegisteredView> views;
  for (size_t c = 0; c < flat_sim.images.size(); ++c) {
    DetectionResult det;
    det.summary.width = flat_sim.images[c].render.image.width;
    det.summary.height = flat_sim.images[c].render.image.height;
    std::vector<const PredictedStar*> stars;
    for (const simulate::TruthStar& t : flat_sim.images[c].stars) {
      // Stars as bright as the render detects (paper-orion: ~V 9) and inside the image.
      if (t.companion || !t.star.in_image || t.star.mag > 8.8) continue;
      const Eigen::Vector2d& uv = t.star.uv_px;
      if (uv.x() < 0 || uv.y() < 0 || uv.x() > det.summary.width - 1 || uv.y() > det.summary.height - 1) continue;
      stars.push_back(&t.star);
    }
    std::stable_sort(stars.begin(), stars.end(), [](const PredictedStar* a, const PredictedStar* b) { return a->mag < b->mag; });
    for (const PredictedStar* s : stars) det.stars.push_back(ExactDetection(*s));
    det.summary.stars = static_cast<int>(det.stars.size());
    RegisteredView v;
    v.camera = flat_sim.user_rig.cameras[c].name;
    v.camera_index = static_cast<int>(c);
    v.exposure_index = 0;
    v.solve = SolveDetections(det, det.summary.width, det.summary.height,
                              HintsFromRig(flat_sim.user_rig, flat_sim.user_rig.cameras[c], flat_sim.user_rig.exposures[0]),
                              catalog);
    views.push_back(std::move(v));
  }
  const RegistrationResult exact = RegisterSolved(flat_sim.user_rig, std::move(views), catalog);
  progress->Advance("fig8", "exact centroids", 3 * kRenderCost);

  // cam_a: the annotated image (a 4x binned preview), identified stars, the quadrilateral.
  const RegisteredView& view = reg.views[0];
  const SolveResult& solve = view.solve;
  constexpr int kBin = 6;
  const Image& full = images[0];
  Image binned(full.width / kBin, full.height / kBin);
  for (int v = 0; v < binned.height; ++v) {
    for (int u = 0; u < binned.width; ++u) {
      double sum = 0;
      for (int dv = 0; dv < kBin; ++dv)
        for (int du = 0; du < kBin; ++du) sum += full.at(u * kBin + du, v * kBin + dv);
      binned.at(u, v) = static_cast<float>(sum / (kBin * kBin));
    }
  }
  const std::string preview_name = "fig8_cam_a_image.png";
  WritePng8(o.out_dir / preview_name, AsinhPreview(binned));
  json identified = json::array();
  for (const SolvedStar& s : solve.stars) {
    identified.push_back({{"u_px", s.measured_uv_px.x()}, {"v_px", s.measured_uv_px.y()}, {"id", s.id},
                          {"name", s.name}, {"mag", s.mag}, {"outlier", s.outlier}});
  }
  json quad_observed = json::array(), quad_reference = json::array();
  {
    std::vector<int> observed_to_detection;
    const SolveOptions defaults;
    for (size_t i = 0; i < solve.detection.stars.size(); ++i) {
      if ((solve.detection.stars[i].flags & defaults.exclude_flags) != 0) continue;
      if (static_cast<int>(observed_to_detection.size()) >= defaults.max_observed_stars) break;
      observed_to_detection.push_back(static_cast<int>(i));
    }
    const IdentifyQuad& q = solve.identification.quad;
    for (int k = 0; k < 4 && solve.identification.identified; ++k) {
      if (q.observed[k] >= 0 && q.observed[k] < static_cast<int>(observed_to_detection.size())) {
        const DetectedStar& d = solve.detection.stars[observed_to_detection[q.observed[k]]];
        quad_observed.push_back(json::array({d.u_px, d.v_px}));
      }
      if (q.reference[k] >= 0 && q.reference[k] < static_cast<int>(solve.reference.stars.size())) {
        const PredictedStar& p = solve.reference.stars[q.reference[k]];
        quad_reference.push_back({{"u_px", p.uv_px.x()}, {"v_px", p.uv_px.y()}, {"id", p.id}, {"name", p.name}});
      }
    }
  }
  json reference = json::array();
  for (const PredictedStar& p : solve.reference.stars) {
    if (p.mag <= 8.5) reference.push_back(json::array({p.uv_px.x(), p.uv_px.y(), p.mag}));
  }
  json cameras = json::array();
  for (const RegisteredCamera& c : reg.cameras) {
    cameras.push_back({{"name", c.name}, {"focal_mm", c.focal_mm.value}, {"focal_sigma_mm", c.focal_mm.sigma}});
  }
  for (size_t c = 0; c < cameras.size() && c < sim.images.size(); ++c) {
    cameras[c]["true_focal_mm"] = std::abs(sim.images[c].true_intrinsics.fx) * rig.cameras[c].pixel_um / 1000.0;
  }
  const double focal_a = reg.cameras.empty() ? NAN : reg.cameras[0].focal_mm.value;
  return json{{"command", Command(o, "fig8")},
              {"mode", "render (3 cameras, detection, seeded solves, joint fit)"},
              {"summary", reg.summary.BriefReport()},
              {"registered_views", reg.summary.solved},
              {"pairs", PairsJson(reg, sim, true)},
              {"exact",
               {{"mode", "star list: exact centroids, no refraction (the paper's < 0.25 px case)"},
                {"summary", exact.summary.BriefReport()},
                {"pairs", PairsJson(exact, flat_sim, true)}}},
              {"cameras", cameras},
              {"pixel_arcsec", std::isfinite(focal_a) ? 6.5e-3 / focal_a * kRadToArcsec : NAN},
              {"paper_pixel_arcsec", "3.9 x 3.4"},
              {"cam_a",
               {{"image", preview_name},
                {"bin", kBin},
                {"width_px", full.width},
                {"height_px", full.height},
                {"identified", identified},
                {"quad_observed_px", quad_observed},
                {"quad_reference", quad_reference},
                {"reference", reference},
                {"detections", solve.detection.stars.size()}}},
              {"paper", "inter-camera re-projection error < 1 px; < 0.25 px without atmospheric and centroid error"}};
}

// ------------------------------------------------------------------------------------------
// Beyond the paper.
json Sweep(const std::string& name, const std::string& title, const std::string& parameter, const std::string& mode,
           const PaperOptions& o) {
  return json{{"name", name}, {"title", title}, {"parameter", parameter}, {"mode", mode},
              {"command", Command(o, name)}, {"steps", json::array()}, {"x_log", false}, {"x_decreasing", false}};
}

// The beyond-the-paper defaults: the paper's envelope (mount error 0.05 deg per axis, uniform)
// and a focal prior within 2 % of the truth (the paper's nominal 400 mm is 1.8 % off).
ExperimentOptions BeyondOptions() {
  ExperimentOptions e = BaseOptions();
  e.mount_error_deg = 0.05;
  e.focal_error = 0.02;
  e.solve.focal_tolerance = 0.04;
  return e;
}

void RunSteps(json* sweep, const std::vector<double>& xs, double cost, Progress* progress,
              const std::function<ExperimentOptions(double, int)>& options_for, const Catalog& catalog) {
  const std::string part = sweep->at("name");
  for (size_t i = 0; i < xs.size(); ++i) {
    const ExperimentOptions e = options_for(xs[i], static_cast<int>(i));
    std::ostringstream step;
    step << sweep->at("parameter").get<std::string>() << " " << xs[i];
    const ExperimentReport r = RunIdentifyExperiment(e, catalog, progress->PerFrame(part, step.str(), cost));
    (*sweep)["steps"].push_back(StepJson(xs[i], r));
  }
  SetEnvelope(sweep);
}

std::string Pct(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f %%", 100 * x);
  return buf;
}
std::string Num(double x, const char* unit, int digits = 3) {
  char buf[48];
  if (x != 0 && std::abs(x) < std::pow(10.0, -digits)) {
    std::snprintf(buf, sizeof buf, "%.1e%s", x, unit);  // too small for the fixed digits
  } else {
    std::snprintf(buf, sizeof buf, "%.*f%s", digits, x, unit);
  }
  return buf;
}

// The headline table: one row per figure, the paper's value beside skyreg's.
json Headline(const json& out) {
  json rows = json::array();
  auto row = [&](const std::string& figure, const std::string& quantity, const std::string& paper,
                 const std::string& skyreg, const std::string& mode, bool pass) {
    rows.push_back({{"figure", figure}, {"quantity", quantity}, {"paper", paper}, {"skyreg", skyreg},
                    {"mode", mode}, {"agrees", pass}});
  };
  if (out.contains("fig5")) {
    const json& f = out["fig5"];
    row("Fig. 5", "double star flagged as outlier", "yes", f["double_flagged"].get<bool>() ? "yes" : "no", "render",
        f["double_flagged"].get<bool>());
    row("Fig. 5", "other stars moved by removing it", "unchanged",
        "max " + Num(f["others_moved_max_px"].get<double>(), " px", 4) + ", RMS " +
            Num(f["others_moved_rms_px"].get<double>(), " px", 4),
        "render", f["others_moved_max_px"].get<double>() < 0.05);
  }
  if (out.contains("fig6")) {
    for (const json& r : out["fig6"]["readings"]) {
      const json& sum = r["summary"];
      const int frames = sum["frames"].get<int>();
      row("Fig. 6 " + r["name"].get<std::string>(), "re-projection error (every star of every frame)", "< 1 px",
          "worst star " + Num(r["reprojection_star_max_px"].get<double>(), " px") + "; median frame RMS " +
              Num(r["reprojection_rms_median_px"].get<double>(), " px") + "; " +
              std::to_string(r["frames_all_stars_under_1px"].get<int>()) + "/" + std::to_string(frames) +
              " frames all < 1 px",
          "render", r["reprojection_star_max_px"].get<double>() < 1.0);
      row("Fig. 6 " + r["name"].get<std::string>(), "star identification rate", "> 97.4 % (section 4)",
          Pct(sum["star_identification_rate"].get<double>()) + ", false " +
              Pct(sum["false_identification_fraction"].get<double>()) + ", frames " +
              Pct(sum["frame_identification_rate"].get<double>()),
          "render", sum["star_identification_rate"].get<double>() > 0.974);
    }
  }
  if (out.contains("fig7")) {
    for (const json& c : out["fig7"]["conditions"]) {
      row("Fig. 7", "star identification, worst focal step (" + c["name"].get<std::string>() + ")", "> 97.4 %",
          Pct(c["min_star_identification_rate"].get<double>()) + ", false <= " +
              Pct(c["max_false_identification_fraction"].get<double>()),
          "render, pooled", c["min_star_identification_rate"].get<double>() > 0.974);
      row("Fig. 7", "quadrilateral identification, worst step (" + c["name"].get<std::string>() + ")", "100 %",
          Pct(c["min_quad_identification_rate"].get<double>()), "render, pooled",
          c["min_quad_identification_rate"].get<double>() >= 1.0);
    }
  }
  if (out.contains("fig8")) {
    const json& f = out["fig8"];
    double worst = 0, worst_exact = 0, rot = 0, rot_image = 0;
    for (const json& p : f["pairs"]) {
      worst = std::max(worst, p["max_px"].get<double>());
      rot = std::max(rot, p["rotation_error_arcsec"].get<double>());
      rot_image = std::max(rot_image, p["image_rotation_error_arcsec"].get<double>());
    }
    for (const json& p : f["exact"]["pairs"]) worst_exact = std::max(worst_exact, p["max_px"].get<double>());
    row("Fig. 8", "inter-camera re-projection error, worst star of 3 pairs", "< 1 px", Num(worst, " px"), "render",
        worst < 1.0);
    row("Fig. 8", "the same without atmospheric and centroid error", "< 0.25 px", Num(worst_exact, " px", 4),
        "star list (exact centroids)", worst_exact < 0.25);
    row("Fig. 8", "relative rotation vs truth, worst pair (camera frame / image frame)", "-",
        Num(rot, "\"", 2) + " / " + Num(rot_image, "\"", 2), "render", true);
    if (f["pixel_arcsec"].is_number()) {
      row("Section 4", "angular pixel size", "3.9\" x 3.4\"", Num(f["pixel_arcsec"].get<double>(), "\" square", 3),
          "render", true);
    }
  }
  if (out.contains("sweeps")) {
    for (const json& s : out["sweeps"]) {
      auto text = [](const json& v) {
        if (v.is_null()) return std::string("-");
        std::ostringstream os;
        os << v.get<double>();
        return os.str();
      };
      const std::string ends = text(s["skyreg_envelope_end"]);
      const std::string breaks = s["breaks_at"].is_null() ? "did not break in the swept range"
                                                           : "breaks at " + text(s["breaks_at"]);
      row("Beyond", s["title"].get<std::string>() + " [" + s["parameter"].get<std::string>() + "]",
          "envelope " + text(s["paper_envelope_end"]), "envelope " + ends + "; " + breaks, s["mode"].get<std::string>(), true);
    }
  }
  return rows;
}

}  // namespace

void PaperOptions::Check() const {
  SKYREG_REQUIRE(frames >= 1, "--frames must be >= 1, got " << frames);
  const std::vector<std::string> parts = PaperParts();
  for (const std::string& p : only) {
    SKYREG_REQUIRE(std::find(parts.begin(), parts.end(), p) != parts.end(),
                   "--only: unknown part \"" << p << "\" (known: fig5 fig6 fig7 fig8 mount focal centroid stars doubles hot cloud distortion)");
  }
  SKYREG_REQUIRE(!out_dir.empty(), "--out: an output directory is required");
}

std::filesystem::path DefaultReportScript() { return SKYREG_PAPER_REPORT_SCRIPT; }

PaperFrameCounts FrameCountsFor(int frames) {
  PaperFrameCounts n;
  n.fig6 = frames;
  n.pool = std::max(2, frames / 10);
  n.solves = std::max(4, frames / 10);
  n.starlist = std::max(10, frames / 2);
  n.renders = std::max(1, frames / 50);
  return n;
}

std::vector<std::string> PaperParts() {
  return {"fig5", "fig6", "fig7", "fig8", "mount", "focal", "centroid", "stars", "doubles", "hot", "cloud", "distortion"};
}

nlohmann::json RunPaperStudy(const PaperOptions& o, const Catalog& catalog, const PaperProgressCallback& callback) {
  o.Check();
  const PaperFrameCounts n = FrameCountsFor(o.frames);
  auto want = [&](const std::string& part) {
    return o.only.empty() || std::find(o.only.begin(), o.only.end(), part) != o.only.end();
  };
  // Sweep values, easiest first.
  const std::vector<double> mount_deg = {0.05, 0.1, 0.2, 0.5, 1, 2, 3, 5, 8, 12, 16, 20};
  const std::vector<double> focal_pct = {1, 2, 3.7, 5, 10, 15, 20, 25, 30, 35, 40};
  const std::vector<double> centroid_px = {0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0};
  const std::vector<double> star_count = {0, 80, 50, 30, 20, 15, 12, 10, 8, 6, 5};  // 0 = all
  const std::vector<double> double_fraction = {0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0};
  const std::vector<double> hot_fraction = {0, 2e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2};
  const std::vector<double> cloud_fraction = {0, 0.2, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 1.0};
  // Ordered by |k1| so that the envelope (the first failing step) holds for both signs.
  const std::vector<double> k1_values = {0, -0.01, 0.01, -0.02, 0.02, -0.04, 0.04, -0.06, 0.06, -0.08, 0.08, -0.1, 0.1};

  // Estimated work, for the progress fraction.
  const bool need_pool = want("fig7") || want("mount") || want("focal") || want("stars");
  double total = 0;
  if (want("fig5")) total += 1.25 * kRenderCost;
  if (want("fig6")) total += 2 * n.fig6 * kRenderCost;
  if (need_pool) total += n.pool * kRenderCost;
  if (want("fig7")) total += 3 * 31 * n.solves * kSolveCost;
  if (want("fig8")) total += 6 * kRenderCost;
  if (want("mount")) total += mount_deg.size() * n.solves * kSolveCost;
  if (want("focal")) total += focal_pct.size() * n.solves * kSolveCost;
  if (want("centroid")) total += centroid_px.size() * n.starlist * kStarListCost;
  if (want("stars")) total += star_count.size() * n.solves * kSolveCost;
  if (want("doubles")) total += double_fraction.size() * n.renders * kRenderCost;
  if (want("hot")) total += hot_fraction.size() * n.renders * kRenderCost;
  if (want("cloud")) total += cloud_fraction.size() * n.renders * kRenderCost;
  if (want("distortion")) total += k1_values.size() * n.renders * kWideRenderCost;
  Progress progress(total, callback);

  json out{{"format", "skyreg-paper-study"},
           {"version", 1},
           {"frames", o.frames},
           {"seed", o.seed},
           {"frame_counts",
            {{"fig6_per_reading", n.fig6}, {"pool_images", n.pool}, {"solves_per_step", n.solves},
             {"starlist_per_step", n.starlist}, {"renders_per_step", n.renders}}},
           {"command", "skyreg experiment paper --out DIR --frames " + std::to_string(o.frames) + " --seed " +
                           std::to_string(o.seed)},
           {"paper", "Zhang et al. 2017, Optics and Precision Engineering 25(6):1679-1687, section 4"}};
  if (want("fig5")) out["fig5"] = RunFig5(o, catalog, &progress);
  if (want("fig6")) out["fig6"] = RunFig6(o, n, catalog, &progress);
  std::shared_ptr<const std::vector<ObservedImage>> pool;
  if (need_pool) {
    ExperimentOptions e = BaseOptions();
    e.seed = Seed(o.seed, kPool);
    pool = std::make_shared<const std::vector<ObservedImage>>(RenderObservedImages(e, catalog, n.pool));
    progress.Advance("pool", "rendering the pooled images", n.pool * kRenderCost);
  }
  if (want("fig7")) out["fig7"] = RunFig7(o, n, catalog, pool, &progress);
  if (want("fig8")) out["fig8"] = RunFig8(o, catalog, &progress);

  const std::string pooled = "render (pooled images: " + std::to_string(n.pool) + " rendered frames, detected once; the hints change)";
  json sweeps = json::array();
  if (want("mount")) {
    json s = Sweep("mount", "Mount pointing error", "mount error per axis (uniform, deg)", pooled, o);
    s["x_log"] = true;
    s["paper_envelope_end"] = 0.05;
    s["paper_envelope_note"] = "the paper: pointing error < 0.05 deg";
    s["setup"] = "reported az, el, roll each off by U(-E, E); pointing tolerance max(1, 1.25 E) deg; focal prior within 2 %";
    RunSteps(&s, mount_deg, kSolveCost, &progress, [&](double x, int i) {
      ExperimentOptions e = BeyondOptions();
      e.seed = Seed(o.seed, kMount, i);
      e.frames = n.solves;
      e.pool = pool;
      e.mount_error_deg = x;
      e.solve.pointing_tolerance_deg = std::min(30.0, std::max(1.0, 1.25 * x));
      return e;
    }, catalog);
    sweeps.push_back(s);
  }
  if (want("focal")) {
    json s = Sweep("focal", "Focal-length prior error", "focal prior error (%)", pooled, o);
    s["x_log"] = true;
    s["paper_envelope_end"] = 3.7;
    s["paper_envelope_note"] = "the paper: prior in [392.5, 407.5] mm, at most 3.7 % from 393.02 mm";
    s["setup"] = "prior f_true (1 +- F), sign alternating; focal tolerance min(0.499, F / (1 - F) + 0.01) (the solver accepts < 0.5)";
    RunSteps(&s, focal_pct, kSolveCost, &progress, [&](double x, int i) {
      ExperimentOptions e = BeyondOptions();
      e.seed = Seed(o.seed, kFocal, i);
      e.frames = n.solves;
      e.pool = pool;
      e.focal_error = x / 100;
      e.focal_error_signed = true;
      e.solve.focal_tolerance = std::min(0.499, e.focal_error / (1 - e.focal_error) + 0.01);
      return e;
    }, catalog);
    sweeps.push_back(s);
  }
  if (want("centroid")) {
    json s = Sweep("centroid", "Centroid noise", "centroid noise sigma per axis (px)",
                   "star list (skyreg's own sky model: truth positions + Gaussian noise, no rendering)", o);
    s["x_log"] = true;
    s["paper_envelope_end"] = 0.5;
    s["paper_envelope_note"] = "the paper: centroid error ~0.5 px in practice";
    s["setup"] = "truth positions of the stars the render detects (logistic dropout at V 9.0) plus Gaussian noise";
    RunSteps(&s, centroid_px, kStarListCost, &progress, [&](double x, int i) {
      ExperimentOptions e = BeyondOptions();
      e.mode = FrameMode::kStarList;
      e.seed = Seed(o.seed, kCentroid, i);
      e.frames = n.starlist;
      e.centroid_sigma_px = x;
      return e;
    }, catalog);
    sweeps.push_back(s);
  }
  if (want("stars")) {
    json s = Sweep("stars", "Star count (limiting magnitude)", "stars detected", pooled, o);
    s["x_log"] = true;
    s["x_decreasing"] = true;
    s["paper_envelope_end"] = nullptr;
    s["paper_envelope_note"] = "the paper: one Orion frame (~130 stars here); no star-count limit studied";
    s["setup"] = "only the brightest n detections kept (a brighter limiting magnitude); step 'all' plotted at the mean count";
    RunSteps(&s, star_count, kSolveCost, &progress, [&](double x, int i) {
      ExperimentOptions e = BeyondOptions();
      e.seed = Seed(o.seed, kStars, i);
      e.frames = n.solves;
      e.pool = pool;
      e.max_detections = static_cast<int>(x);
      return e;
    }, catalog);
    // Step "all": its x is the mean number of detections.
    json& first = s["steps"][0];
    first["x"] = std::round(first["observed_stars_mean"].get<double>());
    s["paper_envelope_end"] = first["x"];
    SetEnvelope(&s);
    sweeps.push_back(s);
  }
  if (want("doubles")) {
    json s = Sweep("doubles", "Double stars", "fraction of bright stars with a close companion", "render", o);
    s["paper_envelope_end"] = 0.01;
    s["paper_envelope_note"] = "the paper: one double star in the field (Fig. 5)";
    s["setup"] = "companions 3-8 arcsec from randomly chosen stars among the 100 brightest, 0-1.5 mag fainter";
    RunSteps(&s, double_fraction, kRenderCost, &progress, [&](double x, int i) {
      simulate::RandomSampler rng(Seed(o.seed, kDoubles, 100 + i));
      constexpr int kCandidates = 100;  // cam_a has ~130 stars in its image; the 100 brightest
      std::vector<int> ranks(kCandidates);
      for (int r = 0; r < kCandidates; ++r) ranks[r] = r + 1;
      for (int r = kCandidates - 1; r > 0; --r) std::swap(ranks[r], ranks[rng.Index(r + 1)]);
      json companions = json::array();
      const int count = static_cast<int>(std::lround(x * kCandidates));
      for (int c = 0; c < count; ++c) {
        companions.push_back({{"primary_rank", ranks[c]},
                              {"camera", "cam_a"},
                              {"separation_arcsec", 3 + 5 * rng.Uniform()},
                              {"position_angle_deg", 360 * rng.Uniform()},
                              {"delta_mag", 1.5 * rng.Uniform()}});
      }
      ExperimentOptions e = BeyondOptions();
      e.seed = Seed(o.seed, kDoubles, i);
      e.frames = n.renders;
      e.rig = PaperRigWithCompanions(companions);
      return e;
    }, catalog);
    sweeps.push_back(s);
  }
  if (want("hot")) {
    json s = Sweep("hot", "Hot pixels", "fraction of hot pixels", "render", o);
    s["x_log"] = "symlog";
    s["paper_envelope_end"] = nullptr;
    s["paper_envelope_note"] = "the paper: not studied (the scenario's default is 2e-5)";
    s["setup"] = "hot pixels with 4000-20000 e- excess over a 17 Mpx frame";
    RunSteps(&s, hot_fraction, kRenderCost, &progress, [&](double x, int i) {
      json doc = simulate::ScenarioRig("paper-orion");
      doc["simulation"]["image"]["hot_pixel_fraction"] = x;
      ExperimentOptions e = BeyondOptions();
      e.seed = Seed(o.seed, kHot, i);
      e.frames = n.renders;
      e.rig = doc;
      return e;
    }, catalog);
    sweeps.push_back(s);
  }
  if (want("cloud")) {
    json s = Sweep("cloud", "Partial cloud cover", "fraction of the image under cloud", "render", o);
    s["paper_envelope_end"] = 0;
    s["paper_envelope_note"] = "the paper: clear sky";
    s["setup"] = "an opaque cloud (12 mag extinction) over the right part of the image (all of it at 1.0), 200 px soft edge";
    RunSteps(&s, cloud_fraction, kRenderCost, &progress, [&](double x, int i) {
      json doc = simulate::ScenarioRig("paper-orion");
      if (x > 0) {
        // Fraction 1: the edge (and its ramp) beyond the left border.
        const double offset_px = x >= 1.0 ? -2304.0 - 200.0 : 4608 * (0.5 - x);
        doc["simulation"]["image"]["cloud"] = {{"extinction_mag", 12.0}, {"direction_deg", 0.0},
                                               {"offset_px", offset_px}, {"edge_width_px", 200.0}};
      }
      ExperimentOptions e = BeyondOptions();
      e.seed = Seed(o.seed, kCloud, i);
      e.frames = n.renders;
      e.rig = doc;
      return e;
    }, catalog);
    sweeps.push_back(s);
  }
  if (want("distortion")) {
    json s = Sweep("distortion", "Lens distortion on a wide field", "radial distortion k1", "render (single-wide: 35 mm, 29 x 22 deg, 4000 x 3000 px)", o);
    s["paper_envelope_end"] = 0;
    s["paper_envelope_note"] = "the paper: no distortion model (400 mm lens)";
    s["setup"] = "true k1 unknown to the solve (k2 = p1 = p2 = 0); mount error 0.3 deg per axis; focal prior within 2 %";
    s["x_order"] = "by |k1|: barrel (k1 < 0) and pincushion (k1 > 0) alternately; the envelope is in |k1|";
    s["envelope_abs"] = true;
    RunSteps(&s, k1_values, kWideRenderCost, &progress, [&](double x, int i) {
      json doc = simulate::ScenarioRig("single-wide");
      doc["simulation"]["cameras"]["wide"]["distortion"] = {{"k1", x}, {"k2", 0.0}, {"k3", 0.0}, {"p1", 0.0}, {"p2", 0.0}};
      ExperimentOptions e = BeyondOptions();
      e.scenario = "single-wide";
      e.camera = "wide";
      e.seed = Seed(o.seed, kDistortion, i);
      e.frames = n.renders;
      e.mount_error_deg = 0.3;
      e.rig = doc;
      return e;
    }, catalog);
    sweeps.push_back(s);
  }
  out["sweeps"] = sweeps;
  out["headline"] = Headline(out);
  return out;
}

}  // namespace skyreg::experiment
