#!/usr/bin/python3
"""`skyreg bench wide` on the diagonal fisheye and the meteor camera without the peer: the
table's shape, and both WCS (hinted and blind) against the simulator's truth above 5 deg, as
astropy.wcs reads them.

Targets: issue 20's, hinted and blind alike: <= 0.05 px RMS (meteor 0.02). A blind solve has no
site; it fits refraction about a zenith of its own and its WCS leaves out what lies below that
zenith's 5 deg (docs/solve.md). Measured 2026-12-24: blind fisheye 0.0197, meteor 0.0037 px;
before the refraction model 0.26 and 0.056 px, and earlier 30 px (the plane correction sent rays
beyond 90 deg to the other side of the sky) and 37 px (the meteor's fitted k1 thrown away for an
equisolid start). No timing is checked.
Usage: bench_wide_smoke_test.py SKYREG. Exit 0 pass, 1 fail, 77 skipped (no astropy).
"""
import subprocess
import sys


def main():
    skyreg = sys.argv[1]
    if subprocess.run(["/usr/bin/python3", "-c", "import astropy.wcs, numpy"],
                      capture_output=True).returncode != 0:
        print("SKIP: /usr/bin/python3 has no astropy/numpy (the benchmark scores with it)")
        return 77
    cmd = [skyreg, "bench", "wide", "--scenarios", "fisheye-diagonal,meteor", "--pairs", "1", "--no-peer",
           "--grid", "32"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    print(p.stdout)
    failures = []
    if p.returncode != 0:
        failures.append("exit %d: %s" % (p.returncode, p.stderr.strip()[-300:]))
    rows = {}
    for line in p.stdout.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 10 and cells[0] in ("fisheye-diagonal", "meteor"):
            rows[(cells[0], cells[2])] = cells
    limits = {("fisheye-diagonal", "hinted"): 0.05, ("fisheye-diagonal", "blind"): 0.05,
              ("meteor", "hinted"): 0.02, ("meteor", "blind"): 0.02}
    for mode, limit in limits.items():
        if mode not in rows:
            failures.append("no %s row" % (mode,))
            continue
        cells = rows[mode]
        if cells[3] != "solved":
            failures.append("%s: skyreg %s" % (mode, cells[3]))
            continue
        rms = float(cells[5].split("/")[0])
        if not rms <= limit:
            failures.append("%s: WCS vs truth %.4f px RMS (limit %.2f)" % (mode, rms, limit))
        if cells[6] != "-":
            failures.append("%s: a peer column without the peer: %s" % (mode, cells[6]))
    for f in failures:
        print("FAIL " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
