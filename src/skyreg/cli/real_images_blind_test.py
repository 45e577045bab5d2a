#!/usr/bin/python3
"""Blind solves of the real images of ../shared/data/real, against astrometry.net's solutions.

`skyreg solve IMAGE --blind` with no hint at all on every image. The reference is a peer's
answer (astrometry.net 0.93 with an index from the same KStars catalogue), good to about a pixel
in the middle of a field (data README), so:
  - never wrong: a solved image's WCS must agree with astrometry.net's within 1.5 px RMS over the
    central half of the image (a false solution is tens of degrees off; a 1 px convention error
    in skyreg's WCS would show here as 1 px everywhere);
  - no pixel-convention error: the median over images of the central-half RMS must stay
    under 0.5 px (measured 2026-12-17: 0.17 px over 23 images); a 0.5-1 px slip of the WCS origin would
    move every image by that much, which the per-image 1.5 px gate alone cannot see;
  - a floor on how many are solved (measured 2026-12-17: 24 of 25, every image astrometry.net
    solves plus apod1, which it does not solve with this catalogue; sdss not solved: beyond the
    index's reach);
  - every image not solved exits 1 with a reason (never 2, never a crash).
Usage: real_images_blind_test.py SKYREG DATA_DIR   (exit 77 = skipped: no data or no astropy)
"""
import atexit
import json
import shutil
import os
import subprocess
import sys
import tempfile
import warnings

MIN_SOLVED = 24            # floor: 24 measured (deterministic: no wall-time budget by default)
MAX_MEDIAN_CENTRE_RMS_PX = 0.5  # median over the compared images of the central-half RMS
MAX_CENTRE_RMS_PX = 1.5    # agreement with astrometry.net over the central half
MAX_WHOLE_RMS_PX = 3.0     # and over the whole image (their SIP and ours differ at the edges)


def main():
    skyreg, data = sys.argv[1], sys.argv[2]
    table = os.path.join(data, "astrometry-net-solutions.tsv")
    if not os.path.exists(table):
        print(f"SKIP: {table} absent (../shared/data is not part of the project)")
        return 77
    try:
        # The grid comparison is the benchmark tool's (tools/real_images_blind.py), one code.
        sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "tools"))
        from real_images_blind import compare as compare_wcs
    except ImportError as e:
        print(f"SKIP: astropy/numpy not importable by /usr/bin/python3 ({e})")
        return 77
    warnings.simplefilter("ignore")
    rows = []
    with open(table) as f:
        header = f.readline().rstrip("\n").split("\t")
        rows = [dict(zip(header, line.rstrip("\n").split("\t"))) for line in f]
    out = tempfile.mkdtemp(prefix="skyreg_blind_real_")
    atexit.register(shutil.rmtree, out, True)  # removed afterwards: CI and developers run it often
    failures, solved, centre_rms = [], 0, []
    for r in rows:
        name = os.path.splitext(os.path.basename(r["image"]))[0]
        wcs_out, json_out = os.path.join(out, name + ".wcs"), os.path.join(out, name + ".json")
        p = subprocess.run([skyreg, "solve", os.path.join(data, r["image"]), "--blind", "--quiet",
                            "--wcs", wcs_out, "--json", json_out], capture_output=True, text=True)
        if p.returncode not in (0, 1):
            failures.append(f"{name}: exit {p.returncode}: {p.stderr.strip()}")
            continue
        d = json.load(open(json_out))
        if p.returncode == 1:
            if d["solved"] or not d["reason"]:
                failures.append(f"{name}: exit 1 without a reason")
            print(f"{name}: not solved: {d['reason'][:100]}")
            continue
        solved += 1
        ref = os.path.join(data, "astrometry-net-wcs", r["image"].split("/")[1], name + ".wcs")
        if r["solved"] != "yes" or not os.path.exists(ref):
            print(f"{name}: solved ({len(d['stars'])} stars); astrometry.net has no solution to compare")
            continue
        w, h = d["camera"]["width"], d["camera"]["height"]
        rms, worst, rms_c = compare_wcs(ref, wcs_out, w, h)
        centre_rms.append(rms_c)
        print(f"{name}: solved, vs astrometry.net RMS {rms:.2f} px (centre {rms_c:.2f}, max {worst:.2f})")
        if not (rms_c <= MAX_CENTRE_RMS_PX and rms <= MAX_WHOLE_RMS_PX):
            failures.append(f"{name}: WCS differs from astrometry.net's: centre RMS {rms_c:.2f} px, "
                            f"whole RMS {rms:.2f} px")
    centre_rms.sort()
    median_c = centre_rms[len(centre_rms) // 2] if centre_rms else 0.0
    print(f"median central-half RMS vs astrometry.net over {len(centre_rms)} images: {median_c:.3f} px "
          f"(gate {MAX_MEDIAN_CENTRE_RMS_PX})")
    if median_c > MAX_MEDIAN_CENTRE_RMS_PX:
        failures.append(f"median central-half RMS {median_c:.3f} px: a pixel-convention error?")
    print(f"solved {solved} of {len(rows)} blind (floor {MIN_SOLVED})")
    if solved < MIN_SOLVED:
        failures.append(f"only {solved} solved (floor {MIN_SOLVED})")
    for f in failures:
        print("FAIL " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
