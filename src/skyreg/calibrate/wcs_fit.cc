// skyreg/calibrate/wcs_fit.cc: the TAN-SIP fit of a calibrated camera (see wcs.h).
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <functional>
#include <optional>
#include <utility>

#include "skyreg/calibrate/sky_direction.h"
#include "skyreg/calibrate/wcs.h"
#include "skyreg/calibrate/wcs_internal.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

struct Sample {
  Eigen::Vector2d uv_rel;  // pixel relative to the reference pixel (SIP's u, v)
  Eigen::Vector2d xy_deg;  // intermediate world coordinates of its sky position (TAN)
};

// Exponents (p, q) with lowest <= p + q <= order, by total degree then by q.
std::vector<std::pair<int, int>> Terms(int lowest, int order) {
  std::vector<std::pair<int, int>> terms;
  for (int degree = lowest; degree <= order; ++degree) {
    for (int q = 0; q <= degree; ++q) terms.push_back({degree - q, q});
  }
  return terms;
}

// x^n for a small n >= 0 by products (std::pow's log and exp cost 6 % of a small blind solve).
double IntPow(double x, int n) {
  double r = 1;
  for (int i = 0; i < n; ++i) r *= x;
  return r;
}

double Monomial(double u, double v, int p, int q) { return IntPow(u, p) * IntPow(v, q); }

// Sum of m(p, q) u^p v^q over the matrix (SIP orders stay below kMaxPowers).
double Polynomial(const Eigen::MatrixXd& m, double u, double v) {
  constexpr int kMaxPowers = 16;
  const int n = static_cast<int>(m.rows());
  SKYREG_CHECK(n <= kMaxPowers, "SIP matrix of " << n << " rows");
  double up[kMaxPowers], vp[kMaxPowers];
  up[0] = vp[0] = 1;
  for (int i = 1; i < n; ++i) {
    up[i] = up[i - 1] * u;
    vp[i] = vp[i - 1] * v;
  }
  double sum = 0;
  for (int p = 0; p < n; ++p) {
    for (int q = 0; q + p < n; ++q) {
      if (m(p, q) != 0) sum += m(p, q) * (up[p] * vp[q]);
    }
  }
  return sum;
}

// Least squares coefficients of targets (columns) on the monomials of `terms`, in pixels.
// Solved in coordinates normalised by `scale` for conditioning, then converted back.
Eigen::MatrixXd FitPolynomial(const std::vector<Eigen::Vector2d>& inputs,
                              const Eigen::MatrixXd& targets,
                              const std::vector<std::pair<int, int>>& terms,
                              double scale) {
  Eigen::MatrixXd design(inputs.size(), terms.size());
  for (size_t i = 0; i < inputs.size(); ++i) {
    for (size_t t = 0; t < terms.size(); ++t) {
      design(i, t) =
          Monomial(inputs[i].x() / scale, inputs[i].y() / scale, terms[t].first, terms[t].second);
    }
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(design);
  SKYREG_REQUIRE(qr.rank() == static_cast<int>(terms.size()),
                 "FitTanSip: the sample grid cannot determine "
                     << terms.size() << " polynomial terms (rank " << qr.rank() << ")");
  Eigen::MatrixXd coefficients = qr.solve(targets);
  for (size_t t = 0; t < terms.size(); ++t) {
    coefficients.row(t) /= IntPow(scale, terms[t].first + terms[t].second);
  }
  return coefficients;
}

// The pixels sampled over the usable frame: a grid_u x grid_v grid (pixel edges included), or
// with `midpoints` its cell midpoints (the points not fitted). A circular fisheye keeps the
// points inside its image circle and adds points on the circle itself (between the grid's own
// angles for the midpoints), so the polynomials are held at the rim, not extrapolated to it.
std::vector<Eigen::Vector2d> UsablePixels(const Intrinsics& intrinsics,
                                          const WcsFitOptions& options,
                                          bool midpoints) {
  std::vector<Eigen::Vector2d> pixels;
  const int nu = midpoints ? options.grid_u - 1 : options.grid_u;
  const int nv = midpoints ? options.grid_v - 1 : options.grid_v;
  const double offset = midpoints ? 0.5 : 0.0;
  const bool circle = intrinsics.image_circle_px > 0;
  const Eigen::Vector2d centre(intrinsics.cx, intrinsics.cy);
  for (int iv = 0; iv < nv; ++iv) {
    for (int iu = 0; iu < nu; ++iu) {
      const Eigen::Vector2d uv(-0.5 + intrinsics.width * (iu + offset) / (options.grid_u - 1),
                               -0.5 + intrinsics.height * (iv + offset) / (options.grid_v - 1));
      if (circle && (uv - centre).norm() > intrinsics.image_circle_px) continue;
      pixels.push_back(uv);
    }
  }
  if (circle) {
    const int n_rim = 2 * (options.grid_u + options.grid_v);
    for (int i = 0; i < n_rim; ++i) {
      const double angle = 2 * M_PI * (i + offset) / n_rim;
      const Eigen::Vector2d uv =
          centre + intrinsics.image_circle_px * Eigen::Vector2d(std::cos(angle), std::sin(angle));
      if (intrinsics.IsInImage(uv)) pixels.push_back(uv);  // a circle cut by the frame's edge
    }
  }
  return pixels;
}

// Astrometric ICRS of a ray in the camera frame; NaN for a ray outside the usable sky (below
// WcsFitOptions::min_elevation_deg), which is then neither fitted nor checked.
using RayToIcrs = std::function<RaDec(const Eigen::Vector3d& ray_in_cam)>;

// ZPN (zenithal polynomial, Calabretta & Greisen 2002 sec. 5.1.7) coefficients PV2_0..PV2_n
// from pairs (zeta, radius): the radius of a pixel about the principal point in focal lengths
// as a polynomial in the off-axis angle zeta (radians), degree kZpnDegree, PV2_0 = 0 (the axis
// is the reference point), least squares. Degree 11: the coefficients are written to 14
// digits and cancel more at higher degrees. Empty when too few pairs.
constexpr int kZpnDegree = 11;
std::vector<double> ZpnFit(const std::vector<double>& zetas, const std::vector<double>& radii) {
  if (static_cast<int>(zetas.size()) < 4 * kZpnDegree) return {};
  const double max_zeta = *std::max_element(zetas.begin(), zetas.end());
  if (!(max_zeta > 0)) return {};
  std::vector<Eigen::Vector2d> inputs;  // (zeta / max_zeta, 0)
  Eigen::MatrixXd targets(radii.size(), 1);
  for (size_t i = 0; i < zetas.size(); ++i) {
    inputs.push_back({zetas[i] / max_zeta, 0.0});
    targets(i, 0) = radii[i];
  }
  std::vector<std::pair<int, int>> terms;
  for (int m = 1; m <= kZpnDegree; ++m) terms.push_back({m, 0});
  const Eigen::MatrixXd c = FitPolynomial(inputs, targets, terms, 1.0);
  std::vector<double> pv2(kZpnDegree + 1, 0.0);
  for (int m = 1; m <= kZpnDegree; ++m) pv2[m] = c(m - 1, 0) / IntPow(max_zeta, m);
  return pv2;
}

// Two ZPN candidates, as every lens model here is radial about its axis:
//  - of the lens: the model's own radius of a ray at zeta (400 angles up to the usable
//    frame's largest), so the projection carries the lens and SIP the sky's non-radial part
//    (refraction, aberration) and the tangential terms;
//  - of the sky: over the usable frame's pixels, the pixel's radius against the angle between
//    its sky position and CRVAL, so a camera at the zenith has the refraction (radial about
//    the zenith) in the projection too.
std::vector<double> ZpnOfLens(const Intrinsics& intrinsics, const WcsFitOptions& options) {
  double max_zeta = 0;
  for (const Eigen::Vector2d& uv : UsablePixels(intrinsics, options, false)) {
    const Eigen::Vector3d ray = intrinsics.CamFromImg(uv);
    if (ray.allFinite()) max_zeta = std::max(max_zeta, std::atan2(ray.head<2>().norm(), ray.z()));
  }
  std::vector<double> zetas, radii;
  constexpr int kAngles = 400;
  for (int i = 1; i <= kAngles; ++i) {
    const double zeta = max_zeta * i / kAngles;
    const Eigen::Vector2d uv =
        intrinsics.ImgFromCam(Eigen::Vector3d(std::sin(zeta), 0.0, std::cos(zeta)));
    if (!uv.allFinite()) continue;
    zetas.push_back(zeta);
    radii.push_back((uv.x() - intrinsics.cx) / intrinsics.fx);
  }
  return ZpnFit(zetas, radii);
}

std::vector<double> ZpnOfSky(const Intrinsics& intrinsics,
                             const RayToIcrs& to_icrs,
                             const RaDec& crval,
                             const WcsFitOptions& options) {
  const Eigen::Vector3d axis = IcrsFromRaDec(crval.ra_rad, crval.dec_rad);
  std::vector<double> zetas, radii;
  for (const Eigen::Vector2d& uv : UsablePixels(intrinsics, options, false)) {
    const Eigen::Vector3d ray = intrinsics.CamFromImg(uv);
    if (!ray.allFinite()) continue;
    const RaDec radec = to_icrs(ray);
    if (!std::isfinite(radec.ra_rad) || !std::isfinite(radec.dec_rad)) continue;
    const Eigen::Vector3d dir = IcrsFromRaDec(radec.ra_rad, radec.dec_rad);
    zetas.push_back(std::atan2(axis.cross(dir).norm(), axis.dot(dir)));
    radii.push_back(Eigen::Vector2d((uv.x() - intrinsics.cx) / intrinsics.fx,
                                    (uv.y() - intrinsics.cy) / intrinsics.fy)
                        .norm());
  }
  return ZpnFit(zetas, radii);
}

std::vector<Sample> SampleImage(const Intrinsics& intrinsics,
                                const RayToIcrs& to_icrs,
                                const WcsSolution& wcs,
                                const WcsFitOptions& options,
                                bool midpoints) {
  std::vector<Eigen::Vector2d> uv_rel;
  std::vector<Eigen::Vector2d> radec_deg;
  for (const Eigen::Vector2d& uv : UsablePixels(intrinsics, options, midpoints)) {
    const Eigen::Vector3d ray_in_cam = intrinsics.CamFromImg(uv);
    if (!ray_in_cam.allFinite()) continue;
    const RaDec radec = to_icrs(ray_in_cam);
    if (!std::isfinite(radec.ra_rad) || !std::isfinite(radec.dec_rad)) continue;
    uv_rel.push_back(uv - Eigen::Vector2d(wcs.crpix1 - 1.0, wcs.crpix2 - 1.0));
    radec_deg.push_back({radec.ra_rad * kRadToDeg, radec.dec_rad * kRadToDeg});
  }
  const std::vector<Eigen::Vector2d> xy = calibrate_internal::ProjectIntermediate(
      wcs.projection, wcs.crval_ra_deg, wcs.crval_dec_deg, radec_deg, wcs.pv2);
  std::vector<Sample> samples;
  for (size_t i = 0; i < xy.size(); ++i) {
    if (xy[i].allFinite()) samples.push_back({uv_rel[i], xy[i]});
  }
  return samples;
}

// Forward SIP + CD: intermediate world coordinates of a relative pixel.
Eigen::Vector2d Forward(const WcsSolution& wcs, const Eigen::Vector2d& uv) {
  Eigen::Vector2d corrected = uv;
  if (wcs.sip_order > 0) {
    corrected += Eigen::Vector2d(Polynomial(wcs.sip_a, uv.x(), uv.y()),
                                 Polynomial(wcs.sip_b, uv.x(), uv.y()));
  }
  return wcs.cd_deg * corrected;
}

// Largest and RMS forward residual (pixels, through CD^-1) over samples.
std::pair<double, double> ForwardResiduals(const WcsSolution& wcs,
                                           const std::vector<Sample>& samples) {
  const Eigen::Matrix2d cd_inverse = wcs.cd_deg.inverse();
  double worst = 0, sum = 0;
  for (const auto& s : samples) {
    const double px = (cd_inverse * (Forward(wcs, s.uv_rel) - s.xy_deg)).norm();
    worst = std::max(worst, px);
    sum += px * px;
  }
  return {worst, std::sqrt(sum / samples.size())};
}

// Fits CD and A, B of the given order (1 = CD only).
void FitForward(const std::vector<Sample>& samples, int order, double scale, WcsSolution* wcs) {
  const auto terms = Terms(1, order);
  std::vector<Eigen::Vector2d> inputs;
  Eigen::MatrixXd targets(samples.size(), 2);
  for (size_t i = 0; i < samples.size(); ++i) {
    inputs.push_back(samples[i].uv_rel);
    targets.row(i) = samples[i].xy_deg.transpose();
  }
  const Eigen::MatrixXd c = FitPolynomial(inputs, targets, terms, scale);
  // terms[0] = (1, 0), terms[1] = (0, 1): x = CD11 u + CD12 v + ..., y = CD21 u + CD22 v + ...
  wcs->cd_deg << c(0, 0), c(1, 0), c(0, 1), c(1, 1);
  const Eigen::Matrix2d cd_inverse = wcs->cd_deg.inverse();
  wcs->sip_order = order >= 2 ? order : 0;
  wcs->sip_a = Eigen::MatrixXd::Zero(order + 1, order + 1);
  wcs->sip_b = Eigen::MatrixXd::Zero(order + 1, order + 1);
  for (size_t t = 2; t < terms.size(); ++t) {
    const Eigen::Vector2d ab = cd_inverse * c.row(t).transpose();
    wcs->sip_a(terms[t].first, terms[t].second) = ab.x();
    wcs->sip_b(terms[t].first, terms[t].second) = ab.y();
  }
}

// Fits AP, BP of the given order; returns the largest inverse residual over `checks`.
double FitInverse(const std::vector<Sample>& samples,
                  const std::vector<Sample>& checks,
                  int order,
                  double scale,
                  WcsSolution* wcs) {
  const Eigen::Matrix2d cd_inverse = wcs->cd_deg.inverse();
  const auto terms = Terms(1, order);
  std::vector<Eigen::Vector2d> inputs;
  Eigen::MatrixXd targets(samples.size(), 2);
  for (size_t i = 0; i < samples.size(); ++i) {
    inputs.push_back(cd_inverse * samples[i].xy_deg);  // SIP's U, V
    targets.row(i) = (samples[i].uv_rel - inputs.back()).transpose();
  }
  const Eigen::MatrixXd c = FitPolynomial(inputs, targets, terms, scale);
  wcs->sip_inverse_order = order;
  wcs->sip_ap = Eigen::MatrixXd::Zero(order + 1, order + 1);
  wcs->sip_bp = Eigen::MatrixXd::Zero(order + 1, order + 1);
  for (size_t t = 0; t < terms.size(); ++t) {
    wcs->sip_ap(terms[t].first, terms[t].second) = c(t, 0);
    wcs->sip_bp(terms[t].first, terms[t].second) = c(t, 1);
  }
  double worst = 0;
  for (const auto* set : {&samples, &checks}) {
    for (const auto& s : *set) {
      const Eigen::Vector2d big_uv = cd_inverse * s.xy_deg;
      const Eigen::Vector2d uv =
          big_uv + Eigen::Vector2d(Polynomial(wcs->sip_ap, big_uv.x(), big_uv.y()),
                                   Polynomial(wcs->sip_bp, big_uv.x(), big_uv.y()));
      worst = std::max(worst, (uv - s.uv_rel).norm());
    }
  }
  return worst;
}

}  // namespace

std::string WcsProjectionCode(Projection projection) {
  switch (projection) {
    case Projection::kEquidistant: return "ARC";
    case Projection::kEquisolid: return "ZEA";
    case Projection::kStereographic: return "STG";
    case Projection::kOrthographic: return "SIN";
    case Projection::kPerspective: break;
  }
  return "TAN";
}

void WcsFitOptions::Check() const {
  SKYREG_REQUIRE(grid_u >= 5 && grid_v >= 5,
                 "WcsFitOptions.grid_u/grid_v must be >= 5, got " << grid_u << " x " << grid_v);
  SKYREG_REQUIRE(max_residual_px > 0,
                 "WcsFitOptions.max_residual_px must be > 0, got " << max_residual_px);
  SKYREG_REQUIRE(max_sip_order >= 1 && max_sip_order <= 9,
                 "WcsFitOptions.max_sip_order must be in [1, 9], got " << max_sip_order);
  SKYREG_REQUIRE(max_inverse_order >= 1 && max_inverse_order <= 9,
                 "WcsFitOptions.max_inverse_order must be in [1, 9], got " << max_inverse_order);
  SKYREG_REQUIRE(min_elevation_deg >= -90 && min_elevation_deg < 90,
                 "WcsFitOptions.min_elevation_deg must be in [-90, 90), got " << min_elevation_deg);
}

namespace {

// The fit behind both public entry points: `to_icrs` maps camera rays to the sky.
WcsSolution FitTanSipOfRays(const Intrinsics& intrinsics,
                            const RayToIcrs& to_icrs,
                            const RayToIcrs& reference_to_icrs,
                            const std::optional<UtcTime>& time,
                            const WcsFitOptions& options);

}  // namespace

WcsSolution FitTanSip(const Intrinsics& intrinsics,
                      const Eigen::Quaterniond& cam_from_enu,
                      const ObservedFrame& frame,
                      const WcsFitOptions& options) {
  const SkyDirection sky = SkyDirection::Horizontal(cam_from_enu, frame);
  const double min_el_rad = options.min_elevation_deg * kDegToRad;
  auto to_icrs = [&](const Eigen::Vector3d& ray_in_cam) { return sky.IcrsOfRay(ray_in_cam, min_el_rad); };
  auto reference_to_icrs = [&](const Eigen::Vector3d& ray_in_cam) { return sky.IcrsOfRay(ray_in_cam); };
  return FitTanSipOfRays(intrinsics, to_icrs, reference_to_icrs, frame.time(), options);
}

WcsSolution FitTanSipIcrs(const Intrinsics& intrinsics,
                          const Eigen::Quaterniond& cam_from_icrs,
                          const std::optional<UtcTime>& time,
                          const WcsFitOptions& options,
                          const PlaneCorrection& plane_correction) {
  const SkyDirection sky = SkyDirection::SkyFrame(cam_from_icrs, plane_correction);
  // A correction with refraction knows its zenith, and so the horizon below which FitTanSip
  // drops the rays as it does a horizontal solution's (below it, ground and a refraction that is
  // not physical: a blind diagonal fisheye's ZPN-SIP fitted them and missed the sky by 0.125 px).
  const double min_el_rad = plane_correction.HasRefraction() ? options.min_elevation_deg * kDegToRad
                                                             : -std::numeric_limits<double>::infinity();
  auto to_icrs = [&](const Eigen::Vector3d& ray_in_cam) { return sky.IcrsOfRay(ray_in_cam, min_el_rad); };
  auto reference_to_icrs = [&](const Eigen::Vector3d& ray_in_cam) { return sky.IcrsOfRay(ray_in_cam); };
  return FitTanSipOfRays(intrinsics, to_icrs, reference_to_icrs, time, options);
}

namespace {

// The fit in projection `base.projection` (the linear part, SIP, inverse; see the header
// comment): `base` carries CRPIX, CRVAL and the time. *n_checks: the points not fitted.
WcsSolution FitInProjection(const Intrinsics& intrinsics,
                            const RayToIcrs& to_icrs,
                            const WcsSolution& base,
                            const WcsFitOptions& options,
                            size_t* n_checks) {
  WcsSolution wcs = base;
  const std::vector<Sample> samples = SampleImage(intrinsics, to_icrs, wcs, options, false);
  const std::vector<Sample> checks = SampleImage(intrinsics, to_icrs, wcs, options, true);
  SKYREG_REQUIRE(
      samples.size() >= 20,
      "FitTanSip: only " << samples.size() << " image pixels map to the sky (need >= 20)");
  wcs.n_samples = static_cast<int>(samples.size());
  const double scale = intrinsics.image_circle_px > 0
                           ? intrinsics.image_circle_px
                           : 0.5 * std::max(intrinsics.width, intrinsics.height);

  // Forward order: the smallest meeting the tolerance on the grid and the midpoints.
  WcsSolution best;
  double best_worst = std::numeric_limits<double>::infinity();
  for (int order = 1; order <= options.max_sip_order; ++order) {
    WcsSolution trial = wcs;
    FitForward(samples, order, scale, &trial);
    const auto [grid_max, grid_rms] = ForwardResiduals(trial, samples);
    const auto [check_max, check_rms] =
        checks.empty() ? std::pair<double, double>(0, 0) : ForwardResiduals(trial, checks);
    trial.max_residual_px = grid_max;
    trial.rms_residual_px = grid_rms;
    trial.check_max_residual_px = check_max;
    trial.check_rms_residual_px = check_rms;
    const double worst = std::max(grid_max, check_max);
    if (worst < best_worst) {
      best = trial;
      best_worst = worst;
    }
    if (worst < options.max_residual_px) break;
  }
  wcs = best;
  wcs.meets_tolerance = best_worst < options.max_residual_px;

  // Inverse order: from the forward order up, the smallest meeting the tolerance.
  if (wcs.sip_order > 0) {
    WcsSolution best_inverse = wcs;
    double best_inverse_worst = std::numeric_limits<double>::infinity();
    for (int order = wcs.sip_order; order <= std::max(options.max_inverse_order, wcs.sip_order);
         ++order) {
      WcsSolution trial = wcs;
      const double worst = FitInverse(samples, checks, order, scale, &trial);
      if (worst < best_inverse_worst) {
        best_inverse = trial;
        best_inverse_worst = worst;
      }
      if (worst < options.max_residual_px) break;
    }
    wcs = best_inverse;
    wcs.inverse_max_residual_px = best_inverse_worst;
    wcs.meets_tolerance = wcs.meets_tolerance && best_inverse_worst < options.max_residual_px;
  }
  *n_checks = checks.size();
  return wcs;
}

WcsSolution FitTanSipOfRays(const Intrinsics& intrinsics,
                            const RayToIcrs& to_icrs,
                            const RayToIcrs& reference_to_icrs,
                            const std::optional<UtcTime>& time,
                            const WcsFitOptions& options) {
  options.Check();
  intrinsics.Check();
  WcsSolution wcs;
  wcs.width = intrinsics.width;
  wcs.height = intrinsics.height;
  wcs.projection = WcsProjectionCode(intrinsics.projection);
  // FITS pixels are 1-based: the principal point (0-based cx, cy) is FITS (cx + 1, cy + 1),
  // the image centre ((width - 1) / 2, (height - 1) / 2) FITS ((width + 1) / 2, (height + 1) / 2).
  const Eigen::Vector2d reference = options.reference_at_centre
                                        ? Eigen::Vector2d(0.5 * (intrinsics.width - 1), 0.5 * (intrinsics.height - 1))
                                        : Eigen::Vector2d(intrinsics.cx, intrinsics.cy);
  wcs.crpix1 = reference.x() + 1.0;
  wcs.crpix2 = reference.y() + 1.0;
  const Eigen::Vector3d reference_ray = options.reference_at_centre
                                            ? Eigen::Vector3d(intrinsics.CamFromImg(reference))
                                            : Eigen::Vector3d(Eigen::Vector3d::UnitZ());
  SKYREG_REQUIRE(reference_ray.allFinite(), "FitTanSip: the model has no ray at the reference pixel");
  const RaDec crval = reference_to_icrs(reference_ray);
  wcs.crval_ra_deg = crval.ra_rad * kRadToDeg;
  wcs.crval_dec_deg = crval.dec_rad * kRadToDeg;
  if (time) {
    wcs.mjd_obs = (time->jd1_utc - 2400000.5) + time->jd2_utc;
    wcs.date_obs = FormatIsoUtc(*time, 3);
    if (!wcs.date_obs.empty() && wcs.date_obs.back() == 'Z') wcs.date_obs.pop_back();
  }

  size_t n_checks = 0;
  WcsSolution chosen = FitInProjection(intrinsics, to_icrs, wcs, options, &n_checks);
  // A perspective lens that TAN-SIP cannot hold (a wide, strongly barrel-distorted lens, as a
  // meteor camera's): its pixels follow the off-axis angle more nearly as a zenithal
  // equal-area or equidistant projection does, so those are tried too and the one that
  // reproduces the model best is kept. Lenses TAN-SIP holds keep TAN.
  std::vector<std::pair<std::string, std::vector<double>>> candidates;  // projection, PV2
  if (!chosen.meets_tolerance && chosen.projection == "TAN") {
    candidates = {{"ZEA", {}}, {"ARC", {}}};
  }
  // Any lens SIP of order 9 cannot hold in its own projection: the zenithal polynomial of the
  // lens's radial map, and of the sky's (ZpnOfLens, ZpnOfSky), when the reference pixel is the
  // principal point (ZPN is radial about CRVAL, which must then be the optical axis).
  if (!chosen.meets_tolerance && !options.reference_at_centre) {
    for (std::vector<double> pv2 :
         {ZpnOfLens(intrinsics, options), ZpnOfSky(intrinsics, to_icrs, crval, options)}) {
      if (!pv2.empty()) candidates.push_back({"ZPN", std::move(pv2)});
    }
  }
  for (const auto& [code, pv2] : candidates) {
    WcsSolution trial_base = wcs;
    trial_base.projection = code;
    trial_base.pv2 = pv2;
    size_t trial_checks = 0;
    WcsSolution trial = FitInProjection(intrinsics, to_icrs, trial_base, options, &trial_checks);
    auto worst = [](const WcsSolution& w) {
      return std::max({w.max_residual_px, w.check_max_residual_px, w.inverse_max_residual_px});
    };
    if (worst(trial) < worst(chosen)) {
      chosen = std::move(trial);
      n_checks = trial_checks;
    }
  }
  wcs = std::move(chosen);
  std::ostringstream message;
  message.precision(3);
  message << wcs.projection
          << (wcs.sip_order > 0 ? "-SIP order " + std::to_string(wcs.sip_order) : "")
          << " (inverse " << wcs.sip_inverse_order << ") vs the camera model over "
          << (intrinsics.image_circle_px > 0 ? "the image circle" : "the frame") << ": "
          << wcs.n_samples << " fitted points max " << wcs.max_residual_px << " px rms "
          << wcs.rms_residual_px << " px; " << n_checks << " points not fitted max "
          << wcs.check_max_residual_px << " px rms " << wcs.check_rms_residual_px
          << " px; inverse max " << wcs.inverse_max_residual_px << " px";
  if (!wcs.meets_tolerance) {
    message << "; above the " << options.max_residual_px << " px tolerance at the highest order";
  }
  wcs.message = message.str();
  return wcs;
}

}  // namespace

std::vector<std::pair<std::string, Eigen::Vector2d>> CentreAndCornerPixels(int width, int height) {
  const double u1 = width - 1.0, v1 = height - 1.0;
  return {{"centre", Eigen::Vector2d(0.5 * u1, 0.5 * v1)},
          {"top-left", Eigen::Vector2d(0, 0)},
          {"top-right", Eigen::Vector2d(u1, 0)},
          {"bottom-left", Eigen::Vector2d(0, v1)},
          {"bottom-right", Eigen::Vector2d(u1, v1)}};
}

std::vector<PixelSigma> PredictedPixelSigmas(
    const CalibrationResult& calibration,
    const std::vector<std::pair<std::string, Eigen::Vector2d>>& points) {
  const Eigen::MatrixXd& cov = calibration.covariance;
  const std::vector<std::string>& names = calibration.covariance_names;
  const int n = static_cast<int>(names.size());
  if (!calibration.summary.covariance_ok || n == 0 || cov.rows() != n || cov.cols() != n) return {};
  const Intrinsics& k0 = calibration.intrinsics;
  const bool has_fy = std::find(names.begin(), names.end(), "fy_px") != names.end();
  // The model with parameter i moved by delta: the world direction `dir_in_cam` (fixed) seen
  // through it. Rotation: q' = exp(rot) q, so a fixed world vector's camera coordinates are
  // rotated by exp(rot).
  auto project = [&](const Eigen::Vector3d& dir_in_cam, int i, double delta) {
    Intrinsics k = k0;
    Eigen::Vector3d d = dir_in_cam;
    if (i >= 0) {
      const std::string& name = names[i];
      if (name == "rot_x_rad" || name == "rot_y_rad" || name == "rot_z_rad") {
        Eigen::Vector3d rot = Eigen::Vector3d::Zero();
        rot(name[4] - 'x') = delta;
        d = Eigen::AngleAxisd(rot.norm(), rot.normalized()) * d;
      } else if (name == "fx_px") {
        k.fx += delta;
        if (!has_fy) k.fy = k0.fy * k.fx / k0.fx;  // a single focal length keeps the aspect
      } else if (name == "fy_px") {
        k.fy += delta;
      } else if (name == "cx_px") {
        k.cx += delta;
      } else if (name == "cy_px") {
        k.cy += delta;
      } else if (name == "k1") {
        k.k1 += delta;
      } else if (name == "k2") {
        k.k2 += delta;
      } else if (name == "k3") {
        k.k3 += delta;
      } else if (name == "p1") {
        k.p1 += delta;
      } else if (name == "p2") {
        k.p2 += delta;
      }
    }
    return k.ImgFromCam(d);
  };
  std::vector<PixelSigma> out;
  for (const auto& [where, uv] : points) {
    const Eigen::Vector3d dir = k0.CamFromImg(uv);
    if (!dir.allFinite()) return {};
    Eigen::MatrixXd jacobian(2, n);
    for (int i = 0; i < n; ++i) {
      // Fixed steps (not scaled by the sigma, so the result depends on the model alone): the
      // model moves by ~1e-3 px at a 1000 px radius, deep in its linear regime and far above
      // the rounding of the projection (~1e-12 px).
      const std::string& name = names[i];
      const double h = name.rfind("rot_", 0) == 0                        ? 1e-7
                       : name == "k1" || name == "k2" || name == "k3"      ? 1e-6
                       : name == "p1" || name == "p2"                      ? 1e-7
                                                                           : 1e-3;  // px
      const Eigen::Vector2d plus = project(dir, i, h), minus = project(dir, i, -h);
      if (!plus.allFinite() || !minus.allFinite()) return {};
      jacobian.col(i) = (plus - minus) / (2 * h);
    }
    PixelSigma p;
    p.where = where;
    p.uv_px = uv;
    // J C J^T summed in a fixed order by plain loops: Eigen's matrix product may split the sum
    // differently with the threads available, and a solution must not depend on that in its
    // last bits (a resumed batch compares its lines with a fresh run's).
    for (int a = 0; a < 2; ++a) {
      for (int b = 0; b < 2; ++b) {
        double sum = 0;
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j < n; ++j) sum += jacobian(a, i) * cov(i, j) * jacobian(b, j);
        }
        p.covariance_px2(a, b) = sum;
      }
    }
    p.sigma_u_px = std::sqrt(std::max(p.covariance_px2(0, 0), 0.0));
    p.sigma_v_px = std::sqrt(std::max(p.covariance_px2(1, 1), 0.0));
    p.sigma_px = std::sqrt(std::max(p.covariance_px2.trace(), 0.0));
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace skyreg
