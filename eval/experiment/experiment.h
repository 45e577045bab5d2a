// skyreg/experiment/experiment.h: end-to-end measurement of the identification and calibration
// targets (issues 5 and 6) on simulated frames with known truth.
//
// One experiment runs N frames of one camera of a scenario (default paper-orion, cam_a). For
// each frame k (seed DeriveSeed(seed, k)):
//   1. the TRUE camera (simulation.cameras overrides) at the scenario's TRUE mount pointing;
//   2. the REPORTED pointing: the true mount (az, el, roll) plus an error drawn per axis
//      uniformly in [-mount_error_deg, +mount_error_deg] by this module (the scenario's own
//      mount error model is not used: the experiment sets the error itself, so it is the same
//      in both modes and its bound is exact);
//   3. the NOMINAL focal length given to the solve: a grid value (focal_prior_mm, cycled over
//      the frames) or the true focal length times (1 + U(-focal_error, +focal_error));
//   4. the observed star list:
//      - kStarList: the exact truth positions (PredictStarMap with the true camera, stars inside
//        the image), each kept with a magnitude-dependent probability (logistic dropout) and
//        displaced by Gaussian noise of centroid_sigma_px per axis; no rendering, no detection;
//        solved with SolveDetections;
//      - kRender: SimulateRig renders the camera (noise seed per frame) and SolveImage detects
//        and solves;
//      - kRandom: uniformly random (non-sky) positions, as many as the true star list has;
//        any identification is false;
//   5. scoring against truth (ScoreIdentifications, MappingAgainstTruth below).
// Units: pixels per docs/conventions.md, focal lengths in mm, angles in degrees in options.
// Failure: bad options or scenario throw InputError; a frame that does not solve is a value.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/solve/solve.h"

namespace skyreg::experiment {

enum class FrameMode { kStarList, kRender, kRandom };

// A rendered and detected image of the experiment's camera with the truth of each detection
// (the rendered star within match_radius_px; an injected companion counts as none).
struct ObservedImage {
  DetectionResult detection;
  std::vector<std::string> truth_ids;     // per detection ("" = no catalogue counterpart)
  std::vector<Eigen::Vector2d> truth_uv;  // per detection (the detection itself without one)
  std::vector<double> truth_mag;          // per detection (NaN without a counterpart)
  double simulate_ms = 0;                 // rendering time
};

struct ExperimentOptions {
  std::string scenario = "paper-orion";  // simulate/scenarios.h preset
  // A complete rig document (rig/rig.h, with a `simulation` object) used instead of the
  // scenario's; null = the scenario. `scenario` then only names it in messages.
  nlohmann::json rig = nullptr;
  std::string camera;                    // camera of the scenario; empty = the first
  int frames = 100;                      // frames to run
  uint64_t seed = 1;                     // frame k uses DeriveSeed(seed, k)
  FrameMode mode = FrameMode::kStarList;
  // Reported pointing error: each of az, el, roll uniform in [-this, +this], degrees.
  double mount_error_deg = 0.05;
  // Gaussian reported-pointing error, sigma of [az, el, roll] in degrees, added to the uniform
  // error above (the paper's Fig. 6 model).
  std::array<double, 3> mount_sigma_deg{0, 0, 0};
  // Focal prior grid [min, max] in step (mm), cycled over frames; used when step > 0.
  double focal_prior_min_mm = 0, focal_prior_max_mm = 0, focal_prior_step_mm = 0;
  // Otherwise the prior is f_true * (1 + U(-focal_error, +focal_error)).
  double focal_error = 0;
  // With focal_error: the prior is f_true * (1 + s * focal_error) with s = +1 on even and -1 on
  // odd frames (an exact error size per frame) instead of the uniform draw.
  bool focal_error_signed = false;
  // Star-list mode: Gaussian centroid noise per axis, pixels.
  double centroid_sigma_px = 0.1;
  // Star-list mode: detection probability p(mag) = detect_max / (1 + exp((mag - dropout_mag50)
  // / dropout_width_mag)).
  double dropout_mag50 = 9.0;  // ~130 stars per paper-orion frame, as the render detects
  double dropout_width_mag = 0.15;
  double detect_max = 0.99;
  // Frame is a false identification when a truth star maps more than this far off, pixels.
  double false_frame_px = 5.0;
  // Render mode: a detection's truth counterpart is the rendered star within this radius.
  double match_radius_px = 1.5;
  // Render mode: 0 = every frame is rendered and detected; n > 0 = n images (seeds
  // DeriveSeed(seed, kPoolStream + i)) are rendered and detected once and frame k solves the
  // detections of image k % n with its own hints (only the reported pointing and focal prior
  // change from frame to frame; the detection time is that of the pooled image).
  int render_pool = 0;
  // Render mode: keep only the brightest this many detections (0 = all): a star-count limit.
  int max_detections = 0;
  // Render mode: images rendered and detected beforehand (RenderObservedImages), shared by
  // several experiments; frame k solves image k % size. Takes precedence over render_pool.
  std::shared_ptr<const std::vector<ObservedImage>> pool;
  SolveOptions solve;  // pointing/focal tolerance etc.

  void Check() const;
};

// Star-level score of one frame.
struct IdentificationScore {
  int detections = 0;        // observed stars
  int with_counterpart = 0;  // observed stars that have a catalogue counterpart
  int identified = 0;        // identifications (solved stars, outliers included)
  int correct = 0;           // identified with the counterpart's id
  int wrong = 0;             // identified with another id, or with no counterpart
  int outliers = 0;          // of the identified, rejected by the calibration
  IdentificationScore& operator+=(const IdentificationScore& o);
};

// Scores identifications: truth_id_by_detection[i] is the catalogue id of detection i's true
// counterpart ("" = none: a random point, an injected companion, an unmatched detection).
// Solved stars flagged outlier (matched, then left out of the fit by the calibration: e.g.
// saturated or blended centroids) are identifications too, scored by id like the others, and
// also counted in `outliers`.
IdentificationScore ScoreIdentifications(std::span<const std::string> truth_id_by_detection,
                                         std::span<const SolvedStar> solved);

// Mapping of the solved camera against truth at a set of truth stars.
struct MappingError {
  int stars = 0;
  double rms_px = 0;
  double max_px = 0;
};
// truth_uv_by_id and solved_uv_by_id: the same catalogue ids through the true and the solved
// camera; ids missing from the solved map count as unmapped and are not included.
MappingError CompareMaps(const std::vector<std::pair<std::string, Eigen::Vector2d>>& truth_uv,
                         const std::vector<std::pair<std::string, Eigen::Vector2d>>& solved_uv);

struct FrameOutcome {
  int index = 0;
  uint64_t seed = 0;
  double focal_prior_mm = 0;
  double focal_true_mm = 0;
  double pointing_error_deg = 0;  // angle between true and reported boresight
  bool solved = false;
  bool false_frame = false;  // solved, but a truth star maps > false_frame_px off
  std::string reason;
  IdentificationScore score;
  MappingError mapping;  // all truth stars in the image through solved vs true camera
  bool quad_correct = false;  // identified, and the quad's four stars are the true ones
  double faintest_mag = 0;    // faintest catalogue magnitude among the observed counterparts
  bool calibrated = false;
  double focal_mm = 0, focal_sigma_mm = 0;
  double reprojection_rms_px = 0;  // non-outlier solved stars: |measured - predicted|
  double injected_rms_px = 0;      // the same stars: |measured - truth|
  double reprojection_max_px = 0;  // the largest |measured - predicted| of those stars
  int fit_stars = 0;
  double simulate_ms = 0;          // building the star list / rendering
  SolveTimings timings;
};

struct ExperimentReport {
  ExperimentOptions options;
  std::string camera;
  std::vector<FrameOutcome> frames;
  // Aggregates (see ReportToJson for their definitions).
  IdentificationScore total;
  int frames_solved = 0, frames_false = 0, frames_calibrated = 0;
  int frames_quad_correct = 0;
  double quad_identification_rate = 0;  // frames_quad_correct / frames
  double star_identification_rate = 0;  // correct / with_counterpart
  double false_identification_fraction = 0;  // wrong / identified
  double frame_identification_rate = 0;      // (solved and not false) / frames
  double focal_error_pct_rms = 0, focal_error_pct_max = 0;
  double mapping_rms_px = 0, mapping_max_px = 0;  // RMS over all stars of all frames; worst
  double reprojection_ratio = 0;  // sqrt(sum reproj^2 / sum injected^2) over calibrated frames
  double reprojection_ratio_max = 0;  // worst frame
  double focal_honesty_rms = 0;   // RMS over frames of (f - f_true) / sigma_f
  double median_simulate_ms = 0, median_detect_ms = 0, median_predict_ms = 0,
         median_identify_ms = 0, median_calibrate_ms = 0, median_total_ms = 0;
};

// Called after each frame (progress display); may be empty.
using FrameCallback = std::function<void(const FrameOutcome&)>;

ExperimentReport RunIdentifyExperiment(const ExperimentOptions& options,
                                       const Catalog& catalog,
                                       const FrameCallback& on_frame = {});

// Renders and detects `count` images of the experiment's camera (options.scenario or
// options.rig, without mount error); image i has noise seed DeriveSeed(options.seed,
// kPoolStream + i), as the pool of render_pool.
std::vector<ObservedImage> RenderObservedImages(const ExperimentOptions& options, const Catalog& catalog,
                                                int count);

// Fills the aggregates of `report` from report.frames.
void Aggregate(ExperimentReport* report);

// The report as JSON (keys carry units) and as a fixed-width table.
nlohmann::json ReportToJson(const ExperimentReport& report, bool with_frames);
std::string ReportTable(const ExperimentReport& report);

const char* FrameModeName(FrameMode mode);

// Stream of DeriveSeed for the pooled images of render_pool.
inline constexpr uint64_t kPoolStream = 1000000;

}  // namespace skyreg::experiment
