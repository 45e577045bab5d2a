#include "skyreg/identify/verify.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "skyreg/identify/chance.h"
#include "skyreg/identify/refit.h"
#include "skyreg/util/median.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg::identify_internal {
namespace {

bool Contains(const std::vector<int>& v, int x) { return std::find(v.begin(), v.end(), x) != v.end(); }

// Density of the reference stars a tested star could match by chance (the `n_reserved` a pass
// could not match excluded), per observed pixel^2.
double ReferenceDensity(const StarField& field, double n_reference_in_image, int n_reserved) {
  const NominalCamera& camera = field.camera();
  return std::max(0.0, n_reference_in_image - n_reserved) / (double(camera.width_px) * camera.height_px);
}

// The chance test of a pass of `field` under `a`: the `n_reserved` reference stars the pass
// could not match are taken out of the density.
IdentifyVerification FieldChanceTest(const StarField& field,
                                     const Alignment& a,
                                     int n_tested,
                                     int n_matched,
                                     double gate_px,
                                     int n_reserved,
                                     int n_freed = 0) {
  const double n_reference_in_image = CountReferenceInImage(field, a);
  const double density = ReferenceDensity(field, n_reference_in_image, n_reserved);
  IdentifyVerification v = ChanceTest(n_tested, n_matched, gate_px, density);
  if (n_freed > 0) v.log_odds = DiscountedLogOdds(n_tested, n_matched, n_freed, ChanceMatchProbability(density, gate_px));
  v.n_reference_in_image = n_reference_in_image;
  return v;
}

// The same with a gate per tested star: p the mean of their chances, gate_px reported the gate
// of that mean chance.
IdentifyVerification FieldChanceTestVarying(const StarField& field,
                                            const Alignment& a,
                                            const std::vector<double>& gates_px,
                                            int n_matched,
                                            int n_reserved) {
  const double n_reference_in_image = CountReferenceInImage(field, a);
  const double density = ReferenceDensity(field, n_reference_in_image, n_reserved);
  double p_sum = 0;
  for (double g : gates_px) p_sum += ChanceMatchProbability(density, g);
  const int n_tested = static_cast<int>(gates_px.size());
  const double p = n_tested ? std::min(0.999, p_sum / n_tested) : 0.0;
  IdentifyVerification v;
  v.n_tested = n_tested;
  v.n_matched = n_matched;
  v.gate_px = density > 0 ? std::sqrt(-std::log1p(-p) / (kPi * density)) : 0.0;
  v.n_expected_by_chance = n_tested * p;
  v.log_odds = BinomialTailLogOdds(n_tested, n_matched, p);
  v.n_reference_in_image = n_reference_in_image;
  return v;
}

// chance.h item 4 for a pass whose standard test `v` fell short: the leave-one-out residuals of
// the `tested` pairs, each predicted by the refit (RefitAlignment's: rotation and focal scale)
// from `a` on every other pair of `tested` and `held` (the quad's, always fitted, never
// counted), over the gates from wide_gate_px down. *v becomes that test when it has more
// evidence. Returns whether the leave-one-out refits ran (TightGateEvidence::leave_one_out; not
// when the pass has more than kTightGateMaxPairs pairs, none to test, or when the plain
// residuals already show the need cannot be met).
bool TryTightGate(const StarField& field,
                  const Alignment& a,
                  const std::vector<StarPair>& tested,
                  const std::vector<StarPair>& held,
                  double wide_gate_px,
                  int n_reserved,
                  double needed_log_odds,
                  const RefitOptions& refit,
                  double min_gate_px,
                  IdentifyVerification* v) {
  const int n_pairs = static_cast<int>(tested.size() + held.size());
  if (tested.empty() || n_pairs > kTightGateMaxPairs) return false;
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
  const double density = ReferenceDensity(field, v->n_reference_in_image, n_reserved);
  RefitOptions fit = refit;
  fit.fit_k1 = refit.fit_k1 && n_pairs >= kRefitK1MinPairs;
  const TightGateEvidence t =
      TightGateTest(dirs, uvs, a.ref_cam_from_obs_cam.transpose(), a.camera, left_out, fit,
                    v->n_tested, wide_gate_px, min_gate_px, density, needed_log_odds);
  if (!t.leave_one_out || t.log_odds <= v->log_odds) return t.leave_one_out;
  v->tight_gate = true;
  v->log_odds = t.log_odds;
  v->gate_px = t.gate_px;
  v->n_matched = t.n_matched;
  v->n_expected_by_chance = v->n_tested * ChanceMatchProbability(density, t.gate_px);
  return true;
}

// MatchGated with a gate per position, gate(uv) pixels (the observed star's position by
// distance, the reference star's predicted one by magnitude), and either order (MatchOrder).
template <typename GateFn>
std::vector<StarPair> MatchGatedBy(const StarField& field,
                                   const Alignment& alignment,
                                   GateFn gate,
                                   const std::vector<int>& skip_observed,
                                   const std::vector<int>& reserved_reference,
                                   MatchOrder order = MatchOrder::kByDistance) {
  const std::vector<Eigen::Vector2d>& uv = field.observed_uv_px();
  std::vector<StarPair> pairs;
  if (order == MatchOrder::kByReferenceMagnitude) {
    std::vector<char> taken(field.num_observed(), 0);
    for (int i : skip_observed) taken[i] = 1;
    Eigen::Vector2d p;
    for (int j = 0; j < field.num_reference(); ++j) {
      if (Contains(reserved_reference, j) || !field.PredictInImage(j, alignment, &p)) continue;
      double d = 0;
      const int i = field.observed_pixels().NearestFree({p.x(), p.y()}, gate(p), taken, &d);
      if (i < 0) continue;
      taken[i] = 1;
      pairs.push_back({i, j, d});
    }
    return pairs;
  }
  std::vector<StarPair> candidates;
  for (int i = 0; i < field.num_observed(); ++i) {
    if (Contains(skip_observed, i)) continue;
    StarPair p;
    p.observed = i;
    if (!field.NearestReference(i, alignment, &p.reference, &p.distance_px) ||
        p.distance_px > gate(uv[i])) {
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
  for (const StarPair& p : candidates) {
    if (used[p.reference]) continue;
    used[p.reference] = 1;
    pairs.push_back(p);
  }
  return pairs;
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
                                 const std::vector<int>& reserved_reference,
                                 MatchOrder order) {
  return MatchGatedBy(field, alignment, [gate_px](const Eigen::Vector2d&) { return gate_px; }, skip_observed,
                      reserved_reference, order);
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

void RefitAlignment(const StarField& field,
                    const std::vector<StarPair>& pairs,
                    Alignment* m,
                    const RefitOptions& refit) {
  std::vector<Eigen::Vector3d> reference_dir(pairs.size());
  std::vector<Eigen::Vector2d> observed_uv(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    reference_dir[i] = field.reference_dir_in_cam(pairs[i].reference);
    observed_uv[i] = field.observed_uv_px()[pairs[i].observed];
  }
  Eigen::Matrix3d obs_cam_from_ref_cam = m->ref_cam_from_obs_cam.transpose();
  RefitCamera(reference_dir, observed_uv, &obs_cam_from_ref_cam, &m->camera, refit);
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

VerifyPlan HintedPlan(const IdentifyOptions& options) {
  VerifyPlan plan;
  plan.quick_test = true;
  plan.gate_px = options.match_gate_px;
  plan.first_log_odds = options.log_odds_threshold;
  plan.first_min_matched = options.min_matches - 4;
  plan.first_pass_tight_gate = true;
  plan.initial_robust_px = 0;
  const GateRule robust{options.refined_gate_sigmas, options.min_refined_gate_px, options.match_gate_px, 0.0};
  RefinePass drop;  // chance matches of the wide first gate would pull a plain fit: drop them
  drop.gate = robust;
  drop.rematch = false;
  RefinePass second;  // a tighter second pass over every star
  second.gate = robust;
  second.rematch = true;
  plan.passes = {drop, second};
  plan.final_rematch = false;
  plan.freed_parameters = 0;  // chance.h item 2: the decisive pass is the first
  plan.log_odds_threshold = options.log_odds_threshold;
  plan.min_matches = options.min_matches;
  return plan;
}

VerifyOutcome VerifyHypothesis(const StarField& field,
                               const Hypothesis& hypothesis,
                               const VerifyPlan& plan) {
  VerifyOutcome out;
  out.log_odds_needed = plan.log_odds_threshold;
  Alignment m = hypothesis.alignment;
  out.alignment = m;
  const QuadFeature& oq = hypothesis.observed_quad;
  const QuadFeature& rq = hypothesis.reference_quad;
  const std::vector<int> quad_obs(oq.vertex.begin(), oq.vertex.end());
  const std::vector<int> quad_ref(rq.vertex.begin(), rq.vertex.end());
  if (plan.quick_test && !PassesQuickTest(field, m, quad_obs, plan.gate_px)) return out;

  out.stage = VerifyStage::kFirstPass;
  const std::vector<Eigen::Vector2d>& uv = field.observed_uv_px();
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (int i = 0; i < 4; ++i) centroid += uv[oq.vertex[i]] / 4.0;
  const bool varying = plan.gate_growth != 0 || plan.gate_radial_px != 0;
  auto first_gate = [&](const Eigen::Vector2d& at) {
    if (!varying) return plan.gate_px;
    const double rn = std::hypot(at.x() - m.camera.cx, at.y() - m.camera.cy) / m.camera.fy;
    return plan.gate_px + plan.gate_growth * (at - centroid).norm() + plan.gate_radial_px * rn * rn * rn;
  };
  const int n_tested = field.num_observed() - 4;
  std::vector<StarPair> first = MatchGatedBy(field, m, first_gate, quad_obs, quad_ref, plan.match_order);
  if (varying) {
    std::vector<double> gates;
    for (int i = 0; i < field.num_observed(); ++i)
      if (!Contains(quad_obs, i)) gates.push_back(first_gate(uv[i]));
    out.first_pass = FieldChanceTestVarying(field, m, gates, static_cast<int>(first.size()), 4);
  } else {
    out.first_pass =
        FieldChanceTest(field, m, n_tested, static_cast<int>(first.size()), plan.gate_px, 4);
  }
  std::vector<StarPair> quad_pairs;
  for (int i = 0; i < 4; ++i) quad_pairs.push_back({oq.vertex[i], rq.vertex[i], 0.0});
  const RefitOptions plain;
  if (plan.first_pass_tight_gate && out.first_pass.log_odds < plan.first_log_odds &&
      static_cast<int>(first.size()) + 4 >= plan.min_matches) {
    out.tight_gate_runs += TryTightGate(field, m, first, quad_pairs, plan.gate_px, 4, plan.first_log_odds,
                                        plain, plan.tight_min_gate_px, &out.first_pass);
  }
  if (out.first_pass.log_odds < plan.first_log_odds ||
      static_cast<int>(first.size()) < plan.first_min_matched) {
    return out;
  }

  // The refit on the quad's and the first pass's pairs, then the refinement passes.
  Stopwatch refine_watch;
  out.stage = VerifyStage::kFinalPass;
  std::vector<StarPair> pairs = std::move(first);
  pairs.insert(pairs.end(), quad_pairs.begin(), quad_pairs.end());
  RefitOptions initial;
  initial.robust_px = plan.initial_robust_px;
  RefitAlignment(field, pairs, &m, initial);
  double rms = RobustRmsResidualPx(field, pairs, m);
  double gate = plan.gate_px;
  for (const RefinePass& pass : plan.passes) {
    const GateRule& rule = pass.gate;
    gate = std::clamp(rule.sigmas * rms, rule.min_px, std::max(rule.min_px, rule.max_px));
    auto pass_gate = [&](const Eigen::Vector2d& at) { return gate + rule.growth * (at - centroid).norm(); };
    RefitOptions refit;
    refit.robust_px = pass.robust_sigmas > 0 ? std::max(pass.robust_min_px, pass.robust_sigmas * rms) : 0.0;
    if (pass.rematch) {
      pairs = MatchGatedBy(field, m, pass_gate, {}, {}, plan.match_order);
      if (static_cast<int>(pairs.size()) < pass.reject_below) {
        out.too_few_pairs = true;
        out.alignment = m;
        out.matches = std::move(pairs);
        out.refine_ms = refine_watch.ElapsedMs();
        return out;
      }
      if (static_cast<int>(pairs.size()) < pass.refit_min_pairs) continue;
    } else {
      std::vector<StarPair> inliers;
      Eigen::Vector2d p;
      for (const StarPair& pr : pairs) {
        if (field.PredictInImage(pr.reference, m, &p) && (p - uv[pr.observed]).norm() <= pass_gate(uv[pr.observed]))
          inliers.push_back(pr);
      }
      if (static_cast<int>(inliers.size()) < pass.refit_min_pairs || inliers.size() >= pairs.size()) continue;
      pairs = std::move(inliers);
    }
    refit.fit_k1 = pass.fit_k1 && static_cast<int>(pairs.size()) >= kRefitK1MinPairs;
    RefitAlignment(field, pairs, &m, refit);
    rms = RobustRmsResidualPx(field, pairs, m);
  }
  if (plan.final_rematch)
    pairs = MatchGatedBy(field, m, [gate](const Eigen::Vector2d&) { return gate; }, {}, {}, plan.match_order);
  out.rms_px = rms;
  out.final_gate_px = gate;
  // Final figures: the quad's stars are excluded from the count when they re-matched.
  std::vector<StarPair> counted, quad_rematched;
  for (const StarPair& p : pairs) {
    bool in_quad = false;
    for (int i = 0; i < 4; ++i) in_quad |= (p.observed == oq.vertex[i] && p.reference == rq.vertex[i]);
    (in_quad ? quad_rematched : counted).push_back(p);
  }
  out.final_pass = FieldChanceTest(field, m, n_tested, static_cast<int>(counted.size()), gate, 4,
                                   plan.freed_parameters);
  if (out.final_pass.log_odds < plan.log_odds_threshold &&
      static_cast<int>(pairs.size()) >= plan.min_matches) {
    RefitOptions tight;
    tight.fit_k1 = plan.tight_fit_k1;
    out.tight_gate_runs += TryTightGate(field, m, counted, quad_rematched, gate, 4, plan.log_odds_threshold,
                                        tight, plan.tight_min_gate_px, &out.final_pass);
  }
  out.refine_ms = refine_watch.ElapsedMs();
  out.alignment = m;
  out.matches = std::move(pairs);
  out.rms_refused = rms > plan.max_rms_px;
  if (out.final_pass.log_odds < plan.log_odds_threshold ||
      static_cast<int>(out.matches.size()) < plan.min_matches || out.rms_refused) {
    return out;
  }
  out.stage = VerifyStage::kAccepted;
  return out;
}

}  // namespace skyreg::identify_internal
