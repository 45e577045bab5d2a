// Stages 4-5 of a solve (stages.h): re-match every detection against the catalogue predicted
// through the current camera, fit the camera (calibrate/camera_fit.h), and the attitude.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "skyreg/calibrate/calibrate.h"
#include "skyreg/calibrate/camera_fit.h"
#include "skyreg/calibrate/projection_choice.h"
#include "skyreg/identify/refit.h"
#include "skyreg/solve/solve.h"

namespace skyreg {
namespace {

// The re-match gate is this many times the last fit's per-axis residual rms (floored by
// SolveOptions::rematch_gate_px / refined_gate_px).
constexpr double kGateSigmas = 5.0;

// The position sigma per axis that MatchToPrediction weighs a detection's candidate stars
// with: the last fit's per-axis residual rms, at least kMinMatchSigmaPx (below a tenth of a
// pixel a centroid's error is its PSF sampling and its blends rather than its noise).
double MatchSigmaPx(double rms_px) {
  constexpr double kMinMatchSigmaPx = 0.1;
  return std::max(kMinMatchSigmaPx, rms_px);
}

// One detection matched to one predicted catalogue star.
struct CatalogMatch {
  int detection_index = -1;
  int predicted_index = -1;
  double distance_px = 0;
};

bool SameMatches(const std::vector<CatalogMatch>& a, const std::vector<CatalogMatch>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].detection_index != b[i].detection_index ||
        a[i].predicted_index != b[i].predicted_index) {
      return false;
    }
  }
  return true;
}

// The detections' PSF width: the median FWHM of the usable detections, or kDefaultFwhmPx for a
// star list that carries none. Two catalogue stars closer than it are seen as one detection.
double MedianFwhmPx(const DetectionResult& detection, const std::vector<char>& usable) {
  constexpr double kDefaultFwhmPx = 2.0;
  std::vector<double> fwhm;
  for (size_t i = 0; i < detection.stars.size(); ++i) {
    if (usable[i] && detection.stars[i].fwhm_px > 0) fwhm.push_back(detection.stars[i].fwhm_px);
  }
  if (fwhm.empty()) return kDefaultFwhmPx;
  std::nth_element(fwhm.begin(), fwhm.begin() + fwhm.size() / 2, fwhm.end());
  return fwhm[fwhm.size() / 2];
}

// log(sum exp(x)) without overflow; -inf for an empty list.
double LogSumExp(const std::vector<double>& x) {
  if (x.empty()) return -std::numeric_limits<double>::infinity();
  const double top = *std::max_element(x.begin(), x.end());
  double sum = 0;
  for (double v : x) sum += std::exp(v - top);
  return top + std::log(sum);
}

// Mutual nearest neighbours within gate_px between usable detections and the predicted stars
// inside the image, sorted by detection index, each kept only when its own evidence names its
// star (issue 21 section 2). Nearest is not enough: where two catalogue stars lie within a few
// sigma_px of each other the centroid noise decides which is nearer (the paper's Orion field
// as a star list at 1 px noise per axis: 14 of 3908 identifications wrong, every one in a pair
// 1.6-3.5 px apart whose detections the noise had moved nearer the other star, swapped the
// pair, or whose other star was not detected). So each detection's hypotheses, among the
// predicted stars of its neighbourhood: "the light of star j" at j's prediction, and, for two
// stars closer than kBlendFwhms PSFs (psf_fwhm_px, the detections' median FWHM), "the blended
// light of j and k" at their flux-weighted centroid with their summed flux: a rendered pair
// that close is one detection, and that is no ambiguity (the detection is reported as the
// nearer star, as a blend's identity is scored). Each hypothesis is a 2-D Gaussian of sigma_px per axis about
// its position (equal priors), times the agreement of the detection's brightness with the
// star's (or the blend's) magnitude (below); the hypotheses naming the match's star add up,
// and so do those naming a star within kSameLightFwhms PSFs of it (no centroid and no
// deblender separates those: a catalogue's duplicate entries, 0.01 px apart on the single-wide
// frames; either name is the same light). The match is kept when its star is at least
// kOddsNeeded times as likely as all other stars together (a posterior of 99 %). Of the
// single stars the positions always favour the nearest (the mutual nearest neighbour); the
// magnitudes weigh in with a bounded term (kMagZCap).
// A bucket grid of gate-sized cells keeps it linear in the number of stars.
std::vector<CatalogMatch> MatchToPrediction(const DetectionResult& detection,
                                            const std::vector<char>& usable,
                                            const PredictedMap& map,
                                            double gate_px,
                                            double sigma_px) {
  constexpr double kOddsNeeded = 100.0;
  constexpr double kBlendFwhms = 1.5;
  constexpr double kSameLightFwhms = 0.25;
  const double cell = std::max(gate_px, 1.0);
  auto key = [cell](double u, double v) {
    return (static_cast<int64_t>(std::floor(u / cell)) << 32) ^
           static_cast<int64_t>(static_cast<uint32_t>(static_cast<int32_t>(std::floor(v / cell))));
  };
  std::unordered_map<int64_t, std::vector<int>> buckets;
  for (size_t j = 0; j < map.stars.size(); ++j) {
    const Eigen::Vector2d& uv = map.stars[j].uv_px;
    if (!std::isfinite(uv.x()) || !std::isfinite(uv.y())) continue;
    buckets[key(uv.x(), uv.y())].push_back(static_cast<int>(j));
  }
  std::vector<CatalogMatch> nearest(detection.stars.size());
  std::unordered_map<int, int> best_detection_for_star;  // predicted -> index into nearest
  for (size_t i = 0; i < detection.stars.size(); ++i) {
    if (!usable[i]) continue;
    const double u = detection.stars[i].u_px, v = detection.stars[i].v_px;
    CatalogMatch best{static_cast<int>(i), -1, gate_px};
    for (int du = -1; du <= 1; ++du) {
      for (int dv = -1; dv <= 1; ++dv) {
        auto it = buckets.find(key(u + du * cell, v + dv * cell));
        if (it == buckets.end()) continue;
        for (int j : it->second) {
          const double d = std::hypot(map.stars[j].uv_px.x() - u, map.stars[j].uv_px.y() - v);
          if (d < best.distance_px) best = CatalogMatch{static_cast<int>(i), j, d};
        }
      }
    }
    if (best.predicted_index < 0) continue;
    nearest[i] = best;
    auto [it, inserted] = best_detection_for_star.try_emplace(best.predicted_index, static_cast<int>(i));
    if (!inserted && nearest[it->second].distance_px > best.distance_px) it->second = static_cast<int>(i);
  }
  const double psf_fwhm_px = MedianFwhmPx(detection, usable);
  const double inv_two_var = 1.0 / (2.0 * sigma_px * sigma_px);
  // The detections' brightness as a second witness: the zero point between their flux and the
  // catalogue magnitude, and its scatter, from the nearest pairs themselves (median and MAD;
  // saturated cores left out, their flux is clipped). The scatter is at least kMagSigmaFloor
  // (the catalogue's band is not the sensor's), and a hypothesis loses at most kMagZCap sigma
  // to it (a variable star, a colour term, vignetting, a blend with a star fainter than the
  // map): at most e^(3.5^2 / 2) = 457 against a hypothesis, enough to tell an unresolved
  // blend from either of its stars alone where the positions cannot (the rendered frames'
  // doubles; at 3 sigma, 90, they were given up), and a bounded weight against the positions.
  constexpr double kMagSigmaFloor = 0.1;
  constexpr double kMagZCap = 3.5;
  constexpr size_t kMinMagPairs = 10;
  auto measurable = [&](int i) {
    const DetectedStar& d = detection.stars[i];
    return d.flux_adu > 0 && std::isfinite(d.flux_adu) && !d.Has(kDetectSaturated);
  };
  std::vector<double> zero_points;
  for (const auto& [star, det] : best_detection_for_star) {
    if (measurable(det) && std::isfinite(map.stars[star].mag)) {
      zero_points.push_back(map.stars[star].mag + 2.5 * std::log10(detection.stars[det].flux_adu));
    }
  }
  const bool use_mags = zero_points.size() >= kMinMagPairs;
  double zero_point = 0, mag_sigma = 0;
  if (use_mags) {
    auto median = [](std::vector<double> x) {
      std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
      return x[x.size() / 2];
    };
    zero_point = median(zero_points);
    for (double& z : zero_points) z = std::abs(z - zero_point);
    mag_sigma = std::max(kMagSigmaFloor, 1.4826 * median(zero_points));
  }
  const double log_odds_needed = std::log(kOddsNeeded);
  auto unambiguous = [&](const CatalogMatch& m) {
    const Eigen::Vector2d uv(detection.stars[m.detection_index].u_px,
                             detection.stars[m.detection_index].v_px);
    std::vector<int> near;  // the predicted stars of the detection's neighbourhood
    for (int du = -1; du <= 1; ++du) {
      for (int dv = -1; dv <= 1; ++dv) {
        auto it = buckets.find(key(uv.x() + du * cell, uv.y() + dv * cell));
        if (it != buckets.end()) near.insert(near.end(), it->second.begin(), it->second.end());
      }
    }
    const bool with_mag = use_mags && measurable(m.detection_index);
    const double mag_seen =
        with_mag ? zero_point - 2.5 * std::log10(detection.stars[m.detection_index].flux_adu) : 0;
    // The log-likelihoods of the hypotheses naming m's star, and those naming another.
    std::vector<double> named, other;
    auto add = [&](int star, const Eigen::Vector2d& at, double mag) {
      double log_likelihood = -(at - uv).squaredNorm() * inv_two_var;
      if (with_mag && std::isfinite(mag)) {
        const double z = std::min(kMagZCap, std::abs(mag - mag_seen) / mag_sigma);
        log_likelihood -= 0.5 * z * z;
      }
      const bool same_light = star == m.predicted_index ||
                              (map.stars[star].uv_px - map.stars[m.predicted_index].uv_px).norm() <
                                  kSameLightFwhms * psf_fwhm_px;
      (same_light ? named : other).push_back(log_likelihood);
    };
    for (size_t a = 0; a < near.size(); ++a) {
      const PredictedStar& pa = map.stars[near[a]];
      add(near[a], pa.uv_px, pa.mag);
      for (size_t b = a + 1; b < near.size(); ++b) {
        const PredictedStar& pb = map.stars[near[b]];
        if ((pa.uv_px - pb.uv_px).norm() >= kBlendFwhms * psf_fwhm_px) continue;
        // Fluxes from the catalogue magnitudes (equal when one is unknown).
        const bool mags = std::isfinite(pa.mag) && std::isfinite(pb.mag);
        const double fa = mags ? std::pow(10.0, -0.4 * (pa.mag - pb.mag)) : 1.0;
        const Eigen::Vector2d centroid = (fa * pa.uv_px + pb.uv_px) / (fa + 1.0);
        const bool a_nearer = (pa.uv_px - uv).squaredNorm() <= (pb.uv_px - uv).squaredNorm();
        const double blend_mag = mags ? pb.mag - 2.5 * std::log10(fa + 1.0) : std::nan("");
        add(a_nearer ? near[a] : near[b], centroid, blend_mag);
      }
    }
    return LogSumExp(named) - LogSumExp(other) >= log_odds_needed;
  };
  std::vector<CatalogMatch> out;
  for (const auto& [star, det] : best_detection_for_star) {
    if (unambiguous(nearest[det])) out.push_back(nearest[det]);
  }
  std::sort(out.begin(), out.end(), [](const CatalogMatch& a, const CatalogMatch& b) {
    return a.detection_index < b.detection_index;
  });
  return out;
}

// The catalogue predicted through the solution's camera as the fit sees it: PredictStarMap
// places a star through the intrinsics and the attitude alone, while a sky-frame solve's fit
// (camera_fit.h) puts it through its plane correction too (plane_correction.h: the stretch and
// curvature of refraction and aberration), and its residuals, whose rms sets the re-match gate,
// are measured there. Without it, the maps that the growth and the rounds re-match against were
// off by the correction, which grows with the distance from the axis: on the real indi-allsky
// frame (linear part 0.999 / 0.003, 0.3 % of the radius) about the 1.5 px gate near 450 px;
// the fit held the centre only (194 of 1338 detections) and put the stars beyond 6-27 px from
// their detections. dir_in_cam stays the catalogue's (the fit's problem takes it and applies the
// correction itself); in_image is the uncorrected position's (the correction moves a star by a
// few pixels at most).
PredictedMap PredictThroughSolution(const Catalog& catalog,
                                    const SkyFrame& world,
                                    const SolveResult& solution,
                                    const PredictedMapOptions& options) {
  PredictedMap map = PredictStarMap(catalog, world, solution.intrinsics, solution.cam_from_world, options);
  if (solution.plane_correction.IsIdentity()) return map;
  for (PredictedStar& p : map.stars) {
    p.uv_px = solution.intrinsics.ImgFromCam(solution.plane_correction.ApplyToRay(p.dir_in_cam));
  }
  return map;
}

// WholeCatalogueMagLimit (stages.h) of the map PredictThroughSolution gives of the whole
// catalogue (options.mag_max infinite).
double SolutionMagLimit(const Catalog& catalog,
                        const SkyFrame& world,
                        const SolveResult& solution,
                        PredictedMapOptions options,
                        int n_detected,
                        double factor) {
  return WholeCatalogueMagLimit(
      catalog.Info().mag_max,
      [&](double mag_max) {
        options.mag_max = mag_max;
        return PredictThroughSolution(catalog, world, solution, options);
      },
      n_detected, factor);
}

CalibrationProblem MakeCalibrationProblem(const DetectionResult& detection,
                                          const PredictedMap& map,
                                          const std::vector<CatalogMatch>& matches,
                                          const SolveResult& current,
                                          const ObservedFrame* frame,
                                          double pixel_um) {
  CalibrationProblem problem;
  problem.cam_from_enu = current.cam_from_world;
  problem.intrinsics = current.intrinsics;
  problem.frame = frame;
  problem.pixel_um = pixel_um;
  // Unit weights: detection's formal position sigmas are far too small for saturated and
  // blended stars (their centroid errors are systematic), and a few such stars would then
  // dominate the fit; the calibration scales its covariance by chi2 / dof instead.
  const bool all_sigmas = false;
  const Eigen::Quaterniond world_from_cam = current.cam_from_world.conjugate();
  for (const CatalogMatch& m : matches) {
    const DetectedStar& d = detection.stars[m.detection_index];
    const PredictedStar& p = map.stars[m.predicted_index];
    CalibrationStar star;
    star.uv_px = Eigen::Vector2d(d.u_px, d.v_px);
    star.sigma_px = all_sigmas ? d.position_sigma_px : 0.0;
    star.dir_in_enu = (world_from_cam * p.dir_in_cam).normalized();  // world directions
    star.observed_index = m.detection_index;
    star.catalog_index = static_cast<int>(p.catalog_index);
    star.label = p.name.empty() ? p.id : p.name;
    problem.stars.push_back(std::move(star));
  }
  return problem;
}

SolvedStar MakeSolvedStar(const DetectionResult& detection,
                          int detection_index,
                          const PredictedStar& p,
                          const Eigen::Vector2d& predicted_uv_px) {
  const DetectedStar& d = detection.stars[detection_index];
  SolvedStar s;
  s.detection_index = detection_index;
  s.catalog_index = p.catalog_index;
  s.id = p.id;
  s.name = p.name;
  s.mag = p.mag;
  s.measured_uv_px = Eigen::Vector2d(d.u_px, d.v_px);
  s.predicted_uv_px = predicted_uv_px;
  s.residual_px = (s.predicted_uv_px - s.measured_uv_px).norm();
  s.detection_flags = d.flags;
  return s;
}


// The identification's verified pairs that one lens agrees on, and the camera through them
// (issue 20: the meteor hours). Verification proves the field against chance; it does
// not make every pair true: on a dense wide field its 10 px gate takes about as many chance
// pairs as the catalogue's density gives (meteor camera at 2021-03-16T00:04Z: 126 pairs, 53
// expected by chance, 62 wrong against the simulator's truth), and its camera is a pinhole fitted
// over all of them, a compromise between the pairs (there 13 px off at the centre and 15-25 px
// out to 800 px). A fit, or a re-match at 5 x its rms, from that camera stays with the chance
// pairs it chose: at a 35 px gate every detection has a catalogue star (the reference spacing
// is about 20 px) and the fit settles at the chance pairs' own scale (8 px RMS per axis, no
// outlier, k1 -0.06 for the true -0.2). So before anything is fitted: the largest set of pairs a
// lens (attitude, focal length and k1 through the first camera's projection; identify/refit.h)
// puts within rematch_gate_px of their detections, by sampling triples of pairs (RANSAC,
// Fischler and Bolles 1981, with its local refit: each larger set is refitted and counted again)
// until a better set is unlikely (kConfidence); the camera refitted to that set replaces the
// first one. Written here rather than taken from a library: the sample's fit is identification's
// own refit, and none of the field's libraries (Ceres, Eigen) samples. Returns the set's pixel
// positions through that camera and its rms in *rms_px; an empty vector (nothing changed) when
// the reference directions are unknown (a blind source's matches), or fewer than kMinPairs pairs
// agree.
std::vector<Eigen::Vector2d> ConsensusOfVerifiedPairs(const ObservedField& field,
                                                      const SolveOptions& options,
                                                      SolveResult* result,
                                                      double* rms_px) {
  constexpr size_t kMinPairs = 10;
  constexpr int kMaxSamples = 500;
  constexpr double kConfidence = 0.999;
  const DetectionResult& detection = *field.detection;
  std::vector<Eigen::Vector3d> dirs;
  std::vector<Eigen::Vector2d> uvs;
  for (const IdentifyMatch& m : result->identification.matches) {
    if (m.reference_index < 0 || m.reference_index >= static_cast<int>(result->reference.stars.size()) ||
        m.observed_index < 0 || m.observed_index >= static_cast<int>(field.observed_to_detection.size())) {
      continue;
    }
    const DetectedStar& d = detection.stars[field.observed_to_detection[m.observed_index]];
    dirs.push_back(result->reference.stars[m.reference_index].dir_in_world);
    uvs.push_back(Eigen::Vector2d(d.u_px, d.v_px));
  }
  const size_t n = dirs.size();
  if (n < kMinPairs || n != result->identification.matches.size()) return {};
  const double tolerance_px = options.rematch_gate_px;
  identify_internal::RefitOptions refit;
  refit.fit_k1 = true;
  auto inliers_of = [&](const Eigen::Matrix3d& cam_from_world, const Intrinsics& camera) {
    std::vector<int> in;
    for (size_t k = 0; k < n; ++k) {
      const Eigen::Vector2d uv = camera.ImgFromCam(cam_from_world * dirs[k]);
      if (uv.allFinite() && (uv - uvs[k]).norm() < tolerance_px) in.push_back(static_cast<int>(k));
    }
    return in;
  };
  auto fit = [&](const std::vector<int>& pairs, Eigen::Matrix3d* cam_from_world, Intrinsics* camera) {
    std::vector<Eigen::Vector3d> d;
    std::vector<Eigen::Vector2d> uv;
    for (int k : pairs) {
      d.push_back(dirs[k]);
      uv.push_back(uvs[k]);
    }
    return identify_internal::RefitCamera(d, uv, cam_from_world, camera, refit);
  };
  const Eigen::Matrix3d start_rotation = result->cam_from_world.toRotationMatrix();
  std::vector<int> best;
  Eigen::Matrix3d best_rotation = start_rotation;
  Intrinsics best_camera = result->intrinsics;
  double best_rms = 0;
  std::mt19937 random(20261224);  // fixed: a solve is repeatable
  std::uniform_int_distribution<size_t> pick(0, n - 1);
  int needed = kMaxSamples;
  for (int sample = 0; sample < needed; ++sample) {
    std::vector<int> triple;
    while (triple.size() < 3) {
      const int k = static_cast<int>(pick(random));
      if (std::find(triple.begin(), triple.end(), k) == triple.end()) triple.push_back(k);
    }
    Eigen::Matrix3d rotation = start_rotation;
    Intrinsics camera = result->intrinsics;
    fit(triple, &rotation, &camera);
    std::vector<int> in = inliers_of(rotation, camera);
    if (in.size() <= std::max(best.size(), size_t{2})) continue;
    double rms = 0;
    for (int turn = 0; turn < 3; ++turn) {  // the local refit, until the set stops growing
      rms = fit(in, &rotation, &camera);
      std::vector<int> again = inliers_of(rotation, camera);
      if (again.size() <= in.size()) break;
      in = std::move(again);
    }
    if (in.size() <= best.size()) continue;
    best = std::move(in);
    best_rotation = rotation;
    best_camera = camera;
    best_rms = rms;
    const double w = static_cast<double>(best.size()) / static_cast<double>(n);
    if (w >= 1.0) break;
    needed = std::min(kMaxSamples, static_cast<int>(std::ceil(std::log(1.0 - kConfidence) /
                                                              std::log(1.0 - w * w * w))));
  }
  if (best.size() < kMinPairs) return {};
  result->cam_from_world = Eigen::Quaterniond(best_rotation).normalized();
  result->intrinsics = best_camera;
  *rms_px = best_rms;
  std::vector<Eigen::Vector2d> held;
  for (int k : best) held.push_back(best_camera.ImgFromCam(best_rotation * dirs[k]));
  return held;
}

// The region the first camera holds, grown out to the frame (issue 20 section 2). The
// identification's camera is a pinhole with a focal scale; on a wide lens it is right near the
// principal point only (a 3.5 mm meteor lens moves its corners by 370 px), and one re-match
// over the whole frame then pairs the outer stars with their neighbours, the fit takes those
// for distortion and settles in a wrong minimum (k1 -0.29, k2 0.33 for the true -0.2, 0.02).
// So: the radius that holds 90 % of the pairs the first camera holds (`held_uv_px`, through
// it: ConsensusOfVerifiedPairs); the stars predicted inside it matched at the refined gate and
// fitted (the distortion terms chosen by the stars, camera_fit.h); the radius grown by kGrowth
// and again, until it holds the whole frame. A frame whose held pairs spread as far as its
// detections (their 90 % radius at least 1 / kGrowth of the detections': every field a pinhole
// holds) is not touched.
void GrowFromCentre(const ObservedField& field,
                    const SkyFrame& world,
                    const Catalog& catalog,
                    const SolveOptions& options,
                    const PredictedMapOptions& fine_options,
                    const std::vector<Eigen::Vector2d>& held_uv_px,
                    double* gate_px,
                    double* rms_px,
                    SolveResult* result) {
  constexpr double kGrowth = 1.3;
  constexpr double kHeldFraction = 0.9;
  const DetectionResult& detection = *field.detection;
  const Intrinsics& start = result->intrinsics;
  const Eigen::Vector2d centre(start.cx, start.cy);
  double frame_radius = 0;
  for (double u : {-0.5, start.width - 0.5}) {
    for (double v : {-0.5, start.height - 0.5}) {
      frame_radius = std::max(frame_radius, (Eigen::Vector2d(u, v) - centre).norm());
    }
  }
  std::vector<double> radii;
  for (const Eigen::Vector2d& uv : held_uv_px) radii.push_back((uv - centre).norm());
  if (radii.size() < 10) return;
  std::sort(radii.begin(), radii.end());
  double radius = radii[static_cast<size_t>(kHeldFraction * (radii.size() - 1))];
  // Against the same quantile of the usable detections' radii: identified stars spread as the
  // detections (every field a pinhole holds) leave the solve as it was.
  std::vector<double> detected;
  for (size_t i = 0; i < detection.stars.size(); ++i) {
    if (field.usable[i]) {
      detected.push_back((Eigen::Vector2d(detection.stars[i].u_px, detection.stars[i].v_px) - centre).norm());
    }
  }
  if (detected.size() < 10) return;
  std::sort(detected.begin(), detected.end());
  const double detected_radius = detected[static_cast<size_t>(kHeldFraction * (detected.size() - 1))];
  if (radius >= detected_radius / kGrowth) return;
  // The reference magnitude limit as the rounds take it (only for frames that grow: it costs
  // a predicted map).
  PredictedMapOptions map_options = fine_options;
  if (!std::isfinite(map_options.mag_max)) {
    int usable = 0;
    for (char u : field.usable) usable += u;
    map_options.mag_max = SolutionMagLimit(catalog, world, *result, map_options, usable,
                                                 2.0 * options.reference_density_factor);
  }
  CameraFitOptions fit_options;
  fit_options.calibration = options.calibration;
  fit_options.threads = options.detection.num_threads;  // the frame's thread budget (solve.h)
  // The terms by the calibration's automatic rule (the field and the star count) at each step;
  // the BIC choice (five held fits) only when the automatic set is not a lens's there.
  fit_options.choose_distortion = false;
  while (radius < frame_radius) {
    radius = std::min(frame_radius, radius * kGrowth);
    PredictedMap map = PredictThroughSolution(catalog, world, *result, map_options);
    std::vector<PredictedStar> inside;
    for (const PredictedStar& p : map.stars) {
      if ((p.uv_px - centre).norm() <= radius) inside.push_back(p);
    }
    map.stars = std::move(inside);
    const std::vector<CatalogMatch> matches =
        MatchToPrediction(detection, field.usable, map, *gate_px, MatchSigmaPx(*rms_px));
    if (matches.size() < 10) return;
    CalibrationProblem problem = MakeCalibrationProblem(detection, map, matches, *result, world.observed(),
                                                        result->hints.pixel_um.value_or(0.0));
    problem.directions_in_icrs = !world.horizontal();
    CameraFit fit = FitCamera(problem, result->plane_correction, fit_options);
    // The step's model is judged where its stars are: within the step's radius. Judged over the
    // whole frame, a polynomial folding beyond where any star constrains it ended the growth
    // (the real Svalbard frame: at 994 px of 2003, folding at ~1275 px; the fit then stopped at
    // 523 stars instead of 1359); the next step refits it with the stars out to its radius.
    const double judged_px = radius;
    if (fit.calibration.summary.success && !ImplausibleDistortion(fit.calibration.intrinsics, judged_px).empty()) {
      CameraFitOptions choose = fit_options;
      choose.choose_distortion = true;
      fit = FitCamera(problem, result->plane_correction, choose);
    }
    if (!fit.calibration.summary.success || !ImplausibleDistortion(fit.calibration.intrinsics, judged_px).empty()) return;
    result->plane_correction = fit.plane_correction;
    result->intrinsics = fit.calibration.intrinsics;
    result->cam_from_world = fit.calibration.cam_from_enu;
    *rms_px = fit.calibration.summary.rms_residual_px;
    *gate_px = std::max(options.refined_gate_px, kGateSigmas * *rms_px);
  }
}

// The refraction scale of an assumed weather (solve.h RefractionEstimate), fitted to the final
// matches after the rounds: the scale from three held fits (camera_fit.h FitRefractionScale),
// then the frame with the weather it gives, the directions from it (ERFA, not the linear
// model), and one last FitCamera whose covariance carries the scale's uncertainty. *world
// becomes that frame; result->hints.weather the weather used.
void FitAssumedRefraction(const DetectionResult& detection,
                          const PredictedMap& map,
                          const std::vector<CatalogMatch>& matches,
                          const Catalog& catalog,
                          CameraFitOptions fit_options,
                          SkyFrame* world,
                          SolveResult* result) {
  RefractionEstimate& estimate = result->refraction;
  const ObservedFrame& frame = *world->observed();
  // The refraction rates: d direction / d scale, from ERFA at 1.1 x the pressure.
  constexpr double kRateStep = 0.1;
  Weather more = frame.weather();
  more.pressure_hpa *= 1.0 + kRateStep;
  const ObservedFrame frame_more(frame.site(), frame.time(), more, frame.earth_orientation());
  CalibrationProblem problem = MakeCalibrationProblem(detection, map, matches, *result, &frame,
                                                      result->hints.pixel_um.value_or(0.0));
  std::vector<Star> stars;
  std::vector<Eigen::Vector3d> rates;
  for (const CatalogMatch& m : matches) {
    stars.push_back(catalog[map.stars[m.predicted_index].catalog_index]);
  }
  for (size_t i = 0; i < stars.size(); ++i) {
    problem.stars[i].dir_in_enu = frame.ObservedDirInEnu(stars[i]);
    rates.push_back((frame_more.ObservedDirInEnu(stars[i]) - problem.stars[i].dir_in_enu) / kRateStep);
  }
  const RefractionScaleFit fit =
      FitRefractionScale(problem, rates, result->calibration, fit_options.calibration, estimate.scale_sigma);
  if (!fit.measured) {
    estimate.message = "refraction scale not fitted: " + fit.message;
    return;
  }
  estimate.stars_scale = fit.data_scale;
  estimate.stars_sigma = fit.data_sigma;
  Weather used = frame.weather();
  used.pressure_hpa *= fit.scale;
  const ObservedFrame frame_used(frame.site(), frame.time(), used, frame.earth_orientation());
  for (size_t i = 0; i < stars.size(); ++i) problem.stars[i].dir_in_enu = frame_used.ObservedDirInEnu(stars[i]);
  problem.frame = &frame_used;
  // The whole fit again at the scale, the model choice included (a refraction scale that is
  // off looks like radial distortion to it), with the scale's uncertainty in the covariance.
  fit_options.refraction_rates = &rates;
  fit_options.refraction_scale_sigma = fit.sigma;
  CameraFit fitted = FitCamera(problem, result->plane_correction, fit_options);
  if (!fitted.calibration.summary.success) {
    estimate.message = "refraction scale not used: the calibration at scale " +
                       std::to_string(fit.scale) + " failed";
    return;
  }
  estimate.scale_fitted = true;
  estimate.scale = fit.scale;
  estimate.scale_sigma = fit.sigma;
  result->intrinsics = fitted.calibration.intrinsics;
  result->cam_from_world = fitted.calibration.cam_from_enu;
  result->calibration = std::move(fitted.calibration);
  result->hints.weather = used;
  *world = SkyFrame(frame_used);
}

// The frame's epoch from the identified stars' proper motions (solve.h EpochEstimate), when a
// sky-frame solve has no time: the catalogue places move along their proper motions, linear in
// the epoch offset t (dir + t rate), so the one-parameter fit of FitRefractionScale applies with
// the rates per kEpochUnitYears (s = 1 + t / unit; its prior N(1, sigma / unit)); then one last
// FitCamera with the places carried to the epoch found, and *world the ICRS world of that epoch.
void FitCatalogueEpoch(const DetectionResult& detection,
                       const PredictedMap& map,
                       const std::vector<CatalogMatch>& matches,
                       const Catalog& catalog,
                       CameraFitOptions fit_options,
                       SkyFrame* world,
                       SolveResult* result) {
  EpochEstimate& estimate = result->epoch;
  constexpr double kEpochUnitYears = 40.0;  // the clamp of the scale, [0, 2], is +-40 years
  CalibrationProblem problem =
      MakeCalibrationProblem(detection, map, matches, *result, nullptr, result->hints.pixel_um.value_or(0.0));
  problem.directions_in_icrs = true;
  std::vector<Eigen::Vector3d> rates;
  double moving = 0;
  for (size_t i = 0; i < matches.size(); ++i) {
    const Star& star = catalog[map.stars[matches[i].predicted_index].catalog_index];
    if (i == 0) estimate.catalogue_jyear = star.epoch_jyear;
    // ERFA's space motion over a year (PropagateStar), per unit.
    const Star later = PropagateStar(star, star.epoch_jyear + 1.0);
    const Eigen::Vector3d now = IcrsFromRaDec(star.ra_rad, star.dec_rad);
    rates.push_back((IcrsFromRaDec(later.ra_rad, later.dec_rad) - now) * kEpochUnitYears);
    moving += rates.back().norm() > 0 ? 1 : 0;
    // The catalogue place itself: the map's direction is in the camera frame of the attitude
    // it was predicted with, which the last fit has moved since.
    problem.stars[i].dir_in_enu = now;
  }
  estimate.jyear = estimate.catalogue_jyear;
  estimate.sigma_years = kEpochPriorSigmaYears;
  if (moving < 10) {
    estimate.message = "epoch not fitted: fewer than 10 identified stars with a proper motion";
    return;
  }
  // The held fits compare the calibration's own model: the directions through its plane
  // correction (the rates are left as they are: the correction changes them by ~1e-4 of
  // themselves). FitCamera below takes the raw directions and applies the correction itself.
  CalibrationProblem corrected = problem;
  std::vector<Eigen::Vector3d> raw_dirs;
  for (const CalibrationStar& star : problem.stars) raw_dirs.push_back(star.dir_in_enu);
  ApplyPlaneCorrection(result->plane_correction, result->calibration.cam_from_enu, raw_dirs, &corrected);
  const RefractionScaleFit fit = FitRefractionScale(corrected, rates, result->calibration, fit_options.calibration,
                                                    kEpochPriorSigmaYears / kEpochUnitYears);
  if (!fit.measured) {
    estimate.message = "epoch not fitted: " + fit.message;
    return;
  }
  const double offset_years = (fit.scale - 1.0) * kEpochUnitYears;
  estimate.stars_sigma_years = fit.data_sigma * kEpochUnitYears;
  // Stars that hardly measure the epoch leave the catalogue's: a refit for a shift of a few
  // milliarcseconds would only move the camera by its own noise.
  if (!(estimate.stars_sigma_years <= kEpochMeasuredYears)) {
    std::ostringstream why;
    why.precision(3);
    why << "epoch not fitted: the stars' proper motions measure it to +-" << estimate.stars_sigma_years
        << " years only (needs " << kEpochMeasuredYears << ")";
    estimate.message = why.str();
    return;
  }
  estimate.sigma_years = fit.sigma * kEpochUnitYears;
  ApplyRefractionScale(fit.scale, rates, &problem);
  CameraFit fitted = FitCamera(problem, result->plane_correction, fit_options);
  if (!fitted.calibration.summary.success) {
    estimate.message = "epoch not used: the calibration at the epoch found failed";
    return;
  }
  estimate.fitted = true;
  estimate.jyear = estimate.catalogue_jyear + offset_years;
  result->plane_correction = fitted.plane_correction;
  result->intrinsics = fitted.calibration.intrinsics;
  result->cam_from_world = fitted.calibration.cam_from_enu;
  result->calibration = std::move(fitted.calibration);
  *world = SkyFrame::Icrs(estimate.jyear);
}

}  // namespace

void RefineSolution(const ObservedField& field,
                    bool first_distortion_fitted,
                    SkyFrame* world_ptr,
                    const Catalog& catalog,
                    const SolveOptions& options,
                    SolveResult* result) {
  const DetectionResult& detection = *field.detection;
  const SolveHints& hints = result->hints;
  const SkyFrame& world = *world_ptr;
  PredictedMapOptions fine_options;
  fine_options.margin_deg = 0.01;
  fine_options.mag_max = options.reference_mag_max;
  std::vector<CatalogMatch> matches;
  PredictedMap fine_map;
  double rms_px = result->identification.rms_residual_px;  // the last fit's residual rms
  double gate_px = std::max(options.rematch_gate_px, kGateSigmas * rms_px);
  int rounds = options.calibrate ? 2 : 1;
  // The calibration options; after the first fit the distortion terms may be narrowed to those
  // the stars support (FitCamera's model choice), and later fits keep that choice.
  CameraFitOptions fit_options;
  fit_options.calibration = options.calibration;
  fit_options.threads = options.detection.num_threads;  // the frame's thread budget (solve.h)
  CalibrationResult fullest;  // the first round's fullest fit when its model choice narrowed
  std::string model_choice;
  // The first camera's projection is to be chosen by the stars (round 0) when nobody named it
  // and it is a fisheye or a lens wider than kWideLensHalfDiagonalRad (stages.h) identified as
  // perspective. The latter starts as equisolid at the identified focal length, as a failed
  // perspective identification does (hinted_source.cc; near the axis every projection is
  // r = f theta): a pinhole cannot be grown out over such a field (a full-frame fisheye at some
  // hours, an all-sky camera once its reference stops at the image circle), and grown as one it
  // ended on the centre's stars (352 of 821, k1 -0.34; 160 of 854 chosen orthographic).
  // Only a camera whose distortion the source did not fit (FirstSolution::distortion_fitted:
  // the hinted identification's pinhole): one that carries its own fitted radial terms (a
  // whole-frame blind solve's k1) keeps them and its projection (restarted as equisolid with
  // k1 = 0, the blind meteor frame grew only 114 of 721 stars and its WCS was 37 px RMS off the
  // truth).
  const bool wide_perspective = !IsFisheye(result->intrinsics.projection) && !first_distortion_fitted &&
                                result->intrinsics.HalfDiagonalFovRad() >= kWideLensHalfDiagonalRad;
  const bool choose_projection = !hints.projection && (IsFisheye(result->intrinsics.projection) || wide_perspective);
  if (choose_projection && wide_perspective) {
    Intrinsics& k = result->intrinsics;
    k.projection = Projection::kEquisolid;
    k.k1 = k.k2 = k.k3 = k.p1 = k.p2 = 0;
  }
  if (options.calibrate) {
    double held_rms_px = 0;
    std::vector<Eigen::Vector2d> held = ConsensusOfVerifiedPairs(field, options, result, &held_rms_px);
    if (held.empty()) {
      for (const IdentifyMatch& m : result->identification.matches) held.push_back(m.predicted_uv_px);
    } else {
      rms_px = held_rms_px;
      gate_px = std::max(options.rematch_gate_px, kGateSigmas * rms_px);
    }
    GrowFromCentre(field, world, catalog, options, fine_options, held, &gate_px, &rms_px, result);
  }
  for (int round = 0; round < rounds; ++round) {
    if (round == 0 && !std::isfinite(options.reference_mag_max)) {
      // The limit from the first refined map, kept for the later rounds. Twice the
      // verification's factor: the re-match's 1.5-3 px gate is hardly diluted, and at 1x it
      // lost 1-5 genuine faint matches on the real frames (tetra3: 122 -> 117 of 139). The map
      // at that limit is the whole catalogue's map limited to it (LimitPredictedMap), its stars
      // and counts.
      int usable = 0;
      for (char u : field.usable) usable += u;
      fine_options.mag_max = SolutionMagLimit(catalog, world, *result, fine_options, usable,
                                                    2.0 * options.reference_density_factor);
    }
    fine_map = PredictThroughSolution(catalog, world, *result, fine_options);
    std::vector<CatalogMatch> round_matches =
        MatchToPrediction(detection, field.usable, fine_map, gate_px, MatchSigmaPx(rms_px));
    if (round > 0 && SameMatches(round_matches, matches)) break;
    matches = std::move(round_matches);
    if (!options.calibrate) break;
    CalibrationProblem problem = MakeCalibrationProblem(detection, fine_map, matches, *result,
                                                        world.observed(), hints.pixel_um.value_or(0.0));
    problem.directions_in_icrs = !world.horizontal();
    // The whole fit (calibrate/camera_fit.h): calibration, the distortion model choice in the
    // first round, the plane-correction turns of an ICRS world.
    CameraFit fit;
    std::string projection_choice;
    if (round == 0 && choose_projection) {
      // A projection nobody named, on a lens a pinhole may not hold: chosen by the stars
      // (calibrate/projection_choice.h). A fisheye hinted_source.cc identified as one among the
      // fisheye projections; a lens identified as perspective (wide_perspective above) among
      // perspective (when every star is within 80 deg of the axis) and the fisheyes.
      ProjectionChoiceOptions choice_options;
      choice_options.fit = fit_options;
      if (!wide_perspective) {
        choice_options.candidates = {Projection::kEquidistant, Projection::kEquisolid,
                                     Projection::kStereographic, Projection::kOrthographic};
      }
      ProjectionChoice choice = FitCameraChoosingProjection(problem, result->plane_correction, choice_options);
      projection_choice = choice.explanation;
      fit = std::move(choice.fit);
    } else {
      fit = FitCamera(problem, result->plane_correction, fit_options);
    }
    if (!fit.distortion_tested && fit_options.calibration.auto_params && fit.calibration.summary.success &&
        !ImplausibleDistortion(fit.calibration.intrinsics).empty()) {
      // The set the first round kept on its fewer matches is not a lens's on these (a meteor
      // lens's k3 folded in the corners, where there are no stars): choose again, the sets
      // that are not a lens's excluded (camera_fit.h ChooseSupportedDistortion).
      CameraFitOptions again = fit_options;
      again.choose_distortion = true;
      fit = FitCamera(problem, result->plane_correction, again);
      // The matches were made through the implausible model: one more round through this one.
      if (round == rounds - 1) ++rounds;
    }
    CalibrationResult calibration = std::move(fit.calibration);
    result->plane_correction = fit.plane_correction;
    if (fit.distortion_tested) {
      fit_options.choose_distortion = false;
      model_choice = fit.model_choice;
      if (fit.distortion_narrowed) {
        fit_options.calibration.auto_params = false;
        fit_options.calibration.params = fit.chosen_params;
        fullest = std::move(fit.fullest);
        fit_options.earlier_fullest = &fullest;
      }
    } else if (calibration.summary.success && !model_choice.empty()) {
      calibration.summary.param_choice += "; " + model_choice;
    }
    if (!projection_choice.empty()) {
      model_choice = projection_choice + (model_choice.empty() ? "" : "; " + model_choice);
      if (calibration.summary.success) calibration.summary.param_choice += "; " + projection_choice;
    }
    if (!calibration.summary.success) {
      result->calibration = std::move(calibration);
      result->calibrated = false;
      break;
    }
    result->intrinsics = calibration.intrinsics;
    result->cam_from_world = calibration.cam_from_enu;
    result->calibration = std::move(calibration);
    result->calibrated = true;
    rms_px = result->calibration.summary.rms_residual_px;
    gate_px = std::max(options.refined_gate_px, kGateSigmas * rms_px);
  }

  if (result->calibrated && result->refraction.assumed && world.horizontal() &&
      world.observed()->weather().RefractionOn()) {
    // As the first round's fit: the parameters automatic when they were, the model chosen again.
    CameraFitOptions first_options;
    first_options.calibration = options.calibration;
    FitAssumedRefraction(detection, fine_map, matches, catalog, first_options, world_ptr, result);
  }
  if (result->calibrated && !world.horizontal() && !std::isfinite(world.epoch_jyear())) {
    // With the rounds' options: their model choice stands (the epoch moves the stars by
    // milliarcseconds, which no distortion term follows).
    FitCatalogueEpoch(detection, fine_map, matches, catalog, fit_options, world_ptr, result);
  }

  // The identified stars through the final camera.
  double sum_sq = 0;
  int n_used = 0;
  result->stars.clear();
  for (size_t k = 0; k < matches.size(); ++k) {
    const CatalogMatch& m = matches[k];
    const PredictedStar& p = fine_map.stars[m.predicted_index];
    SolvedStar s;
    if (result->calibrated) {
      const CalibrationStarResidual& r = result->calibration.residuals[k];
      s = MakeSolvedStar(detection, m.detection_index, p, r.predicted_uv_px);
      s.outlier = !r.used;
      for (const CalibrationOutlier& o : result->calibration.outliers) {
        if (o.star_index == static_cast<int>(k)) s.outlier_reason = o.reason;
      }
      // What detection knew about the centroid, the usual cause (a clipped core is centred on
      // its plateau, a deblended peak shares its light with a neighbour).
      if (s.outlier) {
        if (s.detection_flags & kDetectSaturated) s.outlier_reason += "; detection: saturated core";
        if (s.detection_flags & kDetectBlended) s.outlier_reason += "; detection: deblended from a neighbour";
      }
    } else {
      s = MakeSolvedStar(detection, m.detection_index, p, p.uv_px);
    }
    if (!s.outlier) {
      sum_sq += s.residual_px * s.residual_px;
      ++n_used;
    }
    result->stars.push_back(std::move(s));
  }
  result->summary.identified = n_used;
  result->summary.reference_in_image = static_cast<int>(fine_map.summary.in_image);
  result->summary.rms_residual_px = n_used == 0 ? 0 : std::sqrt(sum_sq / n_used);
  // The fit has moved the principal point: the usable disc about it again (stages.h).
  ApplyImageCircle(field, &result->intrinsics);
  ApplyImageCircle(field, &result->calibration.intrinsics);
}

void FinishAttitude(const SkyFrame& world, SolveResult* result) {
  const Eigen::Vector3d boresight_in_world =
      result->cam_from_world.conjugate() * Eigen::Vector3d::UnitZ();
  const RaDec ra_dec = world.ToIcrs(boresight_in_world);
  result->boresight_ra_rad = ra_dec.ra_rad;
  result->boresight_dec_rad = ra_dec.dec_rad;
  result->has_horizontal = world.horizontal();
  if (!world.horizontal()) {
    result->cam_from_icrs = result->cam_from_world;
    return;
  }
  result->cam_from_enu = result->cam_from_world;
  const AzEl az_el = AzElFromEnu(boresight_in_world);
  result->boresight_az_rad = az_el.az_rad;
  result->boresight_el_rad = az_el.el_rad;
  if (result->calibrated && result->calibration.has_cam_from_icrs) {
    result->cam_from_icrs = result->calibration.cam_from_icrs;
    return;
  }
  const LocalRotation local = world.observed()->EnuFromIcrsRotationNear(
      ra_dec.ra_rad, ra_dec.dec_rad, result->intrinsics.HalfDiagonalFovRad());
  result->cam_from_icrs =
      (result->cam_from_enu * Eigen::Quaterniond(local.enu_from_icrs)).normalized();
}

}  // namespace skyreg
