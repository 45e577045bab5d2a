"""The sky model (sky/observed.h, ERFA): ICRS <-> observed azimuth/elevation.

Angles in degrees; ``site`` is (east longitude deg, geodetic latitude deg, height m, WGS84);
``time`` ISO 8601 UTC ("2016-12-07T15:09:29Z"); refraction is on when pressure_hpa > 0.
Scalars give floats, arrays give arrays.
"""

import numpy as np

from . import _skyreg

__all__ = ["altaz", "radec"]


def _shape_back(value, like):
    return float(value[0]) if np.ndim(like) == 0 else value.reshape(np.shape(like))


def altaz(ra_deg, dec_deg, site, time, pressure_hpa=0.0, temperature_c=10.0, humidity=0.5,
          wavelength_um=0.55, dut1_s=0.0, epoch_jyear=2000.0, pmra_masyr=0.0, pmdec_masyr=0.0,
          parallax_mas=0.0):
    """Observed azimuth and elevation of ICRS directions (ERFA's ICRS -> observed chain).

    Parameters
    ----------
    ra_deg, dec_deg : float or array_like
        ICRS right ascension and declination at the catalogue epoch, degrees.
    site : tuple of float
        (east longitude deg, geodetic latitude deg, height m), WGS84.
    time : str
        ISO 8601 UTC, e.g. "2016-12-07T15:09:29Z".
    pressure_hpa : float, optional
        Air pressure; 0 (default) turns refraction off.
    temperature_c, humidity, wavelength_um : float, optional
        Air temperature (deg C), relative humidity (0..1) and wavelength (um) of refraction.
    dut1_s : float, optional
        UT1 - UTC, seconds.
    epoch_jyear : float, optional
        Julian epoch of the positions (default 2000.0).
    pmra_masyr, pmdec_masyr, parallax_mas : float, optional
        Space motion: proper motion in RA (times cos dec) and Dec, mas/yr; parallax, mas.

    Returns
    -------
    az_deg, el_deg : float or numpy.ndarray
        Observed azimuth (north through east) and elevation, degrees; floats for scalars,
        arrays of the input's shape for arrays.

    Raises
    ------
    InputError
        On a bad site, time or atmosphere value.
    """
    ra = np.atleast_1d(np.asarray(ra_deg, dtype=float)).ravel()
    dec = np.atleast_1d(np.asarray(dec_deg, dtype=float)).ravel()
    az, el = _skyreg.altaz(ra, dec, list(site), str(time), pressure_hpa, temperature_c, humidity,
                           wavelength_um, dut1_s, epoch_jyear, pmra_masyr, pmdec_masyr,
                           parallax_mas)
    return _shape_back(az, ra_deg), _shape_back(el, ra_deg)


def radec(az_deg, el_deg, site, time, pressure_hpa=0.0, temperature_c=10.0, humidity=0.5,
          wavelength_um=0.55, dut1_s=0.0):
    """Astrometric ICRS directions of observed azimuth and elevation (inverse of `altaz`).

    Parameters
    ----------
    az_deg, el_deg : float or array_like
        Observed azimuth (north through east) and elevation, degrees.
    site : tuple of float
        (east longitude deg, geodetic latitude deg, height m), WGS84.
    time : str
        ISO 8601 UTC.
    pressure_hpa : float, optional
        Air pressure; refraction is removed when > 0 (default 0: off).
    temperature_c, humidity, wavelength_um : float, optional
        Air temperature (deg C), relative humidity (0..1) and wavelength (um) of refraction.
    dut1_s : float, optional
        UT1 - UTC, seconds.

    Returns
    -------
    ra_deg, dec_deg : float or numpy.ndarray
        Astrometric ICRS at the observation epoch, degrees (shape as the input).

    Raises
    ------
    InputError
        On a bad site, time or atmosphere value.
    """
    az = np.atleast_1d(np.asarray(az_deg, dtype=float)).ravel()
    el = np.atleast_1d(np.asarray(el_deg, dtype=float)).ravel()
    ra, dec = _skyreg.radec(az, el, list(site), str(time), pressure_hpa, temperature_c, humidity,
                            wavelength_um, dut1_s)
    return _shape_back(ra, az_deg), _shape_back(dec, az_deg)
