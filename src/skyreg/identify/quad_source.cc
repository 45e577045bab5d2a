#include "skyreg/identify/quad_source.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "skyreg/identify/wahba.h"
#include "skyreg/util/timer.h"

namespace skyreg::identify_internal {

bool FitQuadHypothesis(const StarField& field,
                       const QuadFeature& oq,
                       const QuadFeature& rq,
                       const IdentifyOptions& options,
                       Alignment* alignment) {
  const NominalCamera& camera = field.camera();
  const int parity = oq.orientation == rq.orientation ? 1 : -1;
  if (options.parity != 0 && parity != options.parity) return false;
  // Scale: first from the diagonal lengths (eq. 13), then from the angular sizes, which do not
  // depend on where in the (gnomonic) reference map the quad lies.
  double scale = (oq.main_px + oq.other_px) / (rq.main_px + rq.other_px);
  Alignment m;
  std::array<Eigen::Vector3d, 4> ref_dirs;
  for (int i = 0; i < 4; ++i) ref_dirs[i] = field.reference_dir_in_cam(rq.vertex[i]);
  for (int iteration = 0; iteration < 2; ++iteration) {
    m.camera = ScaledCamera(camera, parity, scale);
    double sum_obs = 0, sum_ref = 0;
    std::array<Eigen::Vector3d, 4> obs_dirs;
    for (int i = 0; i < 4; ++i) obs_dirs[i] = field.ObservedDir(oq.vertex[i], m);
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        sum_obs += std::acos(std::clamp(obs_dirs[i].dot(obs_dirs[j]), -1.0, 1.0));
        sum_ref += std::acos(std::clamp(ref_dirs[i].dot(ref_dirs[j]), -1.0, 1.0));
      }
    }
    if (sum_ref <= 0) return false;
    scale *= sum_obs / sum_ref;
  }
  const double ft = options.focal_tolerance;
  if (scale < (1 - ft) * (1 - kScaleSlack) || scale > (1 + ft) * (1 + kScaleSlack)) return false;
  m.camera = ScaledCamera(camera, parity, scale);

  std::vector<Eigen::Vector3d> a(4), b(ref_dirs.begin(), ref_dirs.end());
  for (int i = 0; i < 4; ++i) a[i] = field.ObservedDir(oq.vertex[i], m);
  m.ref_cam_from_obs_cam = SolveWahba(a, b);
  // The four stars themselves must fit a rotation within the gate.
  const double gate_rad = options.match_gate_px / (scale * camera.fx_px);
  for (int i = 0; i < 4; ++i) {
    if ((m.ref_cam_from_obs_cam * a[i] - b[i]).norm() > gate_rad) return false;
  }
  if (options.pointing_tolerance_rad > 0) {
    const double offset_rad = std::acos(std::clamp(m.ref_cam_from_obs_cam(2, 2), -1.0, 1.0));
    if (offset_rad > options.pointing_tolerance_rad + options.pointing_slack_rad) return false;
  }
  *alignment = m;
  return true;
}

QuadHypothesisSource::QuadHypothesisSource(const StarField& field, const IdentifyOptions& options)
    : field_(field),
      options_(options),
      index_(options.ratio_tolerance, options.focal_tolerance) {
  const NominalCamera& camera = field.camera();
  const std::vector<Eigen::Vector2d>& ref_uv = field.reference_uv_px();
  if (field.num_observed() < 4 || field.num_reference() < 4) {
    done_ = true;
    return;
  }
  // Reference area over image area: how many reference stars correspond to the brightest
  // observed ones.
  Eigen::Vector2d lo = ref_uv[0], hi = ref_uv[0];
  for (const auto& uv : ref_uv) {
    lo = lo.cwiseMin(uv);
    hi = hi.cwiseMax(uv);
  }
  area_ratio_ = std::max(1.0, (hi - lo).prod() / (double(camera.width_px) * camera.height_px));

  const double ft = options.focal_tolerance;
  const double diagonal_px = field.image_diagonal_px();
  observed_limits_.min_main_px = options.min_quad_diagonal_fraction * diagonal_px;
  reference_limits_.min_main_px = observed_limits_.min_main_px / ((1 + ft) * (1 + kScaleSlack));
  reference_limits_.max_main_px = diagonal_px / ((1 - ft) * (1 - kScaleSlack));
  reference_limits_.max_extent_px = reference_limits_.max_main_px;
  reference_limits_.min_ratio =
      std::max(0.0, observed_limits_.min_ratio - options.ratio_tolerance);
  // Crossings: observed ones near the principal point; the reference crossing is then within
  // (observed off-axis angle + pointing tolerance) of the nominal axis, plus a margin for the
  // projective difference of the two maps.
  const Eigen::Vector2d principal(camera.cx_px, camera.cy_px);
  observed_limits_.centre = principal;
  observed_limits_.max_crossing_radius_px = options.max_crossing_radius_fraction * diagonal_px;
  reference_limits_.centre = principal;
  if (options.pointing_tolerance_rad > 0) {
    const double off_axis_rad = std::atan(observed_limits_.max_crossing_radius_px /
                                          ((1 - ft) * (1 - kScaleSlack) * camera.fx_px)) +
                                options.pointing_tolerance_rad + options.pointing_slack_rad;
    reference_limits_.max_crossing_radius_px =
        camera.fx_px * std::tan(std::min(off_axis_rad, 1.5)) + 0.02 * diagonal_px;
  }
  k_ = std::min(options.initial_quad_stars, field.num_observed());
}

bool QuadHypothesisSource::StartTier() {
  const int n_obs = field_.num_observed();
  if (in_tier_) {
    // The tier is spent: its quads join the old ones, and the next tier adds stars.
    old_quads_.insert(old_quads_.end(), new_quads_.begin(), new_quads_.end());
    k_prev_ = k_;
    m_prev_ = m_;
    in_tier_ = false;
    if (BudgetSpent()) return false;
    k_ = std::min({k_ + options_.quad_stars_step, options_.max_quad_stars, n_obs});
  }
  m_ = std::min(
      {field_.num_reference(),
       options_.max_reference_quad_stars,
       std::max(4, int(std::ceil(k_ * area_ratio_ * options_.reference_star_margin)))});
  if (k_ == k_prev_ && m_ == m_prev_) return false;
  in_tier_ = true;
  ++stats_.tiers;
  Stopwatch watch;
  new_quads_ = ObservedQuads(field_.observed_uv_px(), k_prev_, k_, observed_limits_);
  stats_.observed_quads_ms += watch.ElapsedMs();
  const int first_new_tier = index_.tiers();
  if (m_ > m_prev_) {
    watch.Restart();
    index_.AddTier(field_.reference_uv_px(), m_prev_, m_, reference_limits_);
    stats_.reference_index_ms += watch.ElapsedMs();
  }
  stats_.reference_quads = index_.size();
  stats_.reference_quad_stars = m_;
  // Quads already tried meet only the new reference tier; new quads meet all tiers.
  queue_.clear();
  queue_next_ = 0;
  if (index_.tiers() > first_new_tier) {
    for (const auto& q : old_quads_) queue_.push_back({&q, first_new_tier});
  }
  for (const auto& q : new_quads_) queue_.push_back({&q, 0});
  n_keep_ = candidate_next_ = 0;
  return true;
}

bool QuadHypothesisSource::Next(Hypothesis* hypothesis) {
  while (!done_) {
    // The ranked candidates of the current observed quad.
    while (candidate_next_ < n_keep_) {
      if (BudgetSpent()) {
        done_ = true;
        return false;
      }
      const QuadCandidate& c = candidates_[candidate_next_++];
      const QuadFeature& rq = index_.quad(c.reference_quad);
      ++stats_.hypotheses;
      Stopwatch watch;
      const bool fitted = FitQuadHypothesis(field_, *current_, rq, options_, &hypothesis->alignment);
      stats_.fit_ms += watch.ElapsedMs();
      if (fitted) {
        hypothesis->observed_quad = *current_;
        hypothesis->reference_quad = rq;
        hypothesis->score = c.score;
        return true;
      }
    }
    // The next observed quad of this tier.
    if (in_tier_ && queue_next_ < queue_.size()) {
      if (BudgetSpent()) {
        done_ = true;
        return false;
      }
      const auto& [oq, first_tier] = queue_[queue_next_++];
      ++stats_.observed_quads;
      Stopwatch watch;
      candidates_.clear();
      index_.Query(*oq, options_.lambda1, first_tier, candidates_);
      stats_.candidates += static_cast<int>(candidates_.size());
      n_keep_ = std::min<int>(options_.max_candidates_per_quad, candidates_.size());
      std::partial_sort(
          candidates_.begin(),
          candidates_.begin() + n_keep_,
          candidates_.end(),
          [](const QuadCandidate& x, const QuadCandidate& y) { return x.score < y.score; });
      stats_.search_ms += watch.ElapsedMs();
      current_ = oq;
      candidate_next_ = 0;
      continue;
    }
    if (!StartTier()) done_ = true;
  }
  return false;
}

void QuadHypothesisSource::Report(IdentifySummary* summary, IdentifyTimings* timings) const {
  summary->tiers = stats_.tiers;
  summary->observed_quads = stats_.observed_quads;
  summary->reference_quads = stats_.reference_quads;
  summary->reference_quad_stars = stats_.reference_quad_stars;
  summary->candidates = stats_.candidates;
  summary->hypotheses = stats_.hypotheses;
  timings->observed_quads_ms = stats_.observed_quads_ms;
  timings->reference_index_ms = stats_.reference_index_ms;
  timings->search_ms = stats_.search_ms;
  timings->verify_ms += stats_.fit_ms;
}

}  // namespace skyreg::identify_internal
