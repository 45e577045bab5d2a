#!/usr/bin/python3
"""Detection on the real images of ../shared/data/real, against a reference skyreg did not make.

For every image astrometry.net solved, the brightest catalogue stars (skyreg's default
catalogue, KStars stars.dat, through `skyreg catalog cone`) are placed in the image with
astrometry.net's WCS (read by astropy.wcs), and `skyreg detect` must have found a star within
3 px of most of them. astrometry.net's solutions are good to about a pixel, and some catalogue
stars are hidden by foreground (trees, roofs), merged with a neighbour, or (bright stars on
photographic plates and processed astrophotos, much wider than the faint stars' PSF) flagged
extended and dropped, so the check is a fraction, per image and over the set; the figures are
printed. Measured 2026-12-14: 301/345 = 0.872 overall, the lowest images roof (foreground)
5/15 and m44-1910-04-01 (plate) 8/15. The 3 px gate cannot see a pixel-convention error, so
the test also takes each image's median offset (detection minus WCS position) and gates the
median over images at 0.2 px per axis: measured 2026-12-17 +0.016 / +0.016 px over 23 images
(per image -0.07..+0.48 px; a 0.5 px convention slip would move all of them).

Usage: real_images_detect_test.py SKYREG DATA_DIR   (exit 77 = skipped: no data or no astropy)
"""
import csv
import json
import math
import os
import subprocess
import sys

BRIGHTEST = 15        # catalogue stars per image to look for
MATCH_PX = 3.0        # detection within this distance of the WCS position
MARGIN_PX = 6         # stars this close to the border are not expected
MIN_PER_IMAGE = 0.5   # every image without foreground: at least this fraction found
MIN_OVERALL = 0.85    # all images together
# Foreground hides part of these fields (data README: roof, tree, orion_trees); their catalogue
# stars behind it cannot be found, so they count in the overall figure only.
FOREGROUND = ("roof", "tree", "orion_trees")
# The median over images of the per-image median offset between detections and the WCS
# positions: astrometry.net's WCS fits these very detections' neighbours, so its own offset is
# a few hundredths of a pixel; half a pixel (the smallest convention slip) would show clearly.
MAX_MEDIAN_OFFSET_PX = 0.2


def median(values):
    v = sorted(values)
    n = len(v)
    return 0.0 if n == 0 else (v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2]))


def main():
    skyreg, data = sys.argv[1], sys.argv[2]
    table = os.path.join(data, "astrometry-net-solutions.tsv")
    if not os.path.exists(table):
        print(f"SKIP: {table} absent (../shared/data is not part of the project)")
        return 77
    try:
        from astropy.io import fits
        from astropy.wcs import WCS, FITSFixedWarning
    except ImportError:
        print("SKIP: astropy absent (/usr/bin/python3 with python3-astropy)")
        return 77
    import warnings
    warnings.simplefilter("ignore", FITSFixedWarning)

    total_expected = total_found = 0
    total_bright = total_pure = 0
    image_offsets = []  # (image, median du, median dv, stars): detection minus WCS position
    failures = []
    with open(table) as f:
        rows = [r for r in csv.DictReader(f, delimiter="\t") if r["solved"] == "yes"]
    for row in rows:
        image = os.path.join(data, row["image"])
        folder = os.path.basename(os.path.dirname(row["image"]))
        stem = os.path.splitext(os.path.basename(row["image"]))[0]
        wcs_path = os.path.join(data, "astrometry-net-wcs", folder, stem + ".wcs")
        det = json.loads(subprocess.run([skyreg, "detect", image, "--json", "-"], check=True,
                                        capture_output=True, text=True).stdout)
        width, height = det["width_px"], det["height_px"]
        stars = [(s["u_px"], s["v_px"]) for s in det["stars"]]
        w = WCS(fits.getheader(wcs_path))
        # astropy's origin 0 is docs/conventions.md's pixel frame (first pixel's centre at 0, 0;
        # row 0 is the file's first row, FITS row 1).
        ra0, dec0 = w.all_pix2world([(width - 1) / 2], [(height - 1) / 2], 0)
        radius = 0.5 * math.hypot(width, height) * float(row["pixscale_arcsec"]) / 3600 * 1.05
        cone = json.loads(subprocess.run(
            [skyreg, "catalog", "cone", "--ra-deg", str(float(ra0[0])), "--dec-deg",
             str(float(dec0[0])), "--radius-deg", str(radius), "--json"],
            check=True, capture_output=True, text=True).stdout)
        cone.sort(key=lambda s: s["mag"])
        expected = []
        if cone:
            x, y = w.all_world2pix([s["ra_deg"] for s in cone], [s["dec_deg"] for s in cone], 0)
            for s, u, v in zip(cone, x, y):
                if MARGIN_PX <= u <= width - 1 - MARGIN_PX and MARGIN_PX <= v <= height - 1 - MARGIN_PX:
                    expected.append((s, u, v))
                if len(expected) == BRIGHTEST:
                    break
        found = 0
        missed = []
        offsets = []
        for s, u, v in expected:
            best, du, dv = min(((math.hypot(a - u, b - v), a - u, b - v) for a, b in stars),
                               default=(math.inf, 0, 0))
            if best <= MATCH_PX:
                found += 1
                offsets.append((du, dv))
            else:
                missed.append(f"{s['id']} mag {s['mag']:.1f} at ({u:.0f}, {v:.0f})")
        fraction = found / len(expected) if expected else 1.0
        # Purity: of the brightest detections, how many have a catalogue star (any magnitude
        # in the catalogue, to V 9) within MATCH_PX (foreground mistaken for stars shows here).
        # Stars fainter than the catalogue (deep images) count against it too, so this is a
        # figure to watch, not a pass/fail.
        cat_uv = []
        if cone:
            cat_uv = [(u, v) for u, v in zip(x, y)
                      if -MATCH_PX <= u <= width - 1 + MATCH_PX and -MATCH_PX <= v <= height - 1 + MATCH_PX]
        brightest = stars[:BRIGHTEST]
        pure = sum(1 for a, b in brightest
                   if min((math.hypot(a - u, b - v) for u, v in cat_uv), default=math.inf) <= MATCH_PX)
        if offsets:
            mu, mv = median([o[0] for o in offsets]), median([o[1] for o in offsets])
            image_offsets.append((row["image"], mu, mv, len(offsets)))
        total_bright += len(brightest)
        total_pure += pure
        total_expected += len(expected)
        total_found += found
        print(f"{row['image']}: {found}/{len(expected)} of the brightest catalogue stars found "
              f"({len(stars)} detections; {pure}/{len(brightest)} brightest detections on a catalogue "
              f"star); missed: {', '.join(missed) or 'none'}")
        if fraction < MIN_PER_IMAGE and stem not in FOREGROUND:
            failures.append(f"{row['image']}: only {found}/{len(expected)}")
    overall = total_found / total_expected
    print(f"overall: {total_found}/{total_expected} = {overall:.3f} over {len(rows)} images "
          f"(targets: >= {MIN_PER_IMAGE} per image, >= {MIN_OVERALL} overall); brightest "
          f"detections on a catalogue star: {total_pure}/{total_bright} = "
          f"{total_pure / max(1, total_bright):.3f}")
    if overall < MIN_OVERALL:
        failures.append(f"overall {overall:.3f} < {MIN_OVERALL}")
    # A pixel-convention error (0- vs 1-based, pixel corner vs centre, a flipped row order)
    # moves every detection of every image by 0.5-1 px the same way, which the 3 px match
    # gate cannot see; the median over images of each image's median offset (detection minus
    # astrometry.net's WCS position) can.
    mu = median([o[1] for o in image_offsets])
    mv = median([o[2] for o in image_offsets])
    for name, u, v, n in image_offsets:
        print(f"  offset {name}: du {u:+.3f} dv {v:+.3f} px ({n} stars)")
    print(f"median offset over {len(image_offsets)} images: du {mu:+.3f} dv {mv:+.3f} px "
          f"(gate {MAX_MEDIAN_OFFSET_PX} px per axis)")
    if max(abs(mu), abs(mv)) > MAX_MEDIAN_OFFSET_PX:
        failures.append(f"median offset ({mu:+.3f}, {mv:+.3f}) px: a pixel-convention error?")
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
