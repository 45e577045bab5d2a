#!/usr/bin/python3
"""CTest PaperReport.QuickReportLoadsInChromium: the quick report opens in a real browser.

Usage: browser_test.py SKYREG WORK_DIR
Runs `skyreg experiment paper --out WORK_DIR/report --frames 2` (the quick look), then loads
report.html in headless Chromium (Debian package `chromium`) with --dump-dom and checks the
marker that the report's own script sets on window load: data-images="OK/TOTAL", where OK counts
images with complete && naturalWidth > 0. Every image must load, and the report must have the
headline table and one section per part. Exits 77 (CTest skip) when chromium is absent.
"""
import glob
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile


def find_chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: browser_test.py SKYREG WORK_DIR")
    skyreg, work = sys.argv[1], sys.argv[2]
    chromium = find_chromium()
    if chromium is None:
        print("SKIP: chromium is not installed (Debian package chromium; tools/install_deps.sh)")
        return 77
    out = os.path.join(work, "report")
    shutil.rmtree(out, ignore_errors=True)
    subprocess.run([skyreg, "experiment", "paper", "--out", out, "--frames", "2", "--seed", "1"], check=True)
    with open(os.path.join(out, "summary.json")) as fh:
        summary = json.load(fh)
    pngs = sorted(glob.glob(os.path.join(out, "*.png")))
    assert pngs, "no PNG written"
    with tempfile.TemporaryDirectory() as profile:
        dom = subprocess.run(
            [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={profile}",
             "--virtual-time-budget=10000", "--dump-dom", "file://" + os.path.abspath(os.path.join(out, "report.html"))],
            check=True, capture_output=True, text=True, timeout=120).stdout
    m = re.search(r'data-images="(\d+)/(\d+)"', dom)
    assert m, "the report's load marker is missing: the page did not load or its script did not run"
    ok, total = int(m.group(1)), int(m.group(2))
    print(f"images loaded: {ok}/{total}")
    # Every plot of the folder is referenced and loads (the Fig. 8 preview is drawn inside a plot).
    referenced = set(re.findall(r'<img src="([^"]+)"', dom))
    assert total == len(referenced) and total >= 12, f"expected one image per plot, got {total}"
    assert ok == total, f"only {ok} of {total} images loaded"
    missing = [r for r in referenced if not os.path.exists(os.path.join(out, r))]
    assert not missing, f"images referenced but absent: {missing}"
    assert "Headline" in dom and dom.count("<section") == 4 + len(summary["sweeps"]), "sections missing"
    print("PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
