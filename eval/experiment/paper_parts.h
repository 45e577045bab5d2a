// eval/experiment/paper_parts.h: the pieces of the paper study (paper.h) shared by its parts,
// one file per figure: paper_fig5.cc (a double star), paper_mount_figs.cc (Figs. 6 and 7, the
// mount-error readings), paper_fig8.cc (the three-camera registration), paper_sweeps.cc (the
// sweeps beyond the paper, one table), paper_headline.cc (the headline table), and paper.cc
// (the table of parts and the driver). Internal to the study: not a public header.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "eval/experiment/experiment.h"
#include "eval/experiment/paper.h"
#include "skyreg/catalog/catalog.h"

namespace skyreg::experiment::paper {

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

uint64_t Seed(uint64_t seed, uint64_t stream, uint64_t step = 0);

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

// What every part gets: the options, the frame counts, the catalogue, the progress, and the
// pooled rendered images (null unless a part that needs them runs).
struct PaperContext {
  const PaperOptions& options;
  PaperFrameCounts counts;
  const Catalog& catalog;
  Progress* progress;
  std::shared_ptr<const std::vector<ObservedImage>> pool;
};

// The command line that runs one part alone.
std::string Command(const PaperOptions& o, const std::string& part);
// The study's base experiment: paper-orion cam_a, rendered.
ExperimentOptions BaseOptions();
// The beyond-the-paper defaults: the paper's envelope (mount error 0.05 deg per axis, uniform)
// and a focal prior within 2 % of the truth (the paper's nominal 400 mm is 1.8 % off).
ExperimentOptions BeyondOptions();
// A sub-report of the frames for which `keep` holds.
ExperimentReport Subset(const ExperimentReport& r, const std::function<bool(const FrameOutcome&)>& keep);
// One step of a figure or sweep: the report's rates, errors and median timings at x.
json StepJson(double x, const ExperimentReport& r);
// A step is inside skyreg's envelope when >= 95 % of its frames are identified correctly and
// no frame is false.
bool StepOk(const json& step);
// skyreg_envelope_end (the last step before the first failing one) and breaks_at of a sweep.
void SetEnvelope(json* sweep);
// Every frame of a report, briefly.
json FrameListJson(const ExperimentReport& r);
// The paper-orion rig with only cam_a's companions replaced (and everything else kept).
json PaperRigWithCompanions(const json& companions);
double AngleArcsec(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);
json Uv(const Eigen::Vector2d& uv);

// The figures (each returns its summary.json section).
json RunFig5(const PaperContext& c);
json RunFig6(const PaperContext& c);
json RunFig7(const PaperContext& c);
json RunFig8(const PaperContext& c);

// A sweep beyond the paper (paper_sweeps.cc): its steps, its cost, how a step is set up.
struct SweepPart {
  std::string name;
  std::vector<double> values;                  // easiest first
  int PaperFrameCounts::*frames_per_step;      // which frame count a step uses
  double unit_cost;                            // estimated CPU seconds per frame
  bool pooled;                                 // solves on the pooled rendered images
  std::function<json(const PaperContext&)> describe;  // the sweep's header (title, setup, envelope)
  std::function<ExperimentOptions(const PaperContext&, double x, int step)> step_options;
  std::function<void(json*)> finish;           // after the steps (may be empty)
};
const std::vector<SweepPart>& Sweeps();
json RunSweep(const SweepPart& sweep, const PaperContext& c);

// The headline table: one row per figure, the paper's value beside skyreg's.
json Headline(const json& out);

}  // namespace skyreg::experiment::paper
