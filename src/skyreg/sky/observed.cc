// ERFA facade for the sky model (see observed.h for the contract).
#include "skyreg/sky/observed.h"

#include <erfa.h>
#include <erfam.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {

// The ERFA per-frame context. ERFA's per-star functions take eraASTROM* (non-const) but only
// read it; nothing writes to a Context after the ObservedFrame constructor.
struct ObservedFrame::Context {
  eraASTROM astrom;                // eraApco13's ICRS <-> observed parameters
  eraASTROM astrom_no_refraction;  // the same with refa = refb = 0 (rigid-rotation helpers)
};

namespace {

constexpr double kJ2000Jyear = 2000.0;
// Stars closer than this to the celestial pole get their RA proper motion from a clamped
// cos(dec); the position itself is still exact.
constexpr double kMinCosDec = 1e-12;

// RA proper motion dRA/dt (rad/yr) from mu_alpha* = dRA/dt cos(dec) in mas/yr.
double RaRateRadPerYear(const Star& star) {
  return star.pmra_masyr * kMasToRad / std::max(std::cos(star.dec_rad), kMinCosDec);
}

// Parallax in arcsec as ERFA takes it; zero or negative (noisy Gaia values) means unknown.
double ParallaxArcsec(const Star& star) {
  return star.parallax_mas > 0 ? star.parallax_mas * 1e-3 : 0.0;
}

// Two-part TDB (~TT) Julian date of a Julian epoch.
void JdFromJulianEpoch(double epoch_jyear, double* jd1, double* jd2) {
  eraEpj2jd(epoch_jyear, jd1, jd2);
}

void StarToCirs(const Star& star, eraASTROM* astrom, double* ri, double* di) {
  if (star.epoch_jyear == kJ2000Jyear) {
    eraAtciq(star.ra_rad,
             star.dec_rad,
             RaRateRadPerYear(star),
             star.pmdec_masyr * kMasToRad,
             ParallaxArcsec(star),
             star.rv_kms,
             astrom,
             ri,
             di);
    return;
  }
  Star at_j2000 = PropagateStar(star, kJ2000Jyear);
  eraAtciq(at_j2000.ra_rad,
           at_j2000.dec_rad,
           RaRateRadPerYear(at_j2000),
           at_j2000.pmdec_masyr * kMasToRad,
           ParallaxArcsec(at_j2000),
           at_j2000.rv_kms,
           astrom,
           ri,
           di);
}

AzEl CirsToObserved(double ri, double di, eraASTROM* astrom) {
  double aob = 0, zob = 0, hob = 0, dob = 0, rob = 0;
  eraAtioq(ri, di, astrom, &aob, &zob, &hob, &dob, &rob);
  return AzEl{aob, 0.5 * kPi - zob};
}

}  // namespace

void Site::Check() const {
  SKYREG_REQUIRE(std::isfinite(lon_rad), "site longitude must be finite");
  SKYREG_REQUIRE(
      std::isfinite(lat_rad) && std::abs(lat_rad) <= 0.5 * kPi,
      "site latitude must be within [-90, 90] deg, got " << lat_rad * kRadToDeg << " deg");
  SKYREG_REQUIRE(std::isfinite(height_m) && height_m >= -12000 && height_m <= 100000,
                 "site height must be within [-12000, 100000] m above the WGS84 ellipsoid, got "
                     << height_m << " m");
}

void Weather::Check() const {
  SKYREG_REQUIRE(
      std::isfinite(pressure_hpa) && pressure_hpa >= 0 && pressure_hpa <= 1500,
      "weather pressure must be within [0, 1500] hPa (0 = no refraction), got " << pressure_hpa);
  SKYREG_REQUIRE(std::isfinite(temperature_c) && temperature_c >= -150 && temperature_c <= 200,
                 "weather temperature must be within [-150, 200] deg C, got " << temperature_c);
  SKYREG_REQUIRE(
      std::isfinite(relative_humidity) && relative_humidity >= 0 && relative_humidity <= 1,
      "weather relative humidity must be a fraction within [0, 1], got " << relative_humidity);
  SKYREG_REQUIRE(std::isfinite(wavelength_um) && wavelength_um >= 0.1 && wavelength_um <= 1e6,
                 "weather wavelength must be within [0.1, 1e6] micrometres, got " << wavelength_um);
}

void EarthOrientation::Check() const {
  SKYREG_REQUIRE(std::isfinite(dut1_s) && std::abs(dut1_s) <= 1.0,
                 "dUT1 = UT1 - UTC must be within +-1 s, got " << dut1_s << " s");
  constexpr double kMaxPolarMotionRad = 10.0 * kArcsecToRad;
  SKYREG_REQUIRE(std::isfinite(xp_rad) && std::abs(xp_rad) <= kMaxPolarMotionRad &&
                     std::isfinite(yp_rad) && std::abs(yp_rad) <= kMaxPolarMotionRad,
                 "polar motion must be within +-10 arcsec, got xp "
                     << xp_rad * kRadToArcsec << ", yp " << yp_rad * kRadToArcsec << " arcsec");
}

Eigen::Vector3d EnuFromAzEl(double az_rad, double el_rad) {
  const double cos_el = std::cos(el_rad);
  return {std::sin(az_rad) * cos_el, std::cos(az_rad) * cos_el, std::sin(el_rad)};
}

AzEl AzElFromEnu(const Eigen::Vector3d& dir_in_enu) {
  const double horizontal = std::hypot(dir_in_enu.x(), dir_in_enu.y());
  AzEl out;
  out.az_rad = horizontal > 0 ? WrapTwoPi(std::atan2(dir_in_enu.x(), dir_in_enu.y())) : 0.0;
  out.el_rad = std::atan2(dir_in_enu.z(), horizontal);
  return out;
}

Eigen::Vector3d IcrsFromRaDec(double ra_rad, double dec_rad) {
  double p[3];
  eraS2c(ra_rad, dec_rad, p);
  return {p[0], p[1], p[2]};
}

RaDec RaDecFromIcrs(const Eigen::Vector3d& dir_in_icrs) {
  double p[3] = {dir_in_icrs.x(), dir_in_icrs.y(), dir_in_icrs.z()};
  RaDec out;
  eraC2s(p, &out.ra_rad, &out.dec_rad);
  out.ra_rad = eraAnp(out.ra_rad);
  return out;
}

Star PropagateStar(const Star& star, double epoch_jyear) {
  SKYREG_REQUIRE(std::isfinite(epoch_jyear) && std::isfinite(star.epoch_jyear),
                 "PropagateStar: epochs must be finite (star " << star.id << ")");
  Star out = star;
  if (epoch_jyear == star.epoch_jyear) return out;
  double ep1a = 0, ep1b = 0, ep2a = 0, ep2b = 0;
  JdFromJulianEpoch(star.epoch_jyear, &ep1a, &ep1b);
  JdFromJulianEpoch(epoch_jyear, &ep2a, &ep2b);
  // Without a parallax a radial velocity has no meaning (no distance): it is left out.
  const bool has_parallax = ParallaxArcsec(star) > 0;
  double ra = 0, dec = 0, pmr = 0, pmd = 0, px_arcsec = 0, rv = 0;
  int status = eraPmsafe(star.ra_rad,
                         star.dec_rad,
                         RaRateRadPerYear(star),
                         star.pmdec_masyr * kMasToRad,
                         ParallaxArcsec(star),
                         has_parallax ? star.rv_kms : 0.0,
                         ep1a,
                         ep1b,
                         ep2a,
                         ep2b,
                         &ra,
                         &dec,
                         &pmr,
                         &pmd,
                         &px_arcsec,
                         &rv);
  // Status > 0 are warnings (distance overridden, excessive velocity, slow
  // convergence); -1 is ERFA's "system error", which only a broken input can cause.
  SKYREG_REQUIRE(status >= 0, "PropagateStar: eraPmsafe failed for star " << star.id);
  out.ra_rad = eraAnp(ra);
  out.dec_rad = dec;
  out.pmra_masyr = pmr * std::cos(dec) / kMasToRad;
  out.pmdec_masyr = pmd / kMasToRad;
  // Without a parallax eraPmsafe substitutes a distance of its own (its Note 6) and derives a
  // radial velocity from it: keep "unknown" as 0 instead.
  out.parallax_mas = has_parallax ? px_arcsec * 1e3 : 0.0;
  out.rv_kms = has_parallax ? rv : star.rv_kms;
  out.epoch_jyear = epoch_jyear;
  return out;
}

ObservedFrame::ObservedFrame(const Site& site,
                             const UtcTime& time,
                             const Weather& weather,
                             const EarthOrientation& earth_orientation)
    : site_(site), time_(time), weather_(weather), earth_orientation_(earth_orientation) {
  site.Check();
  weather.Check();
  earth_orientation.Check();
  auto context = std::make_shared<Context>();
  // eraApco13 with phpa = 0 sets the refraction constants to zero: refraction off.
  int status = eraApco13(time.jd1_utc,
                         time.jd2_utc,
                         earth_orientation.dut1_s,
                         site.lon_rad,
                         site.lat_rad,
                         site.height_m,
                         earth_orientation.xp_rad,
                         earth_orientation.yp_rad,
                         weather.pressure_hpa,
                         weather.temperature_c,
                         weather.relative_humidity,
                         weather.wavelength_um,
                         &context->astrom,
                         &equation_of_origins_rad_);
  // +1 = "dubious year" (before 1960, or beyond the leap-second table's horizon): accepted,
  // and said in warnings() (see time.h).
  SKYREG_REQUIRE(
      status >= 0,
      "observation time " << FormatIsoUtc(time) << " is not an acceptable UTC date (ERFA)");
  context->astrom_no_refraction = context->astrom;
  context->astrom_no_refraction.refa = 0;
  context->astrom_no_refraction.refb = 0;
  context_ = std::move(context);
  epoch_jyear_ = JulianEpochTt(time);
  warnings_ = TimeScaleWarnings(time);
}

void RefractionConstants(const Weather& weather, double* a_rad, double* b_rad) {
  weather.Check();
  *a_rad = 0;
  *b_rad = 0;
  if (!weather.RefractionOn()) return;
  eraRefco(weather.pressure_hpa, weather.temperature_c, weather.relative_humidity, weather.wavelength_um,
           a_rad, b_rad);
}

double ObservedFrame::refraction_a_rad() const { return context_->astrom.refa; }
double ObservedFrame::refraction_b_rad() const { return context_->astrom.refb; }

AzEl ObservedFrame::IcrsToObserved(const Star& star) const {
  double ri = 0, di = 0;
  StarToCirs(star, &context_->astrom, &ri, &di);
  return CirsToObserved(ri, di, &context_->astrom);
}

AzEl ObservedFrame::IcrsToObserved(double ra_rad, double dec_rad) const {
  double ri = 0, di = 0;
  eraAtciqz(ra_rad, dec_rad, &context_->astrom, &ri, &di);
  return CirsToObserved(ri, di, &context_->astrom);
}

std::vector<AzEl> ObservedFrame::IcrsToObserved(std::span<const Star> stars) const {
  std::vector<AzEl> out;
  out.reserve(stars.size());
  for (const Star& star : stars) out.push_back(IcrsToObserved(star));
  return out;
}

Eigen::Vector3d ObservedFrame::ObservedDirInEnu(const Star& star) const {
  return EnuFromAzEl(IcrsToObserved(star));
}

RaDec ObservedFrame::ObservedToIcrs(double az_rad, double el_rad) const {
  eraASTROM* astrom = &context_->astrom;
  double ri = 0, di = 0;
  eraAtoiq("A", WrapTwoPi(az_rad), 0.5 * kPi - el_rad, astrom, &ri, &di);
  if (weather_.RefractionOn()) {
    // eraAtoiq undoes refraction with a one-step approximation that matches eraAtioq only to
    // a few mas at 75 deg zenith distance (0.05" at 85 deg). A few fixed-point steps on the unit
    // sphere, x <- x + g(y) - g(f(x)) with f = eraAtioq and g = eraAtoiq, make this the inverse
    // of IcrsToObserved to well below a microarcsecond.
    const Eigen::Vector3d first_guess = IcrsFromRaDec(ri, di);
    Eigen::Vector3d x = first_guess;
    constexpr int kRefinementSteps = 3;
    for (int step = 0; step < kRefinementSteps; ++step) {
      const RaDec xi = RaDecFromIcrs(x);
      const AzEl forward = CirsToObserved(xi.ra_rad, xi.dec_rad, astrom);
      double r2 = 0, d2 = 0;
      eraAtoiq("A", forward.az_rad, 0.5 * kPi - forward.el_rad, astrom, &r2, &d2);
      x = (x + first_guess - IcrsFromRaDec(r2, d2)).normalized();
    }
    const RaDec refined = RaDecFromIcrs(x);
    ri = refined.ra_rad;
    di = refined.dec_rad;
  }
  RaDec out;
  eraAticq(ri, di, &context_->astrom, &out.ra_rad, &out.dec_rad);
  out.ra_rad = eraAnp(out.ra_rad);
  return out;
}

RaDec ObservedFrame::IcrsToCirs(const Star& star) const {
  RaDec out;
  StarToCirs(star, &context_->astrom, &out.ra_rad, &out.dec_rad);
  out.ra_rad = eraAnp(out.ra_rad);
  return out;
}

RaDec ObservedFrame::IcrsToApparent(const Star& star) const {
  RaDec out = IcrsToCirs(star);
  out.ra_rad = eraAnp(out.ra_rad - equation_of_origins_rad_);
  return out;
}

Eigen::Matrix3d ObservedFrame::EnuFromIcrsRotation() const {
  // ENU_from_CIRS, column by column: the images of the CIRS axes under ERFA's own CIRS ->
  // observed transformation with refraction off (and diurnal aberration already 0 in an
  // eraApco13 context), which is then exactly a rotation.
  eraASTROM* astrom = &context_->astrom_no_refraction;
  Eigen::Matrix3d enu_from_cirs;
  for (int axis = 0; axis < 3; ++axis) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    e[axis] = 1.0;
    RaDec cirs = RaDecFromIcrs(e);
    enu_from_cirs.col(axis) = EnuFromAzEl(CirsToObserved(cirs.ra_rad, cirs.dec_rad, astrom));
  }
  // CIRS_from_ICRS: the CIO-based bias-precession-nutation matrix (ERFA row-major: v' = r v).
  Eigen::Matrix3d cirs_from_icrs;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) cirs_from_icrs(r, c) = context_->astrom.bpn[r][c];
  }
  return enu_from_cirs * cirs_from_icrs;
}

LocalRotation ObservedFrame::EnuFromIcrsRotationNear(double ra_rad,
                                                     double dec_rad,
                                                     double radius_rad) const {
  SKYREG_REQUIRE(std::isfinite(ra_rad) && std::isfinite(dec_rad) && std::abs(dec_rad) <= 0.5 * kPi,
                 "EnuFromIcrsRotationNear: centre must be a valid ra/dec");
  SKYREG_REQUIRE(radius_rad > 0, "EnuFromIcrsRotationNear: radius must be > 0 deg, got "
                                     << radius_rad * kRadToDeg << " deg");
  radius_rad = std::min(radius_rad, 0.5 * kPi);  // at most the hemisphere (header)
  const Eigen::Vector3d centre = IcrsFromRaDec(ra_rad, dec_rad);
  const Eigen::Vector3d east(-std::sin(ra_rad), std::cos(ra_rad), 0.0);
  const Eigen::Vector3d north = centre.cross(east);
  std::vector<Eigen::Vector3d> icrs_dirs = {centre};
  constexpr int kPointsPerRing = 8;
  for (double rho : {0.5 * radius_rad, radius_rad}) {
    for (int k = 0; k < kPointsPerRing; ++k) {
      const double phi = kTwoPi * k / kPointsPerRing;
      icrs_dirs.push_back(std::cos(rho) * centre +
                          std::sin(rho) * (std::cos(phi) * north + std::sin(phi) * east));
    }
  }
  std::vector<Eigen::Vector3d> enu_dirs;
  Eigen::Matrix3d correlation = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& d : icrs_dirs) {
    RaDec rd = RaDecFromIcrs(d);
    enu_dirs.push_back(EnuFromAzEl(IcrsToObserved(rd.ra_rad, rd.dec_rad)));
    correlation += enu_dirs.back() * d.transpose();
  }
  // Kabsch: R = U diag(1, 1, det(U V^T)) V^T maximises sum enu_i . (R icrs_i).
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(correlation, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d fix = Eigen::Matrix3d::Identity();
  fix(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  LocalRotation out;
  out.enu_from_icrs = svd.matrixU() * fix * svd.matrixV().transpose();
  double sum_sq = 0;
  for (size_t i = 0; i < icrs_dirs.size(); ++i) {
    const Eigen::Vector3d rotated = out.enu_from_icrs * icrs_dirs[i];
    const double angle = std::atan2(rotated.cross(enu_dirs[i]).norm(), rotated.dot(enu_dirs[i]));
    sum_sq += angle * angle;
    out.max_residual_rad = std::max(out.max_residual_rad, angle);
  }
  out.rms_residual_rad = std::sqrt(sum_sq / icrs_dirs.size());
  return out;
}

Weather StandardAtmosphere(double height_m) {
  // The standard's formulas are in geopotential height; a site's height is geometric.
  constexpr double kEarthRadiusM = 6356766.0;  // ISO 2533's
  const double z = std::clamp(std::isfinite(height_m) ? height_m : 0.0, -500.0, 11000.0);
  const double h = kEarthRadiusM * z / (kEarthRadiusM + z);
  Weather w;
  w.pressure_hpa = 1013.25 * std::pow(1.0 - 2.25577e-5 * h, 5.25588);
  w.temperature_c = 15.0 - 0.0065 * h;
  w.relative_humidity = 0.5;
  w.wavelength_um = 0.55;
  return w;
}

}  // namespace skyreg
