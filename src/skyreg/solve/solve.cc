#include "skyreg/solve/solve.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "skyreg/solve/blind_source.h"
#include "skyreg/solve/solve_options_table.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {

namespace {
// The largest RMS residual (|residual|, px) of a solution: max(this, kMaxSolvedRmsFwhm PSF FWHM).
constexpr double kMaxSolvedRmsPx = 2.0;
constexpr double kMaxSolvedRmsFwhm = 2.0;
}  // namespace

void SolveOptions::Check() const {
  detection.Check();
  // Every option of the table against its range (solve_options_table.h), then what relates two.
  for (const SolveOptionField& f : SolveOptionTable()) CheckOptionValue(f, f.get(*this), f.name);
  SKYREG_REQUIRE(fov_max_deg == 0 || fov_min_deg <= fov_max_deg,
                 "field-of-view range must be 0 <= min <= max <= 180 deg (0 = the index's), got "
                     << fov_min_deg << ".." << fov_max_deg);
}

std::string SolveSummary::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(2);
  if (solved) {
    os << "solved: " << identified << " of " << detected << " detected stars identified ("
       << reference_in_image << " catalogue stars in the image), rms " << rms_residual_px
       << " px";
  } else {
    os << "not solved: " << reason;
  }
  return os.str();
}

bool HintedSolveFor(const SolveHints& hints, const SolveOptions& options) {
  if (options.mode == SolveMode::kHinted) {
    RequireCompleteHints(hints);
    return true;
  }
  if (options.mode == SolveMode::kAuto && HintsAllowHintedSolve(hints)) return true;
  // An az/el pointing without a site or time is a user's mistake, not a reason to go blind.
  if (options.mode == SolveMode::kAuto && hints.mount && !hints.equatorial &&
      !(hints.site && hints.time)) {
    RequireCompleteHints(hints);
  }
  return false;
}

std::unique_ptr<CandidateSource> DefaultCandidateSource(const SolveHints& hints,
                                                        const SolveOptions& options,
                                                        const Catalog& catalog) {
  if (HintedSolveFor(hints, options)) return std::make_unique<HintedQuadSource>();
  return std::make_unique<BlindIndexSource>(DefaultIndexForThread(catalog));
}

SolveResult SolveDetections(const DetectionResult& detection,
                            int width,
                            int height,
                            const SolveHints& hints,
                            const Catalog& catalog,
                            const SolveOptions& options,
                            CandidateSource* source) {
  Stopwatch total;
  options.Check();
  std::unique_ptr<CandidateSource> default_source;
  if (source == nullptr) {
    default_source = DefaultCandidateSource(hints, options, catalog);
    source = default_source.get();
  }
  SolveResult result;
  result.hints = WithAssumedWeather(hints, &result.refraction);
  result.method = std::string(source->name());
  result.detection = detection;
  result.timings.detect_ms = detection.summary.time_total_ms;
  result.summary.detected = static_cast<int>(detection.stars.size());
  auto finish = [&](std::string reason) {
    result.summary.reason = std::move(reason);
    result.timings.total_ms = total.ElapsedMs() + result.timings.detect_ms;
    return result;
  };

  // 1-2. The observed field and the world.
  const ObservedField field = SelectObservedField(result.detection, width, height, options);
  SkyFrame world = ChooseWorld(result.hints);
  result.world_frame = std::string(world.name());
  if (world.horizontal()) {
    result.warnings = world.observed()->warnings();
  } else if (hints.time) {
    result.warnings = TimeScaleWarnings(*hints.time);
  }
  result.warnings.insert(result.warnings.end(), hints.warnings.begin(), hints.warnings.end());
  for (std::string& w : source->Warnings()) result.warnings.push_back(std::move(w));
  result.summary.used = static_cast<int>(field.observed.size());
  if (field.observed.size() < 4) {
    return finish(field.observed.empty()
                      ? "no stars detected" + (detection.summary.message.empty()
                                                   ? std::string()
                                                   : ": " + detection.summary.message)
                      : "only " + std::to_string(field.observed.size()) +
                            " usable stars detected (at least 4 are needed)");
  }

  // 3. The first camera.
  FirstSolution first = source->FindFirstSolution(CandidateInput{field, result.hints, world, catalog, options});
  result.has_nominal = first.has_nominal;
  result.nominal_intrinsics = first.nominal_intrinsics;
  result.nominal_cam_from_world = first.nominal_cam_from_world;
  result.reference = std::move(first.reference);
  result.identification = std::move(first.identification);
  result.timings.predict_ms = first.predict_ms;
  result.timings.identify_ms = first.identify_ms;
  result.summary.reference = static_cast<int>(result.reference.stars.size());
  result.summary.reference_in_image = static_cast<int>(result.reference.summary.in_image);
  if (!first.identified) return finish(first.reason);
  result.cam_from_world = first.cam_from_world;
  result.intrinsics = first.intrinsics;
  ApplyImageCircle(field, &result.intrinsics);  // the built-in sources set it; any other may not
  if (result.identification.rms_residual_px == 0) {
    result.identification.rms_residual_px = first.rms_residual_px;
  }

  // 4-5. Refinement and the attitude.
  Stopwatch stage;
  RefineSolution(field, first.distortion_fitted, &world, catalog, options, &result);
  if (result.calibrated) {
    result.predicted_error =
        PredictedPixelSigmas(result.calibration, CentreAndCornerPixels(width, height));
  }
  result.timings.calibrate_ms = stage.ElapsedMs();
  if (result.calibrated) {
    // An absurd distortion is a wrong answer, not a solution (calibrate.h).
    if (std::string why = ImplausibleDistortion(result.intrinsics); !why.empty()) return finish(why);
  }
  // The last line of defence: a camera that leaves the identified stars, on average, several PSF
  // widths from where it puts them is not a description of the frame, however many were matched
  // (the re-match gate grows with the rms, so a wrong model can gather chance pairs at its own
  // scale). Added for the meteor hours that "solved" at 11.5 px RMS with 770 stars, whose cause,
  // chance pairs among identification's, refine.cc's ConsensusOfVerifiedPairs now removes: no
  // frame of the simulated nights (meteor, fisheye-diagonal, all-sky; 8 and 16 frames) reaches
  // it since. Kept for a first camera refinement cannot mend. Not solved, with the figures.
  const double rms_limit_px =
      std::max(kMaxSolvedRmsPx, kMaxSolvedRmsFwhm * result.detection.summary.psf_fwhm_px);
  if (result.summary.rms_residual_px > rms_limit_px) {
    std::ostringstream why;
    why.precision(3);
    why << "the fitted camera leaves the " << result.summary.identified << " identified stars "
        << result.summary.rms_residual_px << " px RMS from its predictions (more than " << rms_limit_px
        << " px, " << kMaxSolvedRmsFwhm << " PSF FWHM): a wrong camera model";
    return finish(why.str());
  }
  FinishAttitude(world, &result);
  std::sort(result.stars.begin(), result.stars.end(), [](const SolvedStar& a, const SolvedStar& b) {
    return a.detection_index < b.detection_index;
  });
  result.solved = true;
  result.summary.solved = true;
  return finish("solved");
}

SolveResult SolveImage(const Image& image,
                       const SolveHints& hints,
                       const Catalog& catalog,
                       const SolveOptions& options,
                       CandidateSource* source) {
  options.Check();
  std::unique_ptr<CandidateSource> default_source;
  if (source == nullptr) {
    default_source = DefaultCandidateSource(hints, options, catalog);
    source = default_source.get();
  }
  const DetectionResult detection = DetectStars(image, options.detection);
  return SolveDetections(detection, image.width, image.height, hints, catalog, options, source);
}

}  // namespace skyreg
