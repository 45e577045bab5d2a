// eval/experiment/paper_sweeps.cc: the sweeps beyond the paper, one table (paper_parts.h):
// each pushes one condition from the paper's envelope until skyreg breaks.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "eval/experiment/paper_parts.h"
#include "skyreg/simulate/random.h"
#include "skyreg/simulate/scenarios.h"

namespace skyreg::experiment::paper {
namespace {

// A sweep's header.
json Sweep(const std::string& name, const std::string& title, const std::string& parameter, const std::string& mode,
           const PaperOptions& o) {
  return json{{"name", name}, {"title", title}, {"parameter", parameter}, {"mode", mode},
              {"command", Command(o, name)}, {"steps", json::array()}, {"x_log", false}, {"x_decreasing", false}};
}

std::string Pooled(const PaperContext& c) {
  return "render (pooled images: " + std::to_string(c.counts.pool) + " rendered frames, detected once; the hints change)";
}

std::vector<SweepPart> MakeSweeps() {
  std::vector<SweepPart> sweeps;
  sweeps.push_back(SweepPart{
      "mount", {0.05, 0.1, 0.2, 0.5, 1, 2, 3, 5, 8, 12, 16, 20}, &PaperFrameCounts::solves, kSolveCost, true,
      [](const PaperContext& c) {
        json s = Sweep("mount", "Mount pointing error", "mount error per axis (uniform, deg)", Pooled(c), c.options);
        s["x_log"] = true;
        s["paper_envelope_end"] = 0.05;
        s["paper_envelope_note"] = "the paper: pointing error < 0.05 deg";
        s["setup"] = "reported az, el, roll each off by U(-E, E); pointing tolerance max(1, 1.25 E) deg; focal prior within 2 %";
        return s;
      },
      [](const PaperContext& c, double x, int i) {
        ExperimentOptions e = BeyondOptions();
        e.seed = Seed(c.options.seed, kMount, i);
        e.frames = c.counts.solves;
        e.pool = c.pool;
        e.mount_error_deg = x;
        e.solve.pointing_tolerance_deg = std::min(30.0, std::max(1.0, 1.25 * x));
        return e;
      },
      {}});
  sweeps.push_back(SweepPart{
      "focal", {1, 2, 3.7, 5, 10, 15, 20, 25, 30, 35, 40}, &PaperFrameCounts::solves, kSolveCost, true,
      [](const PaperContext& c) {
        json s = Sweep("focal", "Focal-length prior error", "focal prior error (%)", Pooled(c), c.options);
        s["x_log"] = true;
        s["paper_envelope_end"] = 3.7;
        s["paper_envelope_note"] = "the paper: prior in [392.5, 407.5] mm, at most 3.7 % from 393.02 mm";
        s["setup"] = "prior f_true (1 +- F), sign alternating; focal tolerance min(0.499, F / (1 - F) + 0.01) (the solver accepts < 0.5)";
        return s;
      },
      [](const PaperContext& c, double x, int i) {
        ExperimentOptions e = BeyondOptions();
        e.seed = Seed(c.options.seed, kFocal, i);
        e.frames = c.counts.solves;
        e.pool = c.pool;
        e.focal_error = x / 100;
        e.focal_error_signed = true;
        e.solve.focal_tolerance = std::min(0.499, e.focal_error / (1 - e.focal_error) + 0.01);
        return e;
      },
      {}});
  sweeps.push_back(SweepPart{
      "centroid", {0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0}, &PaperFrameCounts::starlist,
      kStarListCost, false,
      [](const PaperContext& c) {
        json s = Sweep("centroid", "Centroid noise", "centroid noise sigma per axis (px)",
                       "star list (skyreg's own sky model: truth positions + Gaussian noise, no rendering)", c.options);
        s["x_log"] = true;
        s["paper_envelope_end"] = 0.5;
        s["paper_envelope_note"] = "the paper: centroid error ~0.5 px in practice";
        s["setup"] = "truth positions of the stars the render detects (logistic dropout at V 9.0) plus Gaussian noise";
        return s;
      },
      [](const PaperContext& c, double x, int i) {
        ExperimentOptions e = BeyondOptions();
        e.mode = FrameMode::kStarList;
        e.seed = Seed(c.options.seed, kCentroid, i);
        e.frames = c.counts.starlist;
        e.centroid_sigma_px = x;
        return e;
      },
      {}});
  sweeps.push_back(SweepPart{
      "stars", {0, 80, 50, 30, 20, 15, 12, 10, 8, 6, 5}, &PaperFrameCounts::solves, kSolveCost, true,  // 0 = all
      [](const PaperContext& c) {
        json s = Sweep("stars", "Star count (limiting magnitude)", "stars detected", Pooled(c), c.options);
        s["x_log"] = true;
        s["x_decreasing"] = true;
        s["paper_envelope_end"] = nullptr;
        s["paper_envelope_note"] = "the paper: one Orion frame (~130 stars here); no star-count limit studied";
        s["setup"] = "only the brightest n detections kept (a brighter limiting magnitude); step 'all' plotted at the mean count";
        return s;
      },
      [](const PaperContext& c, double x, int i) {
        ExperimentOptions e = BeyondOptions();
        e.seed = Seed(c.options.seed, kStars, i);
        e.frames = c.counts.solves;
        e.pool = c.pool;
        e.max_detections = static_cast<int>(x);
        return e;
      },
      [](json* s) {
        // Step "all": its x is the mean number of detections.
        json& first = (*s)["steps"][0];
        first["x"] = std::round(first["observed_stars_mean"].get<double>());
        (*s)["paper_envelope_end"] = first["x"];
        SetEnvelope(s);
      }});
  sweeps.push_back(SweepPart{
      "doubles", {0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0}, &PaperFrameCounts::renders, kRenderCost, false,
      [](const PaperContext& c) {
        json s = Sweep("doubles", "Double stars", "fraction of bright stars with a close companion", "render", c.options);
        s["paper_envelope_end"] = 0.01;
        s["paper_envelope_note"] = "the paper: one double star in the field (Fig. 5)";
        s["setup"] = "companions 3-8 arcsec from randomly chosen stars among the 100 brightest, 0-1.5 mag fainter";
        return s;
      },
      [](const PaperContext& c, double x, int i) {
        simulate::RandomSampler rng(Seed(c.options.seed, kDoubles, 100 + i));
        constexpr int kCandidates = 100;  // cam_a has ~130 stars in its image; the 100 brightest
        std::vector<int> ranks(kCandidates);
        for (int r = 0; r < kCandidates; ++r) ranks[r] = r + 1;
        for (int r = kCandidates - 1; r > 0; --r) std::swap(ranks[r], ranks[rng.Index(r + 1)]);
        json companions = json::array();
        const int count = static_cast<int>(std::lround(x * kCandidates));
        for (int k = 0; k < count; ++k) {
          companions.push_back({{"primary_rank", ranks[k]},
                                {"camera", "cam_a"},
                                {"separation_arcsec", 3 + 5 * rng.Uniform()},
                                {"position_angle_deg", 360 * rng.Uniform()},
                                {"delta_mag", 1.5 * rng.Uniform()}});
        }
        ExperimentOptions e = BeyondOptions();
        e.seed = Seed(c.options.seed, kDoubles, i);
        e.frames = c.counts.renders;
        e.rig = PaperRigWithCompanions(companions);
        return e;
      },
      {}});
  sweeps.push_back(SweepPart{
      "hot", {0, 2e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2}, &PaperFrameCounts::renders, kRenderCost, false,
      [](const PaperContext& c) {
        json s = Sweep("hot", "Hot pixels", "fraction of hot pixels", "render", c.options);
        s["x_log"] = "symlog";
        s["paper_envelope_end"] = nullptr;
        s["paper_envelope_note"] = "the paper: not studied (the scenario's default is 2e-5)";
        s["setup"] = "hot pixels with 4000-20000 e- excess over a 17 Mpx frame";
        return s;
      },
      [](const PaperContext& c, double x, int i) {
        json doc = simulate::ScenarioRig("paper-orion");
        doc["simulation"]["image"]["hot_pixel_fraction"] = x;
        ExperimentOptions e = BeyondOptions();
        e.seed = Seed(c.options.seed, kHot, i);
        e.frames = c.counts.renders;
        e.rig = doc;
        return e;
      },
      {}});
  sweeps.push_back(SweepPart{
      "cloud", {0, 0.2, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 1.0}, &PaperFrameCounts::renders, kRenderCost, false,
      [](const PaperContext& c) {
        json s = Sweep("cloud", "Partial cloud cover", "fraction of the image under cloud", "render", c.options);
        s["paper_envelope_end"] = 0;
        s["paper_envelope_note"] = "the paper: clear sky";
        s["setup"] = "an opaque cloud (12 mag extinction) over the right part of the image (all of it at 1.0), 200 px soft edge";
        return s;
      },
      [](const PaperContext& c, double x, int i) {
        json doc = simulate::ScenarioRig("paper-orion");
        if (x > 0) {
          // Fraction 1: the edge (and its ramp) beyond the left border.
          const double offset_px = x >= 1.0 ? -2304.0 - 200.0 : 4608 * (0.5 - x);
          doc["simulation"]["image"]["cloud"] = {{"extinction_mag", 12.0}, {"direction_deg", 0.0},
                                                 {"offset_px", offset_px}, {"edge_width_px", 200.0}};
        }
        ExperimentOptions e = BeyondOptions();
        e.seed = Seed(c.options.seed, kCloud, i);
        e.frames = c.counts.renders;
        e.rig = doc;
        return e;
      },
      {}});
  // Ordered by |k1| so that the envelope (the first failing step) holds for both signs.
  sweeps.push_back(SweepPart{
      "distortion", {0, -0.01, 0.01, -0.02, 0.02, -0.04, 0.04, -0.06, 0.06, -0.08, 0.08, -0.1, 0.1},
      &PaperFrameCounts::renders, kWideRenderCost, false,
      [](const PaperContext& c) {
        json s = Sweep("distortion", "Lens distortion on a wide field", "radial distortion k1",
                       "render (single-wide: 35 mm, 29 x 22 deg, 4000 x 3000 px)", c.options);
        s["paper_envelope_end"] = 0;
        s["paper_envelope_note"] = "the paper: no distortion model (400 mm lens)";
        s["setup"] = "true k1 unknown to the solve (k2 = p1 = p2 = 0); mount error 0.3 deg per axis; focal prior within 2 %";
        s["x_order"] = "by |k1|: barrel (k1 < 0) and pincushion (k1 > 0) alternately; the envelope is in |k1|";
        s["envelope_abs"] = true;
        return s;
      },
      [](const PaperContext& c, double x, int i) {
        json doc = simulate::ScenarioRig("single-wide");
        doc["simulation"]["cameras"]["wide"]["distortion"] = {{"k1", x}, {"k2", 0.0}, {"k3", 0.0}, {"p1", 0.0}, {"p2", 0.0}};
        ExperimentOptions e = BeyondOptions();
        e.scenario = "single-wide";
        e.camera = "wide";
        e.seed = Seed(c.options.seed, kDistortion, i);
        e.frames = c.counts.renders;
        e.mount_error_deg = 0.3;
        e.rig = doc;
        return e;
      },
      {}});
  return sweeps;
}

}  // namespace

const std::vector<SweepPart>& Sweeps() {
  static const std::vector<SweepPart> sweeps = MakeSweeps();
  return sweeps;
}

json RunSweep(const SweepPart& sweep, const PaperContext& c) {
  json s = sweep.describe(c);
  const std::string part = s.at("name");
  const double cost = sweep.unit_cost;
  for (size_t i = 0; i < sweep.values.size(); ++i) {
    const double x = sweep.values[i];
    const ExperimentOptions e = sweep.step_options(c, x, static_cast<int>(i));
    std::ostringstream step;
    step << s.at("parameter").get<std::string>() << " " << x;
    const ExperimentReport r = RunIdentifyExperiment(e, c.catalog, c.progress->PerFrame(part, step.str(), cost));
    s["steps"].push_back(StepJson(x, r));
  }
  SetEnvelope(&s);
  if (sweep.finish) sweep.finish(&s);
  return s;
}

}  // namespace skyreg::experiment::paper
