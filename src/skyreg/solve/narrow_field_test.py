#!/usr/bin/python3
"""A narrow field takes a deeper catalogue by itself (issue 21 section 3).

A 0.85 x 0.64 degree camera (800 mm, 1600 x 1200 px of 7.4 um) is simulated on a sky that is
deeper than the default catalogue: the KStars stars (V <= 9) around the pointing plus random
fainter stars, 80 per square degree from V 9 to V 12.5 (Tycho-2 to V 12 holds about 45 per
square degree), written as a CSV catalogue. The frame holds about 2 KStars stars. Then:
- `skyreg solve FRAME` (the header's hints, the default catalogue, no deeper one given and, on a
  machine without astrometry-data-tycho2, none installed): not solved, exit 1, and the reason
  says how many catalogue stars the field holds and what to install or pass;
- `skyreg solve FRAME --deep-catalog SKY.csv`: solved from the CSV, the JSON's "catalog" object
  names it and the count it replaced; every identified star's predicted pixel within 0.1 px of
  its true pixel (the simulator's truth, noise-free), and the WCS (astropy.wcs, SIP included)
  puts every true star within 0.1 px of its true pixel. The mount's reported pointing is the
  default tolerance of 1 deg from nothing, larger than the field: the hinted search runs in
  windows (solve/hinted_source.cc) and must still find it;
- `--deep-catalog none`: the default catalogue only, as the first case;
- the same through the Python API (`skyreg.solve(FRAME, deep_catalog=SKY)` solved at the truth,
  `deep_catalog=False` not solved, a bad value a TypeError), when the module is built;
- with Debian's astrometry-data-tycho2 installed, the frame rendered from its index files
  (`simulate --catalog /usr/share/astrometry`) is solved by a plain `skyreg solve FRAME`: the
  index files taken by themselves, the WCS within 0.1 px of every true star; and with no hint
  (`--blind --ignore-header`) the default catalogue's blind search fails and the index files'
  pattern index solves it; so do the astap_cli and solve-field drop-ins, and `skyreg serve`
  through the nova API with no option; a 0.55 deg field (1240 mm) in the Milky Way is solved
  blind with no hint from the index files' pattern index, which reaches 0.5 deg.

Usage: narrow_field_test.py SKYREG WORKDIR   (exit 77 = skipped: astropy or the default
catalogue absent)
"""
import json
import math
import os
import random
import shutil
import subprocess
import sys
import time

try:
    import numpy as np
    from astropy import units as u
    from astropy.coordinates import AltAz, EarthLocation, SkyCoord
    from astropy.io import fits
    from astropy.time import Time
    from astropy.wcs import WCS
except ImportError:
    print("astropy absent: skipped")
    sys.exit(77)

if not os.path.exists("/usr/share/kstars/stars.dat"):
    print("the default catalogue (kstars-data) is absent: skipped")
    sys.exit(77)

SKYREG, WORK = sys.argv[1], sys.argv[2]
FAILURES = []
SITE = {"lon_deg": 10.0, "lat_deg": 47.0, "height_m": 800.0}
TIME = "2021-03-15T21:30:00Z"
MOUNT = {"az_deg": 200.0, "el_deg": 60.0, "roll_deg": 5.0}


def require(ok, message):
    if not ok:
        FAILURES.append(message)
        print("FAIL " + message)


def rig():
    return {
        "skyreg_rig_version": 1,
        "description": "narrow field: 800 mm, 0.85 x 0.64 deg",
        "site": SITE,
        "weather": {"pressure_hpa": 920.0, "temperature_c": 2.0, "relative_humidity": 0.6,
                    "wavelength_um": 0.55},
        "time": TIME,
        "mount": MOUNT,
        "cameras": [{"name": "cam", "width": 1600, "height": 1200, "focal_mm": 800.0,
                     "pixel_um": 7.4}],
        "simulation": {
            "seed": 2112,
            "mag_max": 12.5,
            "mount_error": {"sigma_deg": [0.01, 0.01, 0.05], "max_abs_deg": 0.03},
            "image": {"psf": "moffat", "fwhm_px": 2.6, "moffat_beta": 3.0, "zero_point_mag": 21.0,
                      "exposure_s": 4.0, "sky_e_per_px_s": 20.0, "read_noise_e": 4.0,
                      "gain_e_per_adu": 1.0, "bias_adu": 1000.0, "full_well_e": 60000.0},
            "cameras": {"cam": {"focal_mm": 802.0, "cx_px": 806.2, "cy_px": 596.1}},
        },
    }


def pointing_radec():
    """The ICRS place of the mount's az/el (astropy, no refraction: only the CSV's centre)."""
    loc = EarthLocation(lon=SITE["lon_deg"] * u.deg, lat=SITE["lat_deg"] * u.deg,
                        height=SITE["height_m"] * u.m)
    frame = AltAz(obstime=Time(TIME), location=loc)
    c = SkyCoord(az=MOUNT["az_deg"] * u.deg, alt=MOUNT["el_deg"] * u.deg, frame=frame).icrs
    return c.ra.deg, c.dec.deg


def write_sky_csv(path, ra0, dec0, radius_deg=3.0, density=80.0):
    """KStars' stars within radius_deg plus random V 9-12.5 stars at `density` per sq. deg."""
    cone = subprocess.run([SKYREG, "catalog", "cone", "--ra-deg", str(ra0), "--dec-deg", str(dec0),
                           "--radius-deg", str(radius_deg), "--json"], capture_output=True,
                          text=True, check=True)
    bright = json.loads(cone.stdout)
    bright = bright["stars"] if isinstance(bright, dict) else bright
    rng = random.Random(7)
    area = 2 * math.pi * (1 - math.cos(math.radians(radius_deg))) * (180 / math.pi) ** 2
    rows = [(s["ra_deg"], s["dec_deg"], s["mag"]) for s in bright]
    n_bright = len(rows)
    # Uniform on the cap; magnitudes with N(< m) growing 10^(0.4 m) (a uniform disc of stars).
    z0 = math.cos(math.radians(radius_deg))
    centre = np.array([math.cos(math.radians(dec0)) * math.cos(math.radians(ra0)),
                       math.cos(math.radians(dec0)) * math.sin(math.radians(ra0)),
                       math.sin(math.radians(dec0))])
    east = np.cross([0.0, 0.0, 1.0], centre)
    east /= np.linalg.norm(east)
    north = np.cross(centre, east)
    lo, hi = 10 ** (0.4 * 9.0), 10 ** (0.4 * 12.5)
    for _ in range(int(density * area)):
        z = rng.uniform(z0, 1.0)
        phi = rng.uniform(0, 2 * math.pi)
        s = math.sqrt(1 - z * z)
        d = z * centre + s * (math.cos(phi) * east + math.sin(phi) * north)
        ra = math.degrees(math.atan2(d[1], d[0])) % 360
        dec = math.degrees(math.asin(d[2]))
        mag = 2.5 * math.log10(rng.uniform(lo, hi))
        rows.append((ra, dec, mag))
    with open(path, "w") as f:
        f.write("ra,dec,mag\n")
        for ra, dec, mag in rows:
            f.write("%.9f,%.9f,%.3f\n" % (ra, dec, mag))
    return n_bright, len(rows)


def solve(frame, name, extra):
    out = os.path.join(WORK, name + ".json")
    wcs = os.path.join(WORK, name + ".wcs")
    run = subprocess.run([SKYREG, "solve", frame, "--json", out, "--wcs", wcs] + extra,
                         capture_output=True, text=True)
    doc = json.load(open(out)) if os.path.exists(out) else None
    return run, doc, wcs


def main():
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    ra0, dec0 = pointing_radec()
    sky = os.path.join(WORK, "sky.csv")
    n_bright, n_all = write_sky_csv(sky, ra0, dec0)
    print("sky: %d KStars stars and %d in all within 3 deg of RA %.3f Dec %.3f" % (
        n_bright, n_all, ra0, dec0))
    rig_path = os.path.join(WORK, "rig.json")
    json.dump(rig(), open(rig_path, "w"), indent=1)
    sim = os.path.join(WORK, "sim")
    subprocess.run([SKYREG, "simulate", "--rig", rig_path, "--catalog", sky, "--out", sim],
                   check=True, stdout=subprocess.DEVNULL)
    frames = [f for f in os.listdir(sim) if f.endswith(".fits")]
    require(len(frames) == 1, "one simulated frame expected, got %s" % frames)
    frame = os.path.join(sim, frames[0])
    truth = json.load(open(frame[:-5] + ".truth.json"))
    in_image = [s for s in truth["stars"] if s["in_image"] and not s.get("companion")]
    true_px = {s["id"]: (s["u_px"], s["v_px"]) for s in in_image}
    print("frame: %d catalogue stars rendered in the image" % len(in_image))

    # The default catalogue alone: too shallow, and said so.
    default_only = ["--deep-catalog", "none"]
    if not os.path.isdir("/usr/share/astrometry") and not os.path.isdir(
            "/usr/share/stellarium/stars/default"):
        default_only = []  # nothing installed: the default run is the same
    for name, extra in (("default", default_only), ("none", ["--deep-catalog", "none"])):
        run, doc, _ = solve(frame, name, extra)
        require(run.returncode == 1, "%s: exit %d, expected 1 (not solved): %s" % (
            name, run.returncode, run.stderr[-400:]))
        if doc is None:
            require(False, "%s: no JSON" % name)
            continue
        require(not doc["solved"], "%s: solved from the default catalogue" % name)
        reason = doc.get("reason", "")
        cat = doc.get("catalog", {})
        stars = cat.get("stars_in_field")
        require(stars is not None and stars < 10,
                "%s: catalog.stars_in_field %s, expected a few" % (name, stars))
        require("stars in this" in reason and "astrometry-data-tycho2" in reason,
                "%s: the reason does not name the shortfall and the package: %r" % (name, reason))
        print("%s: not solved: %s" % (name, reason[-300:]))

    # The deeper catalogue by --deep-catalog: chosen, solved, at the truth.
    run, doc, wcs_path = solve(frame, "deep", ["--deep-catalog", sky])
    require(run.returncode == 0, "deep: exit %d: %s" % (run.returncode, run.stderr[-400:]))
    if doc is None or not doc.get("solved"):
        require(False, "deep: not solved: %s" % (doc or {}).get("reason"))
        return
    cat = doc["catalog"]
    require(cat["path"] == sky, "deep: catalog.path %s, expected %s" % (cat["path"], sky))
    require("deeper_than" in cat and cat["deeper_than"]["stars_in_field"] < 10,
            "deep: catalog.deeper_than missing or wrong: %s" % cat)
    require(cat["stars_in_field"] > 25, "deep: only %s stars in the field" % cat["stars_in_field"])
    worst, matched = 0.0, 0
    for star in doc["stars"]:
        if star["outlier"] or star["catalog_id"] not in true_px:
            continue
        tu, tv = true_px[star["catalog_id"]]
        worst = max(worst, math.hypot(star["predicted_u_px"] - tu, star["predicted_v_px"] - tv))
        matched += 1
    require(matched >= 20, "deep: only %d identified stars with a truth" % matched)
    require(worst < 0.1, "deep: an identified star's prediction %.3f px from its truth" % worst)
    # The WCS against every true star: its ICRS place is its CSV row (the simulator's input;
    # a CSV star's id is "CSV <row>", 1-based), its pixel the simulator's noise-free truth.
    radec = {}
    with open(sky) as f:
        next(f)
        for row, line in enumerate(f, start=1):
            ra, dec, _ = line.split(",")
            radec["CSV %d" % row] = (float(ra), float(dec))
    errs = wcs_errors(wcs_path, in_image, radec)
    rms = math.sqrt(sum(e * e for e in errs) / len(errs))
    require(len(errs) >= 20 and max(errs) < 0.1,
            "deep: WCS vs truth over %d true stars: rms %.4f max %.4f px (bound 0.1)" % (
                len(errs), rms, max(errs)))
    print("deep: WCS vs truth over %d true stars: rms %.4f px, max %.4f px" % (len(errs), rms, max(errs)))
    print("deep: solved, %d identified with a truth, worst prediction %.4f px; catalog %s" % (
        matched, worst, json.dumps(cat)))
    python_api(frame, sky, true_px)
    installed_index(rig_path, ra0, dec0)


def python_api(frame, sky, true_px):
    """The same choice through the Python API (skyreg.solve's deep_catalog), when the module is
    built (PYTHONPATH from ctest)."""
    try:
        import skyreg
    except ImportError as e:
        print("python: the skyreg module is not importable (%s): its part skipped" % e)
        return
    installed = skyreg.installed_deeper_catalogs()
    if os.path.isdir("/usr/share/astrometry"):
        require(installed and installed[0].startswith("/usr/share/astrometry"),
                "python: installed_deeper_catalogs() %s does not start with /usr/share/astrometry" % installed)
    r = skyreg.solve(frame, deep_catalog=sky)
    require(r.solved, "python: deep_catalog=SKY not solved: %s" % r.reason)
    if r.solved:
        require(r.catalog["path"] == sky and r.catalog["deeper_than"]["stars_in_field"] < 10,
                "python: catalog %s" % r.catalog)
        worst, n = 0.0, 0
        for cid, pu, pv, out in zip(r.stars.id, r.stars.predicted_u_px, r.stars.predicted_v_px,
                                    r.stars.outlier):
            if out or cid not in true_px:
                continue
            worst = max(worst, math.hypot(pu - true_px[cid][0], pv - true_px[cid][1]))
            n += 1
        require(n >= 20 and worst < 0.1, "python: %d stars with a truth, worst prediction %.3f px" % (n, worst))
        print("python: deep_catalog=SKY solved, %d identified with a truth, worst prediction %.4f px" % (n, worst))
    r = skyreg.solve(frame, deep_catalog=False)
    require(not r.solved and "stars in this" in r.reason,
            "python: deep_catalog=False: solved %s, reason %r" % (r.solved, r.reason))
    try:
        skyreg.solve(frame, deep_catalog=3)
        require(False, "python: deep_catalog=3 accepted")
    except TypeError:
        pass


def wcs_errors(wcs_path, stars, radec):
    w = WCS(fits.getheader(wcs_path))
    errs = []
    for s in stars:
        ra, dec = radec[s["id"]]
        px = w.all_world2pix([[ra, dec]], 0)[0]
        errs.append(math.hypot(px[0] - s["u_px"], px[1] - s["v_px"]))
    return errs


def installed_index(rig_path, ra0, dec0):
    """The same camera on the sky of Debian's Tycho-2 index files, solved with no option."""
    index = "/usr/share/astrometry"
    if not any(f.startswith("index-") for f in (os.listdir(index) if os.path.isdir(index) else [])):
        print("astrometry-data-tycho2 not installed: its part skipped")
        return
    sim = os.path.join(WORK, "sim_index")
    subprocess.run([SKYREG, "simulate", "--rig", rig_path, "--catalog", index, "--out", sim],
                   check=True, stdout=subprocess.DEVNULL)
    frame = os.path.join(sim, "cam.fits")
    truth = json.load(open(os.path.join(sim, "cam.truth.json")))
    in_image = [s for s in truth["stars"] if s["in_image"] and not s.get("companion")]
    run, doc, wcs_path = solve(frame, "index", [])
    require(run.returncode == 0 and doc and doc["solved"],
            "index: not solved: %s" % ((doc or {}).get("reason"), ))
    if not (doc and doc["solved"]):
        return
    require(doc["catalog"]["path"] == index, "index: catalog %s" % doc["catalog"])
    cone = subprocess.run([SKYREG, "catalog", "cone", "--catalog", index, "--ra-deg", str(ra0),
                           "--dec-deg", str(dec0), "--radius-deg", "2", "--json"],
                          capture_output=True, text=True, check=True)
    stars = json.loads(cone.stdout)
    stars = stars["stars"] if isinstance(stars, dict) else stars
    radec = {s["id"]: (s["ra_deg"], s["dec_deg"]) for s in stars}
    errs = wcs_errors(wcs_path, in_image, radec)
    rms = math.sqrt(sum(e * e for e in errs) / max(1, len(errs)))
    require(len(errs) >= 4 and max(errs) < 0.1,
            "index: WCS vs truth over %d true stars: rms %.4f max %.4f px (bound 0.1)" % (
                len(errs), rms, max(errs) if errs else 0))
    print("index: solved from %s with %d stars in the image; WCS vs truth rms %.4f px, max %.4f px" % (
        index, len(in_image), rms, max(errs) if errs else 0))
    # With no hint at all: the default catalogue's blind search finds nothing, the index files'
    # pattern index (built on first use, ~26 s) does.
    run, doc, wcs_path = solve(frame, "index_blind", ["--blind", "--ignore-header"])
    require(run.returncode == 0 and doc and doc["solved"],
            "index_blind: not solved: %s" % ((doc or {}).get("reason"), ))
    if not (doc and doc["solved"]):
        return
    require(doc["catalog"]["path"] == index and "deeper_than" in doc["catalog"],
            "index_blind: catalog %s" % doc["catalog"])
    errs = wcs_errors(wcs_path, in_image, radec)
    rms = math.sqrt(sum(e * e for e in errs) / max(1, len(errs)))
    require(len(errs) >= 4 and max(errs) < 0.1,
            "index_blind: WCS vs truth rms %.4f max %.4f px (bound 0.1)" % (rms, max(errs) if errs else 0))
    print("index_blind: solved blind from %s; WCS vs truth rms %.4f px, max %.4f px" % (
        index, rms, max(errs) if errs else 0))
    # The drop-ins as N.I.N.A. and StellarSolver call them: blind from the default catalogue,
    # then the index files; the .corr table's stars are the index files' (not the default
    # catalogue's indices: that was an internal error).
    bindir = os.path.dirname(os.path.abspath(SKYREG))
    fov_h = 2 * math.degrees(math.atan(0.5 * 1200 * 7.4e-3 / 800.0))
    astap = subprocess.run([os.path.join(bindir, "astap_cli"), "-f", frame, "-r", "30", "-fov",
                            "%.4f" % fov_h, "-z", "0", "-s", "500", "-o",
                            os.path.join(WORK, "astap")], capture_output=True, text=True)
    ini = open(os.path.join(WORK, "astap.ini")).read() if os.path.exists(
        os.path.join(WORK, "astap.ini")) else ""
    require(astap.returncode == 0 and "PLTSOLVD=T" in ini,
            "astap_cli: exit %d, ini %r" % (astap.returncode, ini[:200]))
    sf_dir = os.path.join(WORK, "solve_field")
    os.makedirs(sf_dir, exist_ok=True)
    sf = subprocess.run([os.path.join(bindir, "solve-field"), "--overwrite", "--no-plots", "--dir",
                         sf_dir, frame], capture_output=True, text=True)
    corr = os.path.join(sf_dir, "cam.corr")
    require(sf.returncode == 0 and os.path.exists(corr),
            "solve-field: exit %d: %s" % (sf.returncode, (sf.stdout + sf.stderr)[-300:]))
    if os.path.exists(corr):
        rows = fits.getdata(corr, 1)
        require(len(rows) >= 4, "solve-field: %d rows in .corr" % len(rows))
        worst = max(math.hypot(r["field_x"] - r["index_x"], r["field_y"] - r["index_y"]) for r in rows)
        require(worst < 0.5, "solve-field: a .corr star %.3f px from its index star" % worst)
        print("drop-ins: astap_cli PLTSOLVD=T; solve-field %d .corr rows, worst %.3f px" % (len(rows), worst))
    serve_narrow(frame, wcs_path)
    narrower_blind(index)


def narrower_blind(index):
    """A 0.55 deg field (1240 mm), blind with no hint, from the index files: below the 0.8 deg the
    default index reaches; the index files' pattern index goes to 0.5 deg (their ~45 stars per
    square degree: blind/pattern_index.h DefaultFovMinDeg). In the Milky Way in Auriga (RA 82,
    Dec +36), where a field this small holds enough Tycho-2 stars."""
    loc = EarthLocation(lon=SITE["lon_deg"] * u.deg, lat=SITE["lat_deg"] * u.deg,
                        height=SITE["height_m"] * u.m)
    altaz = SkyCoord(ra=82.0 * u.deg, dec=36.0 * u.deg).transform_to(
        AltAz(obstime=Time(TIME), location=loc))
    r = rig()
    r["description"] = "narrower field: 1240 mm, 0.55 x 0.41 deg"
    r["mount"] = {"az_deg": float(altaz.az.deg), "el_deg": float(altaz.alt.deg), "roll_deg": 5.0}
    r["cameras"][0]["focal_mm"] = 1240.0
    r["simulation"]["cameras"]["cam"]["focal_mm"] = 1243.0
    path = os.path.join(WORK, "rig_narrower.json")
    json.dump(r, open(path, "w"), indent=1)
    sim = os.path.join(WORK, "sim_narrower")
    subprocess.run([SKYREG, "simulate", "--rig", path, "--catalog", index, "--out", sim],
                   check=True, stdout=subprocess.DEVNULL)
    frame = os.path.join(sim, "cam.fits")
    truth = json.load(open(os.path.join(sim, "cam.truth.json")))
    in_image = [s for s in truth["stars"] if s["in_image"] and not s.get("companion")]
    run, doc, wcs_path = solve(frame, "narrower_blind", ["--blind", "--ignore-header"])
    require(run.returncode == 0 and doc and doc["solved"],
            "narrower_blind: not solved (%d stars in the image): %s" % (
                len(in_image), (doc or {}).get("reason")))
    if not (doc and doc["solved"]):
        return
    require(doc["catalog"]["path"] == index, "narrower_blind: catalog %s" % doc["catalog"])
    cone = subprocess.run([SKYREG, "catalog", "cone", "--catalog", index, "--ra-deg", "82",
                           "--dec-deg", "36", "--radius-deg", "2", "--json"],
                          capture_output=True, text=True, check=True)
    stars = json.loads(cone.stdout)
    stars = stars["stars"] if isinstance(stars, dict) else stars
    radec = {s["id"]: (s["ra_deg"], s["dec_deg"]) for s in stars}
    errs = wcs_errors(wcs_path, [s for s in in_image if s["id"] in radec], radec)
    rms = math.sqrt(sum(e * e for e in errs) / max(1, len(errs)))
    require(len(errs) >= 6 and max(errs) < 0.1,
            "narrower_blind: WCS vs truth over %d true stars: rms %.4f max %.4f px (bound 0.1)" % (
                len(errs), rms, max(errs) if errs else 0))
    print("narrower_blind: 0.55 deg solved blind from %s with %d stars in the image; WCS vs truth "
          "rms %.4f px, max %.4f px" % (index, len(in_image), rms, max(errs) if errs else 0))


def serve_narrow(frame, blind_wcs_path):
    """`skyreg serve` (the nova API, as astroquery and StellarSolver's online mode call it) with
    no option: the default catalogue, then the installed index files, as the drop-in does. The
    job's calibration centre and scale against the blind WCS checked above against the truth."""
    try:
        import requests
    except ImportError:
        print("python3-requests absent: the serve part skipped")
        return
    data = os.path.join(WORK, "serve_data")
    shutil.rmtree(data, ignore_errors=True)
    server = subprocess.Popen([SKYREG, "serve", "--port", "0", "--data", data],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = server.stdout.readline()
        if "listening on http://" not in line:
            require(False, "serve: did not start: %r" % line)
            return
        url = line.split("listening on ")[1].split("/ ")[0]
        session = requests.post(url + "/api/login", data={"request-json": json.dumps({"apikey": "x"})},
                                timeout=30).json()["session"]
        with open(frame, "rb") as f:
            reply = requests.post(url + "/api/upload", data={"request-json": json.dumps({"session": session})},
                                  files={"file": ("narrow.fits", f.read())}, timeout=60).json()
        job, status, t0 = reply["subid"], "", time.time()
        while time.time() - t0 < 240 and status not in ("success", "failure"):
            time.sleep(0.2)
            status = requests.get(url + "/api/jobs/%d" % job, timeout=30).json()["status"]
        require(status == "success", "serve: the narrow frame's job ended %r" % status)
        if status != "success":
            return
        cal = requests.get(url + "/api/jobs/%d/calibration" % job, timeout=30).json()
        w = WCS(fits.getheader(blind_wcs_path))
        centre = w.pixel_to_world(0.5 * (1600 - 1), 0.5 * (1200 - 1))
        sep = centre.separation(SkyCoord(cal["ra"] * u.deg, cal["dec"] * u.deg)).arcsec
        scale = 3600 * math.sqrt(abs(np.linalg.det(w.pixel_scale_matrix)))
        require(sep < 3.0 and abs(cal["pixscale"] / scale - 1) < 0.005,
                "serve: centre %.2f arcsec from the checked WCS's, pixscale %.4f vs %.4f" % (
                    sep, cal["pixscale"], scale))
        print("serve: the narrow frame solved from the installed index files; centre %.2f arcsec from "
              "the checked WCS's, pixscale %.4f arcsec (WCS %.4f)" % (sep, cal["pixscale"], scale))
    finally:
        server.terminate()
        server.wait(timeout=30)

if __name__ == "__main__":
    main()
    if FAILURES:
        print("%d failure(s)" % len(FAILURES))
        sys.exit(1)
    print("ok")
