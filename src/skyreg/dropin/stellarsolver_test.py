#!/usr/bin/env python3
"""Debian's StellarSolver 2.4 (the library KStars/Ekos solves with) solving a frame simulated by
`skyreg simulate --scenario small-test` through skyreg's drop-ins, with StellarSolver's own
code building the command lines and reading the results (stellarsolver_harness.cc): its ASTAP
mode (astap_cli, the .ini and .wcs), its local astrometry.net mode (solve-field, then
wcsinfo) and its online astrometry.net mode (the nova API of `skyreg serve`, started here on a
free port: login, upload, submission, job status, calibration, WCS file), each with scale and
position hints and blind. Truth: a TAN WCS fitted by astropy to the
simulator's true star pixels and their ICRS (astropy from the observed az/el): the centre,
the pixel scale and the field size StellarSolver reports must agree with it.

Usage: stellarsolver_test.py HARNESS|none PROGRAM_DIR SKYREG WORK_DIR   (exit 77 = skipped)"""
import json
import os
import shutil
import subprocess
import sys

HARNESS, PROGRAMS, SKYREG, WORK = sys.argv[1:5]
if HARNESS == "none":
    print("skipped: StellarSolver (libstellarsolver-dev) or Qt5 not found at configure time "
          "(libstellarsolver-dev, which tools/install_deps.sh installs; then re-run cmake), or a sanitizer build")
    sys.exit(77)
try:
    import numpy as np
    from astropy.coordinates import SkyCoord
    from astropy.wcs.utils import fit_wcs_from_points
    import astropy.units as u
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from dropin_testing import check, finish, truth_icrs
except ImportError as e:
    print("skipped: %s" % e)
    sys.exit(77)


def harness(args, what, stall_ok=False):
    # A run that does not end in 240 s (it normally takes 1-9 s) fails its checks with the end of
    # StellarSolver's log, and the other cases still run. Exit 3: StellarSolver's online mode
    # stalled by itself (stellarsolver_harness.cc: its client stops listening when the
    # calibration is answered later than its 2 s poll); with stall_ok that is returned as
    # {"stalled": True} for the caller to run once more, else it fails like any other exit.
    try:
        p = subprocess.run([HARNESS] + args, cwd=WORK, capture_output=True, text=True, timeout=240)
    except subprocess.TimeoutExpired as e:
        log = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or "")
        check(False, "%s: the harness did not finish in 240 s; StellarSolver's log ends:\n%s" % (what, log[-3000:]))
        return {"solved": False}
    if p.returncode == 3 and stall_ok:
        print("note  %s: StellarSolver's online mode stalled (skyreg serve's calibration came after its "
              "2 s poll, which StellarSolver 2.4 never recovers from); run once more. Its log ends:\n%s"
              % (what, p.stderr[-1500:]))
        return {"solved": False, "stalled": True}
    check(p.returncode == 0, "%s: harness exit %d\n%s" % (what, p.returncode, p.stderr[-3000:]))
    try:
        return json.loads(p.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return {"solved": False}


def main():
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    subprocess.run([SKYREG, "simulate", "--scenario", "small-test", "--out", "small"], cwd=WORK, check=True, capture_output=True)
    truth = json.load(open(os.path.join(WORK, "small", "small_e1.truth.json")))
    ra, dec, uv, _ = truth_icrs(truth)
    w = fit_wcs_from_points((uv[:, 0], uv[:, 1]), SkyCoord(ra * u.deg, dec * u.deg), projection="TAN")
    centre = w.pixel_to_world(399.5, 299.5)
    scale = 3600 * np.sqrt(abs(np.linalg.det(w.pixel_scale_matrix)))
    b = truth["attitude"]["boresight"]
    image = os.path.join(WORK, "small", "small_e1.fits")
    cases = [("astap", ["35", "39", "%.6f" % b["ra_deg"], "%.6f" % b["dec_deg"]], "ASTAP mode, hinted"),
             ("astap", [], "ASTAP mode, blind"),
             ("astrometry", ["35", "39", "%.6f" % b["ra_deg"], "%.6f" % b["dec_deg"]], "astrometry.net mode, hinted"),
             ("astrometry", [], "astrometry.net mode, blind")]
    cases += [("online", ["35", "39", "%.6f" % b["ra_deg"], "%.6f" % b["dec_deg"]], "online mode (skyreg serve), hinted"),
              ("online", [], "online mode (skyreg serve), blind")]
    server = subprocess.Popen([SKYREG, "serve", "--port", "0", "--data", os.path.join(WORK, "serve")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = server.stdout.readline()
    check("listening on http://" in line, "skyreg serve started: %r" % line)
    url = line.split("listening on ")[1].split("/ ")[0] if "listening on " in line else "http://127.0.0.1:1"
    try:
        run_cases(cases, image, url, centre, scale)
    finally:
        server.terminate()
        server.wait(timeout=30)
    return finish()


def run_cases(cases, image, url, centre, scale):
    for mode, hints, what in cases:
        where = url if mode == "online" else PROGRAMS
        work = os.path.join(WORK, mode + str(len(hints)))
        s = harness([mode, image, where, work] + hints, what, stall_ok=(mode == "online"))
        if s.get("stalled"):
            # StellarSolver's own stall, detected by the harness: the same case once more, which
            # must then pass every check below as a first run would.
            s = harness([mode, image, where, work + "_again"] + hints, what + " (run again after a stall)")
        check(s.get("solved") is True, "%s: StellarSolver reports solved" % what)
        if not s.get("solved"):
            continue
        sep = SkyCoord(s["ra_deg"] * u.deg, s["dec_deg"] * u.deg).separation(centre).arcsec
        # 2" = 0.05 px of 36.8"/px: the centre of a correct solve; a wrong one is degrees off.
        check(sep < 2.0, "%s: centre (%.5f, %.5f) vs truth %.1f\" (limit 2\")" % (what, s["ra_deg"], s["dec_deg"], sep))
        check(abs(abs(s["pixscale_arcsec"]) / scale - 1) < 2e-3,
              "%s: pixel scale %.4f\" vs truth %.4f\" (limit 0.2 %%)" % (what, s["pixscale_arcsec"], scale))
        fw = 800 * scale / 60
        check(abs(abs(s["field_width_arcmin"]) / fw - 1) < 5e-3,
              "%s: field width %.2f' vs truth %.2f' (limit 0.5 %%)" % (what, s["field_width_arcmin"], fw))
        check(s.get("has_wcs") is True, "%s: StellarSolver loaded the .wcs (has_wcs)" % what)


if __name__ == "__main__":
    sys.exit(main())
