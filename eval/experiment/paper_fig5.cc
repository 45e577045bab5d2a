// eval/experiment/paper_fig5.cc: Fig. 5 of the paper study, a double star (paper.h).
#include <cmath>
#include <map>

#include "eval/experiment/paper_parts.h"
#include "skyreg/rig/rig.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/solve/solve.h"

namespace skyreg::experiment::paper {

json RunFig5(const PaperContext& c) {
  const PaperOptions& o = c.options;
  const Catalog& catalog = c.catalog;
  Progress* progress = c.progress;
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

}  // namespace skyreg::experiment::paper
