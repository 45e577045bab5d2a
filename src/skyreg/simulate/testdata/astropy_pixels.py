#!/usr/bin/python3
"""Independent pixel positions of catalogue stars for the simulator's truth test.

Reads a JSON request (argv[1]) and writes a JSON answer (argv[2]). Everything here follows the
text of docs/conventions.md (CONVENTIONS.md) and the mounting-offset definition in
camera/pointing.h, implemented with astropy and numpy, not from skyreg code:
  catalogue star (ICRS, epoch, pm, parallax) --astropy apply_space_motion + AltAz--> observed
  (az, el) --ENU (sin A cos h, cos A cos h, sin h)--> mount axes x0, y0, z0 with roll -->
  mounting offset mount_from_cam = Ry(pan) Rx(tilt) Rz(roll) --> pinhole + Brown-Conrady.
Companions: astropy's SkyCoord.directional_offset_by(position angle, separation) from the
primary's catalogue place. dUT1 comes from the request and polar motion is forced to 0 (astropy's
get_polar_motion is replaced), as on the skyreg side.
Exit code 3 (and a message) when astropy is missing.
"""
import json
import sys

try:
    import numpy as np
    import astropy.units as u
    from astropy.coordinates import AltAz, EarthLocation, SkyCoord, Distance
    from astropy.time import Time
    from astropy.utils import iers
except ImportError as e:  # pragma: no cover
    print("astropy not available: %s" % e)
    sys.exit(3)

iers.conf.auto_download = False
iers.conf.auto_max_age = None
iers.conf.iers_degraded_accuracy = "warn"


def zero_polar_motion(time):
    return 0.0, 0.0


for name, module in list(sys.modules.items()):
    if name.startswith("astropy.coordinates") and hasattr(module, "get_polar_motion"):
        module.get_polar_motion = zero_polar_motion


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def cam_from_enu(az_deg, el_deg, roll_deg, offset_deg):
    A, h, t = np.radians([az_deg, el_deg, roll_deg])
    x0 = np.array([np.cos(A), -np.sin(A), 0.0])
    z0 = np.array([np.sin(A) * np.cos(h), np.cos(A) * np.cos(h), np.sin(h)])
    y0 = np.cross(z0, x0)
    x = np.cos(t) * x0 + np.sin(t) * y0
    y = -np.sin(t) * x0 + np.cos(t) * y0
    mount_from_enu = np.vstack([x, y, z0])  # rows: the camera axes in ENU
    pan, tilt, roll = np.radians(offset_deg)
    mount_from_cam = rot_y(pan) @ rot_x(tilt) @ rot_z(roll)
    return mount_from_cam.T @ mount_from_enu


def project(cam, d):
    xn, yn = d[0] / d[2], d[1] / d[2]
    r2 = xn * xn + yn * yn
    k = cam["distortion"]
    radial = 1 + r2 * (k["k1"] + r2 * (k["k2"] + r2 * k["k3"]))
    xd = xn * radial + 2 * k["p1"] * xn * yn + k["p2"] * (r2 + 2 * xn * xn)
    yd = yn * radial + k["p1"] * (r2 + 2 * yn * yn) + 2 * k["p2"] * xn * yn
    return cam["fx_px"] * xd + cam["cx_px"], cam["fy_px"] * yd + cam["cy_px"]


def main():
    request = json.load(open(sys.argv[1]))
    answers = []
    for job in request["jobs"]:
        site = job["site"]
        weather = job["weather"]
        location = EarthLocation.from_geodetic(site["lon_deg"] * u.deg, site["lat_deg"] * u.deg,
                                               site["height_m"] * u.m, ellipsoid="WGS84")
        time = Time(job["time_utc"].replace("Z", ""), scale="utc")
        time.delta_ut1_utc = job["dut1_s"]
        frame = AltAz(obstime=time, location=location, pressure=weather["pressure_hpa"] * u.hPa,
                      temperature=weather["temperature_c"] * u.deg_C,
                      relative_humidity=weather["relative_humidity"],
                      obswl=weather["wavelength_um"] * u.micron)
        rotation = cam_from_enu(job["mount"]["az_deg"], job["mount"]["el_deg"],
                                job["mount"]["roll_deg"], job["mount_offset_deg"])
        stars = job["stars"]
        results = []
        if stars:
            def column(key):
                return np.array([star[key] for star in stars], dtype=float)
            plx = column("parallax_mas")
            # Zero parallax: a very distant star (the same limit as ERFA's eraStarpv, 1e-7").
            distance = Distance(parallax=np.where(plx > 0, plx, 1e-4) * u.mas)
            coord = SkyCoord(ra=column("ra_deg") * u.deg, dec=column("dec_deg") * u.deg,
                             pm_ra_cosdec=column("pmra_masyr") * u.mas / u.yr,
                             pm_dec=column("pmdec_masyr") * u.mas / u.yr,
                             distance=distance, radial_velocity=column("rv_kms") * u.km / u.s,
                             obstime=Time(column("epoch_jyear"), format="jyear", scale="tt"))
            companion = np.array(["companion" in star for star in stars])
            if companion.any():
                pa = np.array([star.get("companion", {}).get("position_angle_deg", 0.0) for star in stars])
                sep = np.array([star.get("companion", {}).get("separation_arcsec", 0.0) for star in stars])
                offset = coord.directional_offset_by(pa * u.deg, sep * u.arcsec)
                coord = SkyCoord(ra=np.where(companion, offset.ra.deg, coord.ra.deg) * u.deg,
                                 dec=np.where(companion, offset.dec.deg, coord.dec.deg) * u.deg,
                                 pm_ra_cosdec=coord.pm_ra_cosdec, pm_dec=coord.pm_dec,
                                 distance=distance, radial_velocity=coord.radial_velocity,
                                 obstime=coord.obstime)
            moved = coord.apply_space_motion(new_obstime=time)
            altaz = moved.transform_to(frame)
            A, h = altaz.az.rad, altaz.alt.rad
            enu = np.vstack([np.sin(A) * np.cos(h), np.cos(A) * np.cos(h), np.sin(h)])
            d = rotation @ enu
            for i in range(len(stars)):
                uu, vv = project(job["camera"], d[:, i])
                results.append({"u_px": float(uu), "v_px": float(vv),
                                "az_deg": float(np.degrees(A[i])), "el_deg": float(np.degrees(h[i]))})
        answers.append(results)
    json.dump({"jobs": answers}, open(sys.argv[2], "w"))


if __name__ == "__main__":
    main()
