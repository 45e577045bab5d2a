#!/usr/bin/python3
"""Independent reference for the sky model: astropy's ICRS -> AltAz / CIRS / TETE and back.

Usage: /usr/bin/python3 astropy_observed.py CASES_IN RESULTS_OUT

CASES_IN: whitespace-separated text, '#' lines ignored, one case per line with the columns
  time_iso dut1_s xp_arcsec yp_arcsec lon_deg lat_deg height_m
  pressure_hpa temperature_c rh wavelength_um
  ra_deg dec_deg epoch_jyear pmra_masyr pmdec_masyr parallax_mas rv_kms
  obs_az_deg obs_el_deg
RESULTS_OUT: one line per case, in order:
  az_deg el_deg cirs_ra_deg cirs_dec_deg tete_ra_deg tete_dec_deg inv_ra_deg inv_dec_deg
where (az, el) is the star's observed place, cirs/tete its topocentric CIRS and apparent
(true equator and equinox) RA/Dec, and inv the astrometric ICRS RA/Dec of the observed
direction (obs_az_deg, obs_el_deg).

The star is carried from its catalogue epoch to the observation by SkyCoord.apply_space_motion
(erfa.pmsafe); parallax enters through the distance. IERS downloads are off; dUT1 is given to
Time explicitly and polar motion is injected by replacing astropy's get_polar_motion (astropy
has no public way to pass it), so both sides use identical Earth orientation.
Exit status 3 (message on stdout) when astropy is not importable.
"""
import sys
import warnings

try:
    import numpy as np
    import astropy
    import astropy.units as u
    from astropy.utils import iers
    from astropy.time import Time
    from astropy.coordinates import (AltAz, CIRS, TETE, ICRS, EarthLocation, SkyCoord,
                                     Distance)
    import astropy.coordinates as coordinates
except ImportError as exc:  # pragma: no cover
    print("NO_ASTROPY: %s" % exc)
    sys.exit(3)

iers.conf.auto_download = False
iers.conf.auto_max_age = None
iers.conf.iers_degraded_accuracy = "warn"
warnings.simplefilter("ignore")


def transform(rows, with_distance, times, location, col):
    """Columns az, el, cirs ra/dec, tete ra/dec, inverse ra/dec (deg) for the given rows."""
    c = lambda i: col(i)[rows]
    altaz = AltAz(obstime=times, location=location, pressure=c(7) * u.hPa,
                  temperature=c(8) * u.deg_C, relative_humidity=c(9), obswl=c(10) * u.micron)
    epochs = Time(c(13), format="jyear", scale="tdb")
    kwargs = dict(ra=c(11) * u.deg, dec=c(12) * u.deg, pm_ra_cosdec=c(14) * u.mas / u.yr,
                  pm_dec=c(15) * u.mas / u.yr, obstime=epochs, frame="icrs")
    if with_distance:
        kwargs.update(distance=Distance(parallax=c(16) * u.mas),
                      radial_velocity=c(17) * u.km / u.s)
    moved = SkyCoord(**kwargs).apply_space_motion(new_obstime=times)
    # Positions only from here: no velocity transformation.
    if with_distance:
        at_epoch = SkyCoord(ra=moved.ra, dec=moved.dec, distance=moved.distance, frame="icrs")
    else:
        at_epoch = SkyCoord(ra=moved.ra, dec=moved.dec, frame="icrs")
    observed = at_epoch.transform_to(altaz)
    cirs = at_epoch.transform_to(CIRS(obstime=times, location=location))
    tete = at_epoch.transform_to(TETE(obstime=times, location=location))
    inverse = SkyCoord(az=c(18) * u.deg, alt=c(19) * u.deg, frame=altaz).transform_to(ICRS())
    return np.stack([observed.az.deg, observed.alt.deg, cirs.ra.deg, cirs.dec.deg, tete.ra.deg,
                     tete.dec.deg, inverse.ra.deg, inverse.dec.deg], axis=1)


def main(path_in, path_out):
    rows = []
    with open(path_in) as f:
        for line in f:
            line = line.strip()
            if line and not line.startswith("#"):
                rows.append(line.split())
    n = len(rows)
    col = lambda i: np.array([float(r[i]) for r in rows])
    times = Time([r[0].replace("+00:00", "Z").rstrip("Z") for r in rows], format="isot",
                 scale="utc")
    times.delta_ut1_utc = col(1)
    xp = (col(2) * u.arcsec).to_value(u.radian)
    yp = (col(3) * u.arcsec).to_value(u.radian)

    active = {}

    def polar_motion(time):
        if np.shape(time) != active["xp"].shape:
            raise RuntimeError("unexpected obstime shape %s" % (np.shape(time),))
        return active["xp"].copy(), active["yp"].copy()

    # Every astropy module that imported get_polar_motion by name gets the injected one.
    for name, module in list(sys.modules.items()):
        if name.startswith("astropy.coordinates") and hasattr(module, "get_polar_motion"):
            module.get_polar_motion = polar_motion

    location_all = EarthLocation.from_geodetic(col(4) * u.deg, col(5) * u.deg, col(6) * u.m,
                                               ellipsoid="WGS84")
    results = np.zeros((n, 8))
    plx_all = col(16)
    # Rows with and without a parallax go separately: without one the star has no distance and
    # apply_space_motion uses erfa.pmsafe's own distance override, as ERFA does for skyreg.
    for with_distance in (True, False):
        rows_here = np.nonzero((plx_all > 0) == with_distance)[0]
        if rows_here.size == 0:
            continue
        active["xp"], active["yp"] = xp[rows_here], yp[rows_here]
        results[rows_here] = transform(rows_here, with_distance, times[rows_here],
                                       location_all[rows_here], col)

    with open(path_out, "w") as f:
        for i in range(n):
            f.write(" ".join(repr(float(v)) for v in results[i]) + "\n")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__)
        sys.exit(2)
    main(sys.argv[1], sys.argv[2])
