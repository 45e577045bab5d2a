// skyreg/experiment/paper.h: the paper's experiments (Zhang et al. 2017, section 4, Figs. 5-8)
// reproduced on simulated frames with known truth, and pushed beyond the paper until they break
// (`skyreg experiment paper`, docs/experiments.md).
//
// Parts (each can be run alone; each draws its randomness from DeriveSeed(seed, part stream),
// so one part gives the same numbers alone or inside the whole study):
//   fig5        a double star (companion 5" from a bright star) corrupts one centroid: the
//               solve with and without the calibration's outlier rejection, every residual;
//   fig6        mount az/el errors "of variance 0.0025 deg and 0.05 deg", both readings
//               (A: sigma_az 0.0025, sigma_el 0.05 deg; B: variance in deg^2, sigma_az 0.05,
//               sigma_el 0.224 deg), N rendered full-size frames each, detection included;
//   fig7        the prediction's focal length swept over 392.5:407.5:0.5 mm (true 393.02) with
//               no mount error and with each Fig. 6 reading, on pooled rendered images;
//   fig8        the three-camera paper-orion registration: inter-camera re-projection error
//               (rendered; and exact centroids without refraction), relative rotations against
//               the truth, the annotated cam_a image and the identifying quadrilateral;
//   mount, focal, centroid, stars, doubles, hot, cloud, distortion: beyond the paper, each
//               swept until it breaks (centroid noise in star-list mode, the rest rendered).
// Scale: options.frames = N rendered frames per Fig. 6 reading; the other parts derive their
// frame counts from N (PaperFrameCounts); N = 2 is a quick look, N = 100 the full study.
// Output: one JSON document (summary.json; docs/experiments.md lists its keys) with the
// paper's value beside every figure, plus the image files of Fig. 8 written into out_dir.
// Failure: bad options throw InputError; frames that do not solve are values in the figures.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"

namespace skyreg::experiment {

struct PaperOptions {
  int frames = 100;                // N: rendered frames per Fig. 6 reading (>= 1)
  uint64_t seed = 1;               // every part derives its seeds from this
  std::vector<std::string> only;   // parts to run (PaperParts names); empty = all
  std::filesystem::path out_dir;   // where the Fig. 8 images are written (must exist)

  void Check() const;  // throws InputError naming the option
};

// Frame counts derived from N.
struct PaperFrameCounts {
  int fig6 = 0;          // rendered frames per reading: N
  int pool = 0;          // pooled rendered images (fig7, mount, focal, stars): max(2, N / 10)
  int solves = 0;        // solves per step on the pool: max(4, N / 10)
  int starlist = 0;      // star-list frames per step (centroid): max(10, N / 2)
  int renders = 0;       // rendered frames per step of doubles/hot/cloud/distortion: max(1, N / 50)
};
PaperFrameCounts FrameCountsFor(int frames);

// The part names, in run order.
std::vector<std::string> PaperParts();

struct PaperProgress {
  std::string part;       // part name
  std::string step;       // what is running inside it ("reading A", "k1 -0.04", ...)
  double fraction = 0;    // of the whole run's estimated work, 0..1
};
using PaperProgressCallback = std::function<void(const PaperProgress&)>;

// The report script of this source tree (tools/paper_report/paper_report.py): it reads
// DIR/summary.json and writes the PNG plots and DIR/report.html with /usr/bin/python3 and
// matplotlib.
std::filesystem::path DefaultReportScript();

nlohmann::json RunPaperStudy(const PaperOptions& options,
                             const Catalog& catalog,
                             const PaperProgressCallback& progress = {});

}  // namespace skyreg::experiment
