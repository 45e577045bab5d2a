#!/usr/bin/python3
"""Per-solve latency of skyreg as capture programs call a plate solver (issue 22, section 5):
through `skyreg serve` (resident catalogue and pattern index, the nova API), through the
drop-in programs as fresh processes (`astap_cli` with N.I.N.A.'s arguments, `solve-field` with
the arguments the service itself uses), through `skyreg solve FILE` (header hints), beside the
peer astrometry.net `solve-field` as a fresh process. docs/benchmarks.md.

Usage: /usr/bin/python3 tools/latency_bench.py BUILD_DIR [--scenario small-test] [--rounds 7]
       [--no-peer] [--work DIR] [--serve-also OTHER_BUILD_DIR]

One frame of the scenario (its first image) is solved by every mode once per round; the order
of the modes rotates each round, after one warm-up round that is not timed (it builds the
pattern index cache and fills the page cache). Each solve is timed from the moment the
request is sent (the process started, the upload begun) to the moment the caller has the answer
(the process exited, the job's status "success" seen; the status is polled every 2 ms). Every
answer is checked against the simulator's truth: the solved WCS file, read by astropy.wcs,
maps the true stars' ICRS positions (astropy from their true az/el, not skyreg) to pixels, and
the RMS against their true pixels is printed. A ratio is per round (two modes in the same
round), and its median over the rounds is printed: warm against warm for the service, cold
process against cold process for the rest. --serve-also runs a second server, the `skyreg` of
another build (an earlier commit, say), as one more mode of the same rounds, so that a change to
the service is measured before and after under the same load. Not a ctest: run on an idle
machine.
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
import requests
from astropy.io import fits
from astropy.wcs import WCS, FITSFixedWarning
import warnings

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src", "skyreg", "dropin"))
from dropin_testing import truth_icrs  # noqa: E402  (astropy truth of the simulated stars)

warnings.simplefilter("ignore", FITSFixedWarning)


def reported_radec(truth):
    """The ICRS direction of the pointing the simulated mount reported (what a capture program
    passes as -ra/-spd), by astropy from its az/el."""
    from astropy.coordinates import AltAz, EarthLocation, SkyCoord
    from astropy.time import Time
    import astropy.units as u
    rig = truth["inputs"]
    site, weather = rig["site"], rig["weather"]
    t = Time(truth["exposure"]["time_utc"].rstrip("Z"), scale="utc")
    t.delta_ut1_utc = 0.0
    frame = AltAz(obstime=t, location=EarthLocation.from_geodetic(site["lon_deg"], site["lat_deg"], site["height_m"]),
                  pressure=weather["pressure_hpa"] * u.hPa, temperature=weather["temperature_c"] * u.deg_C,
                  relative_humidity=weather["relative_humidity"], obswl=weather["wavelength_um"] * u.um)
    rep = truth["pointing_reported"]
    c = SkyCoord(az=rep["az_deg"] * u.deg, alt=rep["el_deg"] * u.deg, frame=frame).icrs
    return c.ra.deg, c.dec.deg


def wcs_error_px(wcs_path, ra, dec, uv):
    """RMS (px) of the true stars through the WCS file against their true pixels; None when
    there is no file or it maps nothing."""
    if not os.path.exists(wcs_path) or os.path.getsize(wcs_path) == 0:
        return None
    with fits.open(wcs_path) as h:
        w = WCS(h[0].header)
    x, y = w.all_world2pix(ra, dec, 0, quiet=True)
    d = np.hypot(x - uv[:, 0], y - uv[:, 1])
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean(d * d))) if len(d) else None


def timed(cmd, cwd):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return (time.perf_counter() - t0) * 1000, p.returncode, p.stderr[-400:]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("build", help="the build directory (skyreg, astap_cli, solve-field)")
    ap.add_argument("--scenario", default="small-test", help="a `skyreg simulate --list-scenarios` name")
    ap.add_argument("--rounds", type=int, default=7, help="timed rounds after the warm-up (>= 1)")
    ap.add_argument("--no-peer", action="store_true", help="leave out astrometry.net's solve-field")
    ap.add_argument("--work", default=None, help="keep the frames and answers here (default: a temporary directory, removed)")
    ap.add_argument("--serve-also", default=None, metavar="OTHER_BUILD_DIR",
                    help="also time `skyreg serve` of this other build in the same rounds (before/after a change)")
    a = ap.parse_args()
    if a.rounds < 1:
        sys.exit("--rounds must be >= 1")
    build = os.path.abspath(a.build)
    skyreg, astap, ours_sf = (os.path.join(build, n) for n in ("skyreg", "astap_cli", "solve-field"))
    for p in (skyreg, astap, ours_sf):
        if not os.access(p, os.X_OK):
            sys.exit("not built: " + p)
    peer = None if a.no_peer else shutil.which("solve-field", path="/usr/bin:/usr/local/bin")
    if not a.no_peer and peer is None:
        print("peer: astrometry.net's solve-field is not installed (apt-get install astrometry.net "
              "astrometry-data-tycho2); left out")
    work = os.path.abspath(a.work) if a.work else tempfile.mkdtemp(prefix="skyreg-latency-")
    os.makedirs(work, exist_ok=True)
    try:
        return run(a, work, skyreg, astap, ours_sf, peer)
    finally:
        if not a.work:
            shutil.rmtree(work, ignore_errors=True)


def run(a, work, skyreg, astap, ours_sf, peer):
    sim = os.path.join(work, "sim")
    shutil.rmtree(sim, ignore_errors=True)
    subprocess.run([skyreg, "simulate", "--scenario", a.scenario, "--out", sim], check=True, capture_output=True)
    truths = sorted(f for f in os.listdir(sim) if f.endswith(".truth.json"))
    truth = json.load(open(os.path.join(sim, truths[0])))
    image = os.path.join(sim, truth["image"])
    cam = truth["camera"]
    width, height = cam["width_px"], cam["height_px"]
    ra, dec, uv, _ = truth_icrs(truth)
    scale = 206264.806 / abs(cam["fx_px"])  # arcsec per pixel at the centre
    fov_h = math.degrees(2 * math.atan(height / 2 / abs(cam["fy_px"])))
    rep_ra, rep_dec = reported_radec(truth)
    lo, hi = scale * 0.9, scale * 1.1
    radius = max(5.0, math.hypot(width, height) * scale / 3600)  # half the diagonal, at least 5 deg

    servers = []

    def start_server(binary, data):
        server = subprocess.Popen([binary, "serve", "--port", "0", "--data", os.path.join(work, data)],
                                  stdout=subprocess.PIPE, text=True)
        servers.append(server)
        line = server.stdout.readline()
        url = line.split("listening on ")[1].split("/ ")[0]
        session = requests.Session()
        key = session.post(url + "/api/login", data={"request-json": json.dumps({"apikey": "latency"})}).json()["session"]
        return url, session, key

    try:
        blob = open(image, "rb").read()

        def serve_mode(url, session, key):
            def serve(tag):
                t0 = time.perf_counter()
                r = session.post(url + "/api/upload",
                                 data={"request-json": json.dumps({"session": key, "scale_units": "arcsecperpix",
                                                                   "scale_type": "ul", "scale_lower": lo, "scale_upper": hi})},
                                 files={"file": (os.path.basename(image), blob)})
                sub = r.json()["subid"]
                while True:
                    st = session.get(url + "/api/jobs/%d" % sub).json()["status"]
                    if st in ("success", "failure"):
                        break
                    time.sleep(0.002)
                ms = (time.perf_counter() - t0) * 1000
                out = os.path.join(work, tag + ".wcs")
                if st == "success":
                    open(out, "wb").write(session.get(url + "/wcs_file/%d" % sub).content)
                return ms, st == "success", out
            return serve

        def process(cmd, out):
            def go(tag):
                o = os.path.join(work, tag + out[0])
                if os.path.exists(o):
                    os.remove(o)
                ms, rc, err = timed([c.replace("@OUT", os.path.join(work, tag)) for c in cmd], work)
                return ms, rc == 0 and os.path.exists(o), o
            return go

        # StellarSolver's local astrometry.net arguments (issue 22, section 2).
        sf_args = ["-O", "--no-plots", "--no-verify", "--crpix-center", "--match", "none", "--corr", "none",
                   "--new-fits", "none", "--rdls", "none", "-u", "arcsecperpix", "-L", "%.4f" % lo, "-H", "%.4f" % hi,
                   "--solved", "none", "-W", "@OUT.wcs"]
        modes = [
            ("skyreg serve (nova API, resident)", serve_mode(*start_server(skyreg, "data"))),
            ("solve-field drop-in, fresh process", process([ours_sf] + sf_args + [image], (".wcs",))),
            ("astap_cli, N.I.N.A.'s arguments", process(
                [astap, "-f", image, "-fov", "%.4f" % fov_h, "-z", "0", "-s", "500", "-r", "30",
                 "-ra", "%.6f" % (rep_ra / 15), "-spd", "%.6f" % (rep_dec + 90), "-o", "@OUT", "-wcs"], (".wcs",))),
            ("skyreg solve FILE (header hints)", process([skyreg, "solve", image, "--wcs", "@OUT.wcs", "--quiet"], (".wcs",))),
        ]
        if a.serve_also:
            other = os.path.join(os.path.abspath(a.serve_also), "skyreg")
            modes.append(("skyreg serve of " + a.serve_also, serve_mode(*start_server(other, "data-other"))))
        if peer:
            peer_dir = os.path.join(work, "peer")
            os.makedirs(peer_dir, exist_ok=True)
            modes.append(("astrometry.net solve-field (peer)", process(
                [peer, "--cpulimit", "60", "--ra", "%.5f" % rep_ra, "--dec", "%.5f" % rep_dec, "--radius", "%.2f" % radius,
                 "--dir", peer_dir, "--temp-dir", peer_dir, "--axy", "none", "--index-xyls", "none"] + sf_args + [image],
                (".wcs",))))
        print("skyreg latency: scenario %s, %s (%d x %d, %.2f\"/px), %d rounds after a warm-up; load %s" % (
            a.scenario, truth["image"], width, height, scale, a.rounds,
            " ".join("%.2f" % x for x in os.getloadavg())))
        times = {m[0]: [] for m in modes}
        errors = {m[0]: [] for m in modes}
        failed = {m[0]: 0 for m in modes}
        for r in range(a.rounds + 1):
            order = modes[r % len(modes):] + modes[:r % len(modes)]
            for name, go in order:
                tag = "m%d" % modes.index((name, go))
                ms, ok, out = go(tag)
                if r == 0:
                    continue  # the warm-up
                err = wcs_error_px(out, ra, dec, uv) if ok else None
                if ok and err is not None:
                    times[name].append(ms)
                    errors[name].append(err)
                else:
                    failed[name] += 1
        print("\n| mode | solved | median ms | p90 ms | WCS vs truth RMS px (median) |\n|---|---|---|---|---|")
        for name, _ in modes:
            t = np.array(times[name])
            print("| %s | %d/%d | %s | %s | %s |" % (
                name, len(t), a.rounds, "%.0f" % np.median(t) if len(t) else "-",
                "%.0f" % np.percentile(t, 90) if len(t) else "-",
                "%.4f" % np.median(errors[name]) if errors[name] else "-"))

        def ratio(num, den):
            n, d = times[modes[num][0]], times[modes[den][0]]
            k = min(len(n), len(d))
            if k == 0:
                return "-"
            # Rounds with both solved; the lists keep round order, so pair them round by round
            # only when neither mode failed (else the pairing would shift).
            if failed[modes[num][0]] or failed[modes[den][0]]:
                return "- (a mode failed in some round)"
            return "%.1fx" % np.median(np.array(n[:k]) / np.array(d[:k]))
        print("\nper-round ratios (median over %d rounds):" % a.rounds)
        print("  fresh solve-field drop-in / serve: %s (what the resident service saves a caller)" % ratio(1, 0))
        print("  fresh skyreg solve / serve: %s" % ratio(3, 0))
        if a.serve_also:
            print("  serve of %s / serve: %s" % (a.serve_also, ratio(4, 0)))
        if peer:
            k = 5 if a.serve_also else 4
            print("  astrometry.net solve-field / serve: %s" % ratio(k, 0))
            print("  astrometry.net solve-field / astap_cli drop-in: %s (both fresh processes)" % ratio(k, 2))
    finally:
        for server in servers:
            server.terminate()
            server.wait()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
