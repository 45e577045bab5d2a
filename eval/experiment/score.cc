// Scoring of one frame against truth, aggregation over frames, JSON and table output.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "eval/experiment/experiment.h"
#include "skyreg/util/error.h"
#include "skyreg/util/median.h"

namespace skyreg::experiment {
namespace {

// numpy's median (util/median.h); 0 when no frame has the timing.
double Median(const std::vector<double>& v) { return skyreg::Median(v, 0.0); }

double Ratio(double a, double b) { return b > 0 ? a / b : 0.0; }

}  // namespace

IdentificationScore& IdentificationScore::operator+=(const IdentificationScore& o) {
  detections += o.detections;
  with_counterpart += o.with_counterpart;
  identified += o.identified;
  correct += o.correct;
  wrong += o.wrong;
  outliers += o.outliers;
  return *this;
}

IdentificationScore ScoreIdentifications(std::span<const std::string> truth_id_by_detection,
                                         std::span<const SolvedStar> solved) {
  IdentificationScore score;
  score.detections = static_cast<int>(truth_id_by_detection.size());
  for (const std::string& id : truth_id_by_detection) {
    if (!id.empty()) ++score.with_counterpart;
  }
  for (const SolvedStar& s : solved) {
    SKYREG_CHECK(s.detection_index >= 0 &&
                     static_cast<size_t>(s.detection_index) < truth_id_by_detection.size(),
                 "solved star detection_index " << s.detection_index << " out of range");
    if (s.outlier) ++score.outliers;
    ++score.identified;
    const std::string& truth_id = truth_id_by_detection[s.detection_index];
    if (!truth_id.empty() && truth_id == s.id) {
      ++score.correct;
    } else {
      ++score.wrong;
    }
  }
  return score;
}

MappingError CompareMaps(const std::vector<std::pair<std::string, Eigen::Vector2d>>& truth_uv,
                         const std::vector<std::pair<std::string, Eigen::Vector2d>>& solved_uv) {
  std::map<std::string, Eigen::Vector2d> solved(solved_uv.begin(), solved_uv.end());
  MappingError m;
  double sum_sq = 0;
  for (const auto& [id, uv] : truth_uv) {
    auto it = solved.find(id);
    if (it == solved.end()) continue;
    const double d = (it->second - uv).norm();
    sum_sq += d * d;
    m.max_px = std::max(m.max_px, d);
    ++m.stars;
  }
  m.rms_px = m.stars > 0 ? std::sqrt(sum_sq / m.stars) : 0.0;
  return m;
}

void Aggregate(ExperimentReport* r) {
  r->total = {};
  r->frames_solved = r->frames_false = r->frames_calibrated = r->frames_quad_correct = 0;
  double focal_sq = 0, focal_max = 0, map_sq = 0, map_max = 0, reproj_sq = 0, injected_sq = 0,
         ratio_max = 0, z_sq = 0;
  int map_n = 0, z_n = 0;
  std::vector<double> t_sim, t_det, t_pred, t_id, t_cal, t_tot;
  for (const FrameOutcome& f : r->frames) {
    r->total += f.score;
    if (f.quad_correct) ++r->frames_quad_correct;
    t_sim.push_back(f.simulate_ms);
    t_det.push_back(f.timings.detect_ms);
    t_pred.push_back(f.timings.predict_ms);
    t_id.push_back(f.timings.identify_ms);
    t_cal.push_back(f.timings.calibrate_ms);
    t_tot.push_back(f.timings.total_ms);
    if (!f.solved) continue;
    ++r->frames_solved;
    if (f.false_frame) ++r->frames_false;
    if (f.false_frame || !f.calibrated) continue;
    ++r->frames_calibrated;
    const double e_pct = 100.0 * (f.focal_mm / f.focal_true_mm - 1.0);
    focal_sq += e_pct * e_pct;
    focal_max = std::max(focal_max, std::abs(e_pct));
    map_sq += f.mapping.rms_px * f.mapping.rms_px * f.mapping.stars;
    map_n += f.mapping.stars;
    map_max = std::max(map_max, f.mapping.max_px);
    reproj_sq += f.reprojection_rms_px * f.reprojection_rms_px * f.fit_stars;
    injected_sq += f.injected_rms_px * f.injected_rms_px * f.fit_stars;
    ratio_max = std::max(ratio_max, Ratio(f.reprojection_rms_px, f.injected_rms_px));
    if (f.focal_sigma_mm > 0 && std::isfinite(f.focal_sigma_mm)) {
      const double z = (f.focal_mm - f.focal_true_mm) / f.focal_sigma_mm;
      z_sq += z * z;
      ++z_n;
    }
  }
  const int n = static_cast<int>(r->frames.size());
  r->star_identification_rate = Ratio(r->total.correct, r->total.with_counterpart);
  r->false_identification_fraction = Ratio(r->total.wrong, r->total.identified);
  r->frame_identification_rate = Ratio(r->frames_solved - r->frames_false, n);
  r->quad_identification_rate = Ratio(r->frames_quad_correct, n);
  r->focal_error_pct_rms = r->frames_calibrated > 0 ? std::sqrt(focal_sq / r->frames_calibrated) : 0;
  r->focal_error_pct_max = focal_max;
  r->mapping_rms_px = map_n > 0 ? std::sqrt(map_sq / map_n) : 0;
  r->mapping_max_px = map_max;
  r->reprojection_ratio = injected_sq > 0 ? std::sqrt(reproj_sq / injected_sq) : 0;
  r->reprojection_ratio_max = ratio_max;
  r->focal_honesty_rms = z_n > 0 ? std::sqrt(z_sq / z_n) : 0;
  r->median_simulate_ms = Median(t_sim);
  r->median_detect_ms = Median(t_det);
  r->median_predict_ms = Median(t_pred);
  r->median_identify_ms = Median(t_id);
  r->median_calibrate_ms = Median(t_cal);
  r->median_total_ms = Median(t_tot);
}

const char* FrameModeName(FrameMode mode) {
  switch (mode) {
    case FrameMode::kStarList: return "starlist";
    case FrameMode::kRender: return "render";
    case FrameMode::kRandom: return "random";
  }
  return "?";
}

nlohmann::json ReportToJson(const ExperimentReport& r, bool with_frames) {
  using nlohmann::json;
  const ExperimentOptions& o = r.options;
  json j{
      {"format", "skyreg-experiment-identify"},
      {"version", 1},
      {"options",
       {{"scenario", o.scenario},
        {"camera", r.camera},
        {"frames", o.frames},
        {"seed", o.seed},
        {"mode", FrameModeName(o.mode)},
        {"mount_error_deg", o.mount_error_deg},
        {"focal_prior_mm", o.focal_prior_step_mm > 0
                               ? json{o.focal_prior_min_mm, o.focal_prior_max_mm, o.focal_prior_step_mm}
                               : json(nullptr)},
        {"focal_error", o.focal_error},
        {"centroid_sigma_px", o.centroid_sigma_px},
        {"dropout_mag50", o.dropout_mag50},
        {"pointing_tolerance_deg", o.solve.pointing_tolerance_deg},
        {"focal_tolerance", o.solve.focal_tolerance},
        {"false_frame_px", o.false_frame_px}}},
      {"stars",
       {{"detections", r.total.detections},
        {"with_counterpart", r.total.with_counterpart},
        {"identified", r.total.identified},
        {"correct", r.total.correct},
        {"wrong", r.total.wrong},
        {"outliers", r.total.outliers},
        {"identification_rate", r.star_identification_rate},
        {"false_identification_fraction", r.false_identification_fraction}}},
      {"frames",
       {{"total", r.frames.size()},
        {"solved", r.frames_solved},
        {"false", r.frames_false},
        {"calibrated", r.frames_calibrated},
        {"identification_rate", r.frame_identification_rate},
        {"quad_correct", r.frames_quad_correct},
        {"quad_identification_rate", r.quad_identification_rate}}},
      {"calibration",
       {{"focal_error_pct_rms", r.focal_error_pct_rms},
        {"focal_error_pct_max", r.focal_error_pct_max},
        {"mapping_rms_px", r.mapping_rms_px},
        {"mapping_max_px", r.mapping_max_px},
        {"reprojection_to_injected_rms_ratio", r.reprojection_ratio},
        {"reprojection_to_injected_rms_ratio_max", r.reprojection_ratio_max},
        {"focal_honesty_rms", r.focal_honesty_rms}}},
      {"timing_median_ms",
       {{"simulate", r.median_simulate_ms},
        {"detect", r.median_detect_ms},
        {"predict", r.median_predict_ms},
        {"identify", r.median_identify_ms},
        {"calibrate", r.median_calibrate_ms},
        {"solve_total", r.median_total_ms}}}};
  if (with_frames) {
    json frames = json::array();
    for (const FrameOutcome& f : r.frames) {
      frames.push_back({{"index", f.index},
                        {"seed", f.seed},
                        {"focal_prior_mm", f.focal_prior_mm},
                        {"focal_true_mm", f.focal_true_mm},
                        {"pointing_error_deg", f.pointing_error_deg},
                        {"solved", f.solved},
                        {"false_frame", f.false_frame},
                        {"reason", f.reason},
                        {"detections", f.score.detections},
                        {"with_counterpart", f.score.with_counterpart},
                        {"identified", f.score.identified},
                        {"correct", f.score.correct},
                        {"wrong", f.score.wrong},
                        {"outliers", f.score.outliers},
                        {"quad_correct", f.quad_correct},
                        {"mapping_rms_px", f.mapping.rms_px},
                        {"mapping_max_px", f.mapping.max_px},
                        {"calibrated", f.calibrated},
                        {"focal_mm", f.focal_mm},
                        {"focal_sigma_mm", f.focal_sigma_mm},
                        {"reprojection_rms_px", f.reprojection_rms_px},
                        {"injected_rms_px", f.injected_rms_px},
                        {"reprojection_max_px", f.reprojection_max_px},
                        {"simulate_ms", f.simulate_ms},
                        {"solve_total_ms", f.timings.total_ms}});
    }
    j["frame_list"] = std::move(frames);
  }
  return j;
}

std::string ReportTable(const ExperimentReport& r) {
  std::ostringstream os;
  char line[256];
  auto row = [&](const char* name, const std::string& value, const char* target) {
    std::snprintf(line, sizeof line, "  %-44s %-22s %s\n", name, value.c_str(), target);
    os << line;
  };
  auto fmt = [](const char* f, double a, double b = 0, double c = 0) {
    char buf[96];
    std::snprintf(buf, sizeof buf, f, a, b, c);
    return std::string(buf);
  };
  const ExperimentOptions& o = r.options;
  os << "experiment identify: " << o.scenario << " / " << r.camera << ", " << r.frames.size()
     << " frames, mode " << FrameModeName(o.mode) << ", seed " << o.seed << "\n";
  row("star identification rate", fmt("%.3f %% (%.0f/%.0f)", 100 * r.star_identification_rate,
                                      r.total.correct, r.total.with_counterpart), ">= 99.5 %");
  row("identified stars rejected by calibration", fmt("%.0f", r.total.outliers), "(reported)");
  row("false identifications / identifications",
      fmt("%.3f %% (%.0f/%.0f)", 100 * r.false_identification_fraction, r.total.wrong,
          r.total.identified), "<= 0.1 %");
  const bool random = o.mode == FrameMode::kRandom;
  row(random ? "frames identified (any is false)" : "frames identified",
      fmt("%.1f %% (%.0f/%.0f)", 100 * Ratio(r.frames_solved, r.frames.size()), r.frames_solved, r.frames.size()),
      random ? "0" : "all (paper) / >= 99 %");
  row("false frame identifications", fmt("%.0f", r.frames_false), "0");
  if (!random) {
    row("quadrilateral identification (frames)", fmt("%.1f %% (%.0f/%.0f)", 100 * r.quad_identification_rate, r.frames_quad_correct, r.frames.size()), "100 % (paper)");
  }
  if (o.mode != FrameMode::kRandom) {
    row("focal length error, RMS / max", fmt("%.4f / %.4f %%", r.focal_error_pct_rms, r.focal_error_pct_max), "<= 0.02 %");
    row("mapping error vs truth, RMS / max", fmt("%.4f / %.4f px", r.mapping_rms_px, r.mapping_max_px), "RMS <= 0.05 px");
    row("re-projection / injected centroid RMS", fmt("%.3f (worst %.3f)", r.reprojection_ratio, r.reprojection_ratio_max), "<= 1.1");
    row("focal honesty RMS(err / sigma)", fmt("%.3f (%.0f frames)", r.focal_honesty_rms, r.frames_calibrated), "0.7 - 1.3");
  }
  row("median ms: simulate / detect / predict", fmt("%.1f / %.1f / %.2f", r.median_simulate_ms, r.median_detect_ms, r.median_predict_ms), "");
  row("median ms: identify / calibrate / total", fmt("%.2f / %.2f / %.2f", r.median_identify_ms, r.median_calibrate_ms, r.median_total_ms), "identify < 5 ms");
  return os.str();
}

}  // namespace skyreg::experiment
