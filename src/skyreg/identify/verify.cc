#include "skyreg/identify/verify.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "skyreg/identify/chance.h"
#include "skyreg/identify/refit.h"
#include "skyreg/util/median.h"
#include "skyreg/util/timer.h"

namespace skyreg::identify_internal {
namespace {

bool Contains(const std::vector<int>& v, int x) { return std::find(v.begin(), v.end(), x) != v.end(); }

// The chance test of a pass of `field` under `a`: the `n_reserved` reference stars the pass
// could not match are taken out of the density.
IdentifyVerification FieldChanceTest(const StarField& field,
                                     const Alignment& a,
                                     int n_tested,
                                     int n_matched,
                                     double gate_px,
                                     int n_reserved) {
  const NominalCamera& camera = field.camera();
  const double n_reference_in_image = CountReferenceInImage(field, a);
  // Density of the reference stars a tested star could match by chance (the reserved quad
  // stars excluded), per observed pixel^2.
  const double density = std::max(0.0, n_reference_in_image - n_reserved) /
                         (double(camera.width_px) * camera.height_px);
  IdentifyVerification v = ChanceTest(n_tested, n_matched, gate_px, density);
  v.n_reference_in_image = n_reference_in_image;
  return v;
}

// chance.h item 4 for a pass whose standard test `v` fell short: the leave-one-out residuals of
// the `tested` pairs, each predicted by the refit (RefitAlignment's: rotation and focal scale)
// from `a` on every other pair of `tested` and `held` (the quad's, always fitted, never
// counted), over the gates from wide_gate_px down. *v becomes that test when it has more
// evidence.
void TryTightGate(const StarField& field,
                  const Alignment& a,
                  const std::vector<StarPair>& tested,
                  const std::vector<StarPair>& held,
                  double wide_gate_px,
                  int n_reserved,
                  double needed_log_odds,
                  IdentifyVerification* v) {
  const int n_pairs = static_cast<int>(tested.size() + held.size());
  if (tested.empty() || n_pairs > kTightGateMaxPairs) return;
  std::vector<Eigen::Vector3d> dirs;
  std::vector<Eigen::Vector2d> uvs;
  std::vector<int> left_out;
  for (const std::vector<StarPair>* set : {&tested, &held}) {
    for (const StarPair& p : *set) {
      if (set == &tested) left_out.push_back(static_cast<int>(dirs.size()));
      dirs.push_back(field.reference_dir_in_cam(p.reference));
      uvs.push_back(field.observed_uv_px()[p.observed]);
    }
  }
  const NominalCamera& camera = field.camera();
  const double density = std::max(0.0, v->n_reference_in_image - n_reserved) /
                         (double(camera.width_px) * camera.height_px);
  const TightGateEvidence t =
      TightGateTest(dirs, uvs, a.ref_cam_from_obs_cam.transpose(), a.camera, left_out, RefitOptions{},
                    v->n_tested, wide_gate_px, kTightGateMinPx, density, needed_log_odds);
  if (!t.leave_one_out || t.log_odds <= v->log_odds) return;
  v->tight_gate = true;
  v->log_odds = t.log_odds;
  v->gate_px = t.gate_px;
  v->n_matched = t.n_matched;
  v->n_expected_by_chance = v->n_tested * ChanceMatchProbability(density, t.gate_px);
}

}  // namespace

TightGateEvidence TightGateTest(std::span<const Eigen::Vector3d> reference_dir,
                                std::span<const Eigen::Vector2d> observed_uv_px,
                                const Eigen::Matrix3d& cam_from_ref,
                                const Intrinsics& camera,
                                std::span<const int> tested,
                                const RefitOptions& refit,
                                int n_tested,
                                double wide_gate_px,
                                double min_gate_px,
                                double density,
                                double needed_log_odds) {
  Eigen::Matrix3d rot = cam_from_ref;
  Intrinsics cam = camera;
  RefitCamera(reference_dir, observed_uv_px, &rot, &cam, refit);
  std::vector<double> plain;
  plain.reserve(tested.size());
  for (int k : tested) {
    const Eigen::Vector2d uv = cam.ImgFromCam(rot * reference_dir[k]);
    plain.push_back(uv.allFinite() ? (uv - observed_uv_px[k]).norm() : 1e6);
  }
  TightGateEvidence bound = TightGateLogOdds(n_tested, plain, wide_gate_px, min_gate_px, density);
  if (bound.log_odds < needed_log_odds) {
    bound.leave_one_out = false;
    return bound;
  }
  const std::vector<double> loo =
      LeaveOneOutResidualsPx(reference_dir, observed_uv_px, cam_from_ref, camera, tested, refit);
  return TightGateLogOdds(n_tested, loo, wide_gate_px, min_gate_px, density);
}

bool PassesQuickTest(const StarField& field,
                     const Alignment& alignment,
                     const std::vector<int>& skip_observed,
                     double gate_px) {
  int tested = 0, matched = 0;
  for (int i = 0; i < field.num_observed() && tested < kQuickTestStars; ++i) {
    if (Contains(skip_observed, i)) continue;
    ++tested;
    int ref = -1;
    double d = 0;
    if (field.NearestReference(i, alignment, &ref, &d) && d <= gate_px) ++matched;
  }
  return !(tested >= kQuickTestStars && matched < kQuickTestMinMatches);
}

std::vector<StarPair> MatchGated(const StarField& field,
                                 const Alignment& alignment,
                                 double gate_px,
                                 const std::vector<int>& skip_observed,
                                 const std::vector<int>& reserved_reference) {
  std::vector<StarPair> candidates;
  for (int i = 0; i < field.num_observed(); ++i) {
    if (Contains(skip_observed, i)) continue;
    StarPair p;
    p.observed = i;
    if (!field.NearestReference(i, alignment, &p.reference, &p.distance_px) ||
        p.distance_px > gate_px) {
      continue;
    }
    if (Contains(reserved_reference, p.reference)) continue;
    candidates.push_back(p);
  }
  // One-to-one: where two observed stars claim one reference star the closer one keeps it.
  std::stable_sort(candidates.begin(), candidates.end(), [](const StarPair& a, const StarPair& b) {
    return a.distance_px < b.distance_px;
  });
  std::vector<char> used(field.num_reference(), 0);
  std::vector<StarPair> pairs;
  for (const StarPair& p : candidates) {
    if (used[p.reference]) continue;
    used[p.reference] = 1;
    pairs.push_back(p);
  }
  return pairs;
}

int CountReferenceInImage(const StarField& field, const Alignment& alignment) {
  const NominalCamera& camera = field.camera();
  int n = 0;
  Eigen::Vector2d uv;
  for (int j = 0; j < field.num_reference(); ++j) {
    if (!field.PredictInImage(j, alignment, &uv)) continue;
    if (uv.x() >= -0.5 && uv.x() <= camera.width_px - 0.5 && uv.y() >= -0.5 &&
        uv.y() <= camera.height_px - 0.5) {
      ++n;
    }
  }
  return n;
}

IdentifyVerification ChanceTest(int n_tested, int n_matched, double gate_px, double density_per_px2) {
  IdentifyVerification v;
  v.n_tested = n_tested;
  v.n_matched = n_matched;
  v.gate_px = gate_px;
  const double p = ChanceMatchProbability(density_per_px2, gate_px);
  v.n_expected_by_chance = n_tested * p;
  v.log_odds = BinomialTailLogOdds(n_tested, n_matched, p);
  return v;
}

void RefitAlignment(const StarField& field, const std::vector<StarPair>& pairs, Alignment* m) {
  std::vector<Eigen::Vector3d> reference_dir(pairs.size());
  std::vector<Eigen::Vector2d> observed_uv(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    reference_dir[i] = field.reference_dir_in_cam(pairs[i].reference);
    observed_uv[i] = field.observed_uv_px()[pairs[i].observed];
  }
  Eigen::Matrix3d obs_cam_from_ref_cam = m->ref_cam_from_obs_cam.transpose();
  RefitCamera(reference_dir, observed_uv, &obs_cam_from_ref_cam, &m->camera);
  m->ref_cam_from_obs_cam = obs_cam_from_ref_cam.transpose();
}

double RmsResidualPx(const StarField& field, const std::vector<StarPair>& pairs, const Alignment& a) {
  double sum2 = 0;
  int n = 0;
  Eigen::Vector2d uv;
  for (const StarPair& p : pairs) {
    if (!field.PredictInImage(p.reference, a, &uv)) continue;
    sum2 += (uv - field.observed_uv_px()[p.observed]).squaredNorm();
    ++n;
  }
  return n ? std::sqrt(sum2 / n) : 0.0;
}

double RobustRmsResidualPx(const StarField& field,
                           const std::vector<StarPair>& pairs,
                           const Alignment& a) {
  std::vector<double> r;
  Eigen::Vector2d uv;
  for (const StarPair& p : pairs) {
    if (field.PredictInImage(p.reference, a, &uv))
      r.push_back((uv - field.observed_uv_px()[p.observed]).norm());
  }
  return RobustRmsFromNormsPx(std::move(r));
}

double RobustRmsFromNormsPx(std::vector<double> r) {
  if (r.empty()) return 0.0;
  return UpperMedianInPlace(r) / std::sqrt(std::log(2.0));
}

VerifyOutcome VerifyHypothesis(const StarField& field,
                               const Hypothesis& hypothesis,
                               const IdentifyOptions& options) {
  VerifyOutcome out;
  Alignment m = hypothesis.alignment;
  out.alignment = m;
  const QuadFeature& oq = hypothesis.observed_quad;
  const QuadFeature& rq = hypothesis.reference_quad;
  const std::vector<int> quad_obs(oq.vertex.begin(), oq.vertex.end());
  const std::vector<int> quad_ref(rq.vertex.begin(), rq.vertex.end());
  if (!PassesQuickTest(field, m, quad_obs, options.match_gate_px)) return out;

  out.stage = VerifyStage::kFirstPass;
  const int n_tested = field.num_observed() - 4;
  std::vector<StarPair> first = MatchGated(field, m, options.match_gate_px, quad_obs, quad_ref);
  out.first_pass = FieldChanceTest(
      field, m, n_tested, static_cast<int>(first.size()), options.match_gate_px, 4);
  std::vector<StarPair> quad_pairs;
  for (int i = 0; i < 4; ++i) quad_pairs.push_back({oq.vertex[i], rq.vertex[i], 0.0});
  if (out.first_pass.log_odds < options.log_odds_threshold &&
      static_cast<int>(first.size()) + 4 >= options.min_matches) {
    TryTightGate(field, m, first, quad_pairs, options.match_gate_px, 4, options.log_odds_threshold, &out.first_pass);
  }
  if (out.first_pass.log_odds < options.log_odds_threshold ||
      static_cast<int>(first.size()) + 4 < options.min_matches) {
    return out;
  }

  // Refit on quad + first-pass matches, then a tighter second pass over every star.
  Stopwatch refine_watch;
  first.insert(first.end(), quad_pairs.begin(), quad_pairs.end());
  // Chance matches of the wide first gate would pull a plain least-squares fit: refit, drop
  // pairs beyond the robust gate, refit again.
  RefitAlignment(field, first, &m);
  double gate2 = options.match_gate_px;
  for (int round = 0; round < 2; ++round) {
    gate2 = std::clamp(options.refined_gate_sigmas * RobustRmsResidualPx(field, first, m),
                       options.min_refined_gate_px,
                       options.match_gate_px);
    if (round == 1) break;
    std::vector<StarPair> inliers;
    Eigen::Vector2d uv;
    for (const StarPair& p : first) {
      if (field.PredictInImage(p.reference, m, &uv) &&
          (uv - field.observed_uv_px()[p.observed]).norm() <= gate2)
        inliers.push_back(p);
    }
    if (inliers.size() >= 4 && inliers.size() < first.size()) {
      first = std::move(inliers);
      RefitAlignment(field, first, &m);
    }
  }
  std::vector<StarPair> second = MatchGated(field, m, gate2, {}, {});
  if (static_cast<int>(second.size()) >= 4) RefitAlignment(field, second, &m);
  // Final figures: the quad's stars are excluded from the count when they re-matched.
  std::vector<StarPair> counted, quad_rematched;
  for (const StarPair& p : second) {
    bool in_quad = false;
    for (int i = 0; i < 4; ++i) in_quad |= (p.observed == oq.vertex[i] && p.reference == rq.vertex[i]);
    (in_quad ? quad_rematched : counted).push_back(p);
  }
  out.final_pass = FieldChanceTest(field, m, n_tested, static_cast<int>(counted.size()), gate2, 4);
  if (out.final_pass.log_odds < options.log_odds_threshold &&
      static_cast<int>(second.size()) >= options.min_matches) {
    TryTightGate(field, m, counted, quad_rematched, gate2, 4, options.log_odds_threshold, &out.final_pass);
  }
  out.refine_ms = refine_watch.ElapsedMs();
  out.stage = VerifyStage::kFinalPass;
  out.alignment = m;
  out.matches = std::move(second);
  if (out.final_pass.log_odds < options.log_odds_threshold ||
      static_cast<int>(out.matches.size()) < options.min_matches) {
    return out;
  }
  out.stage = VerifyStage::kAccepted;
  return out;
}

}  // namespace skyreg::identify_internal
