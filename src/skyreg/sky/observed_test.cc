#include "skyreg/sky/observed.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "skyreg/util/error.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

Site Beijing() { return Site{116.4075 * kDegToRad, 39.904 * kDegToRad, 0.0}; }

Star Alnilam() {
  Star s;
  s.id = "HIP 26311";
  s.ra_rad = 84.05338894 * kDegToRad;
  s.dec_rad = -1.20191914 * kDegToRad;
  s.epoch_jyear = 1991.25;  // Hipparcos positions are at J1991.25
  s.pmra_masyr = 1.44;
  s.pmdec_masyr = -0.78;
  s.parallax_mas = 1.65;
  return s;
}

TEST(EnuFromAzEl, FollowsConventions) {
  // CONVENTIONS.md: ENU, azimuth from north through east, (sin A cos h, cos A cos h, sin h).
  EXPECT_TRUE(EnuFromAzEl(0, 0).isApprox(Eigen::Vector3d(0, 1, 0)));          // north
  EXPECT_TRUE(EnuFromAzEl(0.5 * kPi, 0).isApprox(Eigen::Vector3d(1, 0, 0)));  // east
  EXPECT_NEAR((EnuFromAzEl(1.0, 0.5 * kPi) - Eigen::Vector3d(0, 0, 1)).norm(), 0, 1e-15);
  const Eigen::Vector3d d = EnuFromAzEl(200 * kDegToRad, 30 * kDegToRad);
  AzEl back = AzElFromEnu(3.0 * d);  // any length
  EXPECT_NEAR(back.az_rad, 200 * kDegToRad, 1e-14);
  EXPECT_NEAR(back.el_rad, 30 * kDegToRad, 1e-14);
}

TEST(PropagateStar, MatchesLinearProperMotionForASlowStar) {
  // Alnilam over 8.75 yr moves 12.6 mas in RA*cos(dec) and -6.8 mas in Dec; second-order
  // (curvature, perspective) terms are below 1 microarcsecond, so the linear hand value is exact
  // to the 1e-3 mas tolerance.
  Star s = Alnilam();
  Star j2000 = PropagateStar(s, 2000.0);
  const double years = 8.75;
  EXPECT_NEAR((j2000.ra_rad - s.ra_rad) * std::cos(s.dec_rad) * kRadToMas, 1.44 * years, 1e-3);
  EXPECT_NEAR((j2000.dec_rad - s.dec_rad) * kRadToMas, -0.78 * years, 1e-3);
  EXPECT_EQ(j2000.epoch_jyear, 2000.0);
  Star back = PropagateStar(j2000, 1991.25);
  EXPECT_NEAR((back.ra_rad - s.ra_rad) * kRadToMas, 0, 1e-6);
  EXPECT_NEAR((back.dec_rad - s.dec_rad) * kRadToMas, 0, 1e-6);
  EXPECT_NEAR(back.parallax_mas, 1.65, 1e-9);
}

TEST(ObservedFrame, AlnilamNearThePapersPointing) {
  const ObservedFrame frame(Beijing(), ParseIsoUtc("2016-12-07T15:09:29Z"));
  const AzEl az_el = frame.IcrsToObserved(Alnilam());
  // Reference: astropy 5.2.1 (testdata/astropy_observed.py, dUT1 = 0, polar motion 0, no
  // refraction) gives az 146.35986321840807, el 43.55300337987429 deg. 5 mas: the cross-check
  // budget of sky_astropy_test.cc.
  EXPECT_NEAR(az_el.az_rad * kRadToDeg, 146.35986321840807, 5.0 / 3.6e6 / std::cos(0.76));
  EXPECT_NEAR(az_el.el_rad * kRadToDeg, 43.55300337987429, 5.0 / 3.6e6);
  // The paper's pointing (az 146.3578, el 43.5525 deg) is a mount reading, not a computed place:
  // it agrees to about 0.002 deg (7 arcsec in azimuth), which dUT1 (~ -0.45 s then) and the
  // paper's rounding explain. 0.005 deg keeps the check honest without pretending it is exact.
  EXPECT_NEAR(az_el.az_rad * kRadToDeg, 146.3578, 0.005);
  EXPECT_NEAR(az_el.el_rad * kRadToDeg, 43.5525, 0.005);
}

TEST(ObservedFrame, RefractionRaisesTheStar) {
  const UtcTime t = ParseIsoUtc("2016-12-07T15:09:29Z");
  const ObservedFrame dry(Beijing(), t);
  const ObservedFrame wet(Beijing(), t, Weather{1013.25, 10.0, 0.5, 0.55});
  EXPECT_EQ(dry.refraction_a_rad(), 0.0);
  const AzEl a = dry.IcrsToObserved(Alnilam());
  const AzEl b = wet.IcrsToObserved(Alnilam());
  // Classical refraction R = 16.27" P[hPa] / T[K] tan z (Explanatory Supplement; refractivity
  // of air, 60.4" at 0 C and 1013.25 hPa): 58.2" tan z at 10 C, ~61" at z = 46.45 deg. 1 arcsec
  // covers humidity, wavelength and the tan^3 term, which the classical law leaves out.
  const double z = kPi / 2 - a.el_rad;
  EXPECT_NEAR((b.el_rad - a.el_rad) * kRadToArcsec, 16.27 * 1013.25 / 283.15 * std::tan(z), 1.0);
  EXPECT_NEAR(b.az_rad, a.az_rad, 1e-12);  // refraction is purely vertical
}

// ICRS -> observed -> ICRS with ERFA's quick inverse: the functions are documented as
// self-consistent to 1 microarcsecond without refraction and 0.05 arcsec at 85 deg zenith
// distance with it; ObservedToIcrs refines that inverse, and the project requires < 1 mas.
TEST(ObservedFrame, RoundTripsThroughObserved) {
  std::mt19937_64 rng(20161207);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  double worst_dry_mas = 0, worst_wet_mas = 0;
  for (int i = 0; i < 200; ++i) {
    const Site site{
        (uni(rng) * 360 - 180) * kDegToRad, std::asin(uni(rng) * 1.98 - 0.99), uni(rng) * 4000};
    const UtcTime t = AddSeconds(ParseIsoUtc("2000-01-01T00:00:00Z"), uni(rng) * 30 * 3.15e7);
    const Weather weather{uni(rng) * 500 + 550, uni(rng) * 50 - 20, uni(rng), 0.4 + uni(rng)};
    const EarthOrientation eop{uni(rng) * 1.6 - 0.8, 0, 0};
    for (bool refraction : {false, true}) {
      const ObservedFrame frame(site, t, refraction ? weather : Weather{}, eop);
      // A direction at a random elevation, mapped back to ICRS and then forward again.
      // Half the refracted cases go down to the horizon, where eraAtoiq alone is worst.
      const double min_el_deg = refraction ? (i % 2 ? 15.0 : 0.0) : -10.0;
      const AzEl want{uni(rng) * kTwoPi, (min_el_deg + uni(rng) * (89.9 - min_el_deg)) * kDegToRad};
      const RaDec icrs = frame.ObservedToIcrs(want.az_rad, want.el_rad);
      const AzEl got = frame.IcrsToObserved(icrs.ra_rad, icrs.dec_rad);
      const double err_mas = AngleBetween(EnuFromAzEl(got), EnuFromAzEl(want)) * kRadToMas;
      (refraction ? worst_wet_mas : worst_dry_mas) =
          std::max(refraction ? worst_wet_mas : worst_dry_mas, err_mas);
    }
  }
  EXPECT_LT(worst_dry_mas, 1.0);
  EXPECT_LT(worst_wet_mas, 1.0);
  RecordProperty("worst_dry_mas", std::to_string(worst_dry_mas));
  RecordProperty("worst_wet_mas", std::to_string(worst_wet_mas));
}

TEST(ObservedFrame, ApparentDiffersFromCirsByTheEquationOfOrigins) {
  const ObservedFrame frame(Beijing(), ParseIsoUtc("2016-12-07T15:09:29Z"));
  const RaDec cirs = frame.IcrsToCirs(Alnilam());
  const RaDec app = frame.IcrsToApparent(Alnilam());
  EXPECT_NEAR(WrapPi(cirs.ra_rad - app.ra_rad), frame.equation_of_origins_rad(), 1e-12);
  EXPECT_EQ(cirs.dec_rad, app.dec_rad);
  // IERS Conventions 2010 eq. 5.31: EO = -0.014506" - 4612.156534" t - 1.3915817" t^2 - ...
  // minus the equation of the equinoxes (nutation, |dpsi cos eps| < 16"), t in Julian
  // centuries TT since J2000. 20 arcsec covers the nutation term left out here.
  const double t = (frame.epoch_jyear() - 2000.0) / 100.0;
  const double eo_polynomial_arcsec = -0.014506 - 4612.156534 * t - 1.3915817 * t * t;
  EXPECT_NEAR(frame.equation_of_origins_rad() * kRadToArcsec, eo_polynomial_arcsec, 20.0);
}

TEST(ObservedFrame, RigidRotationIsWithinAberrationOfTheObservedPlace) {
  const ObservedFrame frame(Beijing(), ParseIsoUtc("2016-12-07T15:09:29Z"));
  const Eigen::Matrix3d r = frame.EnuFromIcrsRotation();
  EXPECT_NEAR((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-14);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-14);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  double worst_arcsec = 0;
  for (int i = 0; i < 500; ++i) {
    const double ra = uni(rng) * kTwoPi, dec = std::asin(2 * uni(rng) - 1);
    const Eigen::Vector3d observed = EnuFromAzEl(frame.IcrsToObserved(ra, dec));
    worst_arcsec =
        std::max(worst_arcsec, AngleBetween(r * IcrsFromRaDec(ra, dec), observed) * kRadToArcsec);
  }
  // Annual aberration (20.50" for the mean orbital speed, 20.84" near perihelion in
  // December) + diurnal 0.32" cos(lat) = 0.25" + light deflection (a few mas away from the Sun)
  // + parallax 0: the rotation leaves exactly these, so < 21.2".
  EXPECT_LT(worst_arcsec, 21.2);
  EXPECT_GT(worst_arcsec, 19.5);  // and it is not secretly including them
}

TEST(ObservedFrame, LocalRotationAbsorbsAberrationAtTheCentre) {
  const UtcTime t = ParseIsoUtc("2016-12-07T15:09:29Z");
  const Star a = Alnilam();
  const double radius = 5 * kDegToRad;
  const Eigen::Vector3d centre = IcrsFromRaDec(a.ra_rad, a.dec_rad);
  {
    const ObservedFrame dry(Beijing(), t);
    const LocalRotation local = dry.EnuFromIcrsRotationNear(a.ra_rad, a.dec_rad, radius);
    // Without refraction only differential aberration is left: <= 20.84" * sin(5 deg) = 1.82".
    EXPECT_LT(local.max_residual_rad * kRadToArcsec, 1.85);
    const Eigen::Vector3d observed = EnuFromAzEl(dry.IcrsToObserved(a.ra_rad, a.dec_rad));
    // The centre direction: within the RMS-level residual (aberration is smooth, so the fit
    // passes close to the middle of the pattern).
    EXPECT_LT(AngleBetween(local.enu_from_icrs * centre, observed) * kRadToArcsec, 1.0);
  }
  {
    const ObservedFrame wet(Beijing(), t, Weather{1013.25, 10, 0.5, 0.55});
    const LocalRotation local = wet.EnuFromIcrsRotationNear(a.ra_rad, a.dec_rad, radius);
    // Refraction R = 58.2" tan z compresses the field vertically by dR/dz = 58.2" sec^2 z =
    // 122"/rad at z = 46.5 deg, i.e. 10.7" at 5 deg from the centre, which no rotation
    // absorbs; 13" allows for the tan^3 term and aberration.
    EXPECT_LT(local.max_residual_rad * kRadToArcsec, 13.0);
    EXPECT_GT(local.max_residual_rad * kRadToArcsec, 8.0);  // the compression is really there
  }
  const ObservedFrame frame(Beijing(), t);
  EXPECT_THROW(frame.EnuFromIcrsRotationNear(a.ra_rad, a.dec_rad, 0.0), InputError);
}

TEST(ObservedFrame, RejectsBadInputNamingTheField) {
  const UtcTime t = ParseIsoUtc("2016-12-07T15:09:29Z");
  EXPECT_THROW(ObservedFrame(Site{0, 2.0, 0}, t), InputError);
  EXPECT_THROW(ObservedFrame(Beijing(), t, Weather{-1, 10, 0.5, 0.55}), InputError);
  EXPECT_THROW(ObservedFrame(Beijing(), t, Weather{1000, 10, 1.5, 0.55}), InputError);
  EXPECT_THROW(ObservedFrame(Beijing(), t, {}, EarthOrientation{2.0, 0, 0}), InputError);
  try {
    ObservedFrame(Beijing(), t, Weather{1000, 10, 0.5, 0.0});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("wavelength"), std::string::npos);
  }
}

}  // namespace
}  // namespace skyreg
