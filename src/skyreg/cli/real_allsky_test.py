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
at a median residual of 1 px or less. The elevation of a star is that of its pixel's ray through
the solved camera (projection, Kannala-Brandt terms and attitude from the JSON, inverted here).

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

    k1, k2, k3 = cam["k1"], cam["k2"], cam["k3"]
    q = result["attitude"]["cam_from_enu"]
    w, x, y, z = q["w"], q["x"], q["y"], q["z"]
    # Row 2 of enu_from_cam = column 2 of cam_from_enu's rotation matrix: the up component.
    up_from_cam = (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y))

    def elevation_deg(u, v):
        """Elevation of the pixel's ray through the solved fisheye (camera/intrinsics.h's model,
        inverted here: r -> theta_d by the projection, theta_d -> theta by bisection)."""
        xd, yd = (u - cx) / cam["fx_px"], (v - cy) / cam["fy_px"]
        r = math.hypot(xd, yd)
        g_inverse = {"equidistant": lambda r: r, "equisolid": lambda r: 2 * math.asin(min(1.0, r / 2)),
                     "stereographic": lambda r: 2 * math.atan(r / 2),
                     "orthographic": lambda r: math.asin(min(1.0, r))}[projection]
        theta_d = g_inverse(r)
        lo, hi = 0.0, math.pi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            s = mid * mid
            if mid * (1 + s * (k1 + s * (k2 + s * k3))) < theta_d:
                lo = mid
            else:
                hi = mid
        theta = 0.5 * (lo + hi)
        ray = (math.sin(theta) * xd / r, math.sin(theta) * yd / r, math.cos(theta)) if r > 0 else (0, 0, 1)
        return math.degrees(math.asin(sum(a * b for a, b in zip(up_from_cam, ray))))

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
