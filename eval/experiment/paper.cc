// The paper study (paper.h): Figs. 5-8 of Zhang et al. 2017 and the sweeps beyond them. This
// file holds the one table of parts and the driver; each figure has its own file
// (paper_parts.h lists them).
#include "eval/experiment/paper.h"

#include <algorithm>
#include <functional>
#include <memory>
#include <sstream>

#include "eval/experiment/paper_parts.h"
#include "skyreg/util/error.h"

namespace skyreg::experiment {
namespace {

using paper::json;
using paper::PaperContext;

// One part of the study: its name (PaperParts, --only), whether it solves on the pooled
// rendered images, its estimated CPU seconds (for the progress fraction only), and what it
// writes into the study's document.
struct Part {
  std::string name;
  bool pooled = false;
  std::function<double(const PaperFrameCounts&)> cost;
  std::function<void(const PaperContext&, json* out)> run;
};

std::vector<Part> MakeParts() {
  using namespace paper;
  std::vector<Part> parts = {
      {"fig5", false, [](const PaperFrameCounts&) { return 1.25 * kRenderCost; },
       [](const PaperContext& c, json* out) { (*out)["fig5"] = RunFig5(c); }},
      {"fig6", false, [](const PaperFrameCounts& n) { return 2 * n.fig6 * kRenderCost; },
       [](const PaperContext& c, json* out) { (*out)["fig6"] = RunFig6(c); }},
      {"fig7", true, [](const PaperFrameCounts& n) { return 3 * 31 * n.solves * kSolveCost; },
       [](const PaperContext& c, json* out) { (*out)["fig7"] = RunFig7(c); }},
      {"fig8", false, [](const PaperFrameCounts&) { return 6 * kRenderCost; },
       [](const PaperContext& c, json* out) { (*out)["fig8"] = RunFig8(c); }},
  };
  for (const SweepPart& s : Sweeps()) {
    parts.push_back({s.name, s.pooled,
                     [&s](const PaperFrameCounts& n) { return s.values.size() * (n.*s.frames_per_step) * s.unit_cost; },
                     [&s](const PaperContext& c, json* out) { (*out)["sweeps"].push_back(RunSweep(s, c)); }});
  }
  return parts;
}

const std::vector<Part>& Parts() {
  static const std::vector<Part> parts = MakeParts();
  return parts;
}

}  // namespace

std::vector<std::string> PaperParts() {
  std::vector<std::string> names;
  for (const Part& p : Parts()) names.push_back(p.name);
  return names;
}

void PaperOptions::Check() const {
  SKYREG_REQUIRE(frames >= 1, "--frames must be >= 1, got " << frames);
  const std::vector<std::string> parts = PaperParts();
  for (const std::string& p : only) {
    if (std::find(parts.begin(), parts.end(), p) != parts.end()) continue;
    std::ostringstream known;
    for (const std::string& name : parts) known << (name == parts.front() ? "" : " ") << name;
    SKYREG_REQUIRE(false, "--only: unknown part \"" << p << "\" (known: " << known.str() << ")");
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

nlohmann::json RunPaperStudy(const PaperOptions& o, const Catalog& catalog, const PaperProgressCallback& callback) {
  o.Check();
  const PaperFrameCounts n = FrameCountsFor(o.frames);
  std::vector<const Part*> run;
  for (const Part& p : Parts()) {
    if (o.only.empty() || std::find(o.only.begin(), o.only.end(), p.name) != o.only.end()) run.push_back(&p);
  }
  const bool need_pool = std::any_of(run.begin(), run.end(), [](const Part* p) { return p->pooled; });
  double total = need_pool ? n.pool * paper::kRenderCost : 0;
  for (const Part* p : run) total += p->cost(n);
  paper::Progress progress(total, callback);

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
  out["sweeps"] = json::array();
  PaperContext context{o, n, catalog, &progress, nullptr};
  for (const Part* p : run) {
    if (p->pooled && !context.pool) {
      // Rendered and detected once, before the first part that solves on them.
      ExperimentOptions e = paper::BaseOptions();
      e.seed = paper::Seed(o.seed, paper::kPool);
      context.pool = std::make_shared<const std::vector<ObservedImage>>(RenderObservedImages(e, catalog, n.pool));
      progress.Advance("pool", "rendering the pooled images", n.pool * paper::kRenderCost);
    }
    p->run(context, &out);
  }
  out["headline"] = paper::Headline(out);
  return out;
}

}  // namespace skyreg::experiment
