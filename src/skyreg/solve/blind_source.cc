#include "skyreg/solve/blind_source.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "skyreg/solve/solve.h"
#include "skyreg/solve/sub_image.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

// A detection is point-like when its FWHM is within this factor of the frame's PSF FWHM and its
// ellipticity (1 - b/a) at most this: a star's measured FWHM scatters by ~10-20 % at SNR 10
// and its ellipticity stays below ~0.2 (tracking and coma included), foliage and edges are
// 1.5-3x the PSF and 0.3-0.6 elongated.
constexpr double kPointLikeFwhmRatio = 1.5;
constexpr double kPointLikeEllipticity = 0.3;
// The central patches tried when the whole frame finds nothing: half sides as fractions of the
// frame's short side (0.12 of an all-sky camera's 2048 px is 20 deg off the axis of its 1.7 mm
// equisolid lens, where it is 2.6 % from a pinhole; 0.25 holds a diagonal fisheye's 40 deg).
constexpr double kPatchFractions[] = {0.25, 0.12};

// The field range searched on a central patch of half side `half_px`, degrees across it (0, 0:
// the index's whole range). The frame's own range (a hint, degrees across its larger side)
// names a focal length only through the lens's projection, unknown here: the patch's range
// spans what a pinhole (r = f tan theta) and an equidistant fisheye (r = f theta) give for
// the hint's ends. Without a hint, a circular fisheye's image circle of radius R (the lens's
// theta_max, 75-110 deg off the axis for fields of 150-220 deg) bounds f: R / 2.86 (a
// stereographic 220 deg lens) to R / 0.966 (an orthographic 150 deg lens), every projection of
// camera/intrinsics.h between; 10 % more each way for the circle's and the patch's edges.
void PatchFovRange(int width, int height, const BlindOptions& frame, const ImageCircle* circle,
                   double half_px, double* lo_deg, double* hi_deg) {
  *lo_deg = *hi_deg = 0;
  auto across_patch_deg = [&](double focal_px) { return 2.0 * std::atan(half_px / focal_px) * kRadToDeg; };
  if (frame.fov_max_deg > 0 || frame.fov_min_deg > 0) {
    const double half_long = 0.5 * std::max(width, height);
    auto pinhole_f = [&](double fov_deg) { return half_long / std::tan(0.5 * fov_deg * kDegToRad); };
    auto fisheye_f = [&](double fov_deg) { return half_long / (0.5 * fov_deg * kDegToRad); };
    if (frame.fov_min_deg > 0) {
      *lo_deg = std::min(across_patch_deg(pinhole_f(frame.fov_min_deg)),
                         across_patch_deg(fisheye_f(frame.fov_min_deg)));
    }
    if (frame.fov_max_deg > 0) {
      *hi_deg = std::max(across_patch_deg(pinhole_f(frame.fov_max_deg)),
                         across_patch_deg(fisheye_f(frame.fov_max_deg)));
    }
    if (*hi_deg == 0) *hi_deg = 179.0;  // only a lower bound given
    return;
  }
  if (circle != nullptr && circle->radius_px > 0) {
    *lo_deg = across_patch_deg(circle->radius_px / 0.966) / 1.1;
    *hi_deg = std::min(179.0, across_patch_deg(circle->radius_px / 2.86) * 1.1);
  }
}

}  // namespace

FirstSolution BlindIndexSource::FindFirstSolution(const CandidateInput& in) {
  FirstSolution first;
  BlindOptions options = options_;
  if (in.options.fov_min_deg > 0) options.fov_min_deg = in.options.fov_min_deg;
  if (in.options.fov_max_deg > 0) options.fov_max_deg = in.options.fov_max_deg;
  if (in.options.parity != 0) options.parity = in.options.parity;
  // The detections in flux order first. When that finds nothing, once more with the
  // point-like detections first (each group in flux order): lit foliage, roof edges and glints
  // can outshine the stars (tree.jpg: 29 of its 30 brightest detections are leaves, 4-7 px wide
  // with ellipticity 0.3-0.6 against the stars' 2.4 px and 0.08) and fill the patterns the
  // search tries first. A star is round and about as wide as the PSF; saturated stars count as
  // point-like. Not the only order: the bright stars of photographic plates and processed
  // photos are wider than the faint ones (halos) and solve in flux order. Nothing is dropped.
  std::vector<Eigen::Vector2d> uv, point_like, not_point_like;
  std::vector<int> point_like_index, not_point_like_index;  // into in.field.observed
  uv.reserve(in.field.observed.size());
  const DetectionResult* detection = in.field.detection;
  const double psf_px = detection != nullptr ? detection->summary.psf_fwhm_px : 0.0;
  // The acceptance limits follow the measured PSF (blind.h psf_fwhm_px): a 12 Mpx phone frame
  // was refused by a 2 px rms floor its 2x-shrunk copy passed.
  if (options.psf_fwhm_px == 0 && std::isfinite(psf_px) && psf_px > 0 && psf_px <= 100) {
    options.psf_fwhm_px = psf_px;
  }
  for (size_t i = 0; i < in.field.observed.size(); ++i) {
    bool is_point = true;
    if (detection != nullptr && psf_px > 0 && i < in.field.observed_to_detection.size()) {
      const DetectedStar& d = detection->stars[in.field.observed_to_detection[i]];
      is_point = d.Has(kDetectSaturated) ||
                 (d.fwhm_px <= kPointLikeFwhmRatio * psf_px && d.ellipticity <= kPointLikeEllipticity);
    }
    uv.push_back(in.field.observed[i].uv_px);
    (is_point ? point_like : not_point_like).push_back(in.field.observed[i].uv_px);
    (is_point ? point_like_index : not_point_like_index).push_back(static_cast<int>(i));
  }
  point_like.insert(point_like.end(), not_point_like.begin(), not_point_like.end());
  point_like_index.insert(point_like_index.end(), not_point_like_index.begin(), not_point_like_index.end());
  Stopwatch stage;
  // The searches, each one more look at the same frame: the k-th's acceptance threshold grows
  // by ln k (look-elsewhere over the attempts, as over hypotheses in blind.h).
  int searches = 0;
  auto search = [&](std::span<const Eigen::Vector2d> points, int width, int height,
                    double fov_min_deg = 0, double fov_max_deg = 0) {
    BlindOptions o = options;
    if (fov_max_deg > 0) {
      o.fov_min_deg = fov_min_deg;
      o.fov_max_deg = fov_max_deg;
    }
    o.accept_log_odds += std::log(static_cast<double>(++searches));
    return IdentifyBlind(points, width, height, index_, in.catalog, o);
  };
  auto whole_frame = [&]() {
    BlindResult r = search(uv, in.field.width, in.field.height);
    // Only when the order really differs among the stars the patterns are built from.
    const size_t head = std::min<size_t>(uv.size(), 16);
    if (!r.identified && !std::equal(uv.begin(), uv.begin() + head, point_like.begin())) {
      BlindResult again = search(point_like, in.field.width, in.field.height);
      if (again.identified) return again;
      r.reason += "; point-like detections first: " + again.reason;
    }
    return r;
  };
  // A fisheye (or any lens whose whole field no pinhole with k1 holds): the stars of a central
  // patch, where every projection is nearly perspective (issue 20 section 2: "find the field
  // from a patch"), identified as an image of their own; the refinement grows the fit out to
  // the frame and chooses the projection (refine.cc).
  Eigen::Vector2d patch_origin = Eigen::Vector2d::Zero();
  SubImage patch_in_frame;  // the identifying patch's stars in in.field.observed (sub_image.h)
  std::string patch_reasons;
  auto central_patches = [&]() {
    const Eigen::Vector2d centre(0.5 * (in.field.width - 1), 0.5 * (in.field.height - 1));
    const ImageCircle* circle =
        detection != nullptr && detection->image_circle.has_value() ? &*detection->image_circle : nullptr;
    for (double fraction : kPatchFractions) {
      const double half = fraction * std::min(in.field.width, in.field.height);
      const Eigen::Vector2d origin = centre - Eigen::Vector2d(half, half);
      std::vector<Eigen::Vector2d> patch;
      SubImage sub;
      for (size_t i = 0; i < point_like.size(); ++i) {
        if ((point_like[i] - centre).norm() > half) continue;
        patch.push_back(point_like[i] - origin);
        sub.observed_in_frame.push_back(point_like_index[i]);
      }
      if (patch.size() < 20) continue;
      const int size = static_cast<int>(std::ceil(2 * half));
      double lo = 0, hi = 0;
      PatchFovRange(in.field.width, in.field.height, options, circle, half, &lo, &hi);
      BlindResult central = search(patch, size, size, lo, hi);
      if (!central.identified) {
        patch_reasons += "; central patch " + std::to_string(size) + " px: " + central.reason;
        continue;
      }
      patch_origin = origin;
      patch_in_frame = std::move(sub);
      return central;
    }
    return BlindResult();
  };
  // A circular fisheye's disc found by the detection (detect/image_circle.h) says the whole
  // frame is beyond any pinhole: its central patches first (the all-sky frame's two whole-frame
  // searches cost ~0.5 s before they fail), the whole frame after them.
  const bool circular_fisheye = detection != nullptr && detection->image_circle.has_value();
  if (circular_fisheye) {
    last_ = central_patches();
    if (!last_.identified) {
      const std::string patches = patch_reasons;
      last_ = whole_frame();
      last_.reason += patches;
    }
  } else {
    last_ = whole_frame();
    if (!last_.identified) {
      BlindResult central = central_patches();
      if (central.identified) {
        last_ = std::move(central);
      } else {
        last_.reason += patch_reasons;
      }
    }
  }
  first.identify_ms = stage.ElapsedMs();
  IdentifySummary& summary = first.identification.summary;
  summary.hypotheses = static_cast<int>(last_.hypotheses);
  summary.candidates = static_cast<int>(last_.candidates);
  summary.observed_quads = static_cast<int>(last_.patterns_tried);
  summary.best_rejected_log_odds = last_.best_rejected_log_odds;
  summary.reason = last_.reason;
  if (!last_.identified) {
    // What the index can reach, so a frame beyond it says so (issue 11 section 5: "not solved"
    // and the reason): fields outside the bands' range, or fainter than their stars.
    const PatternIndexInfo info = index_.Info();
    double lo = 0, hi = 0, faintest = 0;
    for (const PatternBandInfo& b : info.bands) {
      lo = lo == 0 ? b.fov_lo_deg : std::min(lo, b.fov_lo_deg);
      hi = std::max(hi, b.fov_hi_deg);
      faintest = std::max(faintest, b.mag_max);
    }
    std::ostringstream reach;
    reach.setf(std::ios::fixed);
    reach.precision(1);
    reach << " (the catalogue's pattern index reaches fields " << lo / kBlindBelowSmallestBand << "-" << hi
          << " deg across with its stars to mag " << faintest
          << "; a narrower field, or one where none of those stars is detected, is beyond it)";
    first.reason = "blind: " + last_.reason + reach.str();
    return first;
  }
  first.identified = true;
  first.reason = "identified";
  Intrinsics& k = first.intrinsics;
  k.width = in.field.width;
  k.height = in.field.height;
  k.fx = last_.parity * last_.focal_px;
  k.fy = last_.focal_px;
  k.cx = last_.cx_px + patch_origin.x();
  k.cy = last_.cy_px + patch_origin.y();
  k.k1 = last_.k1;
  first.distortion_fitted = last_.k1_fitted;
  if (!patch_in_frame.observed_in_frame.empty()) {
    // Identified on the central patch: near the axis r = f theta for every projection, so the
    // patch's focal length is the lens's. A frame wider than kWideLensHalfDiagonalRad at it
    // (stages.h) starts as equisolid, without k1.
    k.k1 = 0;
    first.distortion_fitted = false;
    if (std::atan(0.5 * std::hypot(k.width, k.height) / last_.focal_px) > kWideLensHalfDiagonalRad) {
      k.projection = Projection::kEquisolid;
    }
    // The matches for the refinement's growth from the centre (refine.cc GrowFromCentre), in
    // the frame (a patch pixel is the frame's less the patch's origin). They name catalogue
    // stars, not a reference map's (reference_index -1). Only here: fed from whole-frame blind
    // solves, the growth (with its first trigger, the identified stars' 90 % radius against
    // the frame's corners) moved a real frame (orion_trees.jpg, python/tests/test_batch.py)
    // 0.83 deg off; not understood yet.
    for (const BlindMatch& m : last_.matches) {
      IdentifyMatch im;
      im.observed_index = m.observed_index;
      im.predicted_uv_px = m.predicted_uv_px;
      im.residual_px = m.residual_px;
      first.identification.matches.push_back(im);
    }
    MapIdentificationToFrame(patch_in_frame, in.field.observed, [&](const Eigen::Vector2d& uv) {
      return Eigen::Vector2d(uv + patch_origin);
    }, &first.identification);
  }
  ApplyImageCircle(in.field, &k);
  first.cam_from_world = CamFromWorldFromIcrs(in.world,
                                               last_.cam_from_icrs,
                                               last_.ra_deg * kDegToRad,
                                               last_.dec_deg * kDegToRad,
                                               k.HalfDiagonalFovRad());
  first.rms_residual_px = last_.rms_px;
  first.log_odds = last_.log_odds;
  first.n_matched = static_cast<int>(last_.matches.size());
  IdentifyResult& id = first.identification;
  id.identified = true;
  id.parity = last_.parity;
  id.rms_residual_px = last_.rms_px;
  id.final_pass.n_tested = last_.n_tested;
  id.final_pass.n_matched = static_cast<int>(last_.matches.size());
  id.final_pass.gate_px = last_.evidence_gate_px;
  id.final_pass.n_expected_by_chance = last_.expected_by_chance;
  id.final_pass.log_odds = last_.log_odds;
  id.final_pass.tight_gate = last_.tight_gate;
  id.first_pass = id.final_pass;
  summary.reason = "identified";
  return first;
}

const PatternIndex& DefaultIndexForThread(const Catalog& catalog) {
  // Keyed on the catalogue object and what it says of itself; the index checks the full
  // fingerprint when it is opened (OpenOrBuildDefaultIndex).
  struct Cached {
    const Catalog* catalog = nullptr;
    size_t size = 0;
    std::string path;
    std::unique_ptr<PatternIndex> index;
  };
  thread_local Cached cached;
  const std::string path = catalog.Info().path;
  if (!cached.index || cached.catalog != &catalog || cached.size != catalog.size() ||
      cached.path != path) {
    cached.index = std::make_unique<PatternIndex>(OpenOrBuildDefaultIndex(catalog));
    cached.catalog = &catalog;
    cached.size = catalog.size();
    cached.path = path;
  }
  return *cached.index;
}

}  // namespace skyreg
