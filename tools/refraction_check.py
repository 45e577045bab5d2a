#!/usr/bin/python3
"""WCS against the truth when the header has a site and a time but no weather (issue 21 section 1).

For each case a one-camera rig is simulated with a REAL weather (the simulator renders
refraction with it), the weather cards (PRESSURE, AMBTEMP, HUMIDITY) are removed from the FITS
header, and `skyreg solve` runs from the header alone; then the same frame is solved with the
weather given, with refraction off (`--pressure-hpa 0`, what a solve without weather did
before the standard atmosphere) and with no hint at all (`--blind --ignore-header`: the
sky-frame solve, which fits a zenith direction and a refraction scale itself). Each WCS is read by astropy.wcs (all_world2pix, SIP included)
and compared with the simulator's truth: every rendered star's true pixel (truth.json u_px,
v_px, noise-free) against the WCS pixel of its true ICRS place, which is the star's true
observed az/el turned back into ICRS by ERFA with the true weather (skyreg.sky.radec, the sky
model the benchmarks' truth grids use).

Usage: PYTHONPATH=build/python /usr/bin/python3 tools/refraction_check.py [--skyreg build/skyreg]
       [--out DIR] [--cases 135:25,135:60,135:89,400:43.6]
Prints one row per case and solve mode: rms and max |WCS - truth| in pixels over the stars,
and the refraction scale the solve reports. Exit 1 if a header-only solve is above --max-px
(0.02 by default) or a no-hint solve above --max-blind-px (0.03), the issue's targets.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np
from astropy.io import fits
from astropy.wcs import WCS

import skyreg

SITE = {"lon_deg": 116.4075, "lat_deg": 39.904, "height_m": 50.0}
TIME = "2016-12-07T15:09:29Z"
# A cold high: 13.5 % more refraction than the standard atmosphere at 50 m.
WEATHER = {"pressure_hpa": 1030.0, "temperature_c": -15.0, "relative_humidity": 0.3, "wavelength_um": 0.55}


def rig_for(focal_mm, el_deg, seed):
    name = "cam"
    return {
        "skyreg_rig_version": 1,
        "description": "refraction check: %g mm at el %g" % (focal_mm, el_deg),
        "site": SITE,
        "weather": WEATHER,
        "time": TIME,
        "mount": {"az_deg": 200.0, "el_deg": el_deg, "roll_deg": 10.0},
        "cameras": [{"name": name, "width": 4608, "height": 3702, "focal_mm": focal_mm, "pixel_um": 6.5}],
        "simulation": {
            "seed": seed,
            "mount_error": {"sigma_deg": [0.02, 0.02, 0.02], "max_abs_deg": 0.05},
            "image": {"psf": "moffat", "fwhm_px": 2.4, "moffat_beta": 3.0, "zero_point_mag": 18.5,
                      "exposure_s": 2.0, "sky_e_per_px_s": 25.0, "read_noise_e": 3.0,
                      "gain_e_per_adu": 1.0, "bias_adu": 2048.0, "full_well_e": 60000.0,
                      "hot_pixel_fraction": 2e-5, "vignetting_corner_loss": 0.15},
            "cameras": {name: {"focal_mm": focal_mm * 0.99, "cx_px": 2306.7, "cy_px": 1848.4,
                               "distortion": {"k1": 0.02}}},
        },
    }


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


def wcs_error_px(wcs_path, truth):
    w = WCS(fits.getheader(wcs_path))
    stars = [s for s in truth["stars"] if s.get("in_image") and not s.get("companion")]
    az = np.array([s["az_deg"] for s in stars])
    el = np.array([s["el_deg"] for s in stars])
    uv = np.array([[s["u_px"], s["v_px"]] for s in stars])
    site = (SITE["lon_deg"], SITE["lat_deg"], SITE["height_m"])
    ra, dec = skyreg.sky.radec(az, el, site=site, time=TIME, pressure_hpa=WEATHER["pressure_hpa"],
                               temperature_c=WEATHER["temperature_c"], humidity=WEATHER["relative_humidity"])
    px = np.array(w.all_world2pix(np.asarray(ra), np.asarray(dec), 0)).T
    d = np.hypot(px[:, 0] - uv[:, 0], px[:, 1] - uv[:, 1])
    return float(np.sqrt(np.mean(d * d))), float(d.max()), len(stars)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--skyreg", default=os.environ.get("SKYREG_EXE", "build/skyreg"))
    ap.add_argument("--out", default=None)
    ap.add_argument("--cases", default="135:25,135:60,135:89,400:43.6")
    ap.add_argument("--max-px", type=float, default=0.02)
    ap.add_argument("--max-blind-px", type=float, default=0.03)
    a = ap.parse_args()
    out = a.out or tempfile.mkdtemp(prefix="skyreg_refraction_")
    # The true weather's refraction against the sea-level standard atmosphere's, the scale a
    # no-hint solve should find (ERFA's A through skyreg.sky is not exposed: the ratio of
    # eraRefco's A is the refractivity's, about pressure / temperature).
    true_scale = (WEATHER["pressure_hpa"] / 1013.25) * (288.15 / (273.15 + WEATHER["temperature_c"]))
    worst = 0.0
    worst_blind = 0.0
    print("%-14s %-10s %9s %9s %6s  %s" % ("case", "weather", "rms px", "max px", "stars", "refraction"))
    for i, case in enumerate(a.cases.split(",")):
        focal, el = (float(x) for x in case.split(":"))
        d = os.path.join(out, "f%g_el%g" % (focal, el))
        os.makedirs(d, exist_ok=True)
        rig = os.path.join(d, "rig.json")
        with open(rig, "w") as f:
            json.dump(rig_for(focal, el, 100 + i), f)
        rc, text = run([a.skyreg, "simulate", "--rig", rig, "--out", d])
        if rc != 0:
            sys.exit("simulate failed: " + text)
        image = os.path.join(d, "cam.fits")
        truth = json.load(open(os.path.join(d, "cam.truth.json")))
        bare = os.path.join(d, "no_weather.fits")
        with fits.open(image) as h:
            for key in ("PRESSURE", "AMBTEMP", "HUMIDITY"):
                h[0].header.remove(key, ignore_missing=True)
            h.writeto(bare, overwrite=True)
        modes = [("header", bare, []), ("given", image, []), ("none", bare, ["--pressure-hpa", "0"]),
                 ("no hint", bare, ["--blind", "--ignore-header"])]
        for mode, path, extra in modes:
            wcs = os.path.join(d, mode.replace(" ", "_") + ".wcs")
            js = os.path.join(d, mode.replace(" ", "_") + ".json")
            rc, text = run([a.skyreg, "solve", path, "--wcs", wcs, "--json", js, "--quiet"] + extra)
            if rc != 0:
                print("%-14s %-10s not solved: %s" % (case, mode, text.strip()[:200]))
                worst = math.inf if mode == "header" else worst
                worst_blind = math.inf if mode == "no hint" else worst_blind
                continue
            rms, mx, n = wcs_error_px(wcs, truth)
            r = json.load(open(js)).get("refraction", {})
            note = ""
            if r.get("assumed"):
                s = r.get("stars_scale_sigma")
                note = "scale %.4f +- %.4f (stars %.4f +- %s)" % (r["scale"], r["scale_sigma"], r["stars_scale"],
                                                               "inf" if s is None else "%.4f" % s)
            elif "model" in r:
                note = "zenith fitted: axis el %.2f (true %g), scale %.3f +- %.3f (true ~%.3f)" % (
                    r["axis_elevation_deg"], el, r["scale"], r["scale_sigma"], true_scale)
            print("%-14s %-10s %9.4f %9.4f %6d  %s" % (case, mode, rms, mx, n, note))
            if mode == "header":
                worst = max(worst, rms)
            if mode == "no hint":
                worst_blind = max(worst_blind, rms)
    print("worst header-only rms %.4f px (target <= %.3f), no-hint rms %.4f px (target <= %.3f); files in %s"
          % (worst, a.max_px, worst_blind, a.max_blind_px, out))
    return 0 if worst <= a.max_px and worst_blind <= a.max_blind_px else 1


if __name__ == "__main__":
    sys.exit(main())
