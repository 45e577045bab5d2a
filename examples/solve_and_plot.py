#!/usr/bin/python3
"""Solve one frame from Python and plot its residuals (notebook-style: run cell by cell).

    make build
    build/skyreg simulate --scenario paper-orion --out out/orion
    PYTHONPATH=build/python /usr/bin/python3 examples/solve_and_plot.py out/orion/cam_a.fits out/cam_a_residuals.png

Any FITS frame with capture-software hints (DATE-OBS, SITELAT/SITELONG, OBJCTAZ/OBJCTALT,
FOCALLEN, XPIXSZ, ...) works; for other images pass hints=dict(...) to skyreg.solve.
"""

# %% imports
import sys

import matplotlib
matplotlib.use("Agg")  # files, no display needed
import matplotlib.pyplot as plt
import numpy as np
from astropy.wcs import WCS

import skyreg

frame = sys.argv[1] if len(sys.argv) > 1 else "out/orion/cam_a.fits"
png = sys.argv[2] if len(sys.argv) > 2 else "residuals.png"

# %% solve (the catalogue loads once per process and is shared by later calls)
result = skyreg.solve(frame)
print(result.summary)
if not result.solved:
    sys.exit(f"not solved: {result.reason}")
att, cam = result.attitude, result.camera
print(f"boresight RA {att.ra_deg:.5f} Dec {att.dec_deg:+.5f} deg, roll {att.roll_deg:.4f} deg")
est = result.calibration.estimates
print(f"focal {est.focal_mm.value:.3f} +- {est.focal_mm.sigma:.3f} mm, "
      f"k1 {est.k1.value:.5f} +- {est.k1.sigma or 0:.5f}")

# %% the WCS, read by astropy
wcs = WCS(result.wcs_header())
print(wcs)

# %% residuals: measured minus predicted, per identified star
s = result.stars
inlier = ~s.outlier
du = s.measured_u_px - s.predicted_u_px
dv = s.measured_v_px - s.predicted_v_px
print(f"{inlier.sum()} stars, rms {np.sqrt(np.mean(du[inlier]**2 + dv[inlier]**2) / 2):.3f} px per axis")

fig, (ax_field, ax_hist) = plt.subplots(1, 2, figsize=(13, 5), gridspec_kw={"width_ratios": [2, 1]})
# Magnify so that a median residual is drawn 3 % of the image width long.
scale = float(f"{0.03 * cam.width / max(np.median(s.residual_px[inlier]), 1e-6):.1g}")
ax_field.quiver(s.measured_u_px[inlier], s.measured_v_px[inlier], du[inlier], dv[inlier],
                angles="xy", scale_units="xy", scale=1 / scale, color="tab:blue", width=0.003)
ax_field.scatter(s.measured_u_px[~inlier], s.measured_v_px[~inlier], marker="x", color="tab:red",
                 label="outliers")
ax_field.set_xlim(0, cam.width)
ax_field.set_ylim(cam.height, 0)  # v down, as displayed (docs/conventions.md)
ax_field.set_aspect("equal")
ax_field.set_title(f"residuals x {scale:.0f}  ({result.summary})", fontsize=8)
ax_field.set_xlabel("u [px]")
ax_field.set_ylabel("v [px]")
ax_field.legend(loc="lower right", fontsize=8)
ax_hist.hist(s.residual_px[inlier], bins=30, color="tab:blue")
ax_hist.set_xlabel("|residual| [px]")
ax_hist.set_ylabel("stars")
fig.tight_layout()
fig.savefig(png, dpi=110)
print(f"wrote {png}")
