"""skyreg.sky and skyreg.Catalog against the CLI (same library: checks the plumbing, units and
argument order) and astropy (independent)."""

import json

import numpy as np
import pytest

import skyreg
from conftest import run_cli

SITE = (116.4075, 39.904, 50.0)
TIME = "2016-12-07T15:09:29Z"


def test_altaz_equals_the_cli(exe):
    proc = run_cli(exe, "sky", "altaz", "--ra-deg", "84.05338894", "--dec-deg", "-1.20191914",
                   "--site", "116.4075,39.904,50", "--time", TIME, "--pressure-hpa", "1020",
                   "--temperature-c", "-5", "--json")
    cli = json.loads(proc.stdout)
    az, el = skyreg.sky.altaz(84.05338894, -1.20191914, site=SITE, time=TIME, pressure_hpa=1020,
                              temperature_c=-5)
    assert isinstance(az, float)
    # 1e-9 deg: the same ERFA calls; the CLI prints 12 significant digits.
    assert az == pytest.approx(cli["az_deg"], abs=1e-9)
    assert el == pytest.approx(cli["el_deg"], abs=1e-9)


def test_altaz_against_astropy_within_an_arcsec():
    from astropy.coordinates import AltAz, EarthLocation, SkyCoord
    from astropy.time import Time
    import astropy.units as u
    from astropy.utils import iers
    iers.conf.auto_download = False
    ra = np.array([84.05, 83.0, 85.2])
    dec = np.array([-1.2, 0.5, -2.0])
    az, el = skyreg.sky.altaz(ra, dec, site=SITE, time=TIME)
    loc = EarthLocation.from_geodetic(SITE[0] * u.deg, SITE[1] * u.deg, SITE[2] * u.m)
    with iers.conf.set_temp("iers_degraded_accuracy", "ignore"):
        t = Time(TIME.rstrip("Z"), scale="utc")
        t.delta_ut1_utc = 0.0  # skyreg's default dUT1
        frame = AltAz(obstime=t, location=loc, pressure=0 * u.hPa)
        c = SkyCoord(ra * u.deg, dec * u.deg, frame="icrs").transform_to(frame)
    # 1": sky_astropy_test.cc measures <= 1.2 mas with equal Earth orientation; here astropy
    # takes polar motion from its bundled IERS table (skyreg's default is 0), up to ~0.5".
    dist = np.hypot((az - c.az.deg) * np.cos(np.radians(el)), el - c.alt.deg) * 3600
    assert dist.max() < 1.0, dist


def test_radec_inverts_altaz():
    ra, dec = np.array([10.0, 84.05]), np.array([20.0, -1.2])
    az, el = skyreg.sky.altaz(ra, dec, site=SITE, time=TIME, pressure_hpa=1000)
    ra2, dec2 = skyreg.sky.radec(az, el, site=SITE, time=TIME, pressure_hpa=1000)
    # 1e-8 deg = 36 uas: observed.h promises forward/inverse agreement < 1 uas.
    np.testing.assert_allclose(ra2, ra, atol=1e-8)
    np.testing.assert_allclose(dec2, dec, atol=1e-8)


def test_sky_bad_input():
    with pytest.raises(skyreg.InputError, match="dec_deg"):
        skyreg.sky.altaz(0, 95, site=SITE, time=TIME)
    with pytest.raises(skyreg.InputError):
        skyreg.sky.altaz(0, 0, site=SITE, time="yesterday")
    with pytest.raises(skyreg.InputError, match="site"):
        skyreg.sky.altaz(0, 0, site=(1, 2), time=TIME)


def test_catalog_cone_equals_the_cli(exe):
    cat = skyreg.default_catalog()
    assert len(cat) > 100000
    cone = cat.cone(84.05, -1.2, 2.0, mag_max=5)
    proc = run_cli(exe, "catalog", "cone", "--ra-deg", "84.05", "--dec-deg", "-1.2",
                   "--radius-deg", "2", "--mag-max", "5", "--json")
    cli = json.loads(proc.stdout)
    stars = cli["stars"] if isinstance(cli, dict) else cli
    assert list(cone.id) == [s["id"] for s in stars]
    assert np.all(np.diff(cone.mag) >= 0)
    assert "Alnilam" in cone.name
    # Every star within the radius (great-circle distance).
    ra, dec = np.radians(cone.ra_deg), np.radians(cone.dec_deg)
    c = np.sin(dec) * np.sin(np.radians(-1.2)) + np.cos(dec) * np.cos(np.radians(-1.2)) * np.cos(ra - np.radians(84.05))
    assert np.degrees(np.arccos(np.clip(c, -1, 1))).max() <= 2.0 + 1e-9


def test_catalog_bad_path():
    with pytest.raises(skyreg.InputError, match="nothere"):
        skyreg.Catalog("/nothere.dat")
