"""Shared by the drop-in programs' tests (astap_cli_test.py, solve_field_test.py): the check
log and the simulator's truth in ICRS, made by astropy from the true stars' observed az/el
(not by skyreg)."""
import numpy as np
from astropy.coordinates import AltAz, EarthLocation, SkyCoord
from astropy.time import Time
from astropy.utils import iers
import astropy.units as u

iers.conf.auto_download = False
FAILURES = []


def check(ok, message):
    print(("ok    " if ok else "FAIL  ") + message)
    if not ok:
        FAILURES.append(message)


def finish():
    if FAILURES:
        print("%d check(s) failed" % len(FAILURES))
        return 1
    print("all checks passed")
    return 0


def truth_icrs(truth):
    """The simulator's in-image stars: ICRS ra, dec (deg), pixels (0-based), the star records."""
    rig = truth["inputs"]
    site, weather = rig["site"], rig["weather"]
    stars = [s for s in truth["stars"] if s["in_image"] and not s["companion"]]
    t = Time(truth["exposure"]["time_utc"].rstrip("Z"), scale="utc")
    t.delta_ut1_utc = 0.0  # the simulator's dUT1
    frame = AltAz(obstime=t, location=EarthLocation.from_geodetic(site["lon_deg"], site["lat_deg"], site["height_m"]),
                  pressure=weather["pressure_hpa"] * u.hPa, temperature=weather["temperature_c"] * u.deg_C,
                  relative_humidity=weather["relative_humidity"], obswl=weather["wavelength_um"] * u.um)
    c = SkyCoord(az=[s["az_deg"] for s in stars] * u.deg, alt=[s["el_deg"] for s in stars] * u.deg, frame=frame).icrs
    return c.ra.deg, c.dec.deg, np.array([[s["u_px"], s["v_px"]] for s in stars]), stars


def fresh_small_test(skyreg, work):
    """An empty `work` holding `skyreg simulate --scenario small-test --out small`; its truth."""
    import json
    import os
    import shutil
    import subprocess
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    subprocess.run([skyreg, "simulate", "--scenario", "small-test", "--out", "small"], cwd=work, check=True,
                   capture_output=True)
    return json.load(open(os.path.join(work, "small", "small_e1.truth.json")))
