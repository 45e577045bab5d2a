#include "skyreg/blind/pattern_source.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "skyreg/identify/identify.h"
#include "skyreg/identify/wahba.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg::blind_internal {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using identify_internal::Hypothesis;

// Unit direction of an observed pixel for a pinhole of focal f at (cx, cy) (no distortion).
Vector3d PinholeDir(const Vector2d& uv, double cx, double cy, double f, int parity) {
  return ObservedDirInObsCam(uv, NominalCamera{f, f, cx, cy, 0, 0}, parity, 1.0);
}

// The 24 permutations of 4 vertices.
std::array<std::array<int, 4>, 24> MakePermutations() {
  std::array<std::array<int, 4>, 24> out{};
  std::array<int, 4> p = {0, 1, 2, 3};
  int k = 0;
  do out[k++] = p;
  while (std::next_permutation(p.begin(), p.end()));
  return out;
}
const std::array<std::array<int, 4>, 24> kPermutations = MakePermutations();
constexpr int kPairs[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};
constexpr int kTriangles[4][3] = {{0, 1, 2}, {0, 1, 3}, {0, 2, 3}, {1, 2, 3}};

uint64_t PackIds(const std::array<int, 4>& ids) {
  uint64_t k = 0;
  for (int i : ids) k = (k << 16) | static_cast<uint64_t>(i & 0xffff);
  return k;
}

}  // namespace

PatternIndexSource::PatternIndexSource(std::span<const Vector2d> obs,
                                       int width,
                                       int height,
                                       const PatternIndex& index,
                                       const BlindOptions& opt)
    : index_(index), opt_(opt), width_(width), height_(height) {
  const size_t n = std::min(obs.size(), static_cast<size_t>(opt.max_observed_stars));
  obs_.assign(obs.begin(), obs.begin() + n);
  cx_ = 0.5 * (width - 1);
  cy_ = 0.5 * (height - 1);
  half_long_ = 0.5 * std::max(width, height);
  const PatternIndexInfo& info = index.Info();
  // By default down to the index's smallest field / kBlindBelowSmallestBand (BandFocalRange).
  fov_min_rad_ =
      (opt.fov_min_deg > 0 ? opt.fov_min_deg : info.options.fov_min_deg / kBlindBelowSmallestBand) *
      kDegToRad;
  fov_max_rad_ = (opt.fov_max_deg > 0 ? opt.fov_max_deg : info.options.fov_max_deg) * kDegToRad;
  SKYREG_REQUIRE(fov_min_rad_ <= fov_max_rad_,
                 "IdentifyBlind: fov_min_deg " << fov_min_rad_ * kRadToDeg
                                               << " exceeds fov_max_deg "
                                               << fov_max_rad_ * kRadToDeg);
  f_min_ = FocalOf(fov_max_rad_);
  f_max_ = FocalOf(fov_min_rad_);
  for (const Vector2d& p : obs_)
    r_obs_max_ = std::max(r_obs_max_, std::hypot(p.x() - cx_, p.y() - cy_));

  const int p = std::min(static_cast<int>(obs_.size()), opt_.max_pattern_stars);
  if (p < 4) {
    exhausted_ = true;
    return;
  }
  // Phase 1: brightest combinations first (all patterns of the first d+1 stars before star
  // d+1), every band and trial focal length; catches clean fields in a few patterns.
  const int p1 = std::min(p, kPhase1Stars);
  for (int d = 3; d < p1; ++d)
    for (int c = 2; c < d; ++c)
      for (int b = 1; b < c; ++b)
        for (int a = 0; a < b; ++a) phase1_.push_back({a, b, c, d});
  // Phase 2: patterns built as the index builds them, per band and trial focal length: each
  // bright star with every 3 of its brightest neighbours within the band's pattern radius.
  // Robust to dropped stars, spurious detections and brightness-order differences, because
  // a pattern only needs its own 4 stars to be right.
  for (size_t b = 0; b < index_.band_count(); ++b) {
    double f_lo, f_hi;
    if (!BandFocalRange(b, f_lo, f_hi)) continue;
    const double psi = std::atan(r_obs_max_ / f_lo);
    const double span = std::log(f_hi / f_lo);
    // Also at most 8 % from the true focal length: the neighbour radius in pixels scales
    // with it, and a wrong radius changes which stars are the brightest neighbours.
    double eps = std::min(0.08, 0.006 / std::max(1e-12, 0.7 * psi * psi));
    const int steps = std::clamp(static_cast<int>(std::ceil(span / (2.0 * eps))), 1, 16);
    eps = span / (2.0 * steps);
    for (int s = 0; s < steps; ++s)
      guesses_.push_back({b, f_lo * std::exp((s + 0.5) * span / steps), eps});
  }
  seen_.resize(guesses_.size());
  centres_ = std::min(static_cast<int>(obs_.size()), opt_.max_pattern_stars);
}

double PatternIndexSource::FocalOf(double fov_rad) const {
  return half_long_ / std::tan(0.5 * fov_rad);
}

bool PatternIndexSource::BandFocalRange(size_t b, double& f_lo, double& f_hi) const {
  const PatternBandInfo& band = index_.band(b);
  if (band.pattern_count == 0) return false;
  // The smallest band also serves fields up to 25 % smaller than its nominal range (a 0.86
  // deg plate, the 1910 M44 of issue 11): its patterns' chords start at a few hundredths of
  // a degree, so they fit in such a field; the verification's chance test is unchanged.
  const double below = b == 0 ? kBlindBelowSmallestBand : 1.1;
  const double lo = std::max(fov_min_rad_, band.fov_lo_deg * kDegToRad / below);
  const double hi = std::min(fov_max_rad_, band.fov_hi_deg * kDegToRad * 1.1);
  if (lo > hi) return false;
  f_lo = FocalOf(hi);
  f_hi = FocalOf(lo);
  return true;
}

bool PatternIndexSource::Next(Hypothesis* hypothesis) {
  while (!exhausted_) {
    while (record_next_ < records_.size()) {
      if (!FitCandidate(records_[record_next_++], hypothesis)) continue;
      ++stats_.hypotheses;
      if (stats_.hypotheses >= opt_.max_hypotheses) {
        exhausted_ = true;  // this one is still verified
        budget_reason_ = "hypothesis budget";
      }
      return true;
    }
    records_.clear();
    record_next_ = 0;
    if (in_pattern_ && lookup_next_ < lookups_.size()) {
      StartLookup(lookups_[lookup_next_++]);
      continue;
    }
    if (in_pattern_) {
      in_pattern_ = false;
      if (OutOfBudget()) break;
    }
    if (!NextPattern()) exhausted_ = true;
  }
  return false;
}

bool PatternIndexSource::OutOfBudget() {
  if (opt_.max_patterns > 0 && stats_.patterns_tried >= opt_.max_patterns) exhausted_ = true;
  if (opt_.time_budget_ms > 0 && (stats_.patterns_tried & 15) == 0 &&
      watch_.ElapsedMs() > opt_.time_budget_ms) {
    exhausted_ = true;
    budget_reason_ = "time budget";
  }
  return exhausted_;
}

bool PatternIndexSource::NextPattern() {
  if (phase_ == 1) {
    if (phase1_next_ < phase1_.size()) {
      const std::array<int, 4>& ids = phase1_[phase1_next_++];
      tried_.insert(PackIds(ids));
      StartPattern(ids, nullptr);
      return true;
    }
    phase_ = 2;
  }
  while (centre_ < centres_ && !guesses_.empty()) {
    if (!guess_started_) {
      guess_started_ = true;
      combos_.clear();
      combo_next_ = 0;
      const int s = centre_;
      const double radius_px =
          index_.band(guesses_[guess_].band).pattern_radius_rad * guesses_[guess_].f;
      std::vector<int> nb;
      for (int j = 0;
           j < static_cast<int>(obs_.size()) && static_cast<int>(nb.size()) < kPhase2Neighbours;
           ++j)
        if (j != s && (obs_[j] - obs_[s]).norm() <= radius_px) nb.push_back(j);
      const int n = static_cast<int>(nb.size());
      for (int a = 0; a < n; ++a)
        for (int b = a + 1; b < n; ++b)
          for (int c = b + 1; c < n; ++c) {
            std::array<int, 4> ids = {s, nb[a], nb[b], nb[c]};
            std::sort(ids.begin(), ids.end());
            combos_.push_back(ids);
          }
    }
    while (combo_next_ < combos_.size()) {
      const std::array<int, 4> ids = combos_[combo_next_++];
      const uint64_t key = PackIds(ids);
      if (tried_.count(key) || !seen_[guess_].insert(key).second) continue;
      StartPattern(ids, &guesses_[guess_]);
      return true;
    }
    guess_started_ = false;
    if (++guess_ >= guesses_.size()) {
      guess_ = 0;
      ++centre_;
    }
  }
  return false;
}

void PatternIndexSource::StartPattern(const std::array<int, 4>& ids, const Lookup* only) {
  in_pattern_ = true;
  lookups_.clear();
  lookup_next_ = 0;
  ++stats_.patterns_tried;
  Pattern& pt = pattern_;
  pt.ids = ids;
  for (int i = 0; i < 4; ++i) pt.uv[i] = obs_[ids[i]];
  double max_px = 0, min_px = 1e300;
  pt.r_max_px = 0;
  for (const auto& e : kPairs) {
    const double d = (pt.uv[e[0]] - pt.uv[e[1]]).norm();
    max_px = std::max(max_px, d);
    min_px = std::min(min_px, d);
  }
  for (const Vector2d& q : pt.uv)
    pt.r_max_px = std::max(pt.r_max_px, std::hypot(q.x() - cx_, q.y() - cy_));
  pt.tol_noise = 8.5 * opt_.centroid_sigma_px / max_px;
  if (pt.tol_noise > 0.03 || min_px < 3.0 * opt_.centroid_sigma_px) return;  // too small a shape
  if (only != nullptr) {
    lookups_.push_back(*only);
    return;
  }
  for (size_t b = 0; b < index_.band_count(); ++b) {
    double f_lo, f_hi;
    if (!BandFocalRange(b, f_lo, f_hi)) continue;
    // Trial focal lengths: the key's non-scale dependence on f is ~0.7 psi^2 * (relative
    // focal error) at off-axis angle psi (gnomonic unprojection); keep it below 0.006.
    const double psi = std::atan(pt.r_max_px / f_lo);
    const double span = std::log(f_hi / f_lo);
    double eps = std::min(0.5, 0.006 / std::max(1e-12, 0.7 * psi * psi));
    const int steps = std::clamp(static_cast<int>(std::ceil(span / (2.0 * eps))), 1, 16);
    eps = span / (2.0 * steps);
    for (int s = 0; s < steps; ++s)
      lookups_.push_back({b, f_lo * std::exp((s + 0.5) * span / steps), eps});
  }
}

bool PatternIndexSource::StartLookup(const Lookup& l) {
  const PatternBandInfo& band = index_.band(l.band);
  Query& q = query_;
  const Pattern& pt = pattern_;
  q.f = l.f;
  for (int i = 0; i < 4; ++i) q.dir[i] = PinholeDir(pt.uv[i], cx_, cy_, l.f, 1);
  std::array<double, 5> key;
  q.max_chord =
      PatternKey({q.dir[0].data(), q.dir[1].data(), q.dir[2].data(), q.dir[3].data()}, key);
  // The true chord is within the focal step (plus distortion) of this one.
  const double slack = 1.0 + l.eps + opt_.max_abs_k1 * 2.0;
  if (q.max_chord * slack < band.edge_min_rad || q.max_chord / slack > band.edge_max_rad)
    return false;
  const double rn = pt.r_max_px / l.f;
  const double psi = std::atan(rn);
  q.tol = pt.tol_noise + 0.7 * psi * psi * l.eps + 2.0 * opt_.max_abs_k1 * rn * rn;
  if (q.tol > 0.08) return false;  // too loose to be selective
  ++stats_.lookups;
  if (!BandFocalRange(l.band, q.f_band_lo, q.f_band_hi)) return false;
  // Observed chord ratios by vertex pair (for the correspondence).
  for (int e = 0; e < 6; ++e)
    q.obs_ratio[e] = (q.dir[kPairs[e][0]] - q.dir[kPairs[e][1]]).norm() / q.max_chord;
  index_.ForEachNear(
      l.band, key, q.tol, [&](const PatternRecord& rec) { records_.push_back(rec); });
  return true;
}

bool PatternIndexSource::FitCandidate(const PatternRecord& rec, Hypothesis* hypothesis) {
  const Query& q = query_;
  ++stats_.candidates;
  std::array<Vector3d, 4> cat;
  for (int i = 0; i < 4; ++i) {
    const float* xyz = index_.StarXyz(rec.star[i]);  // range-checked
    cat[i] = Vector3d(xyz[0], xyz[1], xyz[2]);
  }
  double cat_chord[4][4];
  double cat_max = 0;
  for (const auto& e : kPairs) {
    const double d = (cat[e[0]] - cat[e[1]]).norm();
    cat_chord[e[0]][e[1]] = cat_chord[e[1]][e[0]] = d;
    cat_max = std::max(cat_max, d);
  }
  // The focal length this candidate implies must lie in the band's and the allowed range
  // (cheap; most chance candidates fail here or at the correspondence below).
  const double f_implied = q.f * q.max_chord / cat_max;
  if (f_implied < q.f_band_lo / 1.15 || f_implied > q.f_band_hi * 1.15) return false;
  // Vertex correspondence: observed i <-> catalogue perm[i].
  int best = -1;
  double best_err = 1e300;
  for (int k = 0; k < 24; ++k) {
    const auto& pm = kPermutations[k];
    double err = 0;
    for (int e = 0; e < 6 && err < best_err; ++e)
      err = std::max(
          err, std::abs(q.obs_ratio[e] - cat_chord[pm[kPairs[e][0]]][pm[kPairs[e][1]]] / cat_max));
    if (err < best_err) {
      best_err = err;
      best = k;
    }
  }
  if (best_err > 1.5 * q.tol) return false;
  const auto& pm = kPermutations[best];
  // Parity from the orientation of the largest observed triangle.
  double best_area = 0;
  int tri = 0;
  for (int t = 0; t < 4; ++t) {
    const auto& v = kTriangles[t];
    const double a = std::abs(q.dir[v[0]].dot(q.dir[v[1]].cross(q.dir[v[2]])));
    if (a > best_area) {
      best_area = a;
      tri = t;
    }
  }
  const auto& v = kTriangles[tri];
  const double det_obs = q.dir[v[0]].dot(q.dir[v[1]].cross(q.dir[v[2]]));
  const double det_cat = cat[pm[v[0]]].dot(cat[pm[v[1]]].cross(cat[pm[v[2]]]));
  // A near-collinear pattern has no reliable orientation.
  if (std::abs(det_obs) < 0.02 * q.max_chord * q.max_chord * q.max_chord) return false;
  const int parity = det_obs * det_cat > 0 ? 1 : -1;
  if (opt_.parity != 0 && parity != opt_.parity) return false;
  return FitFour({cat[pm[0]], cat[pm[1]], cat[pm[2]], cat[pm[3]]},
                 {rec.star[pm[0]], rec.star[pm[1]], rec.star[pm[2]], rec.star[pm[3]]},
                 f_implied,
                 parity,
                 hypothesis);
}

bool PatternIndexSource::FitFour(const std::array<Vector3d, 4>& cat,
                                 const std::array<uint32_t, 4>& cat_ids,
                                 double f,
                                 int parity,
                                 Hypothesis* hypothesis) const {
  const std::array<Vector2d, 4>& uv = pattern_.uv;
  std::vector<Vector3d> a(cat.begin(), cat.end()), o(4);
  Matrix3d rot = Matrix3d::Identity();  // cam_from_icrs
  // The 4 stars after rotation + scale: noise, and the part of the distortion a scale does
  // not absorb (at most |k1| f rn^3 at normalised radius rn).
  const double rn = pattern_.r_max_px / f;
  const double gate4 = 4.0 * opt_.centroid_sigma_px + 1.0 + opt_.max_abs_k1 * f * rn * rn * rn;
  for (int iter = 0; iter < 2; ++iter) {
    if (iter == 1) {
      // After one rotation and scale: far outside the gate is hopeless (saves an SVD).
      for (int i = 0; i < 4; ++i) {
        const Vector3d p = rot * cat[i];
        const Vector2d q(cx_ + parity * f * p.x() / p.z(), cy_ + f * p.y() / p.z());
        if ((q - uv[i]).norm() > 3.0 * gate4) return false;
      }
    }
    for (int i = 0; i < 4; ++i) o[i] = PinholeDir(uv[i], cx_, cy_, f, parity);
    rot = identify_internal::SolveWahba(a, o);
    // Focal length: least squares of (uv - c) = f * q over the 4 stars.
    double num = 0, den = 0;
    for (int i = 0; i < 4; ++i) {
      const Vector3d p = rot * cat[i];
      if (p.z() <= 0) return false;
      const Vector2d q(parity * p.x() / p.z(), p.y() / p.z());
      const Vector2d d(uv[i].x() - cx_, uv[i].y() - cy_);
      num += d.dot(q);
      den += q.squaredNorm();
    }
    if (!(den > 0) || !(num > 0)) return false;
    f = num / den;
  }
  if (!rot.allFinite() || f < f_min_ / 1.15 || f > f_max_ * 1.15) return false;
  Intrinsics camera;
  camera.width = width_;
  camera.height = height_;
  camera.fx = parity * f;
  camera.fy = f;
  camera.cx = cx_;
  camera.cy = cy_;
  for (int i = 0; i < 4; ++i) {
    const Vector2d p = camera.ImgFromCam(rot * cat[i]);
    if (!p.allFinite() || (p - uv[i]).norm() > gate4) return false;
  }
  *hypothesis = Hypothesis{};
  hypothesis->alignment.ref_cam_from_obs_cam = rot.transpose();  // icrs_from_cam
  hypothesis->alignment.camera = camera;
  for (int i = 0; i < 4; ++i) {
    hypothesis->observed_quad.vertex[i] = pattern_.ids[i];
    hypothesis->reference_quad.vertex[i] = static_cast<int>(cat_ids[i]);
  }
  return true;
}

void PatternIndexSource::Report(IdentifySummary* summary, IdentifyTimings*) const {
  summary->observed_quads = static_cast<int>(std::min<long>(stats_.patterns_tried, 1L << 30));
  summary->candidates = static_cast<int>(std::min<long>(stats_.candidates, 1L << 30));
  summary->hypotheses = static_cast<int>(std::min<long>(stats_.hypotheses, 1L << 30));
}

}  // namespace skyreg::blind_internal
