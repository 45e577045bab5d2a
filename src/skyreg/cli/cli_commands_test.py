#!/usr/bin/python3
"""Every `skyreg` subcommand run on good input, its output checked against an independent truth.

One CTest per case (`--list` prints the names; `--case NAME` runs one). The truth is the
simulator's truth files (star pixels, catalogue ids, true focal lengths), astropy (sky
coordinates), published star positions (Vega), or an independent count of the catalogue file.
`--check-coverage` walks `skyreg --help` down to every leaf subcommand and fails when one has
neither a case here nor a named test elsewhere, so a new command cannot ship untested.

The cases share one simulated observation made by `--setup` (a fixture): the `small-test`
scenario (one 800 x 600 camera, two exposures) and a two-camera rig of the same kind.

`--check-strict-numbers` runs every numeric option of every leaf subcommand with values it must
refuse (inf, nan, 1e400, hex, trailing junk, -1 for counts): exit 2 and the flag named.

Usage: cli_commands_test.py SKYREG WORK_DIR (--setup | --case NAME | --check-coverage |
                                            --check-strict-numbers | --list)
Exit 0 pass, 1 fail, 77 skipped (no catalogue or no astropy).
"""
import json, math, os, re, shutil, subprocess, sys

CATALOG = "/usr/share/kstars/stars.dat"

# Leaf subcommands exercised by another CTest, not here (name: the test that runs them).
COVERED_ELSEWHERE = {
    "experiment paper": "PaperReport.QuickReportLoadsInChromium (tools/paper_report/browser_test.py)",
    "bench blind": "Bench.BlindSmokeTwoSimulatedFrames (eval/bench/CMakeLists.txt)",
    "bench wide": "Bench.WideSmokeDiagonalFisheye (eval/bench/CMakeLists.txt)",
    "serve": "Serve.AstroqueryAgainstSkyregServe (src/skyreg/serve/serve_test.py)",
}
# Benchmarks: timing against peers, run by tools/run_benchmarks.sh, not by the test suite (the
# project's rule: speed targets belong in benchmarks, not in timed tests).
BENCHMARKS = {"bench detect", "bench solve", "bench register"}


class Failure(Exception):
    pass


def require(condition, message):
    if not condition:
        raise Failure(message)


def run(skyreg, args, cwd, expect=0):
    p = subprocess.run([skyreg] + args, cwd=cwd, capture_output=True, text=True, timeout=300)
    require(p.returncode == expect,
            "skyreg %s: exit %d, expected %d\nstdout: %s\nstderr: %s" % (
                " ".join(args), p.returncode, expect, p.stdout[-1500:], p.stderr[-1500:]))
    return p


def load(path):
    with open(path) as f:
        return json.load(f)


# ---------------------------------------------------------------------------------------------
# Fixture: the simulated observation.

TWO_CAMERA_RIG = {
    "skyreg_rig_version": 1,
    "description": "two 50 mm cameras 4 deg apart in azimuth, overlapping (CLI test)",
    "site": {"lon_deg": 116.4075, "lat_deg": 39.904, "height_m": 50.0},
    "weather": {"pressure_hpa": 1010.0, "temperature_c": 0.0, "relative_humidity": 0.4},
    "time": "2016-12-07T15:09:29Z",
    "mount": {"az_deg": 146.3578, "el_deg": 43.5525, "roll_deg": -24.3},
    "cameras": [
        {"name": "a", "width": 800, "height": 600, "focal_mm": 50.0, "pixel_um": 9.0},
        {"name": "b", "width": 800, "height": 600, "focal_mm": 50.0, "pixel_um": 9.0,
         "mount_offset_deg": [4.0, 0.0, 0.0]},
    ],
    "simulation": {
        "seed": 11,
        "cameras": {
            "a": {"focal_mm": 50.3, "cx_px": 402.0, "cy_px": 297.5},
            "b": {"focal_mm": 49.8, "cx_px": 398.0, "cy_px": 301.0,
                  "mount_offset_deg": [4.05, -0.03, 0.2]},
        },
        "mount_error": {"sigma_deg": [0.05, 0.05, 0.05], "max_abs_deg": 0.1},
        "image": {"fwhm_px": 2.0, "exposure_s": 2.0, "sky_e_per_px_s": 20.0,
                  "read_noise_e": 4.0, "zero_point_mag": 16.0, "full_well_e": 60000.0},
    },
}


def setup(skyreg, work):
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    run(skyreg, ["simulate", "--scenario", "small-test", "--out", "small"], work)
    os.makedirs(os.path.join(work, "pair"))
    with open(os.path.join(work, "pair", "input_rig.json"), "w") as f:
        json.dump(TWO_CAMERA_RIG, f, indent=1)
    run(skyreg, ["simulate", "--rig", "pair/input_rig.json", "--out", "pair/sim"], work)


# ---------------------------------------------------------------------------------------------
# Checks shared by the cases.

def truth_stars(truth, mag_max=99.0):
    return {s["id"]: s for s in truth["stars"]
            if s["in_image"] and not s["companion"] and s["mag"] <= mag_max}


def check_solution(solution, truth, what):
    """Identified stars are the right catalogue stars, and the solved model puts them where the
    simulator did. The truth pixels are the simulator's, made without skyreg's solver."""
    require(solution["solved"], "%s: not solved: %s" % (what, solution.get("reason")))
    stars = truth_stars(truth)
    inliers = [s for s in solution["stars"] if not s["outlier"]]
    wrong, errors = [], []
    for s in inliers:
        t = stars.get(s["catalog_id"])
        # A wrong identification puts the star tens of pixels away; 1 px is 20 sigma of the
        # centroid noise of these frames (~0.05 px) and far below the 36 arcsec pixel's
        # star spacing.
        if t is None or math.hypot(s["measured_u_px"] - t["u_px"], s["measured_v_px"] - t["v_px"]) > 1.0:
            wrong.append(s["catalog_id"])
        else:
            errors.append(math.hypot(s["predicted_u_px"] - t["u_px"], s["predicted_v_px"] - t["v_px"]))
    require(not wrong, "%s: %d stars identified as the wrong catalogue star: %s" % (what, len(wrong), wrong[:5]))
    bright = truth_stars(truth, 7.0)
    found = {s["catalog_id"] for s in inliers}
    share = len(found & set(bright)) / max(1, len(bright))
    # Stars to V 7 in a 2 s frame are far above the detection threshold; a few fall on hot
    # pixels, on the companion or on the edge, so 90 % not 100 %.
    require(share >= 0.9, "%s: only %.0f %% of the %d truth stars to V 7 identified" % (what, 100 * share, len(bright)))
    rms = math.sqrt(sum(e * e for e in errors) / len(errors))
    # The model's prediction against the true pixel: the frames' centroid noise is ~0.035 px
    # per axis and the fit averages ~270 stars, so its prediction is good to ~0.01 px (0.007
    # measured); 0.05 px catches a model error (a wrong distortion term, a 1 px or a half-pixel
    # convention slip) with room for the noise.
    require(rms < 0.05, "%s: solved model vs true pixels RMS %.3f px" % (what, rms))
    fx_true = truth["camera"]["fx_px"]
    fx = abs(solution["camera"]["fx_px"])
    # 0.1 %: the focal length is fixed to ~0.003 % by hundreds of stars over 8 deg (the
    # calibration's own sigma is 0.2 px of 5600).
    require(abs(fx / fx_true - 1) < 1e-3, "%s: fx %.2f px, truth %.2f px" % (what, fx, fx_true))
    print("%s: %d stars identified, none wrong, %.0f %% of the stars to V 7; model vs truth %.4f px RMS; fx %.2f (truth %.2f)" % (
        what, len(inliers), 100 * share, rms, fx, fx_true))
    return len(inliers), rms


def small(work, name):
    return os.path.join(work, "small", name)


# ---------------------------------------------------------------------------------------------
# The cases: one per leaf subcommand (some commands have a second case for another mode).

def case_version(skyreg, work):
    p = run(skyreg, ["version"], work)
    cmake = open(os.path.join(os.path.dirname(__file__), "..", "..", "..", "CMakeLists.txt")).read()
    version = re.search(r"project\(\s*skyreg\s+VERSION\s+([0-9.]+)", cmake, re.I).group(1)
    require(version in p.stdout, "version prints %r, CMakeLists.txt says %s" % (p.stdout, version))


def count_kstars_stars(path):
    """Data lines of the KStars stars.dat text file, counted without skyreg's reader."""
    n = 0
    with open(path, errors="replace") as f:
        for line in f:
            if line.strip() and not line.startswith("#"):
                n += 1
    return n


def case_catalog_info(skyreg, work):
    info = json.loads(run(skyreg, ["catalog", "info", "--json"], work).stdout)
    n = count_kstars_stars(CATALOG)
    require(info["star_count"] == n, "catalog info: %d stars, the file has %d data lines" % (info["star_count"], n))
    # KStars' stars.dat is the Hipparcos/Tycho selection to V 9; Sirius is the brightest.
    require(abs(info["mag_min"] + 1.44) < 0.05 and 8.5 < info["mag_max"] <= 9.5, "catalog info: magnitudes %s..%s" % (info["mag_min"], info["mag_max"]))


def case_catalog_cone(skyreg, work):
    # Vega, J2000 ICRS (Hipparcos, van Leeuwen 2007): 18h36m56.336s +38d47m01.28s, V 0.03.
    ra, dec = (18 + 36 / 60 + 56.336 / 3600) * 15, 38 + 47 / 60 + 1.28 / 3600
    stars = json.loads(run(skyreg, ["catalog", "cone", "--ra-deg", "%.6f" % ra, "--dec-deg", "%.6f" % dec,
                                    "--radius-deg", "0.5", "--json"], work).stdout)
    require(stars, "catalog cone around Vega: no star")
    v = stars[0]
    sep = math.degrees(math.acos(min(1, math.sin(math.radians(dec)) * math.sin(math.radians(v["dec_deg"])) +
                                     math.cos(math.radians(dec)) * math.cos(math.radians(v["dec_deg"])) *
                                     math.cos(math.radians(v["ra_deg"] - ra))))) * 3600
    # The catalogue rounds positions to 0.1 s of time / 1 arcsec.
    require(sep < 2.0 and abs(v["mag"] - 0.03) < 0.05, "catalog cone: brightest %s at %.1f arcsec, mag %s" % (v["id"], sep, v["mag"]))
    require(all(s["distance_deg"] <= 0.5 for s in stars), "catalog cone: a star outside the radius")
    require([s["mag"] for s in stars] == sorted(s["mag"] for s in stars), "catalog cone: not brightest first")


def astropy_observed():
    try:
        import warnings
        warnings.simplefilter("ignore")
        import astropy.units as u
        from astropy.utils import iers
        from astropy.time import Time
        from astropy.coordinates import AltAz, EarthLocation, SkyCoord, ICRS
    except ImportError:
        print("SKIP: astropy is not importable by /usr/bin/python3")
        sys.exit(77)
    iers.conf.auto_download = False
    iers.conf.auto_max_age = None
    iers.conf.iers_degraded_accuracy = "warn"
    table = iers.IERS_B.open()  # shipped with astropy: no download
    iers.earth_orientation_table.set(table)
    return u, table, Time, AltAz, EarthLocation, SkyCoord, ICRS


SITE = (116.4075, 39.904, 50.0)
TIME = "2016-12-07T15:09:29Z"


def sky_case(skyreg, work, inverse):
    u, table, Time, AltAz, EarthLocation, SkyCoord, ICRS = astropy_observed()
    t = Time(TIME.rstrip("Z"), scale="utc")
    dut1 = float(table.ut1_utc(t).to_value(u.s))
    xp, yp = (float(x.to_value(u.arcsec)) for x in table.pm_xy(t))
    location = EarthLocation.from_geodetic(SITE[0] * u.deg, SITE[1] * u.deg, SITE[2] * u.m)
    frame = AltAz(obstime=t, location=location, pressure=1010 * u.hPa, temperature=0 * u.deg_C,
                  relative_humidity=0.4, obswl=0.55 * u.micron)
    common = ["--site", "%s,%s,%s" % SITE, "--time", TIME, "--pressure-hpa", "1010",
              "--temperature-c", "0", "--humidity", "0.4", "--dut1-s", "%.7f" % dut1,
              "--xp-arcsec", "%.6f" % xp, "--yp-arcsec", "%.6f" % yp, "--json"]
    # Betelgeuse (ICRS J2000, no space motion here: the position is taken at the observation).
    ra, dec = 88.79293899, 7.40706400
    if not inverse:
        out = json.loads(run(skyreg, ["sky", "altaz", "--ra-deg", str(ra), "--dec-deg", str(dec)] + common, work).stdout)
        ref = SkyCoord(ra=ra * u.deg, dec=dec * u.deg, frame="icrs").transform_to(frame)
        daz = (out["az_deg"] - ref.az.deg + 180) % 360 - 180
        err = math.hypot(daz * math.cos(math.radians(ref.alt.deg)), out["el_deg"] - ref.alt.deg) * 3600
        what = "sky altaz"
    else:
        ref = SkyCoord(ra=ra * u.deg, dec=dec * u.deg, frame="icrs").transform_to(frame)
        out = json.loads(run(skyreg, ["sky", "radec", "--az-deg", "%.9f" % ref.az.deg, "--el-deg", "%.9f" % ref.alt.deg] + common, work).stdout)
        back = SkyCoord(az=ref.az, alt=ref.alt, frame=frame).transform_to(ICRS())
        dra = (out["ra_deg"] - back.ra.deg + 180) % 360 - 180
        err = math.hypot(dra * math.cos(math.radians(dec)), out["dec_deg"] - back.dec.deg) * 3600
        what = "sky radec"
    # ERFA on both sides with the same Earth orientation; what differs is astropy's own
    # refraction call and its aberration path (sub-mas in sky_astropy_test). 0.05 arcsec
    # catches a sign or a unit slip of any input (1 s of dUT1 is 15 arcsec).
    require(err < 0.05, "%s vs astropy: %.4f arcsec" % (what, err))


def case_sky_altaz(skyreg, work):
    sky_case(skyreg, work, inverse=False)


def case_sky_radec(skyreg, work):
    sky_case(skyreg, work, inverse=True)


def case_simulate(skyreg, work):
    from astropy.io import fits
    truth = load(small(work, "small_e1.truth.json"))
    header = fits.getheader(small(work, "small_e1.fits"))
    require(header["NAXIS1"] == truth["camera"]["width_px"] and header["NAXIS2"] == truth["camera"]["height_px"],
            "simulate: image size %sx%s vs truth camera" % (header["NAXIS1"], header["NAXIS2"]))
    require(header["DATE-OBS"].rstrip("Z")[:19] == truth["exposure"]["time_utc"].rstrip("Z")[:19],
            "simulate: DATE-OBS %s vs truth %s" % (header["DATE-OBS"], truth["exposure"]["time_utc"]))
    rig = load(small(work, "rig.json"))
    # The user rig carries the REPORTED pointing, never the truth.
    require(rig["exposures"][0]["mount"]["az_deg"] == truth["mount_reported"]["az_deg"],
            "simulate: rig.json mount is not the reported pointing")
    require(truth["mount_reported"] != truth["mount_true"], "simulate: no mount error was simulated")
    data = fits.getdata(small(work, "small_e1.fits")).astype(float)
    # Isolated bright unsaturated stars: the image's peak near each truth pixel is on it.
    inside = [s for s in truth["stars"] if s["in_image"] and not s["saturated"] and 5 < s["u_px"] < 794 and 5 < s["v_px"] < 594]
    isolated = [s for s in inside if all(t is s or math.hypot(t["u_px"] - s["u_px"], t["v_px"] - s["v_px"]) > 8
                                         for t in truth["stars"] if t["in_image"])]
    bright = sorted(isolated, key=lambda s: -s["flux_e"])[:10]
    require(len(bright) == 10, "simulate: fewer than 10 isolated bright stars")
    for s in bright:
        u0, v0 = int(round(s["u_px"])), int(round(s["v_px"]))
        patch = data[v0 - 4:v0 + 5, u0 - 4:u0 + 5]
        dv, du = divmod(int(patch.argmax()), 9)
        # FITS rows are v, columns u, pixel centres at integers (CONVENTIONS.md): the brightest
        # pixel is the one holding the true centre, or its neighbour.
        require(abs(du - 4) <= 1 and abs(dv - 4) <= 1,
                "simulate: %s peaks at (%d, %d), truth (%.2f, %.2f)" % (s["id"], u0 + du - 4, v0 + dv - 4, s["u_px"], s["v_px"]))


def case_detect(skyreg, work):
    run(skyreg, ["detect", small(work, "small_e1.fits"), "--json", "det.json", "--overlay", "det.png"], work)
    det = load(os.path.join(work, "det.json"))
    truth = truth_stars(load(small(work, "small_e1.truth.json")), 7.0)
    points = [(s["u_px"], s["v_px"]) for s in det["stars"]]
    near = 0
    for t in truth.values():
        d = min(math.hypot(u - t["u_px"], v - t["v_px"]) for u, v in points)
        near += d < 0.5
    # Same reasoning as check_solution: stars to V 7 are bright here; 0.5 px is 10 sigma of
    # the centroid noise.
    require(near >= 0.9 * len(truth), "detect: %d of %d truth stars to V 7 within 0.5 px" % (near, len(truth)))
    with open(os.path.join(work, "det.png"), "rb") as f:
        png = f.read(24)
    require(png[:8] == b"\x89PNG\r\n\x1a\n", "detect: overlay is not a PNG")
    w, h = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    require((w, h) == (800, 600), "detect: overlay is %dx%d" % (w, h))


def case_solve(skyreg, work):
    # Hints from the FITS header the simulator wrote (site, time, pointing, focal, pixel).
    run(skyreg, ["solve", small(work, "small_e1.fits"), "--json", "hinted.json", "--wcs", "hinted.wcs"], work)
    check_solution(load(os.path.join(work, "hinted.json")), load(small(work, "small_e1.truth.json")), "solve (hinted)")
    from astropy.io import fits
    from astropy.wcs import WCS
    WCS(fits.getheader(os.path.join(work, "hinted.wcs")))  # astropy must accept the header


def case_solve_blind(skyreg, work):
    run(skyreg, ["solve", small(work, "small_e2.fits"), "--blind", "--ignore-header", "--json", "blind.json"], work)
    d = load(os.path.join(work, "blind.json"))
    require(d["world_frame"] == "icrs", "solve --blind: world frame %s" % d["world_frame"])
    check_solution(d, load(small(work, "small_e2.truth.json")), "solve (blind)")


def case_solve_not_solved(skyreg, work):
    # A sky with no stars: a correct "no" (exit 1) with a reason, never a solution.
    import numpy as np
    from astropy.io import fits
    rng = np.random.default_rng(3)
    fits.writeto(os.path.join(work, "empty.fits"), (500 + 5 * rng.standard_normal((600, 800))).astype("f4"), overwrite=True)
    run(skyreg, ["solve", "empty.fits", "--blind", "--json", "empty.json"], work, expect=1)
    d = load(os.path.join(work, "empty.json"))
    require(not d["solved"] and d["reason"], "solve of an empty sky: %s" % d)


def pair_truth(work, camera):
    return load(os.path.join(work, "pair", "sim", "%s.truth.json" % camera))


def case_register(skyreg, work):
    out = os.path.join(work, "reg")
    run(skyreg, ["register", "pair/sim/rig.json", "--out", out, "--quiet"], work)
    reg = load(os.path.join(out, "registration.json"))
    require(reg["summary"]["success"] and reg["summary"]["solved"] == 2, "register: %s" % reg["summary"])
    pair = reg["pairs"][0]
    require((pair["camera_i"], pair["camera_j"]) == ("a", "b"), "register: pair %s" % pair)
    H = pair["homography_i_from_j"]
    ta, tb = truth_stars(pair_truth(work, "a")), truth_stars(pair_truth(work, "b"))
    common = set(ta) & set(tb)
    require(len(common) >= 20, "register: only %d stars in both truths" % len(common))
    errors = []
    for k in common:
        u, v = tb[k]["u_px"], tb[k]["v_px"]
        w = H[2][0] * u + H[2][1] * v + H[2][2]
        errors.append(math.hypot((H[0][0] * u + H[0][1] * v + H[0][2]) / w - ta[k]["u_px"],
                                 (H[1][0] * u + H[1][1] * v + H[1][2]) / w - ta[k]["v_px"]))
    rms = math.sqrt(sum(e * e for e in errors) / len(errors))
    # No lens distortion in this rig, so the homography is the whole mapping (up to refraction's
    # few-mas differential across 4 deg); 0.1 px is ~3 arcsec at 36 arcsec a pixel: the joint
    # fit over ~500 stars does better, a wrong rotation sign or convention does far worse.
    print("register: homography b -> a vs true pixels %.4f px RMS over %d stars" % (rms, len(errors)))
    require(rms < 0.1, "register: homography b -> a vs true pixels RMS %.3f px over %d stars" % (rms, len(errors)))
    cams = {c["name"]: c for c in reg["cameras"]}
    for name in ("a", "b"):
        f = cams[name]["estimates"]["focal_mm"]
        f_true = TWO_CAMERA_RIG["simulation"]["cameras"][name]["focal_mm"]
        # 5 sigma of the joint fit's own focal sigma, and at least 0.01 mm (the fit's sigma is
        # a few um here).
        require(abs(f["value"] - f_true) < max(5 * f["sigma"], 0.01), "register: %s focal %.4f +- %.4f, truth %.2f" % (name, f["value"], f["sigma"], f_true))


def case_stack(skyreg, work):
    from astropy.io import fits
    out = os.path.join(work, "stack.fits")
    run(skyreg, ["stack", "pair/sim/rig.json", "--out", out, "--quiet"], work)
    data = fits.getdata(out).astype(float)
    weight = fits.getdata(os.path.join(work, "stack.weight.fits"))
    require(data.shape == (600, 800) and weight.shape == (600, 800), "stack: shape %s / %s" % (data.shape, weight.shape))
    require(set(int(w) for w in weight.ravel()[::97]) <= {0, 1, 2} and weight.max() == 2,
            "stack: weights should be 0/1/2 with the overlap at 2")
    # The stack is in the reference camera's frame: bright unsaturated stars of camera a's truth
    # sit at their true pixels there.
    truth = [s for s in truth_stars(pair_truth(work, "a"), 7.5).values() if not s["saturated"]
             and 6 < s["u_px"] < 793 and 6 < s["v_px"] < 593]
    truth = sorted(truth, key=lambda s: -s["flux_e"])[:8]
    errors = []
    for s in truth:
        u0, v0 = int(round(s["u_px"])), int(round(s["v_px"]))
        patch = data[v0 - 3:v0 + 4, u0 - 3:u0 + 4]
        patch = patch - min(patch.min(), 0) - max(0, sorted(patch.ravel())[10])
        patch[patch < 0] = 0
        vv, uu = [x - 3 for x in __import__("numpy").mgrid[0:7, 0:7]]
        total = patch.sum()
        errors.append(math.hypot((patch * uu).sum() / total + u0 - s["u_px"], (patch * vv).sum() / total + v0 - s["v_px"]))
    rms = math.sqrt(sum(e * e for e in errors) / len(errors))
    # A 7x7 first-moment centroid of a 2 px FWHM star, background taken off (0.015 px
    # measured): 0.1 px leaves room for the window's bias on a resampled star; a stack
    # misregistered by a convention slip is off by half a pixel or more.
    print("stack: %d bright stars %.3f px RMS from their true pixels" % (len(errors), rms))
    require(rms < 0.1, "stack: bright stars %.2f px RMS from their true pixels" % rms)


def case_stack_registration(skyreg, work):
    # The registration.json of `skyreg register`, reused: the same stack as registering again
    # (that one is checked against the truth by the stack case), without detecting or solving.
    run(skyreg, ["register", "pair/sim/rig.json", "--out", "reg", "--quiet"], work)
    run(skyreg, ["stack", "pair/sim/rig.json", "--out", "fresh.fits", "--quiet"], work)
    run(skyreg, ["stack", "pair/sim/rig.json", "--registration", "reg/registration.json", "--out", "reused.fits", "--quiet"], work)
    # The same header and the same pixels to float32 rounding: registration.json holds each
    # camera's attitude as a unit quaternion, normalised when written, so the last bits of a
    # resampling weight may differ from the in-memory model's.
    from astropy.io import fits
    import numpy as np
    with fits.open(os.path.join(work, "fresh.fits")) as a, fits.open(os.path.join(work, "reused.fits")) as b:
        require(len(a) == len(b), "stack --registration: %d HDUs, fresh %d" % (len(b), len(a)))
        for ha, hb in zip(a, b):
            require(ha.header.tostring() == hb.header.tostring(), "stack --registration: header differs")
            if ha.data is None:
                continue
            da, db = ha.data.astype(np.float64), hb.data.astype(np.float64)
            require(np.array_equal(np.isnan(da), np.isnan(db)), "stack --registration: NaN pixels differ")
            ok = ~np.isnan(da)
            worst = float(np.max(np.abs(da[ok] - db[ok]))) if ok.any() else 0.0
            scale = float(np.max(np.abs(da[ok]))) if ok.any() else 1.0
            print("stack --registration: largest pixel difference %.3g (values to %.3g)" % (worst, scale))
            require(worst <= 1e-5 * max(scale, 1.0), "stack --registration: not the stack of a fresh registration (%.3g)" % worst)
    # A registration of another rig is bad input (exit 2), named as such.
    p = run(skyreg, ["stack", "small/rig.json", "--registration", "reg/registration.json", "--out", "x.fits"], work, expect=2)
    require("another rig" in p.stderr, "stack --registration of another rig: %s" % p.stderr)


def case_batch(skyreg, work):
    out = os.path.join(work, "batch")
    shutil.rmtree(out, ignore_errors=True)
    images = [small(work, "small_e1.fits"), small(work, "small_e2.fits")]
    run(skyreg, ["batch"] + images + ["--out", out, "--no-progress", "--quiet"], work)

    def lines():
        rows = []
        for name in sorted(os.listdir(out)):
            if name.endswith(".jsonl"):
                rows += [json.loads(l) for l in open(os.path.join(out, name)) if l.strip()]
        return rows

    first = lines()
    require(len(first) == 2 and all(r["solved"] for r in first), "batch: %s" % [(r.get("image"), r.get("solved")) for r in first])
    require(sorted(os.path.basename(r["image"]) for r in first) == ["small_e1.fits", "small_e2.fits"], "batch: images %s" % [r["image"] for r in first])
    run(skyreg, ["batch"] + images + ["--out", out, "--no-progress", "--quiet"], work)
    require(len(lines()) == 2, "batch: a rerun redid finished frames (%d lines)" % len(lines()))


def case_index(skyreg, work):
    index = os.path.join(work, "narrow.idx")
    run(skyreg, ["index", "build", "--fov-min-deg", "20", "--fov-max-deg", "40", "--out", index], work)
    info = run(skyreg, ["index", "info", index], work).stdout
    require("20" in info and "40" in info, "index info does not state the index's field range: %s" % info[:400])
    p = run(skyreg, ["index", "selftest", "--index", index, "--fields", "20", "--random-fields", "50",
                     "--fov-min-deg", "22", "--fov-max-deg", "38", "--k1-max", "0.02"], work)
    sky = re.search(r"sky fields:\s*(\d+) of (\d+) identified, (\d+) wrong", p.stdout)
    rnd = re.search(r"random fields:\s*(\d+) false of (\d+)", p.stdout)
    require(sky and rnd, "index selftest: no result lines in: %s" % p.stdout[:600])
    identified, fields, wrong = (int(x) for x in sky.groups())
    false, randoms = int(rnd.group(1)), int(rnd.group(2))
    require(fields == 20 and randoms == 50, "index selftest ran %d / %d fields" % (fields, randoms))
    # The selftest's fields are drawn from the catalogue the index was built from, inside the
    # index's range: every one must be found, none wrongly, and no random field accepted.
    require(identified == fields and wrong == 0 and false == 0,
            "index selftest: %d of %d identified, %d wrong, %d false" % (identified, fields, wrong, false))


def case_experiment_identify(skyreg, work):
    run(skyreg, ["experiment", "identify", "--preset", "paper", "--frames", "5", "--json", "exp.json"], work)
    d = load(os.path.join(work, "exp.json"))
    frames, stars = d["frames"], d["stars"]
    # The experiment scores each frame against the simulator's truth; the paper preset is the
    # paper's own envelope, where every frame identifies (docs/experiments.md).
    require(frames["total"] == 5 and frames["solved"] == 5 and frames["false"] == 0,
            "experiment identify: frames %s" % frames)
    require(stars["wrong"] == 0 and stars["identification_rate"] > 0.97,
            "experiment identify: stars %s" % stars)


def case_night(skyreg, work):
    # small-test's one camera over its two exposures (the mount moved between them: --attitude
    # free), against the simulator's truth: the one model's focal length and distortion, each
    # frame's attitude, and a WCS per frame.
    out = os.path.join(work, "night")
    run(skyreg, ["night", small(work, "rig.json"), "--attitude", "free", "--out", out, "--quiet"], work)
    night = load(os.path.join(out, "night.json"))
    require(night["format"] == "skyreg-night" and night["attitude"] == "free", "night: %s" % night["format"])
    require(night["summary"]["success"] and night["summary"]["solved"] == 2, "night: %s" % night["summary"])
    est = night["camera"]["estimates"]
    for k, frame in enumerate(night["frames"]):
        name = "e%d" % (k + 1)
        truth = load(small(work, "small_%s.truth.json" % name))
        fx_true = truth["camera"]["fx_px"]
        # The joint fit over ~2 x 270 stars: its focal is good to ~0.005 % (one frame's
        # to ~0.003 % of 5600 px, check_solution); 0.1 % catches a model error.
        require(abs(est["fx_px"]["value"] / fx_true - 1) < 1e-3, "night: fx %.2f vs truth %.2f" % (est["fx_px"]["value"], fx_true))
        require(abs(est["k1"]["value"] - truth["camera"]["distortion"]["k1"]) < 0.005,
                "night: k1 %.4f vs truth %.4f" % (est["k1"]["value"], truth["camera"]["distortion"]["k1"]))
        # Every truth star's observed direction (the simulator's az/el) through the frame's
        # joint model (cam_from_enu, then the pinhole with radial distortion, conventions.md),
        # written out here, against the simulator's pixel.
        w, x, y, z = (frame["cam_from_enu"][c] for c in "wxyz")
        rot = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
               [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
               [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
        cam = night["camera"]["intrinsics"]
        errors = []
        for st in truth_stars(truth).values():
            az, el = math.radians(st["az_deg"]), math.radians(st["el_deg"])
            d = (math.cos(el) * math.sin(az), math.cos(el) * math.cos(az), math.sin(el))
            pc = [sum(rot[i][j] * d[j] for j in range(3)) for i in range(3)]
            xn, yn = pc[0] / pc[2], pc[1] / pc[2]
            r2 = xn * xn + yn * yn
            radial = 1 + cam["k1"] * r2 + cam["k2"] * r2 * r2 + cam["k3"] * r2 ** 3
            u, v = cam["fx_px"] * xn * radial + cam["cx_px"], cam["fy_px"] * yn * radial + cam["cy_px"]
            errors.append(math.hypot(u - st["u_px"], v - st["v_px"]))
        rms = math.sqrt(sum(e * e for e in errors) / len(errors))
        # As check_solution: the model is good to ~0.01 px over ~270 stars a frame; 0.05 px
        # catches a wrong term, attitude or convention.
        require(rms < 0.05, "night: frame %s: model vs the true pixels %.4f px RMS over %d stars" % (name, rms, len(errors)))
        require(os.path.exists(os.path.join(out, "camera_%s.wcs" % name)), "night: no WCS for %s" % name)
        print("night: frame %s: joint model vs true pixels %.4f px RMS over %d stars" % (name, rms, len(errors)))
    print("night: fx %.3f +- %.3f px (truth %.3f), k1 %.5f" % (
        est["fx_px"]["value"], est["fx_px"]["sigma"], fx_true, est["k1"]["value"]))


CASES = {
    "version": case_version,
    "catalog info": case_catalog_info,
    "catalog cone": case_catalog_cone,
    "sky altaz": case_sky_altaz,
    "sky radec": case_sky_radec,
    "simulate": case_simulate,
    "detect": case_detect,
    "solve": case_solve,
    "solve blind": case_solve_blind,
    "solve not-solved": case_solve_not_solved,
    "register": case_register,
    "stack": case_stack,
    "stack registration": case_stack_registration,
    "batch": case_batch,
    "night": case_night,
    "index build": case_index,
    "experiment identify": case_experiment_identify,
}
# Commands a case covers besides its own name.
ALSO_COVERS = {"index build": ["index info", "index selftest"]}


def leaf_commands(skyreg, path=()):
    p = subprocess.run([skyreg] + list(path) + ["--help"], capture_output=True, text=True)
    text = p.stdout
    if "Subcommands:" not in text:
        return [" ".join(path)]
    leaves = []
    for line in text.split("Subcommands:", 1)[1].splitlines():
        m = re.match(r"^  ([a-z][a-z0-9-]*)\s", line)
        if m:
            leaves += leaf_commands(skyreg, path + (m.group(1),))
    return leaves


def check_coverage(skyreg):
    covered = set(CASES) | set(COVERED_ELSEWHERE) | BENCHMARKS
    for v in ALSO_COVERS.values():
        covered |= set(v)
    leaves = leaf_commands(skyreg)
    missing = [c for c in leaves if c not in covered]
    print("leaf subcommands: %s" % ", ".join(leaves))
    for c in leaves:
        how = ("case here" if c in CASES else COVERED_ELSEWHERE.get(c) or
               ("benchmark (tools/run_benchmarks.sh)" if c in BENCHMARKS else "case here" if c in covered else "NONE"))
        print("  %-22s %s" % (c, how))
    require(len(leaves) >= 15, "found only %d leaf subcommands in --help (parser broken?)" % len(leaves))
    require(not missing, "subcommands with no test: %s" % ", ".join(missing))


# Values no numeric option may accept (issue 25 section 3): CLI11's own conversions take them
# (strtold: inf, nan, 1e400 as infinity, hex floats; strtoll base 0: hex and octal integers).
BAD_FLOATS = ["inf", "-inf", "nan", "1e400", "0x1p3", "1.5junk"]
BAD_INTS = ["0x10", "1.5", "inf", "99999999999999999999", "7junk"]


def numeric_options(skyreg, leaf):
    """[(flag, type, help line)] of the options `skyreg LEAF --help` lists as FLOAT or INT."""
    p = subprocess.run([skyreg] + leaf.split() + ["--help"], capture_output=True, text=True)
    out = []
    for line in p.stdout.splitlines():
        m = re.match(r"^\s+(?:-\w,)?(--[a-z0-9-]+)(?:,\S+)? (FLOAT|INT|UINT)\b", line)
        if m:
            out.append((m.group(1), m.group(2), line))
    return out


def check_strict_numbers(skyreg):
    """Every numeric option of every leaf subcommand refuses the values above (exit 2, a message
    naming the flag), and integer options refuse -1 unless their range starts below 0."""
    # One bad value per option, in turn (every value is met by many options; the unit tests
    # solve_option_flags_test and solve_options_table_test try each on one option), plus -1.
    checked, bad, turn = 0, [], 0
    for leaf in leaf_commands(skyreg):
        for flag, kind, line in numeric_options(skyreg, leaf):
            pool = BAD_FLOATS if kind == "FLOAT" else BAD_INTS
            values = [pool[turn % len(pool)]]
            turn += 1
            if kind != "FLOAT" and "[-" not in line:
                values.append("-1")
            for value in values:
                checked += 1
                try:
                    p = subprocess.run([skyreg] + leaf.split() + [flag, value],
                                       capture_output=True, text=True, timeout=20)
                except subprocess.TimeoutExpired:
                    bad.append("skyreg %s %s %s: accepted (still running after 20 s)" % (leaf, flag, value))
                    continue
                message = p.stdout + p.stderr
                if p.returncode != 2 or flag not in message:
                    bad.append("skyreg %s %s %s: exit %d: %s" % (leaf, flag, value, p.returncode,
                                                                 message.strip()[-200:]))
    print("%d (option, value) pairs checked" % checked)
    require(checked > 100, "only %d option values checked (help parser broken?)" % checked)
    require(not bad, "accepted or unclear:\n" + "\n".join(bad[:40]))


def main():
    if "--list" in sys.argv:
        print("\n".join(c.replace(" ", "_") for c in CASES))
        return 0
    skyreg, work = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    try:
        if "--check-coverage" in sys.argv:
            check_coverage(skyreg)
            return 0
        if "--check-strict-numbers" in sys.argv:
            check_strict_numbers(skyreg)
            return 0
        if not os.path.exists(CATALOG):
            print("SKIP: %s is absent (apt-get install kstars-data)" % CATALOG)
            return 77
        if "--setup" in sys.argv:
            setup(skyreg, work)
            return 0
        name = sys.argv[sys.argv.index("--case") + 1].replace("_", " ")
        if not os.path.exists(os.path.join(work, "pair", "sim", "rig.json")):
            print("SKIP: the fixture was not made (CliCommands.Setup failed?)")
            return 77
        case_dir = os.path.join(work, "case_" + name.replace(" ", "_"))
        shutil.rmtree(case_dir, ignore_errors=True)
        os.makedirs(case_dir)
        os.symlink(os.path.join(work, "small"), os.path.join(case_dir, "small"))
        os.symlink(os.path.join(work, "pair"), os.path.join(case_dir, "pair"))
        CASES[name](skyreg, case_dir)
        print("PASS %s" % name)
        return 0
    except Failure as e:
        print("FAIL: %s" % e)
        return 1


if __name__ == "__main__":
    sys.exit(main())
