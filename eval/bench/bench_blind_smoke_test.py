#!/usr/bin/python3
"""Smoke test of `skyreg bench blind`: two simulated frames, skyreg only (--skip-peer).

No timing is asserted (tests never time anything). Checked: the run exits 0, the printed table
has its header and one row per frame, and the JSON rows agree with the simulator's truth as the
benchmark scores it: no frame FALSE, every frame solved (fields 10-30 deg, 1600 x 1200, V <= 9:
well inside what blind solving serves), the centre within 0.1 x field and the WCS within 5 px
RMS of the true camera over the frame (a right blind solve is within ~1 px; a wrong scale or
parity is tens of px). Where Debian's astrometry-data-tycho2 is installed, also one narrow row
(a 1.2 deg field rendered from its index files: skyreg's blind retry with them must solve it).
Usage: bench_blind_smoke_test.py SKYREG (exit 77 = skipped: no astropy)
"""
import atexit
import json
import shutil
import os
import subprocess
import sys
import tempfile


def main():
    skyreg = sys.argv[1]
    if subprocess.run(["/usr/bin/python3", "-c", "import astropy.wcs, numpy"],
                      capture_output=True).returncode != 0:
        print("SKIP: /usr/bin/python3 has no astropy/numpy (the benchmark scores with it)")
        return 77
    out = tempfile.mkdtemp(prefix="skyreg_bench_blind_smoke_")
    atexit.register(shutil.rmtree, out, True)  # removed afterwards: CI and developers run it often
    doc_path = os.path.join(out, "bench.json")
    cmd = [skyreg, "bench", "blind", "--skip-peer", "--real", "none", "--simulated", "2",
           "--sim-fov-min-deg", "10", "--sim-fov-max-deg", "30", "--no-24mpx",
           "--star-list-fields", "20", "--json", doc_path, "--keep", os.path.join(out, "work")]
    index = "/usr/share/astrometry"
    narrow = 1 if os.path.isdir(index) and any(f.startswith("index-") for f in os.listdir(index)) else 0
    cmd += ["--narrow", str(narrow), "--narrow-fov-min-deg", "1.2", "--narrow-fov-max-deg", "1.2"]
    want = 2 + narrow
    p = subprocess.run(cmd, capture_output=True, text=True)
    print(p.stdout)
    failures = []
    if p.returncode != 0:
        failures.append("exit %d: %s" % (p.returncode, p.stderr.strip()[-300:]))
    lines = p.stdout.splitlines()
    header = [l for l in lines if l.startswith("| image | kind |")]
    rows = [l for l in lines if l.startswith("| sim") or l.startswith("| narrow")]
    if len(header) != 1 or len(rows) != want:
        failures.append("table: %d header lines and %d frame rows (want 1 and %d)" % (len(header), len(rows), want))
    for l in rows:
        if l.count("|") != 14:
            failures.append("row with %d cells: %s" % (l.count("|") - 1, l))
    if os.path.exists(doc_path):
        doc = json.load(open(doc_path))
        if len(doc["rows"]) != want:
            failures.append("%d JSON rows" % len(doc["rows"]))
        for r in doc["rows"]:
            s = r["skyreg"]
            if s["verdict"] != "solved":
                failures.append("%s: %s (%s)" % (r["name"], s["verdict"], s["note"]))
                continue
            if not (0 <= s["centre_offset_deg"] <= 0.1 * r["field_deg"]):
                failures.append("%s: centre offset %.3f deg" % (r["name"], s["centre_offset_deg"]))
            if not (0 <= s["error_rms_px"] <= 5.0):
                failures.append("%s: WCS %.2f px RMS from the truth" % (r["name"], s["error_rms_px"]))
            if r["solve_field"]["ran"]:
                failures.append("%s: solve-field ran despite --skip-peer" % r["name"])
        if doc["star_list"]["wrong"] != 0:
            failures.append("star lists: %d wrong" % doc["star_list"]["wrong"])
    else:
        failures.append("no JSON written")
    for f in failures:
        print("FAIL " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
