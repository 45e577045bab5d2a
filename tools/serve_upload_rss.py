#!/usr/bin/python3
"""Peak RSS (VmHWM) of `skyreg serve` around one upload of MB megabytes (docs/serve.md).

The upload is random bytes (not an image), so the job fails at once and no solve adds to the
figure: what is measured is the receiving of the upload. By hand, not a ctest.

Usage: /usr/bin/python3 tools/serve_upload_rss.py SKYREG [MB]   (default 200)"""
import json
import os
import shutil
import subprocess
import sys
import tempfile

import requests


def status_kb(pid, key):
    for line in open("/proc/%d/status" % pid):
        if line.startswith(key + ":"):
            return int(line.split()[1])
    return 0


def main():
    skyreg, mb = sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 200
    data = tempfile.mkdtemp(prefix="skyreg-serve-rss-")
    server = subprocess.Popen([skyreg, "serve", "--port", "0", "--data", data, "--jobs", "1",
                               "--max-upload-mb", str(mb + 100)], stdout=subprocess.PIPE, text=True)
    try:
        url = server.stdout.readline().split("listening on ")[1].split("/ ")[0]
        session = requests.post(url + "/api/login", data={"request-json": json.dumps({"apikey": "k"})},
                                timeout=60).json()["session"]
        before = status_kb(server.pid, "VmHWM")
        body = os.urandom(int(mb * 1e6))
        r = requests.post(url + "/api/upload", data={"request-json": json.dumps({"session": session})},
                          files={"file": ("blob.bin", body)}, timeout=600)
        after = status_kb(server.pid, "VmHWM")
        print("upload of %.0f MB: HTTP %d; server VmHWM after login %d kB, after the upload %d kB (+%d kB)"
              % (mb, r.status_code, before, after, after - before))
    finally:
        server.terminate()
        server.wait()
        shutil.rmtree(data, ignore_errors=True)


if __name__ == "__main__":
    main()
