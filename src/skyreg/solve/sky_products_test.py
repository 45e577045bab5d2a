#!/usr/bin/env python3
"""The wide-field products of `skyreg solve` against independent truth (issue 20 section 3).

Two simulated cameras: a circular equisolid all-sky camera at the zenith (the `allsky`
scenario at half its resolution, 1024 x 1024 on 4.8 um pixels, so the test stays short) and the
`meteor` scenario (1920 x 1080, 88 deg, k1 = -0.2, perspective). Each is solved from its FITS
header (site, time, weather, pointing, focal length) with --json, --maps and --overlay, and:

- maps (--maps): the AZ / EL planes, interpolated at each simulated star's TRUE pixel, against
  the simulator's true observed azimuth / elevation of that star; the RA / DEC planes against
  astropy's transform of that observed az / el (AltAz with the header's pressure, temperature
  and humidity -> ICRS), an independent reduction. Stars above 5 deg elevation; figures in
  units of the camera's central pixel. NaN outside the image circle.
- OpenCV (JSON camera.opencv): the simulator's true camera-frame direction of each star
  projected with OpenCV's own functions (cv2.projectPoints for "pinhole", cv2.fisheye.
  projectPoints for "fisheye") through the solved camera's vectors, against the true pixel. When
  cv2 is not installed, the same formulas written out from OpenCV's documentation (numpy).
- the image circle: the all-sky camera's disc is found from the pixels (detect/image_circle.h);
  the maps are NaN beyond the TRUE circle (2 px margin) and defined within it.
- overlay (--overlay): the true 10 deg altitude circle (the simulator's camera model, written
  out here from docs/conventions.md) must be drawn (grey) along its whole length.

Usage: sky_products_test.py SKYREG WORKDIR   (exit 77 when astropy is missing)
"""
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

try:
    import numpy as np
    from astropy.io import fits
    from astropy.coordinates import AltAz, EarthLocation, SkyCoord, ICRS
    from astropy.time import Time
    import astropy.units as u
    from astropy.utils import iers
    iers.conf.auto_download = False
except ImportError as e:
    print(f"skip: {e}")
    sys.exit(77)

try:
    import cv2
except ImportError:
    cv2 = None

FAILURES = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        FAILURES.append(what)


def run(cmd, cwd):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stdout, r.stderr)
        raise SystemExit(f"FAIL: {' '.join(map(str, cmd))} exited {r.returncode}")
    return r


def unit(az_deg, el_deg):
    a, e = np.radians(az_deg), np.radians(el_deg)
    return np.stack([np.sin(a) * np.cos(e), np.cos(a) * np.cos(e), np.sin(e)], axis=-1)


def unit_radec(ra_deg, dec_deg):
    a, d = np.radians(ra_deg), np.radians(dec_deg)
    return np.stack([np.cos(a) * np.cos(d), np.sin(a) * np.cos(d), np.sin(d)], axis=-1)


def bilinear_dir(plane_a, plane_b, to_unit, uu, vv):
    """Unit vector interpolated bilinearly between the four pixel centres around (u, v)."""
    u0, v0 = int(math.floor(uu)), int(math.floor(vv))
    if u0 < 0 or v0 < 0 or u0 + 1 >= plane_a.shape[1] or v0 + 1 >= plane_a.shape[0]:
        return None  # beyond the outermost pixel centres
    fu, fv = uu - u0, vv - v0
    total = np.zeros(3)
    for du, dv, w in ((0, 0, (1 - fu) * (1 - fv)), (1, 0, fu * (1 - fv)), (0, 1, (1 - fu) * fv),
                      (1, 1, fu * fv)):
        a, b = plane_a[v0 + dv, u0 + du], plane_b[v0 + dv, u0 + du]
        if not (np.isfinite(a) and np.isfinite(b)):
            return None
        total += w * to_unit(a, b)
    return total / np.linalg.norm(total)


def angle_arcsec(p, q):
    return math.degrees(math.atan2(np.linalg.norm(np.cross(p, q)), float(np.dot(p, q)))) * 3600


def opencv_project(cv, dirs):
    """Pixels of camera-frame directions through OpenCV's model with the JSON's vectors."""
    k = np.array(cv["camera_matrix"], dtype=np.float64)
    d = np.array(cv["dist_coeffs"], dtype=np.float64)
    pts = np.asarray(dirs, dtype=np.float64).reshape(-1, 1, 3)
    if cv2 is not None:
        rvec = np.zeros((3, 1))
        tvec = np.zeros((3, 1))
        if cv["model"] == "fisheye":
            out, _ = cv2.fisheye.projectPoints(pts, rvec, tvec, k, d.reshape(4, 1))
        else:
            out, _ = cv2.projectPoints(pts, rvec, tvec, k, d)
        return out.reshape(-1, 2)
    # OpenCV's documented models (calib3d "Camera Calibration and 3D Reconstruction" and the
    # fisheye module), for a camera at the origin.
    x = pts[:, 0, 0] / pts[:, 0, 2]
    y = pts[:, 0, 1] / pts[:, 0, 2]
    if cv["model"] == "fisheye":
        r = np.hypot(x, y)
        th = np.arctan(r)
        thd = th * (1 + d[0] * th**2 + d[1] * th**4 + d[2] * th**6 + d[3] * th**8)
        s = np.where(r > 0, thd / np.where(r > 0, r, 1), 1.0)
        xd, yd = x * s, y * s
    else:
        k1, k2, p1, p2, k3 = d[:5]
        r2 = x * x + y * y
        rad = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
        xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([k[0, 0] * xd + k[0, 2], k[1, 1] * yd + k[1, 2]], axis=-1)


def true_pixel(cam, q_cam_from_enu, enu):
    """The simulator's camera (docs/conventions.md, camera/intrinsics.h) for an ENU direction."""
    w, x, y, z = q_cam_from_enu["w"], q_cam_from_enu["x"], q_cam_from_enu["y"], q_cam_from_enu["z"]
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    p = rot @ enu
    rho = math.hypot(p[0], p[1])
    th = math.atan2(rho, p[2])
    dist = cam["distortion"]
    thd = th * (1 + dist.get("k1", 0) * th**2 + dist.get("k2", 0) * th**4 + dist.get("k3", 0) * th**6)
    r = 2 * math.sin(thd / 2)  # equisolid
    return cam["fx_px"] * r * p[0] / rho + cam["cx_px"], cam["fy_px"] * r * p[1] / rho + cam["cy_px"]


def check_camera(skyreg, work, name, truth, header, doc, maps_path, scale_arcsec, circle):
    stars = [s for s in truth["stars"] if s["in_image"] and s["el_deg"] > 5]
    check(len(stars) >= 50, f"{name}: {len(stars)} simulated stars above 5 deg in the frame")
    # Maps.
    with fits.open(maps_path) as hdul:
        names = [h.name for h in hdul[1:]]
        check(names == ["AZ", "EL", "RA", "DEC"], f"{name}: map planes {names}")
        az, el, ra, dec = (hdul[n].data.astype(np.float64) for n in ("AZ", "EL", "RA", "DEC"))
        check(hdul["AZ"].header.get("BUNIT") == "deg", f"{name}: BUNIT deg")
    h, w = az.shape
    check((w, h) == (truth["camera"]["width_px"], truth["camera"]["height_px"]),
          f"{name}: map size {w} x {h}")
    if circle:
        cx, cy, rc = circle
        vv, uu = np.mgrid[0:h, 0:w]
        outside = np.hypot(uu - cx, vv - cy) > rc + 2
        inside = np.hypot(uu - cx, vv - cy) < rc - 2
        check(np.all(np.isnan(el[outside])), f"{name}: EL is NaN outside the image circle")
        check(np.all(np.isfinite(el[inside])), f"{name}: EL defined inside the image circle")
    loc = EarthLocation.from_geodetic(header["SITELONG"] * u.deg, header["SITELAT"] * u.deg,
                                      header["SITEELEV"] * u.m)
    frame = AltAz(obstime=Time(header["DATE-OBS"], scale="utc"), location=loc,
                  pressure=header["PRESSURE"] * u.hPa, temperature=header["AMBTEMP"] * u.deg_C,
                  relative_humidity=header["HUMIDITY"] / 100.0, obswl=0.55 * u.micron)
    observed = SkyCoord(az=[s["az_deg"] for s in stars] * u.deg, alt=[s["el_deg"] for s in stars] * u.deg,
                        frame=frame).transform_to(ICRS())
    err_azel, err_radec = [], []
    for s, icrs in zip(stars, observed):
        m = bilinear_dir(az, el, unit, s["u_px"], s["v_px"])
        n = bilinear_dir(ra, dec, unit_radec, s["u_px"], s["v_px"])
        if m is None or n is None:
            continue
        err_azel.append(angle_arcsec(m, unit(s["az_deg"], s["el_deg"])) / scale_arcsec)
        err_radec.append(angle_arcsec(n, unit_radec(icrs.ra.deg, icrs.dec.deg)) / scale_arcsec)
    err_azel, err_radec = np.array(err_azel), np.array(err_radec)
    print(f"{name}: maps at {len(err_azel)} stars: AZ/EL vs truth median {np.median(err_azel):.4f} "
          f"max {err_azel.max():.4f} px; RA/DEC vs astropy median {np.median(err_radec):.4f} "
          f"max {err_radec.max():.4f} px")
    check(len(err_azel) >= 0.95 * len(stars), f"{name}: maps defined at the stars")
    check(np.median(err_azel) < 0.01 and err_azel.max() < 0.05, f"{name}: AZ/EL maps vs truth")
    check(np.median(err_radec) < 0.02 and err_radec.max() < 0.08, f"{name}: RA/DEC maps vs astropy")
    # OpenCV vectors.
    cv = doc["camera"]["opencv"]
    dirs = np.array([s["dir_in_cam"] for s in stars])
    if cv["model"] == "fisheye":
        theta = np.degrees(np.arctan2(np.hypot(dirs[:, 0], dirs[:, 1]), dirs[:, 2]))
        keep = theta < cv["valid_to_deg"]
        dirs = dirs[keep]
        sel = [s for s, k in zip(stars, keep) if k]
    else:
        sel = stars
    uv = opencv_project(cv, dirs)
    truth_uv = np.array([[s["u_px"], s["v_px"]] for s in sel])
    d = np.hypot(*(uv - truth_uv).T)
    print(f"{name}: OpenCV {cv['model']} ({'cv2 ' + cv2.__version__ if cv2 else 'documented formulas'}) "
          f"at {len(d)} stars vs the true pixels: median {np.median(d):.4f} max {d.max():.4f} px; "
          f"{cv.get('message', 'exact')}")
    check(np.median(d) < 0.01 and d.max() < 0.05, f"{name}: OpenCV vectors reproduce the true pixels")


def main():
    skyreg, work = Path(sys.argv[1]), Path(sys.argv[2])
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    # The all-sky camera at half resolution.
    run([skyreg, "simulate", "--scenario", "allsky", "--out", "full"], work)
    rig = json.loads((work / "full" / "input_rig.json").read_text())
    cam = rig["cameras"][0]
    cam.update(width=1024, height=1024, pixel_um=4.8, image_circle_px=cam["image_circle_px"] / 2)
    sim = rig["simulation"]["cameras"]["allsky"]
    sim["cx_px"] = (sim["cx_px"] + 0.5) / 2 - 0.5
    sim["cy_px"] = (sim["cy_px"] + 0.5) / 2 - 0.5
    shutil.rmtree(work / "full")
    (work / "allsky_rig.json").write_text(json.dumps(rig, indent=1))
    run([skyreg, "simulate", "--rig", "allsky_rig.json", "--out", "sim"], work)
    run([skyreg, "simulate", "--scenario", "meteor", "--out", "sim"], work)
    for name, projection in (("allsky", "equisolid"), ("meteor", None)):
        cmd = [skyreg, "solve", f"sim/{name}.fits", "--json", f"{name}.json", "--maps",
               f"{name}_maps.fits", "--overlay", f"{name}.png", "--quiet"]
        if projection:
            cmd += ["--projection", projection]
        run(cmd, work)
        truth = json.loads((work / "sim" / f"{name}.truth.json").read_text())
        doc = json.loads((work / f"{name}.json").read_text())
        header = fits.getheader(work / "sim" / f"{name}.fits")
        check(doc["maps"]["planes"] == ["AZ", "EL", "RA", "DEC"], f"{name}: JSON maps entry")
        scale = math.degrees(math.atan(1 / abs(truth["camera"]["fx_px"]))) * 3600
        c = truth["camera"]
        circle = (c["cx_px"], c["cy_px"], c["image_circle_px"]) if c.get("image_circle_px") else None
        check_camera(skyreg, work, name, truth, header, doc, work / f"{name}_maps.fits", scale, circle)
        if name == "allsky":
            # The overlay's altitude circles along the true ones: the 10 deg circle (grey; the
            # horizon itself lies just beyond this lens's image circle, where nothing is drawn).
            from PIL import Image
            png = np.asarray(Image.open(work / f"{name}.png").convert("RGB")).astype(int)
            hits = total = 0
            for i in range(360):
                up, vp = true_pixel(c, truth["attitude"]["cam_from_enu"], unit(float(i), 10.0))
                if not (3 <= up < c["width_px"] - 3 and 3 <= vp < c["height_px"] - 3):
                    continue
                total += 1
                patch = png[int(vp) - 3:int(vp) + 4, int(up) - 3:int(up) + 4]
                grey = (patch.min(axis=-1) > 120) & (patch.max(axis=-1) - patch.min(axis=-1) < 40)
                hits += bool(grey.any())
            print(f"{name}: overlay's 10 deg altitude circle drawn at {hits} of {total} true points")
            check(total >= 300 and hits >= 0.9 * total, f"{name}: overlay altitude circle on the true one")
    if FAILURES:
        print("FAILED:", *FAILURES, sep="\n  ")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
