// eval/experiment/paper_mount_figs.cc: Figs. 6 and 7 of the paper study, the mount-error
// readings and the focal prior swept under them (paper.h).
#include <algorithm>
#include <array>
#include <cmath>

#include "eval/experiment/paper_parts.h"
#include "skyreg/util/error.h"

namespace skyreg::experiment::paper {
namespace {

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

}  // namespace

json RunFig6(const PaperContext& ctx) {
  const PaperOptions& o = ctx.options;
  const PaperFrameCounts& n = ctx.counts;
  const Catalog& catalog = ctx.catalog;
  Progress* progress = ctx.progress;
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

json RunFig7(const PaperContext& ctx) {
  const PaperOptions& o = ctx.options;
  const PaperFrameCounts& n = ctx.counts;
  const Catalog& catalog = ctx.catalog;
  const std::shared_ptr<const std::vector<ObservedImage>>& pool = ctx.pool;
  Progress* progress = ctx.progress;
  SKYREG_CHECK(pool != nullptr, "fig7 needs the pooled images");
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

}  // namespace skyreg::experiment::paper
