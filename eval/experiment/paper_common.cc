// eval/experiment/paper_common.cc: the pieces every part of the paper study shares (paper_parts.h).
#include <algorithm>
#include <cmath>
#include <sstream>

#include "eval/experiment/paper_parts.h"
#include "skyreg/simulate/random.h"
#include "skyreg/simulate/scenarios.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/util/median.h"
#include "skyreg/util/units.h"

namespace skyreg::experiment::paper {

uint64_t Seed(uint64_t seed, uint64_t stream, uint64_t step) {
  return simulate::DeriveSeed(seed, stream * 1000 + step);
}

std::string Command(const PaperOptions& o, const std::string& part) {
  std::ostringstream os;
  os << "skyreg experiment paper --out DIR --frames " << o.frames << " --seed " << o.seed << " --only " << part;
  return os.str();
}

ExperimentOptions BaseOptions() {
  ExperimentOptions o;
  o.scenario = "paper-orion";
  o.camera = "cam_a";
  o.mode = FrameMode::kRender;
  o.mount_error_deg = 0;
  return o;
}

ExperimentOptions BeyondOptions() {
  ExperimentOptions e = BaseOptions();
  e.mount_error_deg = 0.05;
  e.focal_error = 0.02;
  e.solve.focal_tolerance = 0.04;
  return e;
}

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
namespace {
double MedianOf(const std::vector<double>& v) { return Median(v, 0.0); }
}  // namespace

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

json FrameListJson(const ExperimentReport& r) {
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

json PaperRigWithCompanions(const json& companions) {
  json doc = simulate::ScenarioRig("paper-orion");
  doc["simulation"]["companions"] = companions;
  return doc;
}

double AngleArcsec(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return Eigen::AngleAxisd((a * b.conjugate()).normalized()).angle() * kRadToArcsec;
}

json Uv(const Eigen::Vector2d& uv) { return json::array({uv.x(), uv.y()}); }

}  // namespace skyreg::experiment::paper
