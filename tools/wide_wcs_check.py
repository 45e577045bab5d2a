#!/usr/bin/python3
"""The WCS of wide and fisheye cameras against the simulator's truth (issue 20 section 3).

For each scenario (`allsky`, `fisheye-diagonal`, `meteor`) the frame is simulated, solved by
`skyreg solve FRAME --wcs` from its header (site, time, weather), and by the drop-in
`solve-field` (its .wcs, and again with `--crpix-center --tweak-order 3`); each .wcs is read by astropy.wcs (all_world2pix, SIP included) and
compared with the simulator's truth: every rendered star above 5 deg elevation, its true pixel
(truth.json u_px, v_px, noise-free) against the WCS pixel of its true ICRS place (the star's
true observed az/el turned back into ICRS by ERFA with the scenario's weather,
skyreg.sky.radec, as tools/refraction_check.py does).

Usage: PYTHONPATH=build/python /usr/bin/python3 tools/wide_wcs_check.py [--build build]
       [--out DIR] [--scenarios allsky,fisheye-diagonal,meteor]
Prints one row per scenario and program: CTYPE1, SIP order, rms and max |WCS - truth| in
pixels over the stars, and the fit's own figures against the solved model (the header's
COMMENT). Exit 1 when a solve fails or a .wcs is missing.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
from astropy.io import fits
from astropy.wcs import WCS

import skyreg


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


def wcs_vs_truth(path, truth):
    header = fits.getheader(path)
    w = WCS(header)
    inputs = truth["inputs"]
    site = (inputs["site"]["lon_deg"], inputs["site"]["lat_deg"], inputs["site"]["height_m"])
    weather = inputs.get("weather", {})
    stars = [s for s in truth["stars"]
             if s.get("in_image") and not s.get("companion") and s["el_deg"] >= 5.0]
    az = np.array([s["az_deg"] for s in stars])
    el = np.array([s["el_deg"] for s in stars])
    uv = np.array([[s["u_px"], s["v_px"]] for s in stars])
    ra, dec = skyreg.sky.radec(az, el, site=site, time=inputs["time"],
                               pressure_hpa=weather.get("pressure_hpa", 0.0),
                               temperature_c=weather.get("temperature_c", 0.0),
                               humidity=weather.get("relative_humidity", 0.0))
    px = np.array(w.all_world2pix(np.asarray(ra), np.asarray(dec), 0, tolerance=1e-8,
                                  maxiter=200, quiet=True)).T
    d = np.hypot(px[:, 0] - uv[:, 0], px[:, 1] - uv[:, 1])
    comment = " ".join(str(c) for c in header.get("COMMENT", []) if "camera model" in str(c) or
                       "points" in str(c) or "inverse" in str(c))
    return {"ctype": header["CTYPE1"], "order": header.get("A_ORDER", 0),
            "rms": float(np.sqrt(np.mean(d * d))), "max": float(d.max()), "stars": len(stars),
            "comment": comment}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--build", default="build")
    parser.add_argument("--out", default=None)
    parser.add_argument("--scenarios", default="allsky,fisheye-diagonal,meteor")
    args = parser.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="skyreg_wide_wcs_")
    skyreg_bin = os.path.join(args.build, "skyreg")
    solve_field = os.path.join(args.build, "solve-field")
    failed = False
    for scenario in args.scenarios.split(","):
        d = os.path.join(out, scenario)
        rc, text = run([skyreg_bin, "simulate", "--scenario", scenario, "--out", d])
        if rc != 0:
            print("%s: simulate failed: %s" % (scenario, text))
            failed = True
            continue
        frame = [f for f in os.listdir(d) if f.endswith(".fits")][0]
        stem = frame[:-5]
        truth = json.load(open(os.path.join(d, stem + ".truth.json")))
        fits_path = os.path.join(d, frame)
        rc, text = run([skyreg_bin, "solve", fits_path, "--wcs", os.path.join(d, "skyreg.wcs"),
                        "--json", os.path.join(d, "skyreg.json"), "--quiet"])
        rows = []
        if rc == 0:
            rows.append(("skyreg solve --wcs", os.path.join(d, "skyreg.wcs")))
        else:
            print("%s: skyreg solve: exit %d %s" % (scenario, rc, text.strip()[-300:]))
            failed = True
        sf_dir = os.path.join(d, "solve-field")
        os.makedirs(sf_dir, exist_ok=True)
        rc, text = run([solve_field, fits_path, "--dir", sf_dir, "--overwrite", "--no-plots"])
        if rc == 0 and os.path.exists(os.path.join(sf_dir, stem + ".wcs")):
            rows.append(("solve-field .wcs", os.path.join(sf_dir, stem + ".wcs")))
        else:
            print("%s: solve-field: exit %d %s" % (scenario, rc, text.strip()[-300:]))
            failed = True
        cc_dir = os.path.join(d, "solve-field-crpix-center")
        os.makedirs(cc_dir, exist_ok=True)
        rc, text = run([solve_field, fits_path, "--dir", cc_dir, "--overwrite", "--no-plots",
                        "--crpix-center", "--tweak-order", "3"])
        if rc == 0 and os.path.exists(os.path.join(cc_dir, stem + ".wcs")):
            rows.append(("--crpix-center", os.path.join(cc_dir, stem + ".wcs")))
        else:
            print("%s: solve-field --crpix-center: exit %d %s" % (scenario, rc, text.strip()[-300:]))
            failed = True
        for what, path in rows:
            r = wcs_vs_truth(path, truth)
            print("%-17s %-18s %-13s order %d: vs truth (%d stars >= 5 deg) rms %.4f px, max %.4f px"
                  % (scenario, what, r["ctype"], r["order"], r["stars"], r["rms"], r["max"]))
            print("    header: %s" % r["comment"])
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
