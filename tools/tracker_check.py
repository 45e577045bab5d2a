#!/usr/bin/python3
"""Star-tracker frames (issue 21 section 2) scored against the simulator's truth.

For each scenario (`star-tracker`, `star-tracker-wide`, `star-tracker-sparse`) the exposures are
simulated and each frame is solved twice: hinted (`skyreg solve FRAME.fits`: site, time and the
reported pointing from its header) and blind (`skyreg solve FRAME.png --blind`: the 8-bit PNG
with no hint at all). Per solve:
- solved or not;
- identified: the solution's stars that are not outliers;
- wrong: identified stars whose detection is not the light of that catalogue star: no rendered
  star within 1.5 px of the measured position (a hot pixel or noise), or the nearest rendered
  star there is another star;
- WCS vs truth: every rendered in-image star's true pixel (truth u_px, v_px) against the WCS
  pixel of its true ICRS place (its true observed az/el turned back into ICRS by ERFA,
  skyreg.sky.radec, no atmosphere as simulated), rms and max in px.

Usage: PYTHONPATH=build/python /usr/bin/python3 tools/tracker_check.py [--build build]
       [--out DIR] [--scenarios star-tracker,star-tracker-wide,star-tracker-sparse]
       [--modes hinted,blind] [--simulate-build DIR]
       [--solve-args '--threshold 3']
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


def wcs_vs_truth(path, truth):
    w = WCS(fits.getheader(path))
    site = truth["inputs"]["site"]
    stars = [s for s in truth["stars"] if s.get("in_image") and not s.get("companion")]
    az = np.array([s["az_deg"] for s in stars])
    el = np.array([s["el_deg"] for s in stars])
    uv = np.array([[s["u_px"], s["v_px"]] for s in stars])
    ra, dec = skyreg.sky.radec(az, el, site=(site["lon_deg"], site["lat_deg"], site["height_m"]),
                               time=truth["exposure"]["time_utc"], pressure_hpa=0.0)
    px = np.array(w.all_world2pix(np.asarray(ra), np.asarray(dec), 0, tolerance=1e-8,
                                  maxiter=200, quiet=True)).T
    d = np.hypot(px[:, 0] - uv[:, 0], px[:, 1] - uv[:, 1])
    return float(np.sqrt(np.mean(d * d))), float(d.max())


def score(solution, truth):
    rendered = [s for s in truth["stars"] if s.get("in_image")]
    uv = np.array([[s["u_px"], s["v_px"]] for s in rendered])
    identified = [s for s in solution.get("stars", []) if not s.get("outlier")]
    by_id = {str(s["id"]): s for s in truth["stars"]}
    wrong = []
    for s in identified:
        d = np.hypot(uv[:, 0] - s["measured_u_px"], uv[:, 1] - s["measured_v_px"])
        j = int(np.argmin(d))
        t = by_id.get(str(s["catalog_id"]))
        # Right when the named star was rendered within 1.5 px of the detection, and no
        # rendered star brighter than it by more than 1 mag is nearer (its light, not this one's).
        ok = t is not None and np.hypot(t["u_px"] - s["measured_u_px"], t["v_px"] - s["measured_v_px"]) <= 1.5
        if ok and str(rendered[j]["id"]) != str(t["id"]) and rendered[j]["mag"] < t["mag"] - 1.0:
            ok = False
        if not ok:
            wrong.append((s["catalog_id"], round(float(d[j]), 2), round(s["residual_px"], 2)))
    return len(identified), wrong


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--out", default=None)
    ap.add_argument("--simulate-build", default=None,
                    help="build whose skyreg simulates (default --build): to score an older solve")
    ap.add_argument("--scenarios", default="star-tracker,star-tracker-wide,star-tracker-sparse")
    ap.add_argument("--modes", default="hinted,blind")
    ap.add_argument("--solve-args", default="", help="extra skyreg solve flags, e.g. '--threshold 3'")
    args = ap.parse_args()
    exe = os.path.join(args.build, "skyreg")
    out = args.out or tempfile.mkdtemp(prefix="tracker_check_")
    failures = 0
    print(f"{'scenario':18} {'frame':10} {'mode':6} {'solved':6} {'det':>5} {'ident':>5} "
          f"{'wrong':>5} {'rms':>6} {'wcs_rms':>8} {'wcs_max':>8}")
    for scenario in args.scenarios.split(","):
        d = os.path.join(out, scenario)
        subprocess.run([os.path.join(args.simulate_build or args.build, "skyreg"), "simulate", "--scenario", scenario, "--out", d], check=True,
                       capture_output=True)
        stems = sorted(f[:-11] for f in os.listdir(d) if f.endswith(".truth.json"))
        for stem in stems:
            truth = json.load(open(os.path.join(d, stem + ".truth.json")))
            for mode in args.modes.split(","):
                image = os.path.join(d, stem + (".fits" if mode == "hinted" else ".png"))
                js = os.path.join(d, f"{stem}.{mode}.json")
                wcs = os.path.join(d, f"{stem}.{mode}.wcs")
                for f in (js, wcs):
                    if os.path.exists(f):
                        os.remove(f)
                cmd = [exe, "solve", image, "--json", js, "--wcs", wcs, "--quiet"]
                if mode == "blind":
                    cmd.append("--blind")
                cmd += args.solve_args.split()
                p = subprocess.run(cmd, capture_output=True, text=True)
                sol = json.load(open(js)) if os.path.exists(js) else {}
                solved = p.returncode == 0 and os.path.exists(wcs)
                det = sol.get("detection", {}).get("stars", 0)
                if solved:
                    n, wrong = score(sol, truth)
                    wrms, wmax = wcs_vs_truth(wcs, truth)
                    print(f"{scenario:18} {stem:10} {mode:6} {'yes':6} {det:5d} {n:5d} {len(wrong):5d} "
                          f"{sol.get('rms_residual_px', float('nan')):6.3f} {wrms:8.3f} {wmax:8.3f}")
                    if wrong:
                        print("    wrong (catalog id, px to nearest rendered star, residual px):",
                              wrong[:12])
                    failures += len(wrong) > 0
                else:
                    failures += 1
                    why = (p.stdout + p.stderr).strip().splitlines()
                    print(f"{scenario:18} {stem:10} {mode:6} {'no':6} {det:5d}   -- {why[-1] if why else ''}")
    print(f"frames in {out}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
