#include "skyreg/solve/blind_source.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "skyreg/solve/solve.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {

FirstSolution BlindIndexSource::FindFirstSolution(const CandidateInput& in) {
  FirstSolution first;
  BlindOptions options = options_;
  if (in.options.fov_min_deg > 0) options.fov_min_deg = in.options.fov_min_deg;
  if (in.options.fov_max_deg > 0) options.fov_max_deg = in.options.fov_max_deg;
  if (in.options.parity != 0) options.parity = in.options.parity;
  std::vector<Eigen::Vector2d> uv;
  uv.reserve(in.field.observed.size());
  for (const ObservedStar& s : in.field.observed) uv.push_back(s.uv_px);
  Stopwatch stage;
  last_ = IdentifyBlind(uv, in.field.width, in.field.height, index_, in.catalog, options);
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
  k.cx = last_.cx_px;
  k.cy = last_.cy_px;
  k.k1 = last_.k1;
  if (in.world.horizontal()) {
    const LocalRotation local = in.world.observed()->EnuFromIcrsRotationNear(
        last_.ra_deg * kDegToRad, last_.dec_deg * kDegToRad, k.HalfDiagonalFovRad());
    first.cam_from_world =
        (last_.cam_from_icrs * Eigen::Quaterniond(local.enu_from_icrs).conjugate()).normalized();
  } else {
    first.cam_from_world = last_.cam_from_icrs;
  }
  first.rms_residual_px = last_.rms_px;
  first.log_odds = last_.log_odds;
  first.n_matched = static_cast<int>(last_.matches.size());
  IdentifyResult& id = first.identification;
  id.identified = true;
  id.parity = last_.parity;
  id.rms_residual_px = last_.rms_px;
  id.final_pass.n_tested = last_.catalog_tested;
  id.final_pass.n_matched = static_cast<int>(last_.matches.size());
  id.final_pass.gate_px = last_.gate_px;
  id.final_pass.n_expected_by_chance = last_.expected_by_chance;
  id.final_pass.log_odds = last_.log_odds;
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
