"""The page at `/` of `skyreg serve` in headless Chromium: a file DROPPED on it solves.

Chromium is driven through the DevTools protocol over a pipe (--remote-debugging-pipe: JSON
messages ending in a NUL byte on file descriptors 3 and 4, Python's standard library only). The
simulator's small-test FITS frame is dropped on the page's drop zone as a user would (the
protocol's Input.dispatchDragEvent with the file: dragEnter, dragOver, drop at the zone's
centre); the page logs in, uploads through the nova API and polls the job. Checked: the page
says "solved", its centre is the one the server's /api/jobs/N/calibration gives and is within
1" of the simulator's truth (astropy, dropin_testing.truth_icrs), it names the simulated
image's named stars, its annotated picture loaded at the image's size, and its WCS and new FITS
links download FITS files. A screenshot of the solved page is written to WORK/serve-drop.png.

Usage: serve_page_test.py SKYREG WORK_DIR   (exit 77 = skipped: no chromium or astropy)"""
import json
import os
import shutil
import subprocess
import sys
import time
import base64
import fcntl

try:
    import numpy as np
    import requests
    from astropy.coordinates import SkyCoord
    from astropy.wcs.utils import fit_wcs_from_points
    import astropy.units as u
except ImportError as e:
    print("skipped: %s (python3-astropy, python3-requests)" % e)
    sys.exit(77)

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "dropin"))
from dropin_testing import check, finish, fresh_small_test, truth_icrs  # noqa: E402

SKYREG, WORK = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])


class DevTools:
    """The DevTools protocol over Chromium's pipe: commands to the browser, or to a page by its
    flattened session id."""

    def __init__(self, chromium, user_data_dir, url):
        to_chrome_r, self.to_chrome = os.pipe()
        self.from_chrome, from_chrome_w = os.pipe()
        # Chromium reads commands on fd 3 and writes replies on fd 4: the pipe ends moved there
        # in the child (through descriptors >= 10 first, so neither overwrites the other).
        def child_fds():
            high_r, high_w = fcntl.fcntl(to_chrome_r, fcntl.F_DUPFD, 10), fcntl.fcntl(from_chrome_w, fcntl.F_DUPFD, 10)
            os.dup2(high_r, 3)
            os.dup2(high_w, 4)
        self.proc = subprocess.Popen(
            [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--no-first-run", "--remote-debugging-pipe", "--user-data-dir=" + user_data_dir,
             "--window-size=900,1400", url],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            preexec_fn=child_fds, close_fds=False)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self.buffer = b""
        self.next_id = 0
        self.events = []

    def send(self, method, params=None, session=None, timeout=30):
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self.to_chrome, json.dumps(message).encode() + b"\0")
        t0 = time.time()
        while time.time() - t0 < timeout:
            while b"\0" not in self.buffer:
                chunk = os.read(self.from_chrome, 1 << 16)
                if not chunk:
                    raise RuntimeError("chromium closed the pipe")
                self.buffer += chunk
            raw, self.buffer = self.buffer.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError("%s: %s" % (method, reply["error"]))
                return reply.get("result", {})
            self.events.append(reply)
        raise RuntimeError(method + ": no reply")

    def close(self):
        try:
            self.send("Browser.close", timeout=5)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def main():
    chromium = next((shutil.which(n) for n in ("chromium", "chromium-browser") if shutil.which(n)), None)
    if chromium is None:
        print("skipped: chromium is not installed (apt-get install chromium)")
        return 77
    truth = fresh_small_test(SKYREG, WORK)
    fits_path = os.path.join(WORK, "small", "small_e1.fits")
    ra, dec, uv, _ = truth_icrs(truth)
    w = fit_wcs_from_points((uv[:, 0], uv[:, 1]), SkyCoord(ra * u.deg, dec * u.deg), proj_point="center",
                            projection="TAN", sip_degree=None)
    true_centre = w.pixel_to_world((800 - 1) / 2, (600 - 1) / 2)
    true_names = {s["name"] for s in truth["stars"] if s["in_image"] and s["name"]}

    server = subprocess.Popen([SKYREG, "serve", "--port", "0", "--data", os.path.join(WORK, "data")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    tools = None
    try:
        line = server.stdout.readline()
        if "listening on http://" not in line:
            print("server did not start: %r" % line)
            return 1
        url = line.split("listening on ")[1].split("/ ")[0]
        tools = DevTools(chromium, os.path.join(WORK, "chromium-profile"), url + "/")
        page = None
        t0 = time.time()
        while page is None and time.time() - t0 < 30:
            targets = tools.send("Target.getTargets")["targetInfos"]
            page = next((t for t in targets if t["type"] == "page" and t["url"].startswith(url)), None)
            time.sleep(0.1)
        check(page is not None, "chromium opened the page at /")
        if page is None:
            return finish()
        session = tools.send("Target.attachToTarget", {"targetId": page["targetId"], "flatten": True})["sessionId"]

        def js(expression):
            r = tools.send("Runtime.evaluate", {"expression": expression, "returnByValue": True}, session)
            return r["result"].get("value")

        # The page may still be the initial blank document when attached: wait for the drop zone.
        t0 = time.time()
        while not js("document.readyState === 'complete' && !!document.getElementById('drop')") and time.time() - t0 < 30:
            time.sleep(0.1)
        box = json.loads(js("JSON.stringify(document.getElementById('drop').getBoundingClientRect())"))
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        data = {"items": [], "files": [fits_path], "dragOperationsMask": 1}
        for kind in ("dragEnter", "dragOver", "drop"):
            tools.send("Input.dispatchDragEvent", {"type": kind, "x": x, "y": y, "data": data}, session)
        status, t0 = "", time.time()
        while time.time() - t0 < 60:
            status = js("document.getElementById('status').textContent") or ""
            if "solved" in status or "fail" in status or "refused" in status:
                break
            time.sleep(0.1)
        check(status.endswith("(small_e1.fits): solved"), "the dropped file solved: the page says %r" % status)
        job = js("new URLSearchParams(location.search).get('job')")
        cal = requests.get(url + "/api/jobs/%s/calibration" % job, timeout=30).json()
        shown = js("document.getElementById('calibration') ? document.getElementById('calibration').innerText : ''") or ""
        check(("%.6f, %.6f deg" % (cal["ra"], cal["dec"])) in shown,
              "the page shows job %s's centre as the server's calibration gives it (%.6f, %.6f)" % (job, cal["ra"], cal["dec"]))
        dpos = SkyCoord(cal["ra"] * u.deg, cal["dec"] * u.deg).separation(true_centre).arcsec
        check(dpos < 1.0, "that centre is %.3f arcsec from the simulator's truth" % dpos)
        named = [n for n in true_names if n in shown]
        check(len(named) == len(true_names) and len(named) >= 3, "the page names the image's named stars: %s" % sorted(named))
        t0 = time.time()
        size = None
        while time.time() - t0 < 30:
            size = js("(() => { const i = document.getElementById('annotated'); "
                      "return i && i.complete ? [i.naturalWidth, i.naturalHeight] : null; })()")
            if size:
                break
            time.sleep(0.1)
        check(size == [800, 600], "the annotated picture loaded on the page at the image's size: %s" % size)
        links = js("Array.from(document.querySelectorAll('a.download')).map(a => a.href)") or []
        fits_links = [l for l in links if "/wcs_file/" in l or "/new_fits_file/" in l]
        got = [requests.get(l, timeout=60).content[:9] for l in fits_links]
        check(len(fits_links) == 2 and all(g == b"SIMPLE  =" for g in got), "the WCS and new FITS links download FITS files")
        shot = tools.send("Page.captureScreenshot", {"format": "png"}, session, timeout=60)
        open(os.path.join(WORK, "serve-drop.png"), "wb").write(base64.b64decode(shot["data"]))
        print("screenshot: " + os.path.join(WORK, "serve-drop.png"))
    finally:
        if tools:
            tools.close()
        server.terminate()
        server.wait()
    return finish()


if __name__ == "__main__":
    sys.exit(main())
