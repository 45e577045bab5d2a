#!/usr/bin/python3
"""Blind solves of the real images in ../shared/data/real against astrometry.net's solutions.

For every image: `skyreg solve IMAGE --blind --wcs W --json J` (no hint at all), then, where
astrometry.net solved the image, the two WCS compared with astropy.wcs over a grid of the
whole image (pixel -> sky with astrometry.net's, sky -> pixel with skyreg's): RMS and max in
pixels. Prints one Markdown table row per image and a summary line; exit 0.

Usage: tools/real_images_blind.py SKYREG [DATA_DIR] [--tycho2] [--only NAME...]   (--help)
"""
import json, os, subprocess, sys, tempfile, time, warnings
import numpy as np

warnings.simplefilter("ignore")
from astropy.io import fits
from astropy.wcs import WCS


def load_solutions(data, tycho2):
    name = "astrometry-net-tycho2-solutions.tsv" if tycho2 else "astrometry-net-solutions.tsv"
    rows = {}
    with open(os.path.join(data, name)) as f:
        header = f.readline().rstrip("\n").split("\t")
        for line in f:
            r = dict(zip(header, line.rstrip("\n").split("\t")))
            rows[r["image"]] = r
    return rows


def compare(wcs_ref_path, wcs_ours_path, width, height):
    a = WCS(fits.getheader(wcs_ref_path))
    b = WCS(fits.getheader(wcs_ours_path))
    u, v = np.meshgrid(np.linspace(1, width, 24), np.linspace(1, height, 18))
    u, v = u.ravel(), v.ravel()
    ra, dec = a.all_pix2world(u, v, 1)
    u2, v2 = b.all_world2pix(ra, dec, 1)
    d = np.hypot(u2 - u, v2 - v)
    centre = (np.abs(u - width / 2) < width / 4) & (np.abs(v - height / 2) < height / 4)
    return float(np.sqrt(np.mean(d ** 2))), float(d.max()), float(np.sqrt(np.mean(d[centre] ** 2)))


def parse_args(argv=None):
    import argparse
    default_data = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "real")
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("skyreg", help="the skyreg executable (e.g. build/skyreg)")
    p.add_argument("data", nargs="?", default=default_data,
                   help="the real-image directory (default: ../shared/data/real)")
    p.add_argument("--tycho2", action="store_true",
                   help="compare to astrometry.net's Tycho-2 solutions instead of the KStars ones")
    p.add_argument("--only", nargs="+", metavar="NAME", help="only these images (file stems)")
    return p.parse_args(argv)


def main():
    a = parse_args()
    skyreg, data, tycho2, only = a.skyreg, a.data, a.tycho2, a.only
    solutions = load_solutions(data, tycho2)
    wcs_dir = os.path.join(data, "astrometry-net-tycho2-wcs" if tycho2 else "astrometry-net-wcs")
    out = tempfile.mkdtemp(prefix="skyreg_real_blind_")
    print("| image | astrometry.net | skyreg blind | stars | time s | fov deg | vs astrometry.net RMS / max / centre px |")
    print("|---|---|---|---|---|---|---|")
    n_ref = n_ours = n_both = 0
    for image, ref in solutions.items():
        name = os.path.splitext(os.path.basename(image))[0]
        if only and name not in only:
            continue
        path = os.path.join(data, image)
        wcs_out = os.path.join(out, name + ".wcs")
        json_out = os.path.join(out, name + ".json")
        t0 = time.time()
        p = subprocess.run([skyreg, "solve", path, "--blind", "--wcs", wcs_out, "--json", json_out,
                            "--quiet"], capture_output=True, text=True)
        dt = time.time() - t0
        ref_solved = ref["solved"] == "yes"
        n_ref += ref_solved
        ours = "error %d: %s" % (p.returncode, p.stderr.strip()[:80]) if p.returncode == 2 else ""
        stars = fov = cmp = ""
        if os.path.exists(json_out):
            d = json.load(open(json_out))
            if d["solved"]:
                n_ours += 1
                cam = d["camera"]
                ours = "solved"
                stars = "%d/%d" % (len([s for s in d["stars"] if not s["outlier"]]), d["detection"]["stars"])
                fov = "%.2f" % (max(cam["width"], cam["height"]) * cam["pixel_scale_arcsec"] / 3600)
                ref_wcs = os.path.join(wcs_dir, os.path.dirname(image).split("/")[-1], name + ".wcs")
                if ref_solved and os.path.exists(ref_wcs):
                    n_both += 1
                    rms, mx, centre = compare(ref_wcs, wcs_out, cam["width"], cam["height"])
                    cmp = "%.2f / %.2f / %.2f" % (rms, mx, centre)
            else:
                ours = "not solved: " + d["reason"][:70]
        print("| %s | %s | %s | %s | %.1f | %s | %s |" % (
            name, "solved" if ref_solved else "not solved", ours, stars, dt, fov, cmp), flush=True)
    print("\nastrometry.net solved %d, skyreg blind solved %d (%d compared)" % (n_ref, n_ours, n_both))


if __name__ == "__main__":
    main()
