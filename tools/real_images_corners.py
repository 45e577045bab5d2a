#!/usr/bin/python3
"""Which WCS puts the catalogue stars on the detected ones in the outer part of a real image:
skyreg's blind solution or astrometry.net's (issue 11 section 5).

For every image: `skyreg solve IMAGE --blind --wcs W --json J`, `skyreg detect IMAGE --json D`
(the same detection the solve uses) and `skyreg catalog cone` around skyreg's boresight (the
catalogue both solvers were given: KStars). The same catalogue stars are then projected into the
image by each WCS with astropy.wcs (all_world2pix, the SIP terms included) and matched to the
detections (mutual nearest neighbour within --gate-px). Reported per WCS, for the OUTER part of
the image (outside the central half, |u - w/2| > w/4 or |v - h/2| > h/4):
  - n: catalogue stars matched to a detection;
  - rms / median: residual |detected - projected| of those matches, px;
  - common: the same (detection, catalogue star) pairs matched under both WCS, and their RMS
    under each: the like-for-like comparison (neither WCS chooses its own stars).
Catalogue stars are those brighter than the magnitude at which the catalogue has 3x as many
stars in the image as there are detections (both WCS get the same list). Proper motion to
the exposure is not applied (tens of mas over decades, < 0.05 px at these scales).

Usage: tools/real_images_corners.py SKYREG [--data DIR] [--gate-px G] [--only NAME...]
Prints a Markdown table; exit 0.
"""
import argparse
import json
import os
import subprocess
import tempfile
import warnings

import numpy as np

warnings.simplefilter("ignore")
from astropy.io import fits  # noqa: E402
from astropy.wcs import WCS  # noqa: E402

DEFAULT = ["roof", "m44-1975-01-18", "orion2", "orion_belt"]


def find_image(data, name):
    for sub in sorted(os.listdir(os.path.join(data, "images"))):
        for f in os.listdir(os.path.join(data, "images", sub)):
            if os.path.splitext(f)[0] == name:
                return sub, os.path.join(data, "images", sub, f)
    raise SystemExit(f"{name}: not in {data}/images")


def mutual_nearest(det, proj, gate):
    """(i_det, j_cat, distance) pairs: mutual nearest neighbours within gate (brute force: a few
    hundred stars)."""
    if len(det) == 0 or len(proj) == 0:
        return []
    d = np.hypot(det[:, None, 0] - proj[None, :, 0], det[:, None, 1] - proj[None, :, 1])
    best_j = d.argmin(axis=1)
    best_i = d.argmin(axis=0)
    return [(i, j, d[i, j]) for i, j in enumerate(best_j) if best_i[j] == i and d[i, j] <= gate]


def outer_mask(uv, w, h):
    return (np.abs(uv[:, 0] - (w - 1) / 2) > w / 4) | (np.abs(uv[:, 1] - (h - 1) / 2) > h / 4)


def run(skyreg, data, name, gate, out):
    sub, path = find_image(data, name)
    wcs_ours, js, dj = (os.path.join(out, name + e) for e in (".wcs", ".json", ".det.json"))
    subprocess.run([skyreg, "solve", path, "--blind", "--quiet", "--wcs", wcs_ours, "--json", js],
                   capture_output=True, text=True)
    d = json.load(open(js))
    if not d["solved"]:
        return None
    subprocess.run([skyreg, "detect", path, "--json", dj], capture_output=True, text=True, check=True)
    det_doc = json.load(open(dj))
    w, h = det_doc["width_px"], det_doc["height_px"]
    det = np.array([[s["u_px"], s["v_px"]] for s in det_doc["stars"]
                    if not set(s["flags"]) & {"too_sharp", "extended"}])
    cam, att = d["camera"], d["attitude"]
    radius = np.hypot(w, h) / 2 * cam["pixel_scale_arcsec"] / 3600 * 1.05
    cone = subprocess.run([skyreg, "catalog", "cone", "--ra-deg", str(att["ra_deg"] % 360),
                           "--dec-deg", str(att["dec_deg"]), "--radius-deg", str(radius), "--json"],
                          capture_output=True, text=True, check=True)
    cat = json.loads(cone.stdout)
    ra = np.array([s["ra_deg"] for s in cat])
    dec = np.array([s["dec_deg"] for s in cat])
    mag = np.array([s["mag"] for s in cat])
    ref_path = os.path.join(data, "astrometry-net-wcs", sub, name + ".wcs")
    wcs = {"skyreg": WCS(fits.getheader(wcs_ours)), "astrometry.net": WCS(fits.getheader(ref_path))}
    # One magnitude limit for both: 3x the detections among the stars skyreg's WCS puts in the image.
    u, v = wcs["skyreg"].all_world2pix(ra, dec, 0)
    inside = (u > -0.5) & (u < w - 0.5) & (v > -0.5) & (v < h - 0.5)
    mags_in = np.sort(mag[inside])
    limit = mags_in[min(len(mags_in) - 1, 3 * len(det))] if len(mags_in) else 99
    keep = mag <= limit
    rows, pairs = {}, {}
    for key, wc in wcs.items():
        u, v = wc.all_world2pix(ra[keep], dec[keep], 0)
        proj = np.column_stack([u, v])
        ok = np.isfinite(u) & (u > -0.5) & (u < w - 0.5) & (v > -0.5) & (v < h - 0.5)
        idx = np.flatnonzero(ok)
        m = mutual_nearest(det, proj[idx], gate)
        m = [(i, idx[j], dist) for i, j, dist in m]
        outer = [(i, j, dist) for i, j, dist in m if outer_mask(det[i:i + 1], w, h)[0]]
        res = np.array([dist for _, _, dist in outer])
        rows[key] = (len(outer), float(np.sqrt(np.mean(res ** 2))) if len(res) else float("nan"),
                     float(np.median(res)) if len(res) else float("nan"), len(m))
        pairs[key] = {(i, j): dist for i, j, dist in outer}
    common = sorted(set(pairs["skyreg"]) & set(pairs["astrometry.net"]))
    # Where the two WCS differ: at the outer matched stars, and how far out the stars reach
    # (radius of the outermost match / the corner's, from the image centre).
    ra_c, dec_c = ra[keep], dec[keep]
    js = sorted({j for _, j in common})
    if js:
        us, vs = wcs["skyreg"].all_world2pix(ra_c[js], dec_c[js], 0)
        un, vn = wcs["astrometry.net"].all_world2pix(ra_c[js], dec_c[js], 0)
        diff_at_stars = float(np.max(np.hypot(us - un, vs - vn)))
    else:
        diff_at_stars = float("nan")
    centre = np.array([(w - 1) / 2, (h - 1) / 2])
    reach = max((np.hypot(*(det[i] - centre)) for i, _, _ in
                 [(i, j, 0) for i, j in pairs["skyreg"]]), default=0) / np.hypot(*centre)
    crms = {k: float(np.sqrt(np.mean([pairs[k][p] ** 2 for p in common]))) if common else float("nan")
            for k in pairs}
    sigma = d.get("predicted_error", {}).get("corner_max_sigma_px", float("nan"))
    return rows, len(common), crms, limit, sigma, cam, diff_at_stars, reach


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("skyreg", help="the skyreg executable")
    p.add_argument("--data", default=os.path.join(here, "..", "..", "shared", "data", "real"),
                   help="the real-image directory (default: ../shared/data/real)")
    p.add_argument("--gate-px", type=float, default=4.0,
                   help="match gate, px (default 4: above the two WCS's largest difference at "
                        "the stars, below the typical star spacing)")
    p.add_argument("--only", nargs="+", metavar="NAME", default=DEFAULT, help="image stems")
    a = p.parse_args()
    out = tempfile.mkdtemp(prefix="skyreg_corners_")
    print("| image | mag limit | outer matches skyreg / astrometry.net | outer RMS px skyreg / a.net "
          "| outer median px skyreg / a.net | common pairs | common RMS px skyreg / a.net "
          "| max WCS difference at those stars px | outermost star / corner radius "
          "| skyreg predicted corner sigma px | skyreg k1, k2 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in a.only:
        r = run(a.skyreg, a.data, name, a.gate_px, out)
        if r is None:
            print(f"| {name} | not solved by skyreg | | | | | | | | | |")
            continue
        rows, ncommon, crms, limit, sigma, cam, diff_at_stars, reach = r
        s, n = rows["skyreg"], rows["astrometry.net"]
        print(f"| {name} | {limit:.2f} | {s[0]} / {n[0]} | {s[1]:.2f} / {n[1]:.2f} | "
              f"{s[2]:.2f} / {n[2]:.2f} | {ncommon} | {crms['skyreg']:.2f} / {crms['astrometry.net']:.2f} "
              f"| {diff_at_stars:.2f} | {reach:.2f} | {sigma:.2f} | {cam['k1']:.3g}, {cam['k2']:.3g} |", flush=True)


if __name__ == "__main__":
    main()
