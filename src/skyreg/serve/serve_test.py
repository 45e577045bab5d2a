"""skyreg serve against astroquery's own AstrometryNet client (Debian python3-astroquery).

The simulator's truth is the reference: its in-image stars, placed in ICRS by astropy from their
true observed az/el (dropin_testing.truth_icrs), give a TAN WCS fitted by astropy, and from it
the centre, pixel scale, orientation and parity as nova defines them (net/wcs.py TanWCS). Also:
an upload that is not an image fails cleanly, a hostile file name writes nothing outside --data,
url_upload is refused, a server killed with jobs queued resumes them and keeps finished ones,
the API key and the upload size limit are enforced, a public --bind without a key is refused,
a session unused for longer than --session-days is refused and gone from sessions.json, the
file keeps at most --max-sessions, an upload over the limit (with a Content-Length, and sent
chunked without one) gets 413 without the server's peak RSS growing by its size, an upload cut
off by a kill leaves nothing behind, --max-queued refuses uploads beyond it with 503.

Usage: serve_test.py SKYREG WORK_DIR   (exit 77 = skipped: no astroquery or astropy)"""
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time

try:
    import numpy as np
    import requests
    from astropy.coordinates import SkyCoord
    from astropy.io import fits
    from astropy.wcs import WCS
    from astropy.wcs.utils import fit_wcs_from_points
    import astropy.units as u
    from astroquery.astrometry_net import AstrometryNet
    from astroquery.utils import url_helpers
    from PIL import Image
except ImportError as e:
    print("skipped: %s (python3-astroquery, python3-astropy)" % e)
    sys.exit(77)

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "dropin"))
from dropin_testing import check, finish, fresh_small_test, truth_icrs  # noqa: E402

SKYREG, WORK = sys.argv[1], os.path.abspath(sys.argv[2])
DATA = os.path.join(WORK, "data")


def start(*extra):
    p = subprocess.Popen([SKYREG, "serve", "--port", "0", "--data", DATA] + list(extra),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    if "listening on http://" not in line:
        print("server did not start: %r %s" % (line, p.stderr.read()))
        sys.exit(1)
    url = line.split("listening on ")[1].split("/ ")[0]
    print("started: " + line.strip())
    return p, url, line


def quiet(server, what):
    """The server wrote nothing to stderr (a sanitizer build reports there: make asan)."""
    err = server.stderr.read()
    check(err.strip() == "", "%s wrote nothing to stderr%s" % (what, (": " + err[:2000]) if err.strip() else ""))


def api(url, path):
    return requests.get(url + path, timeout=30).json()


def login(url, key="anything"):
    return requests.post(url + "/api/login", data={"request-json": json.dumps({"apikey": key})}, timeout=30).json()


def upload(url, session, name, content, **settings):
    settings["session"] = session
    r = requests.post(url + "/api/upload", data={"request-json": json.dumps(settings)},
                      files={"file": (name, content)}, timeout=60)
    return r


def peak_rss_kb(server):
    for line in open("/proc/%d/status" % server.pid):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    return 0


def chunked_upload(url, session, mb):
    """A multipart upload of `mb` MB of zeros sent chunked (no Content-Length): the size is
    known only while reading, so it must be counted as it arrives."""
    boundary = "skyregtestboundary"
    def body():
        yield ('--%s\r\nContent-Disposition: form-data; name="request-json"\r\n\r\n%s\r\n'
               '--%s\r\nContent-Disposition: form-data; name="file"; filename="big.fits"\r\n'
               'Content-Type: application/octet-stream\r\n\r\nSIMPLE  =' % (boundary, json.dumps({"session": session}),
                                                                            boundary)).encode()
        chunk = b"\0" * (1 << 20)
        for _ in range(int(mb)):
            yield chunk
        yield ("\r\n--%s--\r\n" % boundary).encode()
    return requests.post(url + "/api/upload", data=body(), timeout=120,
                         headers={"Content-Type": "multipart/form-data; boundary=" + boundary})


def wait_done(url, job, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        s = api(url, "/api/jobs/%d" % job)["status"]
        if s in ("success", "failure"):
            return s
        time.sleep(0.1)
    return "timeout"


def truth_figures(truth, width, height):
    """nova's calibration figures of the simulator's truth (a TAN WCS fitted by astropy)."""
    ra, dec, uv, _ = truth_icrs(truth)
    w = fit_wcs_from_points((uv[:, 0], uv[:, 1]), SkyCoord(ra * u.deg, dec * u.deg), proj_point="center",
                            projection="TAN", sip_degree=None)
    cd = w.wcs.cd if w.wcs.has_cd() else w.pixel_scale_matrix
    det = cd[0, 0] * cd[1, 1] - cd[0, 1] * cd[1, 0]
    parity = 1.0 if det >= 0 else -1.0
    c = w.pixel_to_world((width - 1) / 2, (height - 1) / 2)
    pixscale = 3600 * math.sqrt(abs(det))
    orientation = -math.degrees(math.atan2(parity * cd[1, 0] - cd[0, 1], parity * cd[0, 0] + cd[1, 1]))
    return {"ra": c.ra.deg, "dec": c.dec.deg, "pixscale": pixscale, "orientation": orientation, "parity": parity,
            "radius": pixscale * math.hypot(width, height) / 2 / 3600}, (ra, dec, uv)


def wcs_error_px(header, stars):
    ra, dec, uv = stars
    px = np.array(WCS(header).all_world2pix(ra, dec, 0)).T
    return float(np.sqrt(np.mean(np.sum((px - uv) ** 2, axis=1))))


def nova_figures(w, width, height):
    """nova's calibration figures (net/wcs.py TanWCS) of an astropy WCS."""
    cd = w.wcs.cd if w.wcs.has_cd() else w.pixel_scale_matrix
    det = cd[0, 0] * cd[1, 1] - cd[0, 1] * cd[1, 0]
    parity = 1.0 if det >= 0 else -1.0
    ra, dec = w.all_pix2world([[(width + 1) / 2, (height + 1) / 2]], 1)[0]
    return {"ra": ra, "dec": dec, "pixscale": 3600 * math.sqrt(abs(det)), "parity": parity,
            "orientation": -math.degrees(math.atan2(parity * cd[1, 0] - cd[0, 1], parity * cd[0, 0] + cd[1, 1]))}


def check_new_fits(url, job, want_data, job_wcs, cal, stars, shape=None):
    """/new_fits_file/JOB made on request: the upload's pixels (for a FITS upload) with a WCS that
    is the job's (astropy: the same sky at every pixel of a grid as the job's wcs_file; nova's
    figures equal to the job's calibration) and fits the simulator's stars."""
    r = requests.get(url + "/new_fits_file/%d" % job, timeout=60)
    check(r.status_code == 200 and r.content[:9] == b"SIMPLE  =", "new_fits_file/%d: a FITS file" % job)
    if r.status_code != 200:
        return
    with fits.open(__import__("io").BytesIO(r.content)) as h:
        data, header = h[0].data, h[0].header
    if want_data is not None:
        check(data is not None and data.shape == want_data.shape and np.array_equal(data, want_data),
              "new_fits_file/%d: the upload's pixels unchanged" % job)
    else:
        check(data is not None and data.shape == shape, "new_fits_file/%d: the luminance image, %s" % (job, None if data is None else data.shape))
    w = WCS(header)
    height, width = data.shape
    gx, gy = np.meshgrid(np.linspace(0, width - 1, 9), np.linspace(0, height - 1, 7))
    a = np.array(w.all_pix2world(gx.ravel(), gy.ravel(), 0)).T
    b = np.array(job_wcs.all_pix2world(gx.ravel(), gy.ravel(), 0)).T
    sep = SkyCoord(a[:, 0] * u.deg, a[:, 1] * u.deg).separation(SkyCoord(b[:, 0] * u.deg, b[:, 1] * u.deg)).arcsec
    # 1e-4": the cards are written with 14 significant digits (wcslib's WCSHDO_P14).
    check(sep.max() < 1e-4, "new_fits_file/%d: its WCS is the job's wcs_file at 63 pixels (largest %.2g arcsec)"
          % (job, sep.max()))
    got = nova_figures(w, width, height)
    dpos = SkyCoord(got["ra"] * u.deg, got["dec"] * u.deg).separation(SkyCoord(cal["ra"] * u.deg, cal["dec"] * u.deg)).arcsec
    check(dpos < 1e-3 and abs(got["pixscale"] / cal["pixscale"] - 1) < 1e-9 and got["parity"] == cal["parity"] and
          abs((got["orientation"] - cal["orientation"] + 180) % 360 - 180) < 1e-6,
          "new_fits_file/%d: astropy's centre, scale, parity, orientation = the job's calibration (centre %.1g arcsec)"
          % (job, dpos))
    err = wcs_error_px(header, stars)
    check(err < 0.1, "new_fits_file/%d's WCS vs the simulator's stars: %.4f px rms" % (job, err))


def deep_sky_in_field(job_wcs, size):
    """KStars' OpenNGC objects (read here with Python's sqlite3, not skyreg's reader) that reach
    into the image as astropy.wcs places it, as nova.astrometry.net lists them: the centre in the
    image, or the circle of half the major axis about it reaching the image's edge (the edge
    sampled every 0.05 px and put on the sky by astropy). Returns ({first name: (FITS x, y,
    radius px, centre in the image)}, {names too close to call}); None without the file."""
    import sqlite3
    path = "/usr/share/kstars/OpenNGC.kscat"
    if not os.path.exists(path):
        return None
    width, height = size
    db = sqlite3.connect("file:%s?mode=ro" % path, uri=True)
    rows = db.execute("SELECT ra, dec, name, major_axis FROM cat WHERE type NOT IN (0, 1, 17, 255)").fetchall()
    ra = np.array([r[0] for r in rows])
    dec = np.array([r[1] for r in rows])
    reach = np.radians(np.array([r[3] or 0.0 for r in rows]) / 120.0)  # half the major axis, rad
    ra0, dec0 = job_wcs.all_pix2world((width + 1) / 2, (height + 1) / 2, 1)
    centre = SkyCoord(ra0 * u.deg, dec0 * u.deg)
    # The image's edge: its four sides every 0.05 px, as unit vectors.
    step = 0.05
    xs = np.arange(0.5, width + 0.5 + 1e-9, step)
    ys = np.arange(0.5, height + 0.5 + 1e-9, step)
    ex = np.concatenate([xs, xs, np.full_like(ys, 0.5), np.full_like(ys, width + 0.5)])
    ey = np.concatenate([np.full_like(xs, 0.5), np.full_like(xs, height + 0.5), ys, ys])
    edge = SkyCoord(*job_wcs.all_pix2world(ex, ey, 1), unit="deg")
    edge_xyz = edge.cartesian.xyz.value
    field_radius = edge.separation(centre).radian.max()
    scale = np.sqrt(abs(np.linalg.det(job_wcs.pixel_scale_matrix))) * 3600
    # Between two edge points the true nearest point can be closer than the nearer of them by at
    # most half a step: an object within a step of the threshold is too close to call.
    margin = np.radians(step * scale / 3600)
    objects = SkyCoord(ra * u.deg, dec * u.deg)
    near = objects.separation(centre).radian < field_radius + reach + 2 * margin
    x, y = job_wcs.all_world2pix(ra[near], dec[near], 1, tolerance=1e-10, maxiter=100, quiet=True)
    out, close = {}, set()
    for k, i in enumerate(np.where(near)[0]):
        name, major = rows[i][2].strip(), rows[i][3]
        radius = 30.0 * major / scale if major else 0.0
        if 0.5 <= x[k] <= width + 0.5 and 0.5 <= y[k] <= height + 0.5:
            out[name] = (x[k], y[k], radius, True)
            continue
        if not major:
            continue
        chord = np.linalg.norm(edge_xyz - objects[i].cartesian.xyz.value[:, None], axis=0).min()
        to_edge = 2 * np.arcsin(chord / 2)
        if abs(to_edge - reach[i]) < margin:
            close.add(name)
        elif to_edge <= reach[i]:
            out[name] = (x[k], y[k], radius, False)
    return out, close


def check_deep_sky(ann, names, job_wcs, size, objects_min=5, reaching_min=0):
    """The deep-sky annotations and objects_in_field against an independent reading of the
    catalogue placed by astropy.wcs: the same objects (at least `objects_min`), at the same pixels,
    with their major axes, among them at least `reaching_min` whose centre is outside the image
    but whose extent reaches in."""
    found = deep_sky_in_field(job_wcs, size)
    if found is None:
        print("skip deep-sky objects: /usr/share/kstars/OpenNGC.kscat absent")
        return
    want, close = found
    got = {a["names"][0]: a for a in ann["annotations"] if a["type"] != "bright"}
    worst = max((math.hypot(a["pixelx"] - want[n][0], a["pixely"] - want[n][1]) for n, a in got.items() if n in want),
                default=float("inf"))
    worst_r = max((abs(a["radius"] - want[n][2]) for n, a in got.items() if n in want), default=float("inf"))
    reaching = sorted(n for n, w in want.items() if not w[3])
    check(len(want) >= objects_min and set(got) - close == set(want) and worst < 0.01 and worst_r < 1e-6,
          "annotations: the %d deep-sky objects astropy puts in or reaching into the image (%s), each within %.2g px, radius within "
          "%.2g px (%d too close to call: %s)" % (len(want), sorted(want)[:6], worst, worst_r, len(close), sorted(close)))
    check(len(reaching) >= reaching_min,
          "%d of them with the centre outside the image and the circle of the major axis reaching in: %s (pixels %s)"
          % (len(reaching), reaching[:6], ["(%.1f, %.1f)" % want[n][:2] for n in reaching[:6]]))
    check(all(n in names for n in want), "objects_in_field names every deep-sky object in the field (%d)" % len(want))


def check_annotations(url, job, truth, job_wcs, size):
    """The annotated display against the simulator's truth and astropy: the named stars where the
    simulator put them, the constellation figures' ends on true stars, the RA/Dec grid lines drawn
    where astropy.wcs (of the job's WCS file) puts those RA and Dec."""
    width, height = size
    ann = api(url, "/api/jobs/%d/annotations" % job)
    true_stars = [s_ for s_ in truth["stars"] if s_["in_image"] and not s_["companion"]]
    by_name = {s_["name"]: s_ for s_ in true_stars if s_["name"]}
    worst, named = 0.0, set()
    for a in ann["annotations"]:
        if a["type"] != "bright":
            continue  # the deep-sky objects: check_deep_sky
        t = by_name.get(a["names"][0])
        if t is None:
            worst = float("inf")
            continue
        named.add(a["names"][0])
        # FITS 1-based pixels (nova's convention) against the simulator's 0-based ones.
        worst = max(worst, math.hypot(a["pixelx"] - 1 - t["u_px"], a["pixely"] - 1 - t["v_px"]))
    want = {n for n, s_ in by_name.items() if s_["mag"] <= 6.0}
    # 0.1 px: the WCS fits the true stars to 0.008 px rms; catalogue places carried by proper
    # motion only (no parallax) differ from the simulator's by < 0.02 px at 37"/px.
    check(named == want and worst < 0.1, "annotations: the named stars %s where the simulator put them (worst %.4f px)"
          % (sorted(named), worst))
    ends = [(x, y) for seg in ann["constellation_lines"] for x, y in (seg[:2], seg[2:])
            if 0.5 <= x <= width + 0.5 and 0.5 <= y <= height + 0.5]
    uv = np.array([[s_["u_px"], s_["v_px"]] for s_ in true_stars])
    off = [np.min(np.hypot(uv[:, 0] - (x - 1), uv[:, 1] - (y - 1))) for x, y in ends]
    check(len(ends) >= 2 and max(off) < 0.1 and ann["constellation_figures"]["unmatched"] <= 22, "annotations: %d constellation line ends in the image, each on a true star"
          " (worst %.4f px; %d of the sky's segments drawable, %d lack an HD id)" % (
              len(ends), max(off) if off else float("nan"), ann["constellation_figures"]["segments"],
              ann["constellation_figures"]["unmatched"]))
    r = requests.get(url + "/annotated_display/%d" % job, timeout=60)
    check(r.status_code == 200 and r.headers["Content-Type"] == "image/png", "annotated_display/%d: a PNG" % job)
    img = np.asarray(Image.open(__import__("io").BytesIO(r.content)).convert("RGB"), dtype=int)
    check(img.shape[:2] == (height, width), "annotated_display/%d: %d x %d (the image's size)" % (job, img.shape[1], img.shape[0]))
    # The grid colour (0.3, 0.5, 1.0) blended with a grey sky: blue well above red.
    blue = (img[:, :, 2] >= 150) & (img[:, :, 2] - img[:, :, 0] >= 60)

    def drawn(ra, dec):
        """Fraction of the points (ra[i], dec[i]) inside the image (12 px from its edges) with a
        grid pixel within 1 px, and how many there were."""
        x, y = job_wcs.all_world2pix(ra, dec, 0)
        ok = (x > 12) & (x < width - 13) & (y > 12) & (y < height - 13)
        hits = [blue[int(round(yy)) - 1:int(round(yy)) + 2, int(round(xx)) - 1:int(round(xx)) + 2].any()
                for xx, yy in zip(x[ok], y[ok])]
        return (float(np.mean(hits)) if hits else 0.0), len(hits)

    g = ann["grid"]
    dec_span = np.linspace(min(g["dec_deg"]) - 2 * g["dec_step_deg"], max(g["dec_deg"]) + 2 * g["dec_step_deg"], 400)
    ra_span = np.linspace(min(g["ra_deg"]) - 2 * g["ra_step_deg"], max(g["ra_deg"]) + 2 * g["ra_step_deg"], 400)
    on, off_line = [], []
    for ra in g["ra_deg"]:
        on.append(drawn(np.full_like(dec_span, ra), dec_span))
        off_line.append(drawn(np.full_like(dec_span, ra + g["ra_step_deg"] / 2), dec_span))
    for dec in g["dec_deg"]:
        on.append(drawn(ra_span, np.full_like(ra_span, dec)))
        off_line.append(drawn(ra_span, np.full_like(ra_span, dec + g["dec_step_deg"] / 2)))
    on_frac = min(f for f, n in on if n > 0)
    off_frac = max(f for f, n in off_line if n > 0)
    # A label or a star's mark may hide a few points of a line; halfway between two lines only
    # the crossing lines and labels are blue.
    check(len(g["ra_deg"]) >= 2 and len(g["dec_deg"]) >= 2 and on_frac > 0.9 and off_frac < 0.15,
          "annotated_display: grid RA %s, Dec %s (step %g, %g deg) drawn where astropy puts them (worst line %.0f%% of "
          "its points; halfway between lines at most %.0f%%)" % (g["ra_deg"], g["dec_deg"], g["ra_step_deg"],
                                                              g["dec_step_deg"], 100 * on_frac, 100 * off_frac))


def main():
    truth = fresh_small_test(SKYREG, WORK)
    fits_path = os.path.join(WORK, "small", "small_e1.fits")
    png_path = os.path.join(WORK, "small", "small_e1.png")
    want, stars = truth_figures(truth, 800, 600)

    # A public address without an API key is refused before anything starts.
    p = subprocess.run([SKYREG, "serve", "--bind", "0.0.0.0", "--port", "0", "--data", DATA], capture_output=True,
                       text=True, timeout=60)
    check(p.returncode == 2 and "--api-key" in p.stderr, "--bind 0.0.0.0 without --api-key: exit 2, %r" % p.stderr.strip())

    server, url, _ = start("--jobs", "1")
    try:
        # astroquery itself, pointed at the server (its URL / API_URL attributes; conf.server is
        # read when the module is imported).
        an = AstrometryNet
        an.api_key = "any-key"
        an.URL = url
        an.API_URL = url_helpers.join(url, "api")
        an.cache_location = os.path.join(WORK, "astroquery-cache")
        os.makedirs(an.cache_location, exist_ok=True)
        header = an.solve_from_image(fits_path, force_image_upload=True, solve_timeout=120)
        check(bool(header) and "CRVAL1" in header, "astroquery solve_from_image: a WCS header came back")
        if header:
            err = wcs_error_px(header, stars)
            check(err < 0.1, "astroquery's header vs the simulator's stars: %.4f px rms" % err)
        sub = api(url, "/api/submissions/1")
        check(sub["jobs"] == [1] and sub["job_calibrations"] == [[1, 1]], "submission 1: jobs %s, job_calibrations %s"
              % (sub["jobs"], sub["job_calibrations"]))
        cal = api(url, "/api/jobs/1/calibration/")
        info = api(url, "/api/jobs/1/info/")
        check(info["status"] == "success" and info["original_filename"] == "small_e1.fits" and info["calibration"] == cal,
              "jobs/1/info: success, original_filename, the calibration")
        dpos = SkyCoord(cal["ra"] * u.deg, cal["dec"] * u.deg).separation(SkyCoord(want["ra"] * u.deg, want["dec"] * u.deg)).arcsec
        check(dpos < 1.0, "calibration centre (%.6f, %.6f) vs truth (%.6f, %.6f): %.3f arcsec"
              % (cal["ra"], cal["dec"], want["ra"], want["dec"], dpos))
        check(abs(cal["pixscale"] / want["pixscale"] - 1) < 1e-3, "pixscale %.5f vs truth %.5f arcsec/px"
              % (cal["pixscale"], want["pixscale"]))
        dorient = (cal["orientation"] - want["orientation"] + 180) % 360 - 180
        check(abs(dorient) < 0.02, "orientation %.4f vs truth %.4f deg" % (cal["orientation"], want["orientation"]))
        check(cal["parity"] == want["parity"], "parity %s vs truth %s" % (cal["parity"], want["parity"]))
        check(abs(cal["radius"] / want["radius"] - 1) < 1e-3, "radius %.5f vs truth %.5f deg" % (cal["radius"], want["radius"]))
        names = api(url, "/api/jobs/1/objects_in_field")["objects_in_field"]
        true_names = {s_["name"] for s_ in truth["stars"] if s_["in_image"] and s_["name"]}
        wcs_bytes = requests.get(url + "/wcs_file/1", timeout=30).content
        job_wcs = WCS(fits.Header.fromstring(wcs_bytes.decode()))
        dso_names = set()
        for a in api(url, "/api/jobs/1/annotations")["annotations"]:
            if a["type"] != "bright":
                dso_names.update(a["names"])
        star_names = [n for n in names if n not in dso_names]
        check(len(star_names) >= 3 and set(star_names) <= true_names and info["objects_in_field"] == names,
              "objects_in_field: %s, all named stars of the simulated image (%d there), then %d deep-sky names"
              % (star_names[:6], len(true_names), len(names) - len(star_names)))
        check_deep_sky(api(url, "/api/jobs/1/annotations"), names, job_wcs, (800, 600))
        # Success is reported before the products nobody asked for exist: new.fits and the
        # annotated display are made on their first request.
        job_dir = os.path.join(DATA, "jobs", "1")
        check(not os.path.exists(os.path.join(job_dir, "new.fits")) and
              not os.path.exists(os.path.join(job_dir, "annotated.png")) and
              os.path.exists(os.path.join(job_dir, "wcs.fits")),
              "status success while new.fits and annotated.png are not yet written (%s)" % sorted(os.listdir(job_dir)))
        wcs_bytes = requests.get(url + "/wcs_file/1", timeout=30).content
        job_wcs = WCS(fits.Header.fromstring(wcs_bytes.decode()))
        check_new_fits(url, 1, fits.getdata(fits_path), job_wcs, cal, stars)
        check_annotations(url, 1, truth, job_wcs, (800, 600))

        # The page at "/" in headless Chromium (when installed): /?job=1 polls the job and shows
        # its calibration, named stars and download links.
        chromium = next((shutil.which(n) for n in ("chromium", "chromium-browser") if shutil.which(n)), None)
        if chromium is None:
            print("note: chromium not installed, the page is not checked")
        else:
            page = requests.get(url + "/", timeout=30)
            check(page.status_code == 200 and "text/html" in page.headers["Content-Type"], "GET /: the page")
            dom = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                                  "--user-data-dir=" + os.path.join(WORK, "chromium"), "--virtual-time-budget=8000",
                                  "--dump-dom", url + "/?job=1"], capture_output=True, text=True, timeout=120).stdout
            check('id="calibration"' in dom and ("%.6f, %.6f deg" % (cal["ra"], cal["dec"])) in dom and
                  "Alnilam" in dom and 'href="/wcs_file/1"' in dom and "solved" in dom,
                  "the page in Chromium shows job 1's centre, named stars and WCS link")
        session = login(url)["session"]
        # A PNG through the same API, with nova's scale settings.
        r = upload(url, session, "frame.png", open(png_path, "rb").read(), scale_units="arcsecperpix",
                   scale_type="ev", scale_est=want["pixscale"], scale_err=10)
        png_job = r.json()["subid"]
        check(wait_done(url, png_job) == "success", "PNG upload with scale_est/scale_err: solved")
        wcs_png = fits.Header.fromstring(requests.get(url + "/wcs_file/%d" % png_job, timeout=30).text)
        check(wcs_error_px(wcs_png, stars) < 0.1, "PNG's WCS vs the simulator's stars: %.4f px" % wcs_error_px(wcs_png, stars))
        png_pixels = np.asarray(Image.open(png_path).convert("L"), dtype=float)
        check_new_fits(url, png_job, None, WCS(wcs_png), api(url, "/api/jobs/%d/calibration" % png_job), stars,
                       shape=png_pixels.shape)

        # Not an image: astroquery gets its "failure" (an empty result), the job says why.
        with open(os.path.join(WORK, "notes.txt"), "w") as f:
            f.write("these are not the stars you are looking for\n" * 50)
        res = an.solve_from_image(os.path.join(WORK, "notes.txt"), force_image_upload=True, solve_timeout=60)
        bad_job = png_job + 1  # astroquery does not return the submission id
        bad = api(url, "/api/jobs/%d/info" % bad_job)
        check(res == {} and bad["status"] == "failure" and "not an image" in bad.get("error_message", ""),
              "a text upload: astroquery returns {}, job failure: %r" % bad.get("error_message"))
        check(requests.get(url + "/wcs_file/%d" % bad_job, timeout=30).status_code == 404, "no wcs_file for the failed job")
        # A FITS file with no stars solves to a clean failure too.
        rng = np.random.default_rng(3)
        empty = os.path.join(WORK, "empty.fits")
        fits.writeto(empty, (500 + 5 * rng.standard_normal((600, 800))).astype("f4"), overwrite=True)
        r = upload(url, session, "empty.fits", open(empty, "rb").read())
        check(wait_done(url, r.json()["subid"]) == "failure", "an empty sky: status failure")

        # A crop whose left edge passes through IC 434's extent but not its centre (job 1 puts the
        # centre at x = 288 and half its 90' major axis at 73 px; the crop starts at x = 320): an
        # object listed with its centre outside the image, as nova lists it.
        with fits.open(fits_path) as hdul:
            crop = np.ascontiguousarray(hdul[0].data[:, 319:], dtype="f4")
        crop_path = os.path.join(WORK, "crop.fits")
        fits.writeto(crop_path, crop, overwrite=True)
        r = upload(url, session, "crop.fits", open(crop_path, "rb").read(), scale_units="arcsecperpix",
                   scale_type="ev", scale_est=want["pixscale"], scale_err=10)
        crop_job = r.json()["subid"]
        check(wait_done(url, crop_job) == "success", "the frame's right %d columns: solved" % crop.shape[1])
        crop_wcs = WCS(fits.Header.fromstring(requests.get(url + "/wcs_file/%d" % crop_job, timeout=30).content.decode()))
        check_deep_sky(api(url, "/api/jobs/%d/annotations" % crop_job),
                       api(url, "/api/jobs/%d/objects_in_field" % crop_job)["objects_in_field"], crop_wcs,
                       (crop.shape[1], crop.shape[0]), objects_min=4, reaching_min=1)

        # A star list through astroquery's solve_from_source_list (url_upload with x, y): the
        # simulator's stars, brightest first, in FITS's 1-based pixels (an xylist's convention).
        _, _, _, recs = truth_icrs(truth)
        recs = sorted(recs, key=lambda r: r["mag"])[:300]
        header = an.solve_from_source_list([r["u_px"] + 1 for r in recs], [r["v_px"] + 1 for r in recs], 800, 600,
                                           solve_timeout=120)
        check(bool(header) and wcs_error_px(header, stars) < 0.1, "astroquery solve_from_source_list: WCS %.4f px rms"
              " from the simulator's stars" % (wcs_error_px(header, stars) if header else float("nan")))

        # Hostile file names: kept as data, never a path.
        hostile = ["../../../escape.fits", "/tmp/skyreg-serve-escape.fits", "..\\..\\escape2.fits", "a/../../b.fits"]
        ids = []
        for name in hostile:
            r = upload(url, session, name, open(fits_path, "rb").read())
            ids.append(r.json()["subid"])
        for job, name in zip(ids, hostile):
            got = api(url, "/api/jobs/%d/info" % job)["original_filename"]
            # (urllib3 escapes a backslash in the multipart header as two; the server keeps the bytes sent)
            check(got.replace("\\\\", "\\") == name, "file name %r kept as data: %r" % (name, got))
        outside = [p for p in [os.path.join(WORK, "escape.fits"), os.path.join(os.path.dirname(WORK), "escape.fits"),
                               "/tmp/skyreg-serve-escape.fits", os.path.join(WORK, "b.fits"), os.path.join(WORK, "escape2.fits")]
                   if os.path.exists(p)]
        check(not outside, "nothing written outside --data: %s" % outside)
        check(requests.get(url + "/wcs_file/..%2F..%2Fsessions.json", timeout=30).status_code == 404,
              "a path in a file route: 404")

        # url_upload of a URL is refused (the server never fetches a URL).
        r = requests.post(url + "/api/url_upload", data={"request-json": json.dumps(
            {"session": session, "url": "http://example.com/x.fits"})}, timeout=30).json()
        check(r["status"] == "error", "url_upload refused: %s" % r.get("errormessage"))
        check(upload(url, "not-a-session", "x.fits", b"SIMPLE  = T").json()["status"] == "error",
              "an upload without a valid session is refused")
        for job in ids:
            wait_done(url, job)

        # Kill the server (SIGKILL: no chance to tidy) right after queueing three more jobs.
        queued = [upload(url, session, "q%d.fits" % i, open(fits_path, "rb").read()).json()["subid"] for i in range(3)]
        server.send_signal(signal.SIGKILL)
        server.wait()
        quiet(server, "the first server")
        before_cal = cal
        before_wcs = open(os.path.join(DATA, "jobs", "1", "wcs.fits"), "rb").read()
    finally:
        if server.poll() is None:
            server.kill()
            server.wait()

    # Sessions: one last used 8 days ago, one 6 days ago (the server's own file format,
    # session_store.h); and an upload cut off by the kill (a file left in DATA/incoming).
    sessions_path = os.path.join(DATA, "sessions.json")
    on_disk = json.load(open(sessions_path))["sessions"]
    check(session in on_disk and len(on_disk) >= 2, "sessions.json lists the sessions of the first run (%d)" % len(on_disk))
    old_key, recent_key = "0" * 31 + "1", "0" * 31 + "2"
    on_disk[old_key] = int(time.time()) - 8 * 86400
    on_disk[recent_key] = int(time.time()) - 6 * 86400
    json.dump({"sessions": on_disk}, open(sessions_path, "w"))
    leftover = os.path.join(DATA, "incoming", "upload-cutoff")
    open(leftover, "wb").write(b"SIMPLE  =" + b"\0" * 1000)

    # Restart on the same data, with an API key, a 0.5 MB upload limit and 4 sessions at most.
    server, url, line = start("--jobs", "2", "--api-key", "sekrit", "--max-upload-mb", "0.5", "--max-sessions", "8")
    try:
        check(not os.path.exists(leftover), "restart: an upload cut off by the kill is removed")
        on_disk = json.load(open(sessions_path))["sessions"]
        check(old_key not in on_disk and recent_key in on_disk and len(on_disk) <= 8,
              "restart: the session unused for 8 days (> --session-days 7) is gone from sessions.json, the one "
              "of 6 days kept, at most --max-sessions 8 kept (%d)" % len(on_disk))
        r = upload(url, old_key, "small.fits", open(fits_path, "rb").read()).json()
        check(r["status"] == "error" and "session" in r["errormessage"], "the expired session is refused: %s" % r)
        r = upload(url, recent_key, "x.txt", b"x").json()
        check(r["status"] == "success", "the session used 6 days ago is accepted")
        for _ in range(10):
            login(url, "sekrit")
        on_disk = json.load(open(sessions_path))["sessions"]
        check(len(on_disk) == 8 and recent_key not in on_disk,
              "ten logins: sessions.json holds 8 (--max-sessions), the least recently used dropped first")
        check(all(wait_done(url, j) == "success" for j in queued), "after a SIGKILL the queued jobs %s are solved"
              " on restart (%s)" % (queued, line.split("(")[1].strip().rstrip(")")))
        check(api(url, "/api/jobs/1/calibration") == before_cal, "restart: job 1's calibration is served unchanged")
        check(requests.get(url + "/wcs_file/1", timeout=30).content == before_wcs, "restart: job 1's wcs_file unchanged")
        check(login(url, "wrong")["status"] == "error", "--api-key: a wrong key is refused")
        good = login(url, "sekrit")
        check(good["status"] == "success", "--api-key: the right key logs in")
        session = login(url, "sekrit")["session"]
        r = upload(url, session, "big.fits", open(fits_path, "rb").read())
        check(r.status_code == 413, "a %.1f MB upload over --max-upload-mb 0.5: HTTP %d" % (os.path.getsize(fits_path) / 1e6, r.status_code))
        # 64 MB sent chunked: refused while reading (413), the bytes never held in memory
        # (cpp-httplib's own limit covers only a Content-Length; before, the server grew by them).
        before_kb = peak_rss_kb(server)
        r = chunked_upload(url, session, 64)
        after_kb = peak_rss_kb(server)
        check(r.status_code == 413 and "limit" in r.json()["errormessage"],
              "64 MB chunked over --max-upload-mb 0.5: HTTP %d %s" % (r.status_code, r.text[:100]))
        if "libasan" in subprocess.run(["ldd", SKYREG], capture_output=True, text=True).stdout:
            # ASan's quarantine keeps freed blocks (up to 256 MB), so RSS is not the upload's.
            print("note: sanitizer build, peak RSS grew by %d kB (not checked)" % (after_kb - before_kb))
        else:
            check(after_kb - before_kb < 16 * 1024, "the server's peak RSS grew by %d kB for the 64 MB upload "
                  "(< 16 MB)" % (after_kb - before_kb))
        check(os.listdir(os.path.join(DATA, "incoming")) == [], "nothing left in DATA/incoming")
        names = sorted(set(f for _, _, fs_ in os.walk(DATA) for f in fs_))
        allowed = {"job.json", "upload", "wcs.fits", "new.fits", "corr.fits", "rdls.fits", "annotated.png", "sessions.json"}
        check(set(names) <= allowed, "only the server's own file names under --data: %s" % names)
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait()
    quiet(server, "the restarted server")

    # --max-queued 1 with one worker: uploads sent back to back while a job solves get 503.
    server, url, _ = start("--jobs", "1", "--max-queued", "1")
    try:
        session = login(url)["session"]
        replies = [upload(url, session, "b%d.fits" % i, open(fits_path, "rb").read()) for i in range(4)]
        busy = [r for r in replies if r.status_code == 503]
        accepted = [r.json()["subid"] for r in replies if r.status_code == 200]
        check(busy and "busy" in busy[0].json()["errormessage"] and accepted,
              "--max-queued 1: %d of 4 back-to-back uploads refused with 503 (%s)"
              % (len(busy), busy[0].json()["errormessage"] if busy else "none"))
        check(all(wait_done(url, j) == "success" for j in accepted), "the accepted uploads %s solve" % accepted)
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait()
    quiet(server, "the --max-queued server")
    return finish()


if __name__ == "__main__":
    sys.exit(main())
