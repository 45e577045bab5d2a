#!/usr/bin/env python3
"""astap_cli run with the argument lists N.I.N.A. and StellarSolver pass to ASTAP, on a frame
simulated by `skyreg simulate --scenario small-test` (800 x 600 px, 50 mm, 8.2 x 6.2 deg,
distortion k1 = -0.03, refraction). Truth: the simulator's star pixels, whose observed az/el
astropy (not skyreg) turns into ICRS; the .ini's linear WCS (CRPIX, CRVAL, CD) must put those
stars where the simulator did. Also: CDELT/CROTA against the CD matrix as ASTAP defines them,
the .ini's key order and Pascal number format, and ASTAP's exit codes for a corrupt file (16),
an empty sky (2 or 1) and a missing star database (32).

Usage: astap_cli_test.py ASTAP_CLI SKYREG WORK_DIR   (exit 77 = skipped: no astropy)"""
import math
import os
import re
import shutil
import subprocess
import sys

try:
    import numpy as np
    from astropy.io import fits
    from astropy.wcs import WCS
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from dropin_testing import check, finish, truth_icrs
except ImportError as e:
    print("skipped: %s" % e)
    sys.exit(77)

ASTAP, SKYREG, WORK = sys.argv[1:4]


def run(args, expect=None):
    p = subprocess.run([ASTAP] + args, cwd=WORK, capture_output=True, text=True, timeout=120)
    if expect is not None:
        check(p.returncode == expect, "astap_cli %s: exit %d (expected %d)\n%s%s" % (
            " ".join(args), p.returncode, expect, p.stdout[-800:], p.stderr[-800:]))
    return p


def read_ini(path):
    lines = open(path).read().split("\n")
    return lines, dict(l.split("=", 1) for l in lines if "=" in l)


PASCAL = re.compile(r"^[ -]\d\.\d{16}E[+-]\d{3}$")
SOLVED_KEYS = ["PLTSOLVD", "CRPIX1", "CRPIX2", "CRVAL1", "CRVAL2", "CDELT1", "CDELT2", "CROTA1",
               "CROTA2", "CD1_1", "CD1_2", "CD2_1", "CD2_2", "CMDLINE"]



def ini_wcs(d):
    w = WCS(naxis=2)
    w.wcs.ctype = ["RA---TAN", "DEC--TAN"]
    w.wcs.crpix = [float(d["CRPIX1"]), float(d["CRPIX2"])]
    w.wcs.crval = [float(d["CRVAL1"]), float(d["CRVAL2"])]
    w.wcs.cd = [[float(d["CD1_1"]), float(d["CD1_2"])], [float(d["CD2_1"]), float(d["CD2_2"])]]
    return w


def pixel_errors(w, ra, dec, uv):
    px = np.array(w.all_world2pix(ra, dec, 0)).T
    d = np.hypot(px[:, 0] - uv[:, 0], px[:, 1] - uv[:, 1])
    return float(np.sqrt(np.mean(d * d))), float(d.max())


def check_solved_ini(path, truth, what, width=800, height=600):
    lines, d = read_ini(path)
    keys = [l.split("=", 1)[0] for l in lines if "=" in l]
    check(keys[:len(SOLVED_KEYS)] == SOLVED_KEYS, "%s: .ini keys in ASTAP's order: %s" % (what, keys))
    check(d.get("PLTSOLVD") == "T", "%s: PLTSOLVD=%s" % (what, d.get("PLTSOLVD")))
    bad = [k for k in SOLVED_KEYS[1:-1] if not PASCAL.match(d.get(k, ""))]
    check(not bad, "%s: numbers in Pascal's str() form (' 5.4050000000000000E+002'): %s" % (what, bad))
    check(abs(float(d["CRPIX1"]) - (width + 1) / 2) < 1e-9 and abs(float(d["CRPIX2"]) - (height + 1) / 2) < 1e-9,
          "%s: CRPIX at the image centre (%s, %s)" % (what, d["CRPIX1"], d["CRPIX2"]))
    # CDELT/CROTA vs CD as ASTAP writes them (unit_command_line_solving.pas, 2023 method).
    c1, c2 = float(d["CDELT1"]), float(d["CDELT2"])
    r1, r2 = math.radians(float(d["CROTA1"])), math.radians(float(d["CROTA2"]))
    cd = np.array([[float(d["CD1_1"]), float(d["CD1_2"])], [float(d["CD2_1"]), float(d["CD2_2"])]])
    flip = 1 if c1 > 0 else -1
    expect = np.array([[c1 * math.cos(r1), -c1 * math.sin(r1) * flip], [c2 * math.sin(r2) * flip, c2 * math.cos(r2)]])
    check(np.abs(cd - expect).max() < 1e-12, "%s: CD from CDELT/CROTA as ASTAP defines it (max diff %.2e deg)" % (
        what, np.abs(cd - expect).max()))
    check(np.sign(np.linalg.det(cd)) == np.sign(c1), "%s: parity in the sign of CDELT1 (%+g, det CD %+.3e)" % (
        what, c1, np.linalg.det(cd)))
    # The true plate scale: 9 um / 50.4 mm = 36.83"/px.
    true_scale = 9e-3 / truth["camera"]["focal_mm"] * 180 / math.pi * 3600
    check(abs(abs(c1) * 3600 / true_scale - 1) < 2e-3 and abs(c2 * 3600 / true_scale - 1) < 2e-3,
          "%s: CDELT %.4f / %.4f \"/px vs the simulator's %.4f" % (what, c1 * 3600, c2 * 3600, true_scale))
    ra, dec, uv, _ = truth_icrs(truth)
    rms, worst = pixel_errors(ini_wcs(d), ra, dec, uv)
    # A plain TAN cannot follow k1 = -0.03 (0.12 px at the corners) and the differential
    # refraction across 6 deg at el 43 deg; 0.25 px rms / 0.8 px max holds those with room and
    # fails for a wrong centre, scale, rotation or a half-pixel slip (36"/px).
    check(rms < 0.25 and worst < 0.8, "%s: .ini linear WCS vs truth (%d stars): rms %.3f px, max %.3f px" % (
        what, len(uv), rms, worst))
    return d


def main():
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    subprocess.run([SKYREG, "simulate", "--scenario", "small-test", "--out", "small"], cwd=WORK, check=True,
                   capture_output=True)
    import json
    truth = json.load(open(os.path.join(WORK, "small", "small_e1.truth.json")))
    b = truth["attitude"]["boresight"]
    ra_h, spd = b["ra_deg"] / 15, b["dec_deg"] + 90
    image = os.path.join("small", "small_e1.fits")

    # N.I.N.A. (NINA.PlateSolving.Solvers.ASTAPSolver.GetArguments): -f -fov -z -s -r -ra -spd;
    # reads small_e1.ini beside the image.
    run(["-f", image, "-fov", "6.2", "-z", "0", "-s", "500", "-r", "30", "-ra", "%.6f" % ra_h,
         "-spd", "%.6f" % spd], expect=0)
    d = check_solved_ini(os.path.join(WORK, "small", "small_e1.ini"), truth, "N.I.N.A.")
    check(d["CMDLINE"].endswith("-spd %.6f" % spd), "N.I.N.A.: CMDLINE is the command line: %s" % d["CMDLINE"])
    # CROTA2 against the full WCS's own rotation at the centre (astropy on the .wcs).
    w_full = WCS(fits.Header.fromtextfile(os.path.join(WORK, "small", "small_e1.wcs")))
    c0 = w_full.pixel_to_world(399.5, 299.5)
    c1 = w_full.pixel_to_world(399.5, 300.5)
    pa = c0.position_angle(c1).deg
    diff = (float(d["CROTA2"]) + pa + 180) % 360 - 180
    check(abs(diff) < 0.05, "N.I.N.A.: CROTA2 %s = -(position angle of +y) %.4f deg (diff %.4f)" % (d["CROTA2"], pa, diff))
    ra, dec, uv, _ = truth_icrs(truth)
    rms, worst = pixel_errors(w_full, ra, dec, uv)
    check(rms < 0.05, "N.I.N.A.: the text-style .wcs (TAN-SIP) vs truth: rms %.4f px, max %.4f px" % (rms, worst))
    # N.I.N.A. blind (no coordinates): -r 180.
    run(["-f", image, "-fov", "6.2", "-z", "0", "-s", "500", "-r", "180"], expect=0)
    check_solved_ini(os.path.join(WORK, "small", "small_e1.ini"), truth, "N.I.N.A. blind")

    # StellarSolver (ExternalExtractorSolver::runExternalASTAPSolver): -o BASE.ini -speed auto
    # -f FILE -wcs -z 0 -fov H -ra -spd -r -log, then reads BASE.ini and BASE.wcs (wcslib).
    os.makedirs(os.path.join(WORK, "ss"))
    run(["-o", "ss/solution.ini", "-speed", "auto", "-f", image, "-wcs", "-z", "0", "-fov", "6.19",
         "-ra", str(ra_h), "-spd", str(spd), "-r", "15", "-log"], expect=0)
    check_solved_ini(os.path.join(WORK, "ss", "solution.ini"), truth, "StellarSolver")
    hdr = fits.getheader(os.path.join(WORK, "ss", "solution.wcs"))
    rms, worst = pixel_errors(WCS(hdr), ra, dec, uv)
    check(hdr["NAXIS"] == 0 and rms < 0.05, "StellarSolver: -wcs writes a FITS .wcs (NAXIS 0): vs truth rms %.4f px" % rms)
    check(os.path.exists(os.path.join(WORK, "ss", "solution.log")), "StellarSolver: -log writes solution.log")

    # Poor hints: the field height 2x wrong, the position 90 deg away, unknown flags.
    run(["-f", image, "-fov", "12.4", "-ra", "%.4f" % ((ra_h + 6) % 24), "-spd", "30", "-r", "5",
         "-bogus", "-t", "0.007", "-frobnicate", "7", "-o", "poor"], expect=0)
    d = check_solved_ini(os.path.join(WORK, "poor.ini"), truth, "poor hints")
    check(d.get("WARNING", "").startswith("Warning scale was inaccurate!"),
          "poor hints: WARNING= says the scale was wrong: %s" % d.get("WARNING"))

    # -update: the WCS goes into (a copy of) the FITS file.
    shutil.copy(os.path.join(WORK, image), os.path.join(WORK, "update.fits"))
    run(["-f", "update.fits", "-update"], expect=0)
    hdr = fits.getheader(os.path.join(WORK, "update.fits"))
    rms, worst = pixel_errors(WCS(hdr), ra, dec, uv)
    check(rms < 0.05, "-update: the FITS header's WCS vs truth: rms %.4f px" % rms)

    # Exit codes.
    open(os.path.join(WORK, "corrupt.fits"), "wb").write(open(os.path.join(WORK, image), "rb").read()[:5000])
    run(["-f", "corrupt.fits"], expect=16)
    lines, d = read_ini(os.path.join(WORK, "corrupt.ini"))
    check(lines[0] == "" and d.get("PLTSOLVD") == "F" and d.get("ERROR") == "Error reading image file.",
          "corrupt file: .ini %r" % lines)
    rng = np.random.default_rng(3)
    fits.writeto(os.path.join(WORK, "empty.fits"), (500 + 5 * rng.standard_normal((600, 800))).astype("f4"), overwrite=True)
    p = run(["-f", "empty.fits", "-fov", "6"])
    lines, d = read_ini(os.path.join(WORK, "empty.ini"))
    check(p.returncode in (1, 2) and d.get("PLTSOLVD") == "F", "empty sky: exit %d, PLTSOLVD=%s" % (p.returncode, d.get("PLTSOLVD")))
    check(p.returncode != 2 or d.get("ERROR") == "Not enough stars.", "empty sky: ERROR=%s" % d.get("ERROR"))
    run(["-f", image, "-d", "/nonexistent/astap-data", "-o", "nodb"], expect=32)
    lines, d = read_ini(os.path.join(WORK, "nodb.ini"))
    check(d.get("ERROR") == "No star database found.", "missing catalogue: ERROR=%s" % d.get("ERROR"))
    open(os.path.join(WORK, "bad.dat"), "w").write("this is not a star catalogue\n")
    p = run(["-f", image, "-d", "bad.dat", "-o", "baddb"])
    check(p.returncode == 33, "unreadable catalogue: exit %d (expected 33)" % p.returncode)

    return finish()


if __name__ == "__main__":
    sys.exit(main())
