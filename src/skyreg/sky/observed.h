// skyreg/sky/observed.h: the sky model. Where a catalogue star is seen from a site at a time.
//
// MODULE CONTRACT (sky/)
// What: catalogue place (ICRS, catalogue epoch, proper motion, parallax) -> observed azimuth and
//   elevation for one site, instant, weather and Earth orientation, and back; apparent RA/Dec;
//   the rigid ICRS -> ENU rotation of a frame. All astronomy is ERFA's (IAU 2006/2000A
//   precession-nutation, CIO-based, eraEpv00 Earth ephemeris); the SOFA/ERFA "astrometry
//   context" is built once per frame (eraApco13) and the per-star functions (eraAtciq,
//   eraAtioq, eraAtoiq, eraAticq) run per star.
// Frames:
//   ICRS        catalogue frame (Hipparcos/Tycho-2/Gaia realisations count as ICRS). A Star's
//               ra/dec is its barycentric ICRS place at Star::epoch_jyear.
//   astrometric ICRS direction of the star from the observer at the observation epoch: space
//               motion and parallax applied, no aberration or light deflection. This is what a
//               WCS written by skyreg maps pixels to, and what ObservedToIcrs() returns.
//   CIRS        topocentric Celestial Intermediate Reference System: astrometric + light
//               deflection by the Sun + aberration (annual AND diurnal: eraApco13 puts the
//               site's velocity in the observer velocity) + bias-precession-nutation. RA is
//               counted from the CIO.
//   apparent    the same topocentric direction with RA from the true equinox of date
//               (ra_apparent = ra_cirs - equation of the origins): "geocentric apparent" in
//               the classical sense except that it is topocentric (diurnal aberration, site
//               parallax included; they are < 0.32 arcsec).
//   observed    topocentric horizontal coordinates: azimuth from north through east, elevation
//               above the geodetic horizon (WGS84 normal), with polar motion and, when
//               Weather::pressure_hpa > 0, refraction. Directions in ENU per
//               docs/CONVENTIONS.md: (sin A cos h, cos A cos h, sin h).
// Time scales: see sky/time.h. The frame takes UTC; TT for the models, UT1 = UTC + dUT1 for the
//   Earth rotation angle.
// Units: radians inside (names carry _rad), proper motion mas/yr with RA motion multiplied by
//   cos(dec) (as catalogues give it), parallax mas (<= 0 is treated as unknown, i.e. none),
//   radial velocity km/s (used only with a parallax), site height metres
//   above the WGS84 ellipsoid, pressure hPa, temperature deg C, relative humidity 0..1,
//   wavelength micrometres.
// Refraction: ERFA's eraRefco constants A, B of the model dz = A tan z + B tan^3 z (z the
//   observed zenith distance; eraAtioq applies it from the unrefracted side with one
//   Newton-Raphson step), from the local pressure, temperature, humidity and effective
//   wavelength: refractivity of moist air at the observer, Stone's beta, Green's (Spherical
//   Astronomy, 1985) A and B; the optical/IR formula for wavelengths <= 100 um, radio above.
//   ERFA's stated accuracy, given good weather data: within 0.05 arcsec (optical) for zenith
//   distance < 70 deg, better than 30 arcsec at 85 deg, better than 20 arcmin at the horizon.
//   Below about 2.9 deg elevation (sin h < 0.05) eraAtioq freezes the correction near its value
//   there, so refracted places below ~ +3 deg elevation (and anything below the horizon) are
//   continuous but not physically meaningful. ObservedToIcrs() refines eraAtoiq's one-step
//   refraction inverse against eraAtioq, so forward and inverse agree to < 1 microarcsecond
//   with or without refraction (eraAtoiq alone: a few mas at 75 deg zenith distance).
// Accuracy: against astropy 5.2 (same dUT1 and polar motion) sky_astropy_test.cc measures at
//   most 1.2 mas (RMS 0.1 mas) over 1200 random cases with and without refraction; the largest
//   differences are stars without parallax and with ~0.5"/yr proper motion over ~35 years,
//   where eraPmsafe (astropy's path) invents a distance and skyreg keeps linear motion on the
//   sphere after J2000.0. The absolute accuracy is limited by the dUT1 / polar motion given
//   (defaults 0: up to ~13 arcsec from dUT1, ~0.5 arcsec from polar motion) and, with
//   refraction, by the weather data.
// Dates: 1800..9999 (sky/time.h). Before 1960 the time is UT and TT = UT + 32.184 s (ERFA's
//   pre-UTC convention), a < 1 mas approximation measured against astropy with the true Delta T
//   (sky_astropy_test.cc); proper motion and parallax are applied from the catalogue epoch to the
//   observation's own date (eraApco13's epoch), so a 1910 plate sees Barnard's star 15 arcmin
//   from its J2000 place. warnings() says which approximation applies.
// Failure: invalid site / weather / Earth orientation / dates throw InputError naming the field.
//   Per-star functions never throw on finite input.
// Thread safety: an ObservedFrame is immutable after construction; const methods are safe to
//   call from several threads, and copies share the context.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "skyreg/catalog/star.h"
#include "skyreg/sky/time.h"

namespace skyreg {

// Observing site. Longitude east-positive, geodetic latitude (WGS84), height above ellipsoid.
struct Site {
  double lon_rad = 0;   // east-positive longitude, radians
  double lat_rad = 0;   // geodetic latitude, radians, [-pi/2, pi/2]
  double height_m = 0;  // height above the WGS84 ellipsoid, metres
  void Check() const;   // throws InputError on non-finite or out-of-range values
};

// Local weather at the site, for refraction. pressure_hpa = 0 turns refraction off.
struct Weather {
  double pressure_hpa = 0;         // local (not sea-level) pressure, hPa; 0 = no refraction
  double temperature_c = 10;       // ambient temperature, deg C
  double relative_humidity = 0.5;  // 0..1
  double wavelength_um = 0.55;     // effective wavelength, micrometres (0.55 = V band)
  bool RefractionOn() const { return pressure_hpa > 0; }
  void Check() const;  // throws InputError on values outside ERFA's sensible ranges
};

// The weather to assume at a site nobody measured: the ICAO standard atmosphere (ISO 2533) at
// the site's height, pressure 1013.25 hPa (1 - 2.25577e-5 h)^5.25588 and temperature
// 15 C - 6.5 K/km h (the troposphere's lapse rate; h the geopotential height of the site's
// geometric height, clamped to [-500, 11000] m),
// relative humidity 0.5, V band. Real weather departs from it by a few per cent in pressure
// and +-15 K in temperature: refraction from it is right to about kStandardAtmosphereSigma of
// its size (a fit of the refraction scale, calibrate/camera_fit.h, takes it as the prior).
Weather StandardAtmosphere(double height_m);
// The 1-sigma fractional error of refraction computed from StandardAtmosphere instead of the
// real weather: sqrt(3 %^2 (pressure) + 5 %^2 (temperature, 15 K of 288 K)) ~ 6 %.
inline constexpr double kStandardAtmosphereSigma = 0.06;

// ERFA's refraction constants (eraRefco) of a weather: the A and B, radians, of the model
// dz = A tan z + B tan^3 z that eraAtioq applies (a weather with pressure 0 gives 0, 0). A
// sky-frame solve (no site) scales StandardAtmosphere(0)'s about a zenith it fits
// (camera/plane_correction.h).
void RefractionConstants(const Weather& weather, double* a_rad, double* b_rad);

// IERS Earth orientation parameters for the instant (Bulletin A/B). Defaults: none known.
struct EarthOrientation {
  double dut1_s = 0;  // UT1 - UTC, seconds (|dut1| < 0.9 s)
  double xp_rad = 0;  // polar motion x, radians (IERS gives arcsec; typically < 0.5 arcsec)
  double yp_rad = 0;  // polar motion y, radians
  void Check() const;
};

// Observed horizontal direction. Azimuth from north through east, [0, 2 pi); elevation.
struct AzEl {
  double az_rad = 0;
  double el_rad = 0;
};

// An equatorial direction (which frame is said where it is returned).
struct RaDec {
  double ra_rad = 0;   // [0, 2 pi)
  double dec_rad = 0;  // [-pi/2, pi/2]
};

// ENU unit vector of (azimuth, elevation): (sin A cos h, cos A cos h, sin h) (CONVENTIONS.md).
Eigen::Vector3d EnuFromAzEl(double az_rad, double el_rad);
inline Eigen::Vector3d EnuFromAzEl(const AzEl& az_el) {
  return EnuFromAzEl(az_el.az_rad, az_el.el_rad);
}
// Inverse of EnuFromAzEl for any non-zero vector (azimuth 0 at the zenith/nadir).
AzEl AzElFromEnu(const Eigen::Vector3d& dir_in_enu);

// ICRS unit vector of (ra, dec) and back.
Eigen::Vector3d IcrsFromRaDec(double ra_rad, double dec_rad);
RaDec RaDecFromIcrs(const Eigen::Vector3d& dir_in_icrs);

// The star's catalogue place carried to another catalogue epoch by rigorous space motion
// (eraPmsafe: straight-line motion, proper motion, parallax, radial velocity, light time).
// Precompute PropagateStar(star, 2000.0) for a catalogue at another epoch (Hipparcos 1991.25)
// to make ObservedFrame::IcrsToObserved take its fast path.
Star PropagateStar(const Star& star, double epoch_jyear);

// Best rigid rotation from ICRS unit vectors to observed ENU unit vectors near one direction.
struct LocalRotation {
  Eigen::Matrix3d enu_from_icrs = Eigen::Matrix3d::Identity();
  double rms_residual_rad = 0;  // RMS angle between rotated ICRS and observed, over the samples
  double max_residual_rad = 0;  // largest such angle
};

// Everything star-independent for one site, instant, weather and Earth orientation.
class ObservedFrame {
 public:
  ObservedFrame(const Site& site,
                const UtcTime& time,
                const Weather& weather = {},
                const EarthOrientation& earth_orientation = {});

  // Observed az/el of a catalogue star: space motion and parallax from Star::epoch_jyear to
  // the observation (stars at epoch 2000.0 go straight to eraAtciq, others through
  // eraPmsafe to J2000.0 first), then light deflection, aberration, precession-nutation,
  // Earth rotation, polar motion, refraction.
  AzEl IcrsToObserved(const Star& star) const;
  // Observed az/el of a fixed astrometric ICRS direction (no proper motion, no parallax).
  AzEl IcrsToObserved(double ra_rad, double dec_rad) const;
  // Many stars: out[i] = IcrsToObserved(stars[i]).
  std::vector<AzEl> IcrsToObserved(std::span<const Star> stars) const;
  // ENU unit vector of the observed place of the star.
  Eigen::Vector3d ObservedDirInEnu(const Star& star) const;

  // Astrometric ICRS RA/Dec at the observation epoch of an observed az/el (refraction removed
  // when the frame has it): eraAtoiq then eraAticq. Inverse of IcrsToObserved(ra, dec).
  RaDec ObservedToIcrs(double az_rad, double el_rad) const;

  // Topocentric CIRS RA/Dec (RA from the CIO) of the star.
  RaDec IcrsToCirs(const Star& star) const;
  // Topocentric apparent RA/Dec, RA from the true equinox of date: CIRS RA minus the equation
  // of the origins.
  RaDec IcrsToApparent(const Star& star) const;

  // Rigid rotation taking ICRS unit vectors to ENU for this frame: ENU_from_CIRS (Earth rotation
  // angle, polar motion, TIO locator, site longitude/latitude; evaluated with ERFA's own
  // eraAtioq with refraction switched off) times the CIO-based bias-precession-nutation matrix
  // (eraApco13's). It deliberately leaves out every direction-dependent term: annual
  // aberration (up to 20.5 arcsec), diurnal aberration (< 0.32 arcsec), light deflection
  // (4 mas at 90 deg from the Sun, 1.75 arcsec at the limb), parallax and refraction. So
  // EnuFromIcrsRotation() * IcrsFromRaDec(ra, dec) differs from the observed direction by up
  // to ~20.5 arcsec (plus refraction when on). For the best rotation over a field, use
  // EnuFromIcrsRotationNear().
  Eigen::Matrix3d EnuFromIcrsRotation() const;

  // Best rigid rotation (least squares over a pattern of 17 directions: the centre and two
  // rings at radius_rad/2 and radius_rad) from astrometric ICRS directions around
  // (ra_rad, dec_rad) to their full observed ENU directions, including aberration, deflection
  // and, when the frame has it, refraction at that part of the sky (Kabsch/Wahba solution,
  // SVD). The residuals report what a rigid rotation cannot absorb: differential aberration
  // (~20.5" x field radius in radians) and differential refraction. A radius beyond 90 deg (a
  // fisheye's field) is fitted over the hemisphere around the centre; radius_rad must be > 0.
  LocalRotation EnuFromIcrsRotationNear(double ra_rad, double dec_rad, double radius_rad) const;

  const Site& site() const { return site_; }
  const UtcTime& time() const { return time_; }
  const Weather& weather() const { return weather_; }
  const EarthOrientation& earth_orientation() const { return earth_orientation_; }
  // Julian epoch (TT) of the observation.
  double epoch_jyear() const { return epoch_jyear_; }
  // Refraction constants A and B of dz = A tan z + B tan^3 z (0 when refraction is off).
  double refraction_a_rad() const;
  double refraction_b_rad() const;
  // Equation of the origins (CIO RA minus equinox RA), radians.
  double equation_of_origins_rad() const { return equation_of_origins_rad_; }
  // Approximations in force for this frame, as sentences for the user (empty normally): ERFA's
  // "dubious year" for a date before 1960 (UTC taken as UT, see sky/time.h) or beyond the
  // leap-second table. Library code never prints them; callers show them (solve results, CLI).
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  struct Context;  // holds ERFA's eraASTROM (erfa.h stays inside observed.cc)
  Site site_;
  UtcTime time_;
  Weather weather_;
  EarthOrientation earth_orientation_;
  double epoch_jyear_ = 0;
  double equation_of_origins_rad_ = 0;
  std::vector<std::string> warnings_;
  std::shared_ptr<Context> context_;  // never modified after construction
};

}  // namespace skyreg
