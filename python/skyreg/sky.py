"""The sky model (sky/observed.h, ERFA): ICRS <-> observed azimuth/elevation.

Angles in degrees; ``site`` is (east longitude deg, geodetic latitude deg, height m, WGS84);
``time`` ISO 8601 UTC ("2016-12-07T15:09:29Z"); refraction is on when pressure_hpa > 0.
Scalars give floats, arrays give arrays.
"""

import numpy as np

from . import _skyreg


def _shape_back(value, like):
    return float(value[0]) if np.ndim(like) == 0 else value.reshape(np.shape(like))


def altaz(ra_deg, dec_deg, site, time, pressure_hpa=0.0, temperature_c=10.0, humidity=0.5,
          wavelength_um=0.55, dut1_s=0.0, epoch_jyear=2000.0, pmra_masyr=0.0, pmdec_masyr=0.0,
          parallax_mas=0.0):
    """Observed (az_deg, el_deg) of ICRS (ra_deg, dec_deg) at catalogue epoch `epoch_jyear`
    (space motion from pmra_masyr (times cos dec), pmdec_masyr, parallax_mas)."""
    ra = np.atleast_1d(np.asarray(ra_deg, dtype=float)).ravel()
    dec = np.atleast_1d(np.asarray(dec_deg, dtype=float)).ravel()
    az, el = _skyreg.altaz(ra, dec, list(site), str(time), pressure_hpa, temperature_c, humidity,
                           wavelength_um, dut1_s, epoch_jyear, pmra_masyr, pmdec_masyr,
                           parallax_mas)
    return _shape_back(az, ra_deg), _shape_back(el, ra_deg)


def radec(az_deg, el_deg, site, time, pressure_hpa=0.0, temperature_c=10.0, humidity=0.5,
          wavelength_um=0.55, dut1_s=0.0):
    """Astrometric ICRS (ra_deg, dec_deg) at the observation epoch of observed (az_deg, el_deg)
    (refraction removed when pressure_hpa > 0). Inverse of altaz for a fixed direction."""
    az = np.atleast_1d(np.asarray(az_deg, dtype=float)).ravel()
    el = np.atleast_1d(np.asarray(el_deg, dtype=float)).ravel()
    ra, dec = _skyreg.radec(az, el, list(site), str(time), pressure_hpa, temperature_c, humidity,
                            wavelength_um, dut1_s)
    return _shape_back(ra, az_deg), _shape_back(dec, az_deg)
