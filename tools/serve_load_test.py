#!/usr/bin/env python3
"""Load test of `skyreg serve` (docs/serve.md): parallel clients upload frames through nova's
API and wait for each; reports whether anything was lost and the latency percentiles (upload
sent -> job "success" seen). Not a ctest: run by hand on an idle machine.

Usage: /usr/bin/python3 tools/serve_load_test.py SKYREG [--clients 8] [--uploads 200]
       [--jobs 0] [--kind fits|png|xyls] [--work DIR]"""
import argparse
import json
import os
import shutil
import subprocess
import tempfile
import threading
import time

import numpy as np
import requests


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("skyreg")
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--uploads", type=int, default=200, help="in all, spread over the clients")
    ap.add_argument("--jobs", type=int, default=0, help="the server's solver workers (0: one per core)")
    ap.add_argument("--kind", choices=["fits", "png", "xyls"], default="fits")
    ap.add_argument("--work", default=None)
    a = ap.parse_args()
    work = os.path.abspath(a.work or tempfile.mkdtemp(prefix="serve-load-"))
    os.makedirs(work, exist_ok=True)
    shutil.rmtree(os.path.join(work, "data"), ignore_errors=True)
    subprocess.run([os.path.abspath(a.skyreg), "simulate", "--scenario", "small-test", "--out", "small"], cwd=work, check=True,
                   capture_output=True)
    truth = json.load(open(os.path.join(work, "small", "small_e1.truth.json")))
    image = open(os.path.join(work, "small", "small_e1." + ("png" if a.kind == "png" else "fits")), "rb").read()
    stars = sorted([s for s in truth["stars"] if s["in_image"] and not s["companion"]], key=lambda s: s["mag"])[:300]
    server = subprocess.Popen([os.path.abspath(a.skyreg), "serve", "--port", "0", "--data", os.path.join(work, "data"),
                               "--jobs", str(a.jobs)], stdout=subprocess.PIPE, text=True)
    line = server.stdout.readline()
    url = line.split("listening on ")[1].split("/ ")[0]
    print(line.strip())
    latencies, failures, ids, lock = [], [], [], threading.Lock()

    def client(n):
        s = requests.Session()
        key = s.post(url + "/api/login", data={"request-json": json.dumps({"apikey": "load"})}).json()["session"]
        for _ in range(n):
            t0 = time.time()
            if a.kind == "xyls":
                r = s.post(url + "/api/url_upload", data={"request-json": json.dumps({
                    "session": key, "x": [st["u_px"] + 1 for st in stars], "y": [st["v_px"] + 1 for st in stars],
                    "image_width": 800, "image_height": 600})})
            else:
                r = s.post(url + "/api/upload", data={"request-json": json.dumps({"session": key})},
                           files={"file": ("frame." + a.kind, image)})
            sub = r.json()["subid"]
            while True:
                st = s.get(url + "/api/jobs/%d" % sub).json()["status"]
                if st in ("success", "failure"):
                    break
                time.sleep(0.02)
            with lock:
                ids.append(sub)
                (latencies if st == "success" else failures).append(time.time() - t0)

    per = [a.uploads // a.clients + (1 if i < a.uploads % a.clients else 0) for i in range(a.clients)]
    t0 = time.time()
    threads = [threading.Thread(target=client, args=(n,)) for n in per]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.time() - t0
    # Nothing lost: every id distinct and every job on the server solved.
    solved = sum(requests.get(url + "/api/jobs/%d" % i).json()["status"] == "success" for i in ids)
    server.terminate()
    server.wait()
    lat = np.array(latencies) * 1000
    print("uploads %d from %d clients (%s), server --jobs %s: %d distinct submissions, %d solved, %d failed, "
          "%d lost" % (a.uploads, a.clients, a.kind, a.jobs, len(set(ids)), solved, len(failures),
                       a.uploads - len(set(ids))))
    if len(lat):
        print("latency upload -> success (ms): p50 %.0f  p90 %.0f  p99 %.0f  max %.0f; %.1f solves/s over %.1f s"
              % (np.percentile(lat, 50), np.percentile(lat, 90), np.percentile(lat, 99), lat.max(),
                 len(lat) / wall, wall))
    return 0 if solved == a.uploads and len(set(ids)) == a.uploads else 1


if __name__ == "__main__":
    raise SystemExit(main())
