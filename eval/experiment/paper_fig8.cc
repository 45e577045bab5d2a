// eval/experiment/paper_fig8.cc: Fig. 8 of the paper study, the three-camera registration (paper.h).
#include <algorithm>
#include <cmath>

#include "eval/experiment/paper_parts.h"
#include "skyreg/image/preview.h"
#include "skyreg/register/pixel_map.h"
#include "skyreg/register/register.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/util/units.h"

namespace skyreg::experiment::paper {
namespace {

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

}  // namespace

json RunFig8(const PaperContext& c) {
  const PaperOptions& o = c.options;
  const Catalog& catalog = c.catalog;
  Progress* progress = c.progress;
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

}  // namespace skyreg::experiment::paper
