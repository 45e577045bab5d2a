#!/usr/bin/env python3
"""solve-field and wcsinfo run with the argument lists StellarSolver and Siril pass to
astrometry.net, on a frame simulated by `skyreg simulate --scenario small-test` and on star
lists (.xyls FITS tables) made here with astropy from the simulator's true star pixels.
Truth: the simulator's star pixels, whose observed az/el astropy turns into ICRS; wcsinfo's
figures against astropy.wcs on the same .wcs file (centre, scale, parity, field size, h:m:s);
the .corr's identifications against the simulator's catalogue indices.

Usage: solve_field_test.py SOLVE_FIELD WCSINFO SKYREG WORK_DIR   (exit 77 = skipped)"""
import json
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
    import astropy.units as u
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from dropin_testing import check, finish, truth_icrs
except ImportError as e:
    print("skipped: %s" % e)
    sys.exit(77)

SOLVE_FIELD, WCSINFO, SKYREG, WORK = sys.argv[1:5]


def run(program, args, expect=0):
    p = subprocess.run([program] + args, cwd=WORK, capture_output=True, text=True, timeout=120)
    check(p.returncode == expect, "%s %s: exit %d (expected %d)\n%s%s" % (
        os.path.basename(program), " ".join(args), p.returncode, expect, p.stdout[-1500:], p.stderr[-800:]))
    return p



def wcs_vs_truth(path, truth, what, limit_px):
    w = WCS(fits.getheader(os.path.join(WORK, path)))
    ra, dec, uv, _ = truth_icrs(truth)
    px = np.array(w.all_world2pix(ra, dec, 0)).T
    d = np.hypot(px[:, 0] - uv[:, 0], px[:, 1] - uv[:, 1])
    rms = float(np.sqrt(np.mean(d * d)))
    check(rms < limit_px, "%s: the .wcs vs truth (%d stars): rms %.4f px, max %.4f px (limit rms %.2f)" % (
        what, len(d), rms, d.max(), limit_px))
    return w


def wcsinfo(path):
    p = run(WCSINFO, [path])
    return dict(line.split(" ", 1) for line in p.stdout.splitlines() if " " in line)


def check_wcsinfo(path, what):
    """wcsinfo's figures against astropy.wcs on the same file (astrometry.net's definitions)."""
    info = wcsinfo(path)
    for key in ["ra_center", "dec_center", "orientation_center", "fieldw", "fieldh", "fieldunits",
                "ra_center_hms", "dec_center_dms", "pixscale", "parity"]:
        check(key in info, "%s: wcsinfo prints %s" % (what, key))
    h = fits.getheader(os.path.join(WORK, path))
    w = WCS(h)
    W, H = h["IMAGEW"], h["IMAGEH"]
    c = w.pixel_to_world((W - 1) / 2, (H - 1) / 2)  # FITS pixel ((W+1)/2, (H+1)/2)
    check(abs(float(info["ra_center"]) - c.ra.deg) < 1e-7 and abs(float(info["dec_center"]) - c.dec.deg) < 1e-7,
          "%s: ra/dec_center %s %s = astropy's centre %.9f %.9f" % (what, info["ra_center"], info["dec_center"], c.ra.deg, c.dec.deg))
    check(info["ra_center_hms"] == c.ra.to_string(unit=u.hour, sep=":", precision=3, pad=True) and
          info["dec_center_dms"] == c.dec.to_string(unit=u.deg, sep=":", precision=3, pad=True, alwayssign=True),
          "%s: %s %s as astropy writes them" % (what, info["ra_center_hms"], info["dec_center_dms"]))
    cd = w.wcs.cd if w.wcs.has_cd() else w.wcs.get_pc() * w.wcs.cdelt[:, None]
    det = np.linalg.det(cd)
    check(abs(float(info["pixscale"]) - 3600 * math.sqrt(abs(det))) < 1e-6 and int(info["parity"]) == (1 if det >= 0 else -1),
          "%s: pixscale %s, parity %s from det CD %.3e" % (what, info["pixscale"], info["parity"], det))
    # Field width through the middle row, edge to edge (astrometry.net's sip_get_field_size).
    mid = w.pixel_to_world([-0.5, (W - 1) / 2, W - 0.5], [(H - 1) / 2] * 3)
    width = (mid[0].separation(mid[1]) + mid[1].separation(mid[2])).deg
    mid = w.pixel_to_world([(W - 1) / 2] * 3, [-0.5, (H - 1) / 2, H - 0.5])
    height = (mid[0].separation(mid[1]) + mid[1].separation(mid[2])).deg
    check(info["fieldunits"] == "degrees" and abs(float(info["fieldw"]) - width) < 6e-3 and abs(float(info["fieldh"]) - height) < 6e-3,
          "%s: field %s x %s %s vs astropy %.4f x %.4f deg" % (what, info["fieldw"], info["fieldh"], info["fieldunits"], width, height))
    # Orientation: astrometry.net's formula on astropy's CD.
    p = 1 if det >= 0 else -1
    orient = -math.degrees(math.atan2(p * cd[1, 0] - cd[0, 1], p * cd[0, 0] + cd[1, 1]))
    check(abs(float(info["orientation"]) - orient) < 1e-5, "%s: orientation %s vs %.6f" % (what, info["orientation"], orient))
    # The Mercator lines: astrometry.net's definitions (x = RA / 360, y = 1/2 + asinh(tan Dec) /
    # 2 pi) on astropy's centre, and, where astrometry.net is installed, its own wcsinfo.
    check(abs(float(info["ra_center_merc"]) - c.ra.deg / 360) < 1e-8 and
          abs(float(info["dec_center_merc"]) - (0.5 + math.asinh(math.tan(c.dec.rad)) / (2 * math.pi))) < 1e-8,
          "%s: ra/dec_center_merc %s %s" % (what, info["ra_center_merc"], info["dec_center_merc"]))
    peer = shutil.which("wcsinfo", path="/usr/bin")
    if peer:
        out = subprocess.run([peer, os.path.join(WORK, path)], capture_output=True, text=True).stdout
        theirs = dict(line.split(" ", 1) for line in out.splitlines() if " " in line)
        for key in ["ra_center_merc", "dec_center_merc", "ra_min_merc", "ra_max_merc", "dec_min_merc",
                    "dec_max_merc", "merc_diff"]:
            check(key in theirs and key in info and abs(float(info[key]) - float(theirs[key])) < 2e-5,
                  "%s: %s %s vs astrometry.net's wcsinfo %s" % (what, key, info.get(key), theirs.get(key)))
        check(info.get("merczoom") == theirs.get("merczoom"),
              "%s: merczoom %s vs astrometry.net's %s" % (what, info.get("merczoom"), theirs.get("merczoom")))
    else:
        print("note  astrometry.net's wcsinfo absent: Mercator lines checked by their definition only")
    return info


def write_xyls(path, stars, columns=("X", "Y", "FLUX"), mag=False, image_size=True):
    x = np.array([s["u_px"] + 1 for s in stars])
    y = np.array([s["v_px"] + 1 for s in stars])
    cols = [fits.Column(name=columns[0], format="D", array=x), fits.Column(name=columns[1], format="D", array=y)]
    flux = np.array([s["flux_e"] for s in stars])
    cols.append(fits.Column(name=columns[2], format="D", array=-2.5 * np.log10(flux) if mag else flux))
    table = fits.BinTableHDU.from_columns(cols)
    if image_size:
        table.header["IMAGEW"] = 800
        table.header["IMAGEH"] = 600
    fits.HDUList([fits.PrimaryHDU(), table]).writeto(os.path.join(WORK, path), overwrite=True)


def main():
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    subprocess.run([SKYREG, "simulate", "--scenario", "small-test", "--out", "small"], cwd=WORK, check=True, capture_output=True)
    truth = json.load(open(os.path.join(WORK, "small", "small_e1.truth.json")))
    b = truth["attitude"]["boresight"]
    _, _, _, stars = truth_icrs(truth)
    shuffled = sorted(stars, key=lambda s: (s["u_px"] * 7919) % 101)  # not in brightness order

    # StellarSolver (ExternalExtractorSolver::getSolverArgsList), image input, scale in
    # arcsecperpix and a position: the exact list, then wcsinfo on the .wcs.
    common = ["-O", "--no-plots", "--no-verify", "--crpix-center", "--match", "none", "--corr", "none",
              "--new-fits", "none", "--rdls", "none", "--objs", "500", "--odds-to-solve", "1e+09",
              "--odds-to-tune-up", "1e+06"]
    run(SOLVE_FIELD, common + ["--downsample", "2", "-L", "35", "-H", "39", "-u", "app", "-3", "%.6f" % b["ra_deg"],
                               "-4", "%.6f" % b["dec_deg"], "-5", "15", "--no-remove-lines", "--uniformize", "0",
                               "--fits-image", "-v", "--backend-config", "ss.cfg", "--cancel", "ss.cancel",
                               "-W", "ss.wcs", "small/small_e1.fits"])
    wcs_vs_truth("ss.wcs", truth, "StellarSolver image", 0.05)
    check_wcsinfo("ss.wcs", "StellarSolver image")
    # --crpix-center: CRPIX at the image centre, FITS ((800 + 1) / 2, (600 + 1) / 2), read by astropy.
    from astropy.io import fits as _fits
    header = _fits.Header.fromfile(os.path.join(WORK, "ss.wcs"))
    check(abs(header["CRPIX1"] - 400.5) < 1e-9 and abs(header["CRPIX2"] - 300.5) < 1e-9,
          "--crpix-center: CRPIX (%s, %s), expected (400.5, 300.5)" % (header["CRPIX1"], header["CRPIX2"]))
    # StellarSolver with its own extraction: an .xyls with X_IMAGE/Y_IMAGE/MAG_AUTO.
    write_xyls("ss.xyls", shuffled, ("X_IMAGE", "Y_IMAGE", "MAG_AUTO"), mag=True, image_size=False)
    run(SOLVE_FIELD, common + ["-L", "7", "-H", "9", "-u", "degwidth", "--width", "800", "--height", "600",
                               "--x-column", "X_IMAGE", "--y-column", "Y_IMAGE", "--sort-column", "MAG_AUTO",
                               "--sort-ascending", "--no-remove-lines", "--uniformize", "0", "-vv",
                               "--backend-config", "ss.cfg", "--cancel", "ss.cancel", "-W", "ss_xy.wcs", "ss.xyls"])
    wcs_vs_truth("ss_xy.wcs", truth, "StellarSolver star list", 0.05)
    check_wcsinfo("ss_xy.wcs", "StellarSolver star list")

    # Siril (astrometry_solver.c local_asnet_platesolve): an .xyls of X, Y, FLUX; stdout's
    # "Field center" line; the .wcs beside the table.
    write_xyls("siril.xyls", shuffled)
    p = run(SOLVE_FIELD, ["-C", "stop", "--temp-axy", "-p", "-O", "-N", "none", "-R", "none", "-M", "none",
                          "-B", "none", "-U", "none", "-S", "none", "--crpix-center", "-s", "FLUX",
                          "-u", "arcsecperpix", "-L", "33.150", "-H", "40.516", "-l", "10", "-T",
                          "--ra", "%f" % b["ra_deg"], "--dec", "%f" % b["dec_deg"], "--radius", "10.0", "siril.xyls"])
    m = re.search(r"^Field center: \(RA,Dec\) = \(([-0-9.]+), ([-0-9.]+)\) deg\.$", p.stdout, re.M)
    check(m is not None and re.search(r"^Field center: \(RA H:M:S, Dec D:M:S\) = \(\d\d:\d\d:\d\d\.\d{3}, [+-]\d\d:\d\d:\d\d\.\d{3}\)\.$", p.stdout, re.M) is not None,
          "Siril: the Field center lines on stdout")
    w = wcs_vs_truth("siril.wcs", truth, "Siril star list", 0.05)
    if m:
        c = w.pixel_to_world(399.5, 299.5)
        check(abs(float(m.group(1)) - c.ra.deg) < 1e-6 and abs(float(m.group(2)) - c.dec.deg) < 1e-6,
              "Siril: Field center (%s, %s) is the .wcs's centre" % (m.group(1), m.group(2)))
    check(not os.path.exists(os.path.join(WORK, "siril.solved")), "Siril: -S none writes no .solved")
    p = run(SOLVE_FIELD, ["--version"])
    check(p.stdout.strip() != "", "--version prints a version: %s" % p.stdout.strip())

    # Poor hints: the scale 2x off still solves (retried over every scale).
    run(SOLVE_FIELD, ["-O", "-p", "-L", "70", "-H", "80", "-u", "app", "-W", "poor.wcs", "siril.xyls"])
    wcs_vs_truth("poor.wcs", truth, "scale 2x off", 0.05)

    # .corr and .rdls (section 4): the identifications against the simulator's catalogue indices.
    run(SOLVE_FIELD, ["-O", "-p", "--corr", "t.corr", "--rdls", "t.rdls", "-W", "t.wcs", "--solved", "t.solved",
                      "small/small_e1.fits"])
    corr = fits.getdata(os.path.join(WORK, "t.corr"), 1)
    by_index = {s["catalog_index"]: s for s in stars}
    wrong = [int(r["index_id"]) for r in corr if int(r["index_id"]) not in by_index or
             math.hypot(r["field_x"] - 1 - by_index[int(r["index_id"])]["u_px"], r["field_y"] - 1 - by_index[int(r["index_id"])]["v_px"]) > 1.0]
    resid = np.hypot(corr["field_x"] - corr["index_x"], corr["field_y"] - corr["index_y"])
    check(len(corr) > 200 and not wrong, ".corr: %d matches, %d not the simulator's star at that pixel" % (len(corr), len(wrong)))
    check(float(np.median(resid)) < 0.3, ".corr: median field-index distance %.3f px" % float(np.median(resid)))
    rd = fits.getdata(os.path.join(WORK, "t.rdls"), 1)
    px = np.array(WCS(fits.getheader(os.path.join(WORK, "t.wcs"))).all_world2pix(rd["RA"], rd["DEC"], 0)).T
    inside = (px[:, 0] > -1) & (px[:, 0] < 800) & (px[:, 1] > -1) & (px[:, 1] < 600)
    check(len(rd) >= len(corr) and inside.all(), ".rdls: %d catalogue stars, all inside the image" % len(rd))
    check(open(os.path.join(WORK, "t.solved"), "rb").read() == b"\x01", "--solved: one byte 1")

    # The RMS line, and a .new FITS file for a PNG input (the image solved, with the WCS).
    p = run(SOLVE_FIELD, ["-O", "-p", "-N", "png.new", "-W", "png.wcs", "small/small_e1.png"])
    m = re.search(r"^Matched (\d+) stars: RMS ([0-9.]+) pixels = ([0-9.]+) arcsec\.$", p.stdout, re.M)
    check(m is not None and int(m.group(1)) > 100 and abs(float(m.group(3)) - 36.85 * float(m.group(2))) < 0.01 + 1e-3 * float(m.group(3)),
          "PNG: the Matched/RMS line: %s" % (m.group(0) if m else None))
    if os.path.exists(os.path.join(WORK, "png.new")):
        new_hdu = fits.open(os.path.join(WORK, "png.new"))[0]
        w_new, w_wcs = WCS(new_hdu.header), WCS(fits.getheader(os.path.join(WORK, "png.wcs")))
        sky_new = w_new.all_pix2world([[0, 0], [799, 599], [400, 300]], 0)
        sky_wcs = w_wcs.all_pix2world([[0, 0], [799, 599], [400, 300]], 0)
        check(new_hdu.data.shape == (600, 800) and np.abs(sky_new - sky_wcs).max() < 1e-9,
              "PNG: png.new is the 800 x 600 image with the .wcs's WCS")
        wcs_vs_truth("png.wcs", truth, "PNG input", 0.1)
    else:
        check(False, "PNG: png.new written")

    # --cancel: the cancel file exists: nothing is written.
    open(os.path.join(WORK, "stop.now"), "w").close()
    p = run(SOLVE_FIELD, ["-O", "-p", "--cancel", "stop.now", "-W", "cancelled.wcs", "siril.xyls"])
    check(not os.path.exists(os.path.join(WORK, "cancelled.wcs")), "--cancel: no .wcs when the cancel file exists")
    # Without -O an existing .wcs is kept (solve-field's rule).
    before = open(os.path.join(WORK, "t.wcs"), "rb").read()
    run(SOLVE_FIELD, ["-p", "-W", "t.wcs", "siril.xyls"])
    check(open(os.path.join(WORK, "t.wcs"), "rb").read() == before, "no --overwrite: the existing .wcs is kept")
    # An empty sky: "Did not solve", no .wcs, exit 0 (as solve-field).
    rng = np.random.default_rng(3)
    fits.writeto(os.path.join(WORK, "empty.fits"), (500 + 5 * rng.standard_normal((600, 800))).astype("f4"), overwrite=True)
    p = run(SOLVE_FIELD, ["-O", "-p", "empty.fits"])
    check("Did not solve" in p.stdout and not os.path.exists(os.path.join(WORK, "empty.wcs")), "empty sky: Did not solve, no .wcs")
    # wcsinfo on a file that is not a WCS: astrometry.net's -1.
    run(WCSINFO, ["siril.xyls"], expect=255)

    return finish()


if __name__ == "__main__":
    sys.exit(main())
