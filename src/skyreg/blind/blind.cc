#include "skyreg/blind/blind.h"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "skyreg/blind/pattern_index.h"
#include "skyreg/blind/pattern_source.h"
#include "skyreg/catalog/catalog.h"
#include "skyreg/camera/intrinsics.h"
#include "skyreg/identify/chance.h"
#include "skyreg/identify/hypothesis.h"
#include "skyreg/identify/point_index.h"
#include "skyreg/identify/verify.h"
#include "skyreg/util/error.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using identify_internal::LookElsewhereThreshold;

Vector3d UnitVector(const Catalog& catalog, uint32_t i) {
  const double ra = catalog.ra_rad(i), dec = catalog.dec_rad(i);
  const double cd = std::cos(dec);
  return {cd * std::cos(ra), cd * std::sin(ra), std::sin(dec)};
}

// Pixel of a camera-frame direction through the hypothesis's camera (camera/intrinsics.h);
// false behind the camera or outside the distortion's valid region (where it folds).
bool Project(const Intrinsics& c, const Vector3d& p, Vector2d& uv) {
  uv = c.ImgFromCam(p);
  return uv.allFinite();
}

constexpr int kPairs[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};

struct Pair {
  int obs;
  int proj;  // into the projected catalogue list
};

class Solver {
 public:
  Solver(std::span<const Vector2d> obs, int width, int height, const PatternIndex& index,
         const Catalog& catalog, const BlindOptions& opt)
      : index_(index), catalog_(catalog), caller_opt_(opt), psf_scale_(PsfScale(opt)),
        opt_(ScaledToPsf(opt)),
        width_(width), height_(height), obs_span_(obs) {
    const size_t n = std::min(obs.size(), static_cast<size_t>(opt.max_observed_stars));
    obs_.assign(obs.begin(), obs.begin() + n);
    cx_ = 0.5 * (width - 1);
    cy_ = 0.5 * (height - 1);
    half_long_ = 0.5 * std::max(width, height);
    half_diag_ = 0.5 * std::hypot(width, height);
    density_ = static_cast<double>(obs_.size()) / (static_cast<double>(width) * height);
    std::vector<identify_internal::PointIndex<2>::Point> points;
    for (const Vector2d& p : obs_) points.push_back({p.x(), p.y()});
    obs_index_.Build(std::move(points));
    for (size_t i = 0; i < obs_.size(); ++i)
      observed_stars_.push_back({obs_[i], static_cast<double>(obs_.size() - i)});
  }

  BlindResult Run() {
    Stopwatch watch;
    // The pattern source keeps the caller's centroid sigma: its key tolerance is relative to
    // the pattern's size, and a sigma grown with a wide PSF (apod3.jpg: 10 px) made every
    // pattern "too small a shape" (tol_noise > 0.03) and the frame unsolvable.
    blind_internal::PatternIndexSource source(obs_span_, width_, height_, index_, caller_opt_);
    const int p = std::min(static_cast<int>(obs_.size()), opt_.max_pattern_stars);
    if (p < 4) {
      result_.reason = "fewer than 4 observed stars";
      result_.elapsed_ms = watch.ElapsedMs();
      return result_;
    }
    source_ = &source;
    identify_internal::Hypothesis h;
    while (!result_.identified && source.Next(&h)) Verify(h);
    const blind_internal::PatternSourceStats& st = source.stats();
    result_.patterns_tried = st.patterns_tried;
    result_.lookups = st.lookups;
    result_.candidates = st.candidates;
    result_.hypotheses = st.hypotheses;
    result_.elapsed_ms = watch.ElapsedMs();
    if (!result_.identified) {
      std::ostringstream os;
      os << "no hypothesis verified";
      if (!source.budget_reason().empty()) os << " (" << source.budget_reason() << " exhausted)";
      os << ": " << result_.patterns_tried << " patterns, " << result_.lookups << " lookups, "
         << result_.candidates << " index candidates, " << result_.hypotheses << " hypotheses, "
         << result_.verifications << " past the quick check";
      if (!result_.best_rejection.empty()) {
        os << "; " << result_.best_rejection;
      } else {
        os << "; none reached the final chance test (best log-odds so far "
           << result_.best_rejected_log_odds << ")";
      }
      result_.reason = os.str();
    }
    return result_;
  }

 private:
  struct Projected {
    uint32_t catalog_index;
    Vector2d uv;
  };

  // The faintest magnitude the verification takes for the camera: about 1.6 x twice the
  // observed stars are expected in the image at that depth (the catalogue's sky-average counts).
  double MagnitudeLimit(const Intrinsics& cam) const {
    const double a = std::atan(0.5 * width_ / cam.fy), b = std::atan(0.5 * height_ / cam.fy);
    const double solid_angle = 4.0 * std::asin(std::sin(a) * std::sin(b));
    const double rank = 2.0 * obs_.size() * 4.0 * kPi / solid_angle * 1.6 + 20.0;
    return catalog_.mag(static_cast<uint32_t>(std::min<double>(rank, catalog_.size() - 1)));
  }

  // The cone that holds the image and `margin` px around it for the camera (its k1 bound).
  double ConeRadius(const Intrinsics& cam, double margin) const {
    const double rd = (half_diag_ + margin) / cam.fy;
    return std::min(kPi, std::atan(rd * (1.0 + opt_.max_abs_k1 * rd * rd)) * 1.02 + 1e-4);
  }

  // The local check's catalogue stars: those at MagnitudeLimit within disc_radius of `centre`
  // that fall in the image, from the index's float unit vectors (no trigonometry).
  void ProjectNear(const Matrix3d& rot, const Intrinsics& cam, const Vector3d& centre, double disc_radius,
                   std::vector<Projected>& out) const {
    out.clear();
    const double ra = std::atan2(centre.y(), centre.x());
    const double dec = std::asin(std::clamp(centre.z(), -1.0, 1.0));
    const double radius = std::min(ConeRadius(cam, 0.0), disc_radius);
    for (uint32_t j : catalog_.Cone(ra, dec, radius, MagnitudeLimit(cam))) {
      const float* xyz = index_.StarXyz(j);
      const Vector3d d(xyz[0], xyz[1], xyz[2]);
      Vector2d uv;
      if (!Project(cam, rot * d, uv)) continue;
      if (uv.x() < -0.5 || uv.y() < -0.5 || uv.x() > width_ - 0.5 || uv.y() > height_ - 0.5) continue;
      out.push_back({j, uv});
    }
  }

  // Greedy gated nearest neighbour, catalogue stars in magnitude order: each takes the nearest
  // observed star not yet taken within its gate (PointIndex::NearestFree over the observed
  // pixels, the step of identify's MatchOrder::kByReferenceMagnitude).
  template <typename GateFn>
  void Match(const std::vector<Projected>& proj, GateFn gate, std::vector<Pair>& pairs) {
    pairs.clear();
    used_.assign(obs_.size(), 0);
    for (size_t j = 0; j < proj.size(); ++j) {
      double d = 0;
      const int i = obs_index_.NearestFree({proj[j].uv.x(), proj[j].uv.y()}, gate(j), used_, &d);
      if (i < 0) continue;
      used_[i] = 1;
      pairs.push_back({i, static_cast<int>(j)});
    }
  }

  // The catalogue stars the verification matches against, as identify's reference stars in the
  // hypothesis's camera frame: the brightest in the image, at most `limit`, down to
  // MagnitudeLimit, with those of that depth predicted within `margin` px outside it (a refit
  // may move them in), and the pattern's 4 stars always among them. Returns the number
  // inside the image.
  int BuildReferences(const Matrix3d& rot, const Intrinsics& cam, size_t limit, double margin,
                      const std::array<uint32_t, 4>& pattern) {
    refs_.clear();
    const Vector3d bore = rot.transpose() * Vector3d::UnitZ();
    const double ra = std::atan2(bore.y(), bore.x());
    const double dec = std::asin(std::clamp(bore.z(), -1.0, 1.0));
    const double radius = ConeRadius(cam, margin);
    const double mag_max = MagnitudeLimit(cam);
    int inside = 0;
    auto add = [&](uint32_t j, bool force) {
      const Vector3d d = rot * UnitVector(catalog_, j);
      if (!(d.z() > 1e-9)) return;
      Vector2d uv;
      if (!Project(cam, d, uv)) return;
      const bool in = uv.x() >= -0.5 && uv.y() >= -0.5 && uv.x() <= width_ - 0.5 && uv.y() <= height_ - 0.5;
      if (!force && (uv.x() < -0.5 - margin || uv.y() < -0.5 - margin || uv.x() > width_ - 0.5 + margin ||
                     uv.y() > height_ - 0.5 + margin)) {
        return;
      }
      ReferenceStar s;
      s.uv_px = uv;
      s.dir_in_cam = d;
      s.catalog_index = static_cast<int>(j);
      s.mag = catalog_.mag(j);
      refs_.push_back(s);
      inside += in;
    };
    for (uint32_t j : catalog_.Cone(ra, dec, radius, mag_max)) {
      if (static_cast<size_t>(inside) >= limit) break;
      add(j, false);
    }
    for (uint32_t c : pattern) {
      bool present = false;
      for (const ReferenceStar& s : refs_) present |= s.catalog_index == static_cast<int>(c);
      if (!present) add(c, true);
    }
    return inside;
  }

  void Verify(const identify_internal::Hypothesis& h) {
    std::array<int, 4> ids;
    std::array<Vector2d, 4> uv;
    std::array<Vector3d, 4> cat;
    std::array<uint32_t, 4> cat_ids;
    for (int i = 0; i < 4; ++i) {
      ids[i] = h.observed_quad.vertex[i];
      uv[i] = obs_[ids[i]];
      cat_ids[i] = static_cast<uint32_t>(h.reference_quad.vertex[i]);
      const float* xyz = index_.StarXyz(cat_ids[i]);
      cat[i] = Vector3d(xyz[0], xyz[1], xyz[2]);
    }
    const Matrix3d rot = h.alignment.ref_cam_from_obs_cam.transpose();  // cam_from_icrs
    const Intrinsics& cam = h.alignment.camera;  // the 4-star pinhole; the refit adds k1
    const size_t limit = 2 * obs_.size();
    const Vector2d centroid = (uv[0] + uv[1] + uv[2] + uv[3]) / 4.0;
    const double sigma = opt_.centroid_sigma_px;
    const double g0 = 3.0 * sigma + 1.0 * psf_scale_;
    {
      // The pattern source's local check, near the pattern where the 4-star hypothesis is most
      // accurate: a small cone (cheap), at least 2 more matches when >= 4 catalogue stars fall
      // there. Most chance hypotheses end here, before the verification.
      const Vector3d c = (cat[0] + cat[1] + cat[2] + cat[3]).normalized();
      double chord = 0;
      for (const auto& e : kPairs) chord = std::max(chord, (cat[e[0]] - cat[e[1]]).norm());
      ProjectNear(rot, cam, c, 1.5 * chord, proj_);
      int n = 0;
      for (const Projected& p : proj_)
        n += std::find(cat_ids.begin(), cat_ids.end(), p.catalog_index) == cat_ids.end();
      if (n >= 4) {
        Match(proj_, [&](size_t j) { return g0 + 0.01 * (proj_[j].uv - centroid).norm(); }, pairs_);
        int k = 0;
        for (const Pair& p : pairs_)
          k += std::find(ids.begin(), ids.end(), p.obs) == ids.end() &&
               std::find(cat_ids.begin(), cat_ids.end(), proj_[p.proj].catalog_index) == cat_ids.end();
        if (k < 2) return;
      }
    }
    ++result_.verifications;
    // The one verification (identify/verify.h VerifyHypothesis) on the catalogue around the
    // hypothesis, with the pattern index's plan: gates that first allow for the 4-star focal
    // length and for distortion away from the pattern, a Cauchy refit, shrinking gates, k1 on
    // wide fields, the look-elsewhere threshold.
    const double g_min = std::max(1.5 * psf_scale_, 3.0 * sigma);
    // The catalogue stars the hypothesis puts in the image, none outside: a margin of 3 first
    // gates let a star predicted outside take a detection at the edge (the real Svalbard
    // all-sky frame's central patch: 41 pairs instead of 42, and the fit grown from them ended
    // at 676 stars, 3.4 px, instead of 1360, 0.35 px).
    if (BuildReferences(rot, cam, limit, 0.0, cat_ids) < 6) return;
    const identify_internal::StarField field(observed_stars_, refs_, {cam.fy, cam.fy, cam.cx, cam.cy, width_, height_});
    identify_internal::Hypothesis hv;
    hv.alignment.camera = cam;  // reference frame = the hypothesis's camera frame
    std::vector<int> rank_of(refs_.size());
    for (int rank = 0; rank < field.num_reference(); ++rank) rank_of[field.reference_index(rank)] = rank;
    for (int i = 0; i < 4; ++i) {
      hv.observed_quad.vertex[i] = ids[i];  // observed ranks = indices (observed_stars_ is in rank order)
      for (size_t k = 0; k < refs_.size(); ++k)
        if (refs_[k].catalog_index == static_cast<int>(cat_ids[i])) hv.reference_quad.vertex[i] = rank_of[k];
    }
    const bool fit_k1 = half_diag_ / cam.fy > opt_.fit_k1_min_radius;
    identify_internal::VerifyPlan plan;
    plan.quick_test = false;
    plan.match_order = identify_internal::MatchOrder::kByReferenceMagnitude;
    plan.gate_px = g0;
    plan.gate_growth = 0.01;
    plan.gate_radial_px = 1.5 * opt_.max_abs_k1 * cam.fy;
    plan.first_log_odds = 4.0;
    plan.first_min_matched = 3;
    plan.first_pass_tight_gate = false;
    plan.initial_robust_px = 2.0 * g0;
    const double alpha[4] = {0.005, 0.002, 0.0, 0.0};
    plan.passes.clear();
    for (int pass = 0; pass < 6; ++pass) {
      identify_internal::RefinePass rp;
      rp.gate = pass < 4 ? identify_internal::GateRule{4.0, g_min, 1e300, alpha[pass]}
                         : identify_internal::GateRule{4.0, g_min, 3.0 * g0, 0.0};
      rp.rematch = true;
      rp.reject_below = 5;
      rp.refit_min_pairs = 5;
      rp.robust_sigmas = pass < 4 ? 2.0 : 0.0;
      rp.robust_min_px = g_min;
      rp.fit_k1 = fit_k1;
      plan.passes.push_back(rp);
    }
    plan.final_rematch = true;
    plan.freed_parameters = fit_k1 ? 2 : 1;
    const long tried = source_->stats().hypotheses;
    plan.log_odds_threshold = LookElsewhereThreshold(opt_.accept_log_odds, tried);
    plan.min_matches = opt_.min_matches;
    // Automatic: max(2 px x the PSF scale, 4 sigma, 1e-3 half-diagonal) (large frames of wide
    // lenses keep a few px of distortion the k1 refit does not model); every term grows with
    // the image's resolution when the PSF is wider than the reference (blind.h).
    plan.max_rms_px = opt_.max_rms_px > 0 ? opt_.max_rms_px
                                          : std::max({2.0 * psf_scale_, 4.0 * sigma, 1e-3 * half_diag_});
    plan.tight_min_gate_px = identify_internal::kTightGateMinPx * psf_scale_;
    plan.tight_fit_k1 = fit_k1;
    const identify_internal::VerifyOutcome out = identify_internal::VerifyHypothesis(field, hv, plan);
    const IdentifyVerification& v = out.final_pass;
    result_.tight_gate_tests += out.tight_gate_runs > 0;
    if (out.stage == identify_internal::VerifyStage::kFirstPass) {
      result_.best_rejected_log_odds = std::max(result_.best_rejected_log_odds, out.first_pass.log_odds);
      return;
    }
    if (out.too_few_pairs) return;
    const Matrix3d cam_from_icrs = out.alignment.ref_cam_from_obs_cam.transpose() * rot;
    const Intrinsics& fitted = out.alignment.camera;
    const int matched = static_cast<int>(out.matches.size());
    if (!out.accepted()) {
      const double log_odds = v.log_odds;
      result_.best_rejected_log_odds = std::max(result_.best_rejected_log_odds, log_odds);
      if (log_odds > best_final_log_odds_) {
        best_final_log_odds_ = log_odds;
        std::ostringstream why;
        why.setf(std::ios::fixed);
        why.precision(1);
        const Vector3d bore = cam_from_icrs.transpose() * Vector3d::UnitZ();
        why << "the best hypothesis (" << matched << " stars matched, log-odds " << log_odds
            << ", field " << 2.0 * std::atan(half_long_ / fitted.fy) * kRadToDeg << " deg at RA "
            << WrapTwoPi(std::atan2(bore.y(), bore.x())) * kRadToDeg << ", Dec "
            << std::asin(std::clamp(bore.z(), -1.0, 1.0)) * kRadToDeg << ") was refused: ";
        std::vector<std::string> failed;
        auto text = [](auto&& write) {
          std::ostringstream os;
          os.setf(std::ios::fixed);
          os.precision(2);
          write(os);
          return os.str();
        };
        if (log_odds < plan.log_odds_threshold) {
          failed.push_back(text([&](std::ostream& os) {
            os << "log-odds " << log_odds << " < " << plan.log_odds_threshold << " (accept_log_odds "
               << opt_.accept_log_odds << " + ln of " << tried << " hypotheses tried";
            if (v.tight_gate) os << "; the leave-one-out test, " << v.n_matched << " within " << v.gate_px << " px";
            os << ")";
          }));
        }
        if (matched < opt_.min_matches) {
          failed.push_back(text([&](std::ostream& os) {
            os << matched << " matches < min_matches " << opt_.min_matches;
          }));
        }
        if (out.rms_refused) {
          failed.push_back(text([&](std::ostream& os) {
            os << "rms " << out.rms_px << " px > limit " << plan.max_rms_px << " px";
            if (opt_.max_rms_px > 0) {
              os << " (max_rms_px)";
            } else {
              os << " (max of 2 px";
              if (psf_scale_ > 1) {
                os << " x PSF scale " << psf_scale_ << " (FWHM " << opt_.psf_fwhm_px << " px / "
                   << kBlindReferenceFwhmPx << ")";
              }
              os << ", 4 x centroid sigma " << sigma << " px, 1e-3 x half-diagonal " << half_diag_
                 << " px)";
            }
          }));
        }
        for (size_t i = 0; i < failed.size(); ++i) why << (i ? "; " : "") << failed[i];
        result_.best_rejection = why.str();
      }
      return;
    }
    // Accepted.
    BlindResult& r = result_;
    r.identified = true;
    r.reason = "identified";
    r.cam_from_icrs = Eigen::Quaterniond(cam_from_icrs).normalized();
    r.focal_px = fitted.fy;
    r.parity = fitted.Parity();
    r.k1 = fitted.k1;
    r.k1_fitted = fit_k1;
    r.cx_px = cx_;
    r.cy_px = cy_;
    r.fov_deg = 2.0 * std::atan(half_long_ / fitted.fy) * kRadToDeg;
    const Vector3d bore = cam_from_icrs.transpose() * Vector3d::UnitZ();
    r.ra_deg = WrapTwoPi(std::atan2(bore.y(), bore.x())) * kRadToDeg;
    r.dec_deg = std::asin(std::clamp(bore.z(), -1.0, 1.0)) * kRadToDeg;
    r.log_odds = v.log_odds;
    r.n_tested = v.n_tested;
    r.gate_px = out.final_gate_px;
    r.tight_gate = v.tight_gate;
    r.evidence_gate_px = v.gate_px;
    r.expected_by_chance = v.n_expected_by_chance;
    double ss = 0;
    for (const identify_internal::StarPair& pr : out.matches) {
      BlindMatch m;
      m.observed_index = field.observed_index(pr.observed);
      m.catalog_index = static_cast<uint32_t>(refs_[field.reference_index(pr.reference)].catalog_index);
      if (!field.PredictInImage(pr.reference, out.alignment, &m.predicted_uv_px)) continue;
      m.residual_px = (obs_[m.observed_index] - m.predicted_uv_px).norm();
      ss += m.residual_px * m.residual_px;
      r.matches.push_back(m);
    }
    std::sort(r.matches.begin(), r.matches.end(),
              [](const BlindMatch& x, const BlindMatch& y) { return x.observed_index < y.observed_index; });
    r.rms_px = r.matches.empty() ? 0 : std::sqrt(ss / r.matches.size());
  }

  const PatternIndex& index_;
  const Catalog& catalog_;
  // max(1, psf_fwhm_px / kBlindReferenceFwhmPx): the unit of the pixel constants (blind.h).
  static double PsfScale(const BlindOptions& opt) {
    return std::max(1.0, opt.psf_fwhm_px / kBlindReferenceFwhmPx);
  }
  // The options with the centroid sigma grown with the PSF (the verification's gates and rms
  // limit follow it).
  static BlindOptions ScaledToPsf(const BlindOptions& opt) {
    BlindOptions scaled = opt;
    scaled.centroid_sigma_px *= PsfScale(opt);
    return scaled;
  }
  const BlindOptions& caller_opt_;
  const double psf_scale_;
  const BlindOptions opt_;
  int width_, height_;
  std::span<const Vector2d> obs_span_;
  std::vector<Vector2d> obs_;
  double cx_ = 0, cy_ = 0, half_long_ = 0, half_diag_ = 0, density_ = 0;
  const blind_internal::PatternIndexSource* source_ = nullptr;
  BlindResult result_;
  std::vector<Projected> proj_;
  std::vector<Pair> pairs_;
  double best_final_log_odds_ = -std::numeric_limits<double>::infinity();
  identify_internal::PointIndex<2> obs_index_;  // observed pixels
  std::vector<char> used_;  // scratch of Match
  std::vector<ObservedStar> observed_stars_;  // obs_ as identify's observed stars, in rank order
  std::vector<ReferenceStar> refs_;           // scratch of BuildReferences
};

}  // namespace

void BlindOptions::Check() const {
  SKYREG_REQUIRE(std::isfinite(fov_min_deg) && fov_min_deg >= 0 && fov_min_deg < 180,
                 "fov_min_deg must be in [0, 180) (0 = the index's), got " << fov_min_deg);
  SKYREG_REQUIRE(std::isfinite(fov_max_deg) && fov_max_deg >= 0 && fov_max_deg < 180,
                 "fov_max_deg must be in [0, 180) (0 = the index's), got " << fov_max_deg);
  SKYREG_REQUIRE(fov_max_deg == 0 || fov_min_deg <= fov_max_deg,
                 "fov_min_deg " << fov_min_deg << " exceeds fov_max_deg " << fov_max_deg);
  SKYREG_REQUIRE(parity == 0 || parity == 1 || parity == -1,
                 "parity must be 0 (both), +1 or -1, got " << parity);
  SKYREG_REQUIRE(max_observed_stars >= 4 && max_observed_stars <= 10000,
                 "max_observed_stars must be in [4, 10000], got " << max_observed_stars);
  SKYREG_REQUIRE(max_pattern_stars >= 4 && max_pattern_stars <= 64,
                 "max_pattern_stars must be in [4, 64], got " << max_pattern_stars);
  SKYREG_REQUIRE(std::isfinite(centroid_sigma_px) && centroid_sigma_px > 0 && centroid_sigma_px <= 20,
                 "centroid_sigma_px must be in (0, 20], got " << centroid_sigma_px);
  SKYREG_REQUIRE(std::isfinite(max_abs_k1) && max_abs_k1 >= 0 && max_abs_k1 <= 0.3,
                 "max_abs_k1 must be in [0, 0.3], got " << max_abs_k1);
  SKYREG_REQUIRE(std::isfinite(fit_k1_min_radius) && fit_k1_min_radius >= 0,
                 "fit_k1_min_radius must be >= 0, got " << fit_k1_min_radius);
  SKYREG_REQUIRE(std::isfinite(accept_log_odds) && accept_log_odds >= 5,
                 "accept_log_odds must be >= 5 (ln 150), got " << accept_log_odds);
  SKYREG_REQUIRE(min_matches >= 5, "min_matches must be >= 5, got " << min_matches);
  SKYREG_REQUIRE(max_hypotheses >= 1, "max_hypotheses must be >= 1, got " << max_hypotheses);
  SKYREG_REQUIRE(max_patterns >= 0, "max_patterns must be >= 0, got " << max_patterns);
  SKYREG_REQUIRE(std::isfinite(psf_fwhm_px) && psf_fwhm_px >= 0 && psf_fwhm_px <= 100,
                 "psf_fwhm_px must be in [0, 100] (0 = unknown), got " << psf_fwhm_px);
  SKYREG_REQUIRE(std::isfinite(max_rms_px) && max_rms_px >= 0,
                 "max_rms_px must be >= 0 (0 = automatic), got " << max_rms_px);
  SKYREG_REQUIRE(std::isfinite(time_budget_ms) && time_budget_ms >= 0,
                 "time_budget_ms must be >= 0, got " << time_budget_ms);
}

std::string BlindResult::BriefReport() const {
  char line[512];
  if (identified) {
    std::snprintf(line, sizeof(line),
                  "identified %zu stars, ra %.4f dec %+.4f deg, fov %.3f deg, focal %.1f px, parity "
                  "%+d, k1 %.4f, rms %.2f px, log-odds %.1f, %ld hypotheses, %.2f ms",
                  matches.size(), ra_deg, dec_deg, fov_deg, focal_px, parity, k1, rms_px, log_odds,
                  hypotheses, elapsed_ms);
  } else {
    std::snprintf(line, sizeof(line), "not identified: %s, %.2f ms", reason.c_str(), elapsed_ms);
  }
  return line;
}

BlindResult IdentifyBlind(std::span<const Eigen::Vector2d> observed_uv_px, int width, int height,
                          const PatternIndex& index, const Catalog& catalog,
                          const BlindOptions& options) {
  options.Check();
  SKYREG_REQUIRE(width > 0 && height > 0 && width <= 1000000 && height <= 1000000,
                 "IdentifyBlind: image size must be positive, got " << width << " x " << height);
  index.CheckCatalog(catalog);
  for (size_t i = 0; i < observed_uv_px.size(); ++i)
    SKYREG_REQUIRE(observed_uv_px[i].allFinite(),
                   "IdentifyBlind: observed star " << i << " has a non-finite centroid");
  Solver solver(observed_uv_px, width, height, index, catalog, options);
  return solver.Run();
}

}  // namespace skyreg
