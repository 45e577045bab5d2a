#!/usr/bin/python3
"""The sky mask (detect/sky_mask.h, issue 20 section 1) against the simulator's truth.

An all-sky frame (`skyreg simulate --scenario allsky`) gets 40 "house lights" (star-like
Gaussians, PSF width, bright) in a sector near its horizon, where trees and houses stand on
real all-sky frames, and a mask that is black over that sector. Checked:
- without the mask, `skyreg detect` finds most of the lights (so the test can fail);
- with the mask (`--mask`, a FITS image; Python's `mask=` an array), no detection and no
  identified star lies in the masked sector, the frame still solves, the identified stars
  outside it are as many as without the mask, and every identified star is the light of
  that catalogue star (its truth pixel within 1 px of the measured one);
- the solve JSON's "sky_mask" counts the masked pixels, also in `skyreg batch` with a manifest
  line's own "mask";
- a mask of another size and an all-black mask are refused (exit 2, named).

Usage: sky_mask_test.py SKYREG WORKDIR   (PYTHONPATH=build/python for the Python part)
"""
import json
import os
import subprocess
import sys

import numpy as np
from astropy.io import fits

skyreg_bin, work = sys.argv[1], sys.argv[2]
os.makedirs(work, exist_ok=True)
failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)


def run(*args):
    return subprocess.run([skyreg_bin, *args], capture_output=True, text=True)


sim = os.path.join(work, "sim")
r = run("simulate", "--scenario", "allsky", "--out", sim)
assert r.returncode == 0, r.stderr
frame = os.path.join(sim, "allsky.fits")
truth = json.load(open(os.path.join(sim, "allsky.truth.json")))

with fits.open(frame) as hdul:
    header = hdul[0].header.copy()
    data = hdul[0].data.astype(np.float64)
h, w = data.shape
cx, cy = (w - 1) / 2, (h - 1) / 2
# The image circle's radius from the truth: the farthest rendered star from the centre.
uv = np.array([[s["u_px"], s["v_px"]] for s in truth["stars"] if s.get("in_image")])
radius = float(np.max(np.hypot(uv[:, 0] - cx, uv[:, 1] - cy)))
# The sector: 40-100 deg of image angle, from 0.70 to 0.97 of the circle's radius.
vv, uu = np.mgrid[0:h, 0:w]
rr = np.hypot(uu - cx, vv - cy)
aa = np.degrees(np.arctan2(vv - cy, uu - cx)) % 360
sector = (aa >= 40) & (aa <= 100) & (rr >= 0.70 * radius) & (rr <= 0.97 * radius)


def in_sector(u, v):
    a = np.degrees(np.arctan2(v - cy, u - cx)) % 360
    r_ = np.hypot(u - cx, v - cy)
    return (a >= 40) & (a <= 100) & (r_ >= 0.70 * radius) & (r_ <= 0.97 * radius)


# 40 lights well inside the sector, on a fixed lattice of angles and radii.
rng = np.random.default_rng(7)
lights = []
for k in range(40):
    a = np.radians(45 + 50 * rng.random())
    r_ = (0.74 + 0.19 * rng.random()) * radius
    lights.append((cx + r_ * np.cos(a), cy + r_ * np.sin(a)))
sigma = 1.2
background = float(np.median(data))
for (lu, lv) in lights:
    u0, v0 = int(lu), int(lv)
    ys, xs = np.mgrid[v0 - 6:v0 + 7, u0 - 6:u0 + 7]
    data[ys, xs] += 3000.0 * np.exp(-((xs - lu) ** 2 + (ys - lv) ** 2) / (2 * sigma ** 2))
lit = os.path.join(work, "allsky_lights.fits")
header["BZERO"] = 32768
fits.PrimaryHDU(np.clip(np.round(data), 0, 65535).astype(np.uint16), header=header).writeto(lit, overwrite=True)
mask_path = os.path.join(work, "mask.fits")
mask = np.where(sector, 0, 255).astype(np.uint8)
fits.PrimaryHDU(mask).writeto(mask_path, overwrite=True)


def detections(*extra):
    out = os.path.join(work, "det.json")
    r = run("detect", lit, "--json", out, *extra)
    assert r.returncode == 0, r.stderr
    stars = json.load(open(out))["stars"]
    return np.array([[s["u_px"], s["v_px"]] for s in stars])


def found_lights(det):
    return sum(1 for (lu, lv) in lights if len(det) and np.min(np.hypot(det[:, 0] - lu, det[:, 1] - lv)) < 1.5)


det = detections()
n_lights = found_lights(det)
check(n_lights >= 30, f"without the mask {n_lights} of 40 lights are detected (>= 30)")
det_masked = detections("--mask", mask_path)
n_in = int(np.sum(in_sector(det_masked[:, 0], det_masked[:, 1])))
check(n_in == 0, f"with the mask {n_in} detections in the masked sector (0); "
      f"{len(det_masked)} detections in all, {len(det)} without the mask")

by_id = {str(s["id"]): s for s in truth["stars"]}


def solve(*extra):
    out = os.path.join(work, "solve.json")
    r = run("solve", lit, "--json", out, "--quiet", *extra)
    doc = json.load(open(out))
    return r.returncode, doc


def score(doc):
    stars = [s for s in doc.get("stars", []) if not s.get("outlier")]
    inside = sum(1 for s in stars if in_sector(s["measured_u_px"], s["measured_v_px"]))
    wrong = 0
    for s in stars:
        t = by_id.get(str(s["catalog_id"]))
        if t is None or not t.get("in_image") or np.hypot(t["u_px"] - s["measured_u_px"],
                                                          t["v_px"] - s["measured_v_px"]) > 1.0:
            wrong += 1
    return len(stars), inside, wrong


overlay0 = os.path.join(work, "overlay_unmasked.png")
overlay1 = os.path.join(work, "overlay_masked.png")
rc0, doc0 = solve("--overlay", overlay0)
n0, inside0, wrong0 = score(doc0)
rc1, doc1 = solve("--mask", mask_path, "--overlay", overlay1)
n1, inside1, wrong1 = score(doc1)
print(f"     without the mask: rc {rc0}, {n0} identified, {inside0} in the sector, {wrong0} not their star's light")
print(f"     with the mask:    rc {rc1}, {n1} identified, {inside1} in the sector, {wrong1} not their star's light")
check(rc1 == 0 and doc1["solved"], "with the mask the frame solves")
check(inside1 == 0, f"with the mask no identified star in the masked sector ({inside1})")
check(wrong1 == 0, f"with the mask every identified star is its catalogue star's light ({wrong1} not)")
check(n1 >= (n0 - inside0) * 0.97, f"with the mask {n1} identified, >= 97 % of the {n0 - inside0} outside the sector without it")
# The overlay of the masked solve shows the scene with the masked sector at half brightness
# (solve_overlay.h), not blanked: the house lights stay visible there.
from PIL import Image as PilImage
grey0 = np.asarray(PilImage.open(overlay0).convert("L"), dtype=np.float64)
grey1 = np.asarray(PilImage.open(overlay1).convert("L"), dtype=np.float64)
check(grey0.shape == (h, w) and grey1.shape == (h, w), f"the overlays are {grey1.shape}, the frame ({h}, {w})")
# The scene, not the marks drawn on it (the unmasked overlay circles the detected lights): the
# sector's median (its sky) and the lights' own peak pixels.
ratio = float(np.median(grey1[sector]) / max(np.median(grey0[sector]), 1.0))
peaks0 = np.array([grey0[int(round(lv)), int(round(lu))] for (lu, lv) in lights])
peaks1 = np.array([grey1[int(round(lv)), int(round(lu))] for (lu, lv) in lights])
print(f"     overlay: sector median {np.median(grey0[sector]):.0f} -> {np.median(grey1[sector]):.0f} with the mask; "
      f"the lights' peaks median {np.median(peaks0):.0f} -> {np.median(peaks1):.0f}")
check(0.35 <= ratio <= 0.6, f"the masked overlay shows the sector's sky at half brightness ({ratio:.2f}), not blanked")
check(np.median(peaks1) >= 0.35 * np.median(peaks0) and np.median(peaks1) >= 40,
      f"the house lights stay visible in the masked overlay (peak median {np.median(peaks1):.0f})")
outside = ~sector & (rr < 0.6 * radius)
same = float(np.median(grey1[outside]) / max(np.median(grey0[outside]), 1.0))
check(0.9 <= same <= 1.1, f"outside the sector the overlays agree ({same:.2f})")
expected_masked = int(np.sum(mask == 0))
got = doc1.get("sky_mask", {}).get("masked_px")
check(got == expected_masked, f"the JSON's sky_mask.masked_px {got} = the mask's black pixels {expected_masked}")

# skyreg batch: a manifest line's own "mask".
manifest = os.path.join(work, "manifest.txt")
with open(manifest, "w") as f:
    f.write(json.dumps({"image": os.path.basename(lit), "mask": os.path.basename(mask_path)}) + "\n")
batch_out = os.path.join(work, "batch_out")
r = run("batch", manifest, "--out", batch_out, "--no-progress", "--quiet")
lines = []
for name in sorted(os.listdir(batch_out)) if os.path.isdir(batch_out) else []:
    if name.endswith(".jsonl"):
        lines += [json.loads(t) for t in open(os.path.join(batch_out, name)) if t.strip()]
got_b = lines[0].get("result", {}).get("sky_mask", {}).get("masked_px") if lines else None
check(r.returncode == 0 and len(lines) == 1 and lines[0]["solved"] and got_b == expected_masked,
      f"skyreg batch with a manifest line's mask: solved, sky_mask.masked_px {got_b} (rc {r.returncode})")

# Refusals.
small = os.path.join(work, "small_mask.fits")
fits.PrimaryHDU(mask[: h // 2, : w // 2]).writeto(small, overwrite=True)
r = run("solve", lit, "--quiet", "--mask", small)
check(r.returncode == 2 and "frame's size" in r.stderr, f"a mask of another size: exit {r.returncode}, {r.stderr.strip()[:120]}")
black = os.path.join(work, "black_mask.fits")
fits.PrimaryHDU(np.zeros_like(mask)).writeto(black, overwrite=True)
r = run("detect", lit, "--mask", black)
check(r.returncode == 2 and "no sky" in r.stderr, f"an all-black mask: exit {r.returncode}, {r.stderr.strip()[:120]}")

# Python: the mask as an array (when the module is built: PYTHONPATH from ctest).
try:
    import skyreg
except ImportError as e:
    skyreg = None
    print(f"     python: the skyreg module is not importable ({e}): its part skipped")
if skyreg is not None:
    res = skyreg.solve(lit, mask=mask)
    doc = res.document
    n2, inside2, wrong2 = score(doc)
    check(res.solved and inside2 == 0 and wrong2 == 0 and doc["sky_mask"]["masked_px"] == expected_masked,
          f"Python skyreg.solve(path, mask=array): solved, {n2} identified, {inside2} in the sector, {wrong2} wrong")

print("FAILED: " + "; ".join(failures) if failures else "all passed")
sys.exit(1 if failures else 0)
