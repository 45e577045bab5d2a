#!/usr/bin/env python3
"""Real all-sky frame, judged by the sky itself (issue 20 section 5).

The Svalbard frame (data/real/images/allsky/LYR-Sony-111220_200933.jpg: Sony a7s with a
circular fisheye at the Kjell Henriksen Observatory, Longyearbyen, 78.15 N 16.04 E 520 m; the
file name and the EXIF DateTime give 2020-12-11 20:09) has no reference solution. skyreg solves
it from the site, the time, "pointing up" (az 0, el 90, 10 deg tolerance) and a nominal 8 mm
lens on 8.4 um pixels, with no projection given (the solve identifies it as a fisheye and
chooses the projection). The solution is judged zone by zone from the zenith to the horizon:
in each band of elevation the identified stars and their median residual (detected centroid vs
the catalogue star through the solution); every band down to 5 deg must hold at least 20 stars
at a median residual of 1 px or less. The elevation of a star is taken from its radius through the solved fisheye
(theta = r / f for the equidistant and equisolid models near enough for 15-30 deg zones; the
camera points within 2 deg of the zenith).

Usage: real_allsky_test.py SKYREG REAL_DIR (../shared/data/real; exit 77 when the frame is absent)
"""
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path


def main():
    skyreg, data = sys.argv[1], Path(sys.argv[2])
    frame = data / "images/allsky/LYR-Sony-111220_200933.jpg"
    if not frame.exists():
        print(f"skip: {frame} absent")
        return 77
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "lyr.json"
        cmd = [skyreg, "solve", str(frame), "--site", "16.04,78.15,520", "--time",
               "2020-12-11T20:09:33Z", "--pointing-azel", "0,90,0", "--focal-mm", "8",
               "--pixel-um", "8.4", "--pointing-tol-deg", "10", "--focal-tol", "0.2",
               "--json", str(out), "--quiet"]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            print("FAIL: not solved:", run.stdout, run.stderr)
            return 1
        result = json.loads(out.read_text())
    cam = result["camera"]
    f, cx, cy = abs(cam["fx_px"]), cam["cx_px"], cam["cy_px"]
    projection = cam["projection"]
    print(f"solved as {projection}, f {f:.1f} px, centre ({cx:.1f}, {cy:.1f}), "
          f"{len(result['stars'])} stars, rms {result['rms_residual_px']:.3f} px")

    def elevation_deg(u, v):
        r = math.hypot(u - cx, v - cy)
        theta = r / f if projection == "equidistant" else 2 * math.asin(min(1.0, r / (2 * f)))
        return 90.0 - math.degrees(theta)

    zones = [(60, 90), (30, 60), (15, 30), (5, 15)]
    failures = []
    print("| elevation | identified | median residual px |")
    print("|---|---|---|")
    for lo, hi in zones:
        res = [s["residual_px"] for s in result["stars"]
               if not s["outlier"] and lo <= elevation_deg(s["measured_u_px"], s["measured_v_px"]) < hi]
        res.sort()
        median = res[len(res) // 2] if res else float("nan")
        print(f"| {lo}-{hi} deg | {len(res)} | {median:.3f} |")
        if len(res) < 20 or not median <= 1.0:
            failures.append(f"zone {lo}-{hi} deg: {len(res)} stars, median residual {median}")
    if projection not in ("equidistant", "equisolid"):
        failures.append(f"projection {projection}: a circular fisheye is equidistant or equisolid")
    if len(result["stars"]) < 1000:
        failures.append(f"only {len(result['stars'])} stars identified")
    for f_ in failures:
        print("FAIL:", f_)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
