#include "skyreg/identify/identify.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "skyreg/identify/chance.h"
#include "skyreg/identify/point_index.h"
#include "skyreg/identify/quad.h"
#include "skyreg/identify/wahba.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"

namespace skyreg {

using identify_internal::BinomialTailLogOdds;
using identify_internal::ChanceMatchProbability;
using identify_internal::ObservedQuadLimits;
using identify_internal::ObservedQuads;
using identify_internal::PointIndex;
using identify_internal::QuadCandidate;
using identify_internal::QuadFeature;
using identify_internal::ReferenceQuadIndex;
using identify_internal::SolveWahba;

void IdentifyOptions::Check() const {
  SKYREG_REQUIRE(pointing_tolerance_rad >= 0 && pointing_tolerance_rad < kPi / 2,
                 "IdentifyOptions.pointing_tolerance_rad must be in [0, pi/2), got "
                     << pointing_tolerance_rad);
  SKYREG_REQUIRE(pointing_slack_rad >= 0, "IdentifyOptions.pointing_slack_rad must be >= 0");
  SKYREG_REQUIRE(focal_tolerance >= 0 && focal_tolerance < 0.5,
                 "IdentifyOptions.focal_tolerance must be in [0, 0.5), got " << focal_tolerance);
  SKYREG_REQUIRE(parity == 0 || parity == 1 || parity == -1,
                 "IdentifyOptions.parity must be 0, +1 or -1, got " << parity);
  SKYREG_REQUIRE(ratio_tolerance > 0 && ratio_tolerance < 0.25,
                 "IdentifyOptions.ratio_tolerance must be in (0, 0.25), got " << ratio_tolerance);
  SKYREG_REQUIRE(lambda1 >= 0, "IdentifyOptions.lambda1 must be >= 0");
  SKYREG_REQUIRE(
      initial_quad_stars >= 4 && quad_stars_step >= 1 && max_quad_stars >= initial_quad_stars,
      "IdentifyOptions: need initial_quad_stars >= 4, quad_stars_step >= 1, "
      "max_quad_stars >= initial_quad_stars");
  SKYREG_REQUIRE(reference_star_margin >= 1 && max_reference_quad_stars >= 4,
                 "IdentifyOptions: need reference_star_margin >= 1, max_reference_quad_stars >= 4");
  SKYREG_REQUIRE(min_quad_diagonal_fraction >= 0 && min_quad_diagonal_fraction < 1,
                 "IdentifyOptions.min_quad_diagonal_fraction must be in [0, 1)");
  SKYREG_REQUIRE(max_crossing_radius_fraction > 0,
                 "IdentifyOptions.max_crossing_radius_fraction must be > 0");
  SKYREG_REQUIRE(max_candidates_per_quad >= 1 && max_hypotheses >= 1,
                 "IdentifyOptions: max_candidates_per_quad and max_hypotheses must be >= 1");
  SKYREG_REQUIRE(match_gate_px > 0 && min_refined_gate_px > 0 && refined_gate_sigmas > 0,
                 "IdentifyOptions: match gates must be positive");
  SKYREG_REQUIRE(log_odds_threshold > 0, "IdentifyOptions.log_odds_threshold must be > 0");
  SKYREG_REQUIRE(min_matches >= 4, "IdentifyOptions.min_matches must be >= 4");
}

Eigen::Vector3d ObservedDirInObsCam(const Eigen::Vector2d& uv_px,
                                    const NominalCamera& camera,
                                    int parity,
                                    double scale) {
  return Eigen::Vector3d(parity * (uv_px.x() - camera.cx_px) / (scale * camera.fx_px),
                         (uv_px.y() - camera.cy_px) / (scale * camera.fy_px),
                         1.0)
      .normalized();
}

std::string IdentifySummary::BriefReport() const {
  char buf[256];
  std::snprintf(buf,
                sizeof(buf),
                "%s (%d tiers, %d observed quads, %d reference quads, %d candidates, %d "
                "hypotheses, %d verified)",
                reason.c_str(),
                tiers,
                observed_quads,
                reference_quads,
                candidates,
                hypotheses,
                full_verifications);
  return buf;
}

namespace {

// Allowed relative slack on the scale check beyond focal_tolerance (noise of a 4-star fit).
constexpr double kScaleSlack = 0.01;
// The quick test: the brightest non-quad observed stars tried first, and the matches needed
// among them. A random alignment matches one of them with probability ~ n p ~ 0.1.
constexpr int kQuickTestStars = 16;
constexpr int kQuickTestMinMatches = 3;

struct Pair {
  int obs = -1;  // rank
  int ref = -1;  // rank
  double distance_px = 0;
};

struct Model {
  Eigen::Matrix3d ref_from_obs = Eigen::Matrix3d::Identity();
  int parity = 1;
  double scale = 1;
};

class Identifier {
 public:
  Identifier(const std::vector<ObservedStar>& observed,
             const std::vector<ReferenceStar>& reference,
             const NominalCamera& camera,
             const IdentifyOptions& options)
      : camera_(camera), options_(options) {
    obs_order_.resize(observed.size());
    std::iota(obs_order_.begin(), obs_order_.end(), 0);
    std::stable_sort(obs_order_.begin(), obs_order_.end(), [&](int a, int b) {
      return observed[a].flux > observed[b].flux;
    });
    for (int i : obs_order_) obs_uv_.push_back(observed[i].uv_px);
    ref_order_.resize(reference.size());
    std::iota(ref_order_.begin(), ref_order_.end(), 0);
    std::stable_sort(ref_order_.begin(), ref_order_.end(), [&](int a, int b) {
      return reference[a].mag < reference[b].mag;
    });
    std::vector<PointIndex<2>::Point> plane;
    for (int i : ref_order_) {
      ref_uv_.push_back(reference[i].uv_px);
      const Eigen::Vector3d d = reference[i].dir_in_cam.normalized();
      ref_dir_.push_back(d);
      plane.push_back(RefPlane(d));
    }
    ref_plane_.Build(std::move(plane));
    image_diagonal_px_ = std::hypot(camera.width, camera.height);
  }

  IdentifyResult Run();

 private:
  // Gnomonic position of a nominal-frame direction in the nominal image, pixels.
  PointIndex<2>::Point RefPlane(const Eigen::Vector3d& d) const {
    return {camera_.fx_px * d.x() / d.z() + camera_.cx_px,
            camera_.fy_px * d.y() / d.z() + camera_.cy_px};
  }
  Eigen::Vector3d ObsDir(int rank, const Model& m) const {
    return ObservedDirInObsCam(obs_uv_[rank], camera_, m.parity, m.scale);
  }
  // Reference star `rank` predicted in the observed image; false if behind the camera.
  bool PredictInImage(int rank, const Model& m, Eigen::Vector2d* uv) const {
    const Eigen::Vector3d c = m.ref_from_obs.transpose() * ref_dir_[rank];
    if (c.z() <= 0) return false;
    *uv = Eigen::Vector2d(m.parity * m.scale * camera_.fx_px * c.x() / c.z() + camera_.cx_px,
                          m.scale * camera_.fy_px * c.y() / c.z() + camera_.cy_px);
    return true;
  }
  // Nearest reference star to observed star `rank` under `m`, distance in observed pixels.
  bool NearestReference(int rank, const Model& m, int* ref, double* distance_px) const {
    const Eigen::Vector3d r = m.ref_from_obs * ObsDir(rank, m);
    if (r.z() <= 0) return false;
    double d = 0;
    if (!ref_plane_.Nearest(RefPlane(r), ref, &d)) return false;
    *distance_px = d * m.scale;
    return true;
  }

  bool TryCandidate(const QuadFeature& oq,
                    const QuadFeature& rq,
                    double score,
                    IdentifyResult* result);
  // One-to-one gated matching of observed ranks (all, or all but `skip_obs`); reference ranks
  // in `reserved_ref` are not available.
  std::vector<Pair> MatchPass(const Model& m,
                              double gate_px,
                              const std::vector<int>& skip_obs,
                              const std::vector<int>& reserved_ref) const;
  int ReferenceInImage(const Model& m) const;
  IdentifyVerification Verify(
      const Model& m, int n_tested, int n_matched, double gate_px, int n_reserved) const;
  // Rotation + scale least squares over the pairs (alternating Wahba / linear scale).
  void Refit(const std::vector<Pair>& pairs, Model* m) const;
  double RmsResidual(const std::vector<Pair>& pairs, const Model& m) const;
  // The same from the median, so that a few chance matches do not widen the second gate:
  // for Gaussian errors the residual norm is Rayleigh, rms / median = 1 / sqrt(ln 2).
  double RobustRmsResidual(const std::vector<Pair>& pairs, const Model& m) const;

  const NominalCamera& camera_;
  const IdentifyOptions& options_;
  std::vector<int> obs_order_, ref_order_;  // rank -> caller's index
  std::vector<Eigen::Vector2d> obs_uv_, ref_uv_;
  std::vector<Eigen::Vector3d> ref_dir_;
  PointIndex<2> ref_plane_;
  double image_diagonal_px_ = 0;
  IdentifySummary summary_;
  IdentifyTimings timings_;
  double best_rejected_log_odds_ = -1;
};

std::vector<Pair> Identifier::MatchPass(const Model& m,
                                        double gate_px,
                                        const std::vector<int>& skip_obs,
                                        const std::vector<int>& reserved_ref) const {
  std::vector<Pair> candidates;
  for (int i = 0; i < static_cast<int>(obs_uv_.size()); ++i) {
    if (std::find(skip_obs.begin(), skip_obs.end(), i) != skip_obs.end()) continue;
    Pair p;
    p.obs = i;
    if (!NearestReference(i, m, &p.ref, &p.distance_px) || p.distance_px > gate_px) continue;
    if (std::find(reserved_ref.begin(), reserved_ref.end(), p.ref) != reserved_ref.end()) continue;
    candidates.push_back(p);
  }
  // One-to-one: where two observed stars claim one reference star the closer one keeps it.
  std::stable_sort(candidates.begin(), candidates.end(), [](const Pair& a, const Pair& b) {
    return a.distance_px < b.distance_px;
  });
  std::vector<char> used(ref_dir_.size(), 0);
  std::vector<Pair> pairs;
  for (const Pair& p : candidates) {
    if (used[p.ref]) continue;
    used[p.ref] = 1;
    pairs.push_back(p);
  }
  return pairs;
}

int Identifier::ReferenceInImage(const Model& m) const {
  int n = 0;
  Eigen::Vector2d uv;
  for (int j = 0; j < static_cast<int>(ref_dir_.size()); ++j) {
    if (!PredictInImage(j, m, &uv)) continue;
    if (uv.x() >= -0.5 && uv.x() <= camera_.width - 0.5 && uv.y() >= -0.5 &&
        uv.y() <= camera_.height - 0.5) {
      ++n;
    }
  }
  return n;
}

IdentifyVerification Identifier::Verify(
    const Model& m, int n_tested, int n_matched, double gate_px, int n_reserved) const {
  IdentifyVerification v;
  v.n_tested = n_tested;
  v.n_matched = n_matched;
  v.gate_px = gate_px;
  v.n_reference_in_image = ReferenceInImage(m);
  // Density of the reference stars a tested star could match by chance (the reserved quad
  // stars excluded), per observed pixel^2.
  const double density =
      std::max(0.0, v.n_reference_in_image - n_reserved) / (double(camera_.width) * camera_.height);
  const double p = ChanceMatchProbability(density, gate_px);
  v.n_expected_by_chance = n_tested * p;
  v.log_odds = BinomialTailLogOdds(n_tested, n_matched, p);
  return v;
}

void Identifier::Refit(const std::vector<Pair>& pairs, Model* m) const {
  std::vector<Eigen::Vector3d> a(pairs.size()), b(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) b[i] = ref_dir_[pairs[i].ref];
  for (int iteration = 0; iteration < 3; ++iteration) {
    for (size_t i = 0; i < pairs.size(); ++i) a[i] = ObsDir(pairs[i].obs, *m);
    m->ref_from_obs = SolveWahba(a, b);
    // Given the rotation, the scale is linear: u - cx = scale * parity * fx * x / z, etc.
    double num = 0, den = 0;
    for (const Pair& p : pairs) {
      const Eigen::Vector3d c = m->ref_from_obs.transpose() * ref_dir_[p.ref];
      const double gx = m->parity * camera_.fx_px * c.x() / c.z(),
                   gy = camera_.fy_px * c.y() / c.z();
      num += gx * (obs_uv_[p.obs].x() - camera_.cx_px) + gy * (obs_uv_[p.obs].y() - camera_.cy_px);
      den += gx * gx + gy * gy;
    }
    if (den > 0) m->scale = num / den;
  }
  for (size_t i = 0; i < pairs.size(); ++i) a[i] = ObsDir(pairs[i].obs, *m);
  m->ref_from_obs = SolveWahba(a, b);
}

double Identifier::RmsResidual(const std::vector<Pair>& pairs, const Model& m) const {
  double sum2 = 0;
  int n = 0;
  Eigen::Vector2d uv;
  for (const Pair& p : pairs) {
    if (!PredictInImage(p.ref, m, &uv)) continue;
    sum2 += (uv - obs_uv_[p.obs]).squaredNorm();
    ++n;
  }
  return n ? std::sqrt(sum2 / n) : 0.0;
}

double Identifier::RobustRmsResidual(const std::vector<Pair>& pairs, const Model& m) const {
  std::vector<double> r;
  Eigen::Vector2d uv;
  for (const Pair& p : pairs) {
    if (PredictInImage(p.ref, m, &uv)) r.push_back((uv - obs_uv_[p.obs]).norm());
  }
  if (r.empty()) return 0.0;
  std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
  return r[r.size() / 2] / std::sqrt(std::log(2.0));
}

bool Identifier::TryCandidate(const QuadFeature& oq,
                              const QuadFeature& rq,
                              double score,
                              IdentifyResult* result) {
  ++summary_.hypotheses;
  Model m;
  m.parity = oq.orientation == rq.orientation ? 1 : -1;
  if (options_.parity != 0 && m.parity != options_.parity) return false;
  // Scale: first from the diagonal lengths (eq. 13), then from the angular sizes, which do not
  // depend on where in the (gnomonic) reference map the quad lies.
  m.scale = (oq.main_px + oq.other_px) / (rq.main_px + rq.other_px);
  std::array<Eigen::Vector3d, 4> ref_dirs;
  for (int i = 0; i < 4; ++i) ref_dirs[i] = ref_dir_[rq.vertex[i]];
  for (int iteration = 0; iteration < 2; ++iteration) {
    double sum_obs = 0, sum_ref = 0;
    std::array<Eigen::Vector3d, 4> obs_dirs;
    for (int i = 0; i < 4; ++i) obs_dirs[i] = ObsDir(oq.vertex[i], m);
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        sum_obs += std::acos(std::clamp(obs_dirs[i].dot(obs_dirs[j]), -1.0, 1.0));
        sum_ref += std::acos(std::clamp(ref_dirs[i].dot(ref_dirs[j]), -1.0, 1.0));
      }
    }
    if (sum_ref <= 0) return false;
    m.scale *= sum_obs / sum_ref;
  }
  const double ft = options_.focal_tolerance;
  if (m.scale < (1 - ft) * (1 - kScaleSlack) || m.scale > (1 + ft) * (1 + kScaleSlack))
    return false;

  std::vector<Eigen::Vector3d> a(4), b(ref_dirs.begin(), ref_dirs.end());
  for (int i = 0; i < 4; ++i) a[i] = ObsDir(oq.vertex[i], m);
  m.ref_from_obs = SolveWahba(a, b);
  // The four stars themselves must fit a rotation within the gate.
  const double gate_rad = options_.match_gate_px / (m.scale * camera_.fx_px);
  for (int i = 0; i < 4; ++i) {
    if ((m.ref_from_obs * a[i] - b[i]).norm() > gate_rad) return false;
  }
  if (options_.pointing_tolerance_rad > 0) {
    const double offset_rad = std::acos(std::clamp(m.ref_from_obs(2, 2), -1.0, 1.0));
    if (offset_rad > options_.pointing_tolerance_rad + options_.pointing_slack_rad) return false;
  }

  // Quick test on the brightest other stars, then the full first pass.
  const std::vector<int> quad_obs(oq.vertex.begin(), oq.vertex.end());
  const std::vector<int> quad_ref(rq.vertex.begin(), rq.vertex.end());
  {
    int tested = 0, matched = 0;
    for (int i = 0; i < static_cast<int>(obs_uv_.size()) && tested < kQuickTestStars; ++i) {
      if (std::find(quad_obs.begin(), quad_obs.end(), i) != quad_obs.end()) continue;
      ++tested;
      int ref = -1;
      double d = 0;
      if (NearestReference(i, m, &ref, &d) && d <= options_.match_gate_px) ++matched;
    }
    if (tested >= kQuickTestStars && matched < kQuickTestMinMatches) return false;
  }
  ++summary_.full_verifications;
  const int n_tested = static_cast<int>(obs_uv_.size()) - 4;
  std::vector<Pair> first = MatchPass(m, options_.match_gate_px, quad_obs, quad_ref);
  const IdentifyVerification v1 =
      Verify(m, n_tested, static_cast<int>(first.size()), options_.match_gate_px, 4);
  auto reject = [&](const IdentifyVerification& v) {
    if (v.log_odds > best_rejected_log_odds_) {
      best_rejected_log_odds_ = v.log_odds;
      summary_.best_rejected_matched = v.n_matched;
      summary_.best_rejected_expected = v.n_expected_by_chance;
      summary_.best_rejected_log_odds = v.log_odds;
    }
    return false;
  };
  if (v1.log_odds < options_.log_odds_threshold ||
      static_cast<int>(first.size()) + 4 < options_.min_matches) {
    return reject(v1);
  }

  // Refit on quad + first-pass matches, then a tighter second pass over every star.
  Stopwatch refine_watch;
  for (int i = 0; i < 4; ++i) first.push_back({oq.vertex[i], rq.vertex[i], 0.0});
  // Chance matches of the wide first gate would pull a plain least-squares fit: refit, drop
  // pairs beyond the robust gate, refit again.
  Refit(first, &m);
  double gate2 = options_.match_gate_px;
  for (int round = 0; round < 2; ++round) {
    gate2 = std::clamp(options_.refined_gate_sigmas * RobustRmsResidual(first, m),
                       options_.min_refined_gate_px,
                       options_.match_gate_px);
    if (round == 1) break;
    std::vector<Pair> inliers;
    Eigen::Vector2d uv;
    for (const Pair& p : first) {
      if (PredictInImage(p.ref, m, &uv) && (uv - obs_uv_[p.obs]).norm() <= gate2)
        inliers.push_back(p);
    }
    if (inliers.size() >= 4 && inliers.size() < first.size()) {
      first = std::move(inliers);
      Refit(first, &m);
    }
  }
  std::vector<Pair> second = MatchPass(m, gate2, {}, {});
  if (static_cast<int>(second.size()) >= 4) Refit(second, &m);
  // Final figures: the quad's stars are excluded from the count when they re-matched.
  int quad_rematched = 0;
  for (const Pair& p : second) {
    for (int i = 0; i < 4; ++i) quad_rematched += (p.obs == oq.vertex[i] && p.ref == rq.vertex[i]);
  }
  const IdentifyVerification v2 =
      Verify(m, n_tested, static_cast<int>(second.size()) - quad_rematched, gate2, 4);
  timings_.refine_ms += refine_watch.ElapsedMs();
  if (v2.log_odds < options_.log_odds_threshold ||
      static_cast<int>(second.size()) < options_.min_matches) {
    return reject(v2);
  }

  result->identified = true;
  result->ref_cam_from_obs_cam = m.ref_from_obs;
  result->parity = m.parity;
  result->scale = m.scale;
  result->rms_residual_px = RmsResidual(second, m);
  result->first_pass = v1;
  result->final_pass = v2;
  for (const Pair& p : second) {
    IdentifyMatch match;
    match.observed_index = obs_order_[p.obs];
    match.reference_index = ref_order_[p.ref];
    PredictInImage(p.ref, m, &match.predicted_uv_px);
    match.residual_px = (match.predicted_uv_px - obs_uv_[p.obs]).norm();
    result->matches.push_back(match);
  }
  std::sort(result->matches.begin(),
            result->matches.end(),
            [](const IdentifyMatch& x, const IdentifyMatch& y) {
              return x.observed_index < y.observed_index;
            });
  IdentifyQuad& q = result->quad;
  for (int i = 0; i < 4; ++i) {
    q.observed[i] = obs_order_[oq.vertex[i]];
    q.reference[i] = ref_order_[rq.vertex[i]];
  }
  q.observed_ratio_main = oq.ratio_main;
  q.observed_ratio_other = oq.ratio_other;
  q.reference_ratio_main = rq.ratio_main;
  q.reference_ratio_other = rq.ratio_other;
  q.observed_main_px = oq.main_px;
  q.reference_main_px = rq.main_px;
  q.score = score;
  return true;
}

IdentifyResult Identifier::Run() {
  IdentifyResult result;
  Stopwatch total;
  const int n_obs = static_cast<int>(obs_uv_.size());
  const int n_ref = static_cast<int>(ref_uv_.size());
  auto finish = [&](std::string reason) {
    summary_.reason = std::move(reason);
    timings_.total_ms = total.ElapsedMs();
    result.summary = summary_;
    result.timings = timings_;
    return result;
  };
  if (n_obs < 4) return finish("fewer than 4 observed stars");
  if (n_ref < 4) return finish("fewer than 4 reference stars");

  // Reference area over image area: how many reference stars correspond to the brightest
  // observed ones.
  Eigen::Vector2d lo = ref_uv_[0], hi = ref_uv_[0];
  for (const auto& uv : ref_uv_) {
    lo = lo.cwiseMin(uv);
    hi = hi.cwiseMax(uv);
  }
  const double area_ratio =
      std::max(1.0, (hi - lo).prod() / (double(camera_.width) * camera_.height));

  const double ft = options_.focal_tolerance;
  ObservedQuadLimits obs_limits;
  obs_limits.min_main_px = options_.min_quad_diagonal_fraction * image_diagonal_px_;
  ReferenceQuadIndex::Limits ref_limits;
  ref_limits.min_main_px = obs_limits.min_main_px / ((1 + ft) * (1 + kScaleSlack));
  ref_limits.max_main_px = image_diagonal_px_ / ((1 - ft) * (1 - kScaleSlack));
  ref_limits.max_extent_px = ref_limits.max_main_px;
  ref_limits.min_ratio = std::max(0.0, obs_limits.min_ratio - options_.ratio_tolerance);
  // Crossings: observed ones near the principal point; the reference crossing is then within
  // (observed off-axis angle + pointing tolerance) of the nominal axis, plus a margin for the
  // projective difference of the two maps.
  const Eigen::Vector2d principal(camera_.cx_px, camera_.cy_px);
  obs_limits.centre = principal;
  obs_limits.max_crossing_radius_px = options_.max_crossing_radius_fraction * image_diagonal_px_;
  ref_limits.centre = principal;
  if (options_.pointing_tolerance_rad > 0) {
    const double off_axis_rad = std::atan(obs_limits.max_crossing_radius_px /
                                          ((1 - ft) * (1 - kScaleSlack) * camera_.fx_px)) +
                                options_.pointing_tolerance_rad + options_.pointing_slack_rad;
    ref_limits.max_crossing_radius_px =
        camera_.fx_px * std::tan(std::min(off_axis_rad, 1.5)) + 0.02 * image_diagonal_px_;
  }
  ReferenceQuadIndex index(options_.ratio_tolerance, options_.focal_tolerance);

  std::vector<QuadFeature> old_quads;
  std::vector<QuadCandidate> candidates;
  int k_prev = 0, m_prev = 0;
  for (int k = std::min(options_.initial_quad_stars, n_obs);;
       k = std::min({k + options_.quad_stars_step, options_.max_quad_stars, n_obs})) {
    const int m =
        std::min({n_ref,
                  options_.max_reference_quad_stars,
                  std::max(4, int(std::ceil(k * area_ratio * options_.reference_star_margin)))});
    if (k == k_prev && m == m_prev) break;
    ++summary_.tiers;
    Stopwatch watch;
    std::vector<QuadFeature> new_quads = ObservedQuads(obs_uv_, k_prev, k, obs_limits);
    timings_.observed_quads_ms += watch.ElapsedMs();
    const int first_new_tier = index.tiers();
    if (m > m_prev) {
      watch.Restart();
      index.AddTier(ref_uv_, m_prev, m, ref_limits);
      timings_.reference_index_ms += watch.ElapsedMs();
    }
    summary_.reference_quads = index.size();
    summary_.reference_quad_stars = m;
    // Quads already tried meet only the new reference tier; new quads meet all tiers.
    std::vector<std::pair<const QuadFeature*, int>> queue;
    if (index.tiers() > first_new_tier) {
      for (const auto& q : old_quads) queue.push_back({&q, first_new_tier});
    }
    for (const auto& q : new_quads) queue.push_back({&q, 0});
    for (const auto& [oq, first_tier] : queue) {
      if (summary_.hypotheses >= options_.max_hypotheses) break;
      ++summary_.observed_quads;
      watch.Restart();
      candidates.clear();
      index.Query(*oq, options_.lambda1, first_tier, candidates);
      summary_.candidates += static_cast<int>(candidates.size());
      const int n_keep = std::min<int>(options_.max_candidates_per_quad, candidates.size());
      std::partial_sort(
          candidates.begin(),
          candidates.begin() + n_keep,
          candidates.end(),
          [](const QuadCandidate& x, const QuadCandidate& y) { return x.score < y.score; });
      timings_.search_ms += watch.ElapsedMs();
      for (int c = 0; c < n_keep && summary_.hypotheses < options_.max_hypotheses; ++c) {
        watch.Restart();
        const double refine_before = timings_.refine_ms;
        const bool ok = TryCandidate(
            *oq, index.quad(candidates[c].reference_quad), candidates[c].score, &result);
        timings_.verify_ms += watch.ElapsedMs() - (timings_.refine_ms - refine_before);
        if (ok) return finish("identified");
      }
    }
    old_quads.insert(old_quads.end(), new_quads.begin(), new_quads.end());
    k_prev = k;
    m_prev = m;
    if (summary_.hypotheses >= options_.max_hypotheses) break;
  }
  char buf[200];
  if (summary_.full_verifications > 0) {
    std::snprintf(buf,
                  sizeof(buf),
                  "no quad hypothesis verified: best had %d matches, %.1f expected by chance",
                  summary_.best_rejected_matched,
                  summary_.best_rejected_expected);
  } else if (summary_.hypotheses > 0) {
    std::snprintf(buf,
                  sizeof(buf),
                  "no quad hypothesis verified: %d candidates fitted no rotation within the "
                  "tolerances or matched fewer than %d of the brightest %d other stars",
                  summary_.hypotheses,
                  kQuickTestMinMatches,
                  kQuickTestStars);
  } else {
    std::snprintf(buf,
                  sizeof(buf),
                  "no reference quad resembles any of %d observed quads",
                  summary_.observed_quads);
  }
  return finish(buf);
}

void RequireFinite(const Eigen::Vector2d& v, const char* what, int i) {
  SKYREG_REQUIRE(v.allFinite(), "IdentifyStars: " << what << "[" << i << "].uv_px is not finite");
}

}  // namespace

IdentifyResult IdentifyStars(const std::vector<ObservedStar>& observed,
                             const std::vector<ReferenceStar>& reference,
                             const NominalCamera& camera,
                             const IdentifyOptions& options) {
  options.Check();
  SKYREG_REQUIRE(std::isfinite(camera.fx_px) && std::isfinite(camera.fy_px) && camera.fx_px > 0 &&
                     camera.fy_px > 0,
                 "IdentifyStars: NominalCamera fx_px, fy_px must be positive, got "
                     << camera.fx_px << ", " << camera.fy_px);
  SKYREG_REQUIRE(std::isfinite(camera.cx_px) && std::isfinite(camera.cy_px),
                 "IdentifyStars: NominalCamera principal point is not finite");
  SKYREG_REQUIRE(camera.width > 0 && camera.height > 0,
                 "IdentifyStars: NominalCamera width, height must be positive, got "
                     << camera.width << " x " << camera.height);
  for (size_t i = 0; i < observed.size(); ++i) {
    RequireFinite(observed[i].uv_px, "observed", static_cast<int>(i));
    SKYREG_REQUIRE(std::isfinite(observed[i].flux),
                   "IdentifyStars: observed[" << i << "].flux is not finite");
  }
  for (size_t i = 0; i < reference.size(); ++i) {
    RequireFinite(reference[i].uv_px, "reference", static_cast<int>(i));
    const Eigen::Vector3d& d = reference[i].dir_in_cam;
    SKYREG_REQUIRE(d.allFinite() && d.norm() > 0 && d.z() > 0,
                   "IdentifyStars: reference[" << i
                                               << "].dir_in_cam must be a finite direction "
                                                  "in front of the camera (z > 0)");
    SKYREG_REQUIRE(std::isfinite(reference[i].mag),
                   "IdentifyStars: reference[" << i << "].mag is not finite");
  }
  Identifier identifier(observed, reference, camera, options);
  return identifier.Run();
}

}  // namespace skyreg
