#!/usr/bin/python3
"""Plots and HTML report of `skyreg experiment paper`.

Usage: /usr/bin/python3 tools/paper_report/paper_report.py DIR
Reads DIR/summary.json (written by `skyreg experiment paper --out DIR`), draws every plot with
matplotlib (Debian python3-matplotlib) into DIR/*.png and writes DIR/report.html: the headline
table, then one section per figure with its plot, the command that reproduced it and a sentence
comparing it with the paper. The folder is self-contained (relative image links only).
"""
import html
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

DPI = 100
PAPER_STYLE = dict(color="0.35", linestyle="--", linewidth=1.5)
SKYREG_STYLE = dict(color="tab:green", linestyle="-", linewidth=2.0, alpha=0.8)
BREAK_STYLE = dict(color="tab:red", linestyle=":", linewidth=2.0)


# What a reader needs to read a sweep's numbers right (how a figure is scored there).
SWEEP_NOTES = {
    "doubles": "A detection whose nearest rendered star (within 1.5 px) is the companion has no catalogue "
               "counterpart, so identifying it as its primary counts as a false star identification: the false "
               "rates here are resolved companions named after their primary, not misidentified frames.",
    "cloud": "Under the opaque part nothing is detected; from 80 % cover on no hypothesis verifies (the "
             "predicted stars under the cloud are missing), a 'not solved' rather than a false solution.",
    "centroid": "A false frame is a solution that maps some truth star more than 5 px off; with 5 px centroid "
                "noise one such frame appeared.",
    "stars": "With 6 or fewer stars the quad leaves at most 2 other stars, fewer than the 3 matches the "
             "identification's quick verification needs: 'not solved' (7 is the floor; 8 solved every frame).",
    "mount": "At 20 deg per axis (pointing tolerance 25 deg) the quad search over the widened predicted map finds "
             "no verified hypothesis: 'not solved', never a false solution.",
    "focal": "From 35 % the frames whose prior is 35-40 % too short need a focal tolerance above the solver's "
             "limit (< 0.5): half the frames (the negative sign) cannot solve by construction.",
}


def pct(x):
    return "-" if x is None else f"{100 * x:.2f} %"


def save(fig, out_dir, name):
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, name), dpi=DPI)
    plt.close(fig)
    return name


# --------------------------------------------------------------------------------------------
def plot_fig5(f, out_dir):
    stars = f["stars"]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    scale, cap = 3000.0, 600.0  # residual magnification; drawn arrows capped at this many px
    for ax, key, title in ((axes[0], "residual_without_px", "without outlier rejection"),
                           (axes[1], "residual_with_px", "with outlier rejection (skyreg default)")):
        for kind, color, label in (("normal", "tab:blue", "star (used in the fit)"),
                                   ("outlier", "tab:orange", "other outlier"), ("double", "tab:red", "double star")):
            sel = [st for st in stars if (st["double"] if kind == "double" else
                                          (st["outlier"] and not st["double"]) if kind == "outlier" else
                                          not st["outlier"] and not st["double"])]
            if not sel:
                continue
            du, dv = [], []
            for st in sel:
                r = st[key]
                n = math.hypot(*r)
                k = min(scale, cap / n) if n > 0 else scale
                du.append(k * r[0])
                dv.append(k * r[1])
                if kind != "normal":
                    ax.annotate(f"{n:.2f} px", (st["u_px"], st["v_px"]), xytext=(4, 4), textcoords="offset points",
                                color=color, fontsize=8)
            ax.quiver([st["u_px"] for st in sel], [st["v_px"] for st in sel], du, dv, color=color, angles="xy",
                      scale_units="xy", scale=1.0, width=0.004, label=label)
        ax.set_xlim(0, f["width_px"])
        ax.set_ylim(f["height_px"], 0)
        ax.set_aspect("equal")
        ax.set_title(f"residuals x{scale:.0f} (capped at {cap:.0f} px), {title}", fontsize=9)
        ax.set_xlabel("u (px)")
        ax.set_ylabel("v (px)")
        ax.legend(loc="lower right", fontsize=7)
    ax = axes[2]
    moved = [math.hypot(st["residual_with_px"][0] - st["residual_without_px"][0],
                        st["residual_with_px"][1] - st["residual_without_px"][1]) for st in stars if not st["double"]]
    ax.hist(moved, bins=25, color="tab:blue")
    ax.set_xlabel("|predicted position with - without rejection| (px)")
    ax.set_ylabel("stars (the double excluded)")
    ax.set_title(f"how far the other {len(moved)} stars move: max {max(moved + [0]):.4f} px", fontsize=9)
    return save(fig, out_dir, "fig5.png")


def plot_fig6(f, out_dir):
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    colors = {"A": "tab:blue", "B": "tab:orange"}
    for r in f["readings"]:
        frames = [x for x in r["frame_list"] if x["solved"] and not x["false_frame"]]
        c = colors.get(r["name"], "tab:gray")
        bins = [10 ** (-3 + 0.05 * k) for k in range(0, 71)]  # 0.001 .. 3 px, log-spaced
        axes[0].hist([x["reprojection_rms_px"] for x in frames], bins=bins, alpha=0.6, color=c,
                     label=f"reading {r['name']} ({len(frames)} frames)")
        axes[1].hist([x["reprojection_max_px"] for x in frames], bins=bins, alpha=0.6, color=c,
                     label=f"reading {r['name']}")
        axes[2].hist([100 * x["star_identification_rate"] for x in r["frame_list"]], bins=[95 + 0.1 * k for k in range(56)],
                     alpha=0.6, color=c, label=f"reading {r['name']}")
    axes[0].set_xlabel("per-frame RMS re-projection error (px)")
    axes[1].set_xlabel("per-frame worst star re-projection error (px)")
    for ax in axes[:2]:
        ax.axvline(1.0, **PAPER_STYLE, label="paper: < 1 px")
        ax.set_xscale("log")
        ax.set_ylabel("frames")
        ax.legend(fontsize=8)
    axes[2].axvline(97.4, **PAPER_STYLE, label="paper: > 97.4 %")
    axes[2].set_xlabel("per-frame star identification rate (%)")
    axes[2].set_ylabel("frames")
    axes[2].legend(fontsize=8)
    return save(fig, out_dir, "fig6.png")


def plot_fig7(f, out_dir):
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    markers = ["o", "s", "^"]
    for i, c in enumerate(f["conditions"]):
        xs = [s["x"] for s in c["steps"]]
        axes[0].plot(xs, [100 * s["star_identification_rate"] for s in c["steps"]], marker=markers[i % 3],
                     markersize=4, label=c["name"])
        axes[1].plot(xs, [100 * s["false_identification_fraction"] for s in c["steps"]], marker=markers[i % 3],
                     markersize=4, label=c["name"])
        axes[2].plot(xs, [100 * s["quad_identification_rate"] for s in c["steps"]], marker=markers[i % 3],
                     markersize=4, label=c["name"])
    axes[0].axhline(97.4, **PAPER_STYLE, label="paper: > 97.4 %")
    axes[2].axhline(100, **PAPER_STYLE, label="paper: 100 %")
    axes[0].set_ylabel("star identification rate (%)")
    axes[1].set_ylabel("false identifications (% of identified)")
    axes[2].set_ylabel("quadrilateral identification (% of frames)")
    lo0 = min([100 * s["star_identification_rate"] for c in f["conditions"] for s in c["steps"]] + [97])
    axes[0].set_ylim(min(lo0, 96.5) - 0.5, 100.3)
    axes[2].set_ylim(min([100 * s["quad_identification_rate"] for c in f["conditions"] for s in c["steps"]] + [95]) - 2,
                     101)
    axes[1].set_ylim(bottom=0, top=max([100 * s["false_identification_fraction"]
                                        for c in f["conditions"] for s in c["steps"]] + [1]) * 1.2)
    for ax in axes:
        ax.axvline(f["true_focal_mm"], color="tab:green", linewidth=1, label=f"true f {f['true_focal_mm']} mm")
        ax.axvline(f["five_mm_error_prior_mm"], color="tab:purple", linewidth=1, linestyle="-.",
                   label="5 mm focal error")
        ax.set_xlabel("focal length of the prediction (mm)")
        ax.legend(fontsize=7)
    return save(fig, out_dir, "fig7.png")


def plot_fig8_image(f, out_dir):
    a = f["cam_a"]
    img = plt.imread(os.path.join(out_dir, a["image"]))
    w, h = a["width_px"], a["height_px"]
    fig, ax = plt.subplots(figsize=(11, 11 * h / w))
    ax.imshow(img, cmap="gray", extent=[-0.5, w - 0.5, h - 0.5, -0.5], interpolation="antialiased")
    ident = a["identified"]
    ok = [s for s in ident if not s["outlier"]]
    bad = [s for s in ident if s["outlier"]]
    ax.scatter([s["u_px"] for s in ok], [s["v_px"] for s in ok], s=90, facecolors="none", edgecolors="lime",
               linewidths=0.9, label=f"identified ({len(ident)})")
    if bad:
        ax.scatter([s["u_px"] for s in bad], [s["v_px"] for s in bad], s=90, facecolors="none", edgecolors="red",
                   linewidths=1.2, label=f"rejected by the calibration ({len(bad)})")
    for s in ident:
        if s["name"] and (s["mag"] <= 6.5 or not s["name"].startswith("HD")):
            ax.annotate(s["name"], (s["u_px"], s["v_px"]), xytext=(6, -6), textcoords="offset points", color="yellow",
                        fontsize=8)
    q = a["quad_observed_px"]
    if len(q) == 4:
        ax.plot([q[0][0], q[1][0]], [q[0][1], q[1][1]], color="cyan", linewidth=1.5, label="quadrilateral diagonals")
        ax.plot([q[2][0], q[3][0]], [q[2][1], q[3][1]], color="cyan", linewidth=1.5)
        ax.plot([p[0] for p in q], [p[1] for p in q], "o", color="cyan", markersize=5)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_title("cam_a (paper-orion, rendered): identified stars and the identifying quadrilateral", fontsize=11)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    return save(fig, out_dir, "fig8_image.png")


def plot_fig8_maps(f, out_dir):
    a = f["cam_a"]
    w, h = a["width_px"], a["height_px"]
    fig, axes = plt.subplots(1, 2, figsize=(14, 5.6))
    ident = a["identified"]
    mags = [s["mag"] for s in ident]
    axes[0].scatter([s["u_px"] for s in ident], [s["v_px"] for s in ident],
                    s=[max(2.0, 4 * (9.5 - m) ** 2) for m in mags], color="k")
    axes[0].set_title("observed map (cam_a detections that were identified)", fontsize=10)
    ref = a["reference"]
    axes[1].scatter([r[0] for r in ref], [r[1] for r in ref], s=[max(2.0, 4 * (9.5 - r[2]) ** 2) for r in ref],
                    color="k")
    axes[1].set_title("predicted map (nominal 400 mm camera at the reported pointing, V <= 8.5)", fontsize=10)
    q = a["quad_observed_px"]
    qr = [[p["u_px"], p["v_px"]] for p in a["quad_reference"]]
    for ax, pts in ((axes[0], q), (axes[1], qr)):
        if len(pts) == 4:
            ax.plot([pts[0][0], pts[1][0]], [pts[0][1], pts[1][1]], color="tab:cyan", linewidth=2)
            ax.plot([pts[2][0], pts[3][0]], [pts[2][1], pts[3][1]], color="tab:cyan", linewidth=2)
            order = [0, 2, 1, 3, 0]
            ax.plot([pts[k][0] for k in order], [pts[k][1] for k in order], color="tab:orange", linewidth=1)
            for k, p in enumerate(pts):
                ax.annotate("ABCD"[k], p, xytext=(5, 5), textcoords="offset points", color="tab:red", fontsize=11)
        ax.set_xlim(-0.5, w - 0.5)
        ax.set_ylim(h - 0.5, -0.5)
        ax.set_aspect("equal")
        ax.set_xlabel("u (px)")
        ax.set_ylabel("v (px)")
    return save(fig, out_dir, "fig8_maps.png")


def plot_fig8_residuals(f, out_dir):
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    log_bins = [10 ** (-14 + 0.25 * k) for k in range(0, 61)]  # 1e-14 .. 1 px
    for pairs, ax, title in ((f["pairs"], axes[0], "rendered images (detection, refraction modelled)"),
                             (f["exact"]["pairs"], axes[1], "exact centroids, no refraction (log scale)")):
        for p in pairs:
            values = [max(math.hypot(*r), 1e-14) for r in p["residuals_px"]]
            ax.hist(values, bins=30 if ax is axes[0] else log_bins, alpha=0.55,
                    label=f"{p['camera_i']} <- {p['camera_j']} ({p['stars']} stars)")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("|inter-camera re-projection error| (px)")
        ax.set_ylabel("stars")
    axes[0].axvline(1.0, **PAPER_STYLE, label="paper: < 1 px")
    axes[1].axvline(0.25, **PAPER_STYLE, label="paper: < 0.25 px")
    axes[1].set_xscale("log")
    for ax in axes[:2]:
        ax.legend(fontsize=7)
    ax = axes[2]
    for p in f["pairs"]:
        ax.scatter([r[0] for r in p["residuals_px"]], [r[1] for r in p["residuals_px"]], s=6, alpha=0.6,
                   label=f"{p['camera_i']} <- {p['camera_j']}")
    ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, **PAPER_STYLE))
    ax.set_aspect("equal")
    lim = max([abs(c) for p in f["pairs"] for r in p["residuals_px"] for c in r] + [0.1]) * 1.2
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_title("residual vectors, rendered images", fontsize=10)
    ax.set_xlabel("du (px)")
    ax.set_ylabel("dv (px)")
    ax.legend(fontsize=7)
    return save(fig, out_dir, "fig8_residuals.png")


def plot_sweep(s, out_dir):
    steps = sorted(s["steps"], key=lambda st: st["x"])  # lines in x order (distortion runs by |k1|)
    xs = [st["x"] for st in steps]
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.9))
    panels = [
        (axes[0], [(100 * st["frame_identification_rate"], 100 * st["star_identification_rate"]) for st in steps],
         ("frames identified", "stars identified"), "rate (%)"),
    ]
    ax = axes[0]
    ax.plot(xs, [100 * st["frame_identification_rate"] for st in steps], "o-", label="frames identified")
    ax.plot(xs, [100 * st["star_identification_rate"] for st in steps], "s--", label="stars identified")
    ax.set_ylabel("rate (%)")
    ax.set_ylim(-3, 103)
    ax = axes[1]
    ax.plot(xs, [100 * st["false_identification_fraction"] for st in steps], "o-", color="tab:red",
            label="false star identifications (%)")
    ax.plot(xs, [100 * st["false_frames"] / max(1, st["frames"]) for st in steps], "s--", color="tab:purple",
            label="false frames (%)")
    ax.set_ylabel("false (%)")
    top = max([100 * st["false_identification_fraction"] for st in steps] +
              [100 * st["false_frames"] / max(1, st["frames"]) for st in steps] + [1.0])
    ax.set_ylim(-0.05 * top, 1.1 * top)
    ax = axes[2]
    pts = [(x, st["mapping_rms_px"], st["mapping_max_px"]) for x, st in zip(xs, steps) if st["mapping_max_px"] > 0]
    if pts:
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label="RMS")
        ax.plot([p[0] for p in pts], [p[2] for p in pts], "s--", label="worst star")
        ax.set_yscale("log")
    ax.set_ylabel("WCS error vs truth (px)")
    ax = axes[3]
    ax.plot(xs, [max(st.get("median_solve_ms", st["median_time_ms"]), 1e-3) for st in steps], "o-",
            color="tab:brown", label="solve (predict, identify, calibrate)")
    if any(st.get("median_detect_ms", 0) > 0 for st in steps):
        ax.plot(xs, [max(st["median_detect_ms"], 1e-3) for st in steps], "s--", color="tab:gray",
                label="detection" + (" (pooled image)" if "pooled" in s["mode"] else ""))
    ax.set_yscale("log")
    ax.set_ylabel("time per frame (ms)")
    env_paper, env_sky, brk = s.get("paper_envelope_end"), s.get("skyreg_envelope_end"), s.get("breaks_at")
    mirrored = bool(s.get("envelope_abs"))
    for ax in axes:
        if s.get("x_log") == "symlog":
            positive = [x for x in xs if x > 0]
            ax.set_xscale("symlog", linthresh=min(positive) if positive else 1e-5)
            ax.set_xlim(0, max(xs) * 1.5)
        elif s.get("x_log"):
            ax.set_xscale("log")
        if s.get("x_decreasing"):
            ax.invert_xaxis()
        for value, style, label in ((env_paper, PAPER_STYLE, "paper's envelope ends"),
                                    (env_sky, SKYREG_STYLE, "skyreg's envelope ends"),
                                    (brk, BREAK_STYLE, "skyreg breaks")):
            if value is None:
                continue
            ax.axvline(value, **style, label=label if ax is axes[0] else None)
            if mirrored and value != 0:
                ax.axvline(-value, **style)
        ax.set_xlabel(s["parameter"], fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(f"{s['title']} ({s['mode']})", fontsize=11)
    return save(fig, out_dir, f"sweep_{s['name']}.png")


# --------------------------------------------------------------------------------------------
def esc(x):
    return html.escape(str(x))


def section(title, mode, images, command, comparison, extra=""):
    imgs = "".join(f'<img src="{esc(i)}" alt="{esc(title)}">' for i in images)
    return (f'<section><h2>{esc(title)}</h2><p class="mode">Measured with: {esc(mode)}</p>{imgs}'
            f'<p class="cmp">{comparison}</p>{extra}<pre>{esc(command)}</pre></section>')


def fmt(x, digits=3):
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "n/a"
    if x != 0 and abs(x) < 10 ** -digits:
        return f"{x:.1e}"
    return f"{x:.{digits}f}"


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: paper_report.py DIR")
    out_dir = sys.argv[1]
    with open(os.path.join(out_dir, "summary.json")) as fh:
        s = json.load(fh)
    run = s.get("run", {})
    parts = []
    toc = []

    if "fig5" in s:
        f = s["fig5"]
        c = f["companion"]
        name = c["primary_name"] or c["primary_id"]
        cmp_text = (f"A companion {c['separation_arcsec']:.0f}&Prime; from {esc(name)} ({c['delta_mag']} mag fainter) "
                    f"blends with it into one detection. Without rejection its residual is "
                    f"{fmt(f['double_residual_without_px'])} px (rank {f['double_residual_rank_without']} of "
                    f"{f['other_stars'] + 1} stars); with skyreg's rejection it is "
                    f"<b>{'flagged as an outlier' if f['double_flagged'] else 'NOT flagged'}</b>, and the other "
                    f"{f['other_stars']} stars' predicted positions move by at most "
                    f"{fmt(f['others_moved_max_px'], 4)} px (RMS {fmt(f['others_moved_rms_px'], 4)} px). "
                    f"The paper: the double star shows as an outlier and removing it leaves the rest unchanged; "
                    f"{'skyreg agrees' if f['double_flagged'] and f['others_moved_max_px'] < 0.05 else 'skyreg differs'}."
                    f" The calibration also flagged {f['other_outliers_flagged']} other stars (saturated cores or "
                    f"natural blends, orange).")
        parts.append(("fig5", section("Fig. 5: a double star corrupts one centroid", f["mode"], [plot_fig5(f, out_dir)],
                                      f["command"], cmp_text)))
    if "fig6" in s:
        f = s["fig6"]
        rows = "".join(
            f"<tr><td>{esc(r['label'])}</td><td>{r['summary']['frames']}</td>"
            f"<td>{pct(r['summary']['frame_identification_rate'])}</td>"
            f"<td>{pct(r['summary']['star_identification_rate'])}</td>"
            f"<td>{pct(r['summary']['false_identification_fraction'])}</td>"
            f"<td>{fmt(r['reprojection_rms_median_px'])}</td><td>{fmt(r['reprojection_star_max_px'])}</td>"
            f"<td>{fmt(r['summary']['mapping_rms_px'], 4)}</td></tr>" for r in f["readings"])
        table = ("<table><tr><th>reading</th><th>frames</th><th>frames identified</th><th>stars identified</th>"
                 "<th>false</th><th>median frame RMS (px)</th><th>worst star (px)</th><th>WCS vs truth RMS (px)</th>"
                 f"</tr>{rows}</table>")
        worst = max(r["reprojection_star_max_px"] for r in f["readings"])
        cmp_text = ("The paper prints the mount errors as &ldquo;variance 0.0025&deg; and 0.05&deg;&rdquo;. Reading A "
                    "takes the printed numbers as standard deviations (azimuth 0.0025&deg;, elevation 0.05&deg;); "
                    "reading B takes them as variances in deg&sup2; (&sigma; 0.05&deg; and 0.224&deg;). Roll error 0. "
                    f"The paper: re-projection error &lt; 1 px. skyreg: the worst star of all frames of both readings "
                    f"is {fmt(worst)} px off ({'inside' if worst < 1 else 'outside'} the paper's bound; stars the "
                    f"calibration rejected as outliers, saturated cores and blends, are not counted, as in the paper). "
                    f"Focal prior: {esc(f['focal_prior'])}. The mount errors do not change the figures: the "
                    f"identification absorbs them before the fit.")
        parts.append(("fig6", section("Fig. 6: mount azimuth/elevation errors", f["mode"] + f", {f['frames_per_reading']}"
                                      " full-size frames per reading, detection included", [plot_fig6(f, out_dir)],
                                      f["command"], cmp_text, table)))
    if "fig7" in s:
        f = s["fig7"]
        rows = "".join(f"<tr><td>{esc(c['name'])}</td><td>{pct(c['min_star_identification_rate'])}</td>"
                       f"<td>{pct(c['max_false_identification_fraction'])}</td>"
                       f"<td>{pct(c['min_quad_identification_rate'])}</td></tr>" for c in f["conditions"])
        table = ("<table><tr><th>condition</th><th>worst step: stars identified</th><th>worst step: false</th>"
                 f"<th>worst step: quadrilateral identified</th></tr>{rows}</table>")
        worst = min(c["min_star_identification_rate"] for c in f["conditions"])
        quad = min(c["min_quad_identification_rate"] for c in f["conditions"])
        cmp_text = (f"The focal length of the predicted map swept over 392.5-407.5 mm in 0.5 mm steps (true 393.02 mm; "
                    f"398 mm is the paper's 5 mm error), {f['frames_per_step']} frames per step and condition. "
                    f"The paper: star identification &gt; 97.4 %, quadrilaterals 100 %. skyreg: worst step "
                    f"{pct(worst)} of stars, quadrilaterals {pct(quad)}.")
        parts.append(("fig7", section("Fig. 7: focal-length error of the prediction", f["mode"], [plot_fig7(f, out_dir)],
                                      f["command"], cmp_text, table)))
    if "fig8" in s:
        f = s["fig8"]
        rows = ""
        for label, pairs in (("rendered", f["pairs"]), ("exact centroids, no refraction", f["exact"]["pairs"])):
            for p in pairs:
                rows += (f"<tr><td>{esc(label)}</td><td>{esc(p['camera_i'])} &larr; {esc(p['camera_j'])}</td>"
                         f"<td>{p['stars']}</td><td>{fmt(p['rms_px'], 4)}</td><td>{fmt(p['max_px'], 4)}</td>"
                         f"<td>{fmt(p['true_rotation_angle_deg'], 4)}</td>"
                         f"<td>{fmt(p['rotation_error_arcsec'], 2)}</td><td>{fmt(p['image_rotation_error_arcsec'], 2)}"
                         "</td></tr>")
        table = ("<table><tr><th>run</th><th>pair</th><th>common stars</th><th>RMS per axis (px)</th><th>worst (px)</th>"
                 "<th>true relative rotation (&deg;)</th><th>rotation error, camera frame (&Prime;)</th>"
                 f"<th>rotation error, image frame (&Prime;)</th></tr>{rows}</table>")
        cams = "".join(f"<li>{esc(c['name'])}: focal {fmt(c['focal_mm'], 3)} &plusmn; {fmt(c['focal_sigma_mm'], 3)} mm "
                       f"(true {fmt(c.get('true_focal_mm'), 2)} mm)</li>" for c in f["cameras"])
        worst = max([p["max_px"] for p in f["pairs"]] + [0])
        worst_exact = max([p["max_px"] for p in f["exact"]["pairs"]] + [0])
        cmp_text = (f"The paper: inter-camera re-projection error &lt; 1 px, &lt; 0.25 px without atmospheric and centroid "
                    f"error. skyreg: worst star {fmt(worst)} px on rendered images, {fmt(worst_exact, 4)} px from exact "
                    f"centroids without refraction. Angular pixel size {fmt(f['pixel_arcsec'], 3)}&Prime; square "
                    f"(paper: {esc(f['paper_pixel_arcsec'])}&Prime;; 6.5 &micro;m at 393 mm is 3.41&Prime;). "
                    f"{esc(f['summary'])}. The camera-frame rotation error is limited by the principal-point/tilt "
                    f"degeneracy of a narrow field; the image-frame rotation is the well-determined one.")
        imgs = [plot_fig8_image(f, out_dir), plot_fig8_maps(f, out_dir), plot_fig8_residuals(f, out_dir)]
        parts.append(("fig8", section("Fig. 8: three-camera registration (Orion)", f["mode"], imgs, f["command"],
                                      cmp_text, table + f"<ul>{cams}</ul>")))
    for sw in s.get("sweeps", []):
        steps = sw["steps"]
        brk = sw.get("breaks_at")
        end = sw.get("skyreg_envelope_end")
        pe = sw.get("paper_envelope_end")
        rows = "".join(f"<tr><td>{st['x']:g}</td><td>{st['frames']}</td><td>{pct(st['frame_identification_rate'])}</td>"
                       f"<td>{pct(st['star_identification_rate'])}</td><td>{pct(st['false_identification_fraction'])}"
                       f"</td><td>{st['false_frames']}</td><td>{fmt(st['mapping_rms_px'], 4)}</td>"
                       f"<td>{fmt(st['median_time_ms'], 1)}</td></tr>" for st in steps)
        table = ("<details><summary>numbers per step</summary><table><tr><th>x</th><th>frames</th><th>frames identified"
                 "</th><th>stars identified</th><th>false stars</th><th>false frames</th><th>WCS RMS (px)</th>"
                 f"<th>median ms</th></tr>{rows}</table></details>")
        unit = "|k1| = " if sw.get("envelope_abs") else ""
        if brk is not None:
            how = (f"skyreg's envelope ends at {unit}{'-' if end is None else format(abs(end) if unit else end, 'g')}: "
                   f"it breaks at {unit}{abs(brk) if unit else brk:g} (fewer than 95 % of the frames identified "
                   "correctly, or a false frame).")
        else:
            how = (f"skyreg did not break within the swept range (up to {unit}{'-' if end is None else format(abs(end) if unit else end, 'g')}): "
                   "its envelope is at least that wide.")
        false_total = sum(st["false_frames"] for st in steps)
        paper_end = ("the paper gives no envelope for it" if pe is None
                     else f"the paper's envelope ends at {pe:g}")
        cmp_text = (f"{esc(sw.get('paper_envelope_note', ''))}; {paper_end}. {how} False frames over the whole sweep: {false_total}. "
                    f"Set-up: {esc(sw.get('setup', ''))}. {esc(SWEEP_NOTES.get(sw['name'], ''))}")
        parts.append((sw["name"], section(f"Beyond the paper: {sw['title']}", sw["mode"], [plot_sweep(sw, out_dir)],
                                          sw["command"], cmp_text, table)))

    head_rows = "".join(
        f"<tr class=\"{'ok' if h['agrees'] else 'bad'}\"><td>{esc(h['figure'])}</td><td>{esc(h['quantity'])}</td>"
        f"<td>{esc(h['paper'])}</td><td>{esc(h['skyreg'])}</td><td>{esc(h['mode'])}</td></tr>"
        for h in s.get("headline", []))
    toc = " &middot; ".join(f'<a href="#{esc(k)}">{esc(k)}</a>' for k, _ in parts)
    body = "".join(p.replace("<section>", f'<section id="{esc(k)}">', 1) for k, p in parts)
    n = s["frame_counts"]
    run_text = (f"Run {esc(run.get('started_utc', '?'))} to {esc(run.get('finished_utc', '?'))}: "
                f"{fmt(run.get('wall_s'), 0)} s wall, {fmt(run.get('cpu_s'), 0)} s CPU on {run.get('cores', '?')} "
                f"shared cores (load average at the end {', '.join(fmt(x, 1) for x in run.get('load_average_at_end', []))}); timings in "
                "the plots are from this shared machine.")
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>skyreg: the paper's experiments</title>
<style>
body {{ font-family: sans-serif; max-width: 1400px; margin: 1em auto; padding: 0 1em; color: #222; }}
h1 {{ font-size: 1.6em; }} h2 {{ font-size: 1.25em; border-bottom: 1px solid #ccc; margin-top: 2em; }}
table {{ border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }}
td, th {{ border: 1px solid #bbb; padding: 3px 8px; text-align: left; vertical-align: top; }}
th {{ background: #eee; }} tr.bad td {{ background: #fde4e4; }} tr.ok td:nth-child(4) {{ background: #e6f6e6; }}
img {{ max-width: 100%; display: block; margin: 0.5em 0; border: 1px solid #ddd; }}
pre {{ background: #f4f4f4; padding: 6px 10px; overflow-x: auto; }}
.mode {{ color: #555; font-style: italic; margin: 0.2em 0; }} .cmp {{ max-width: 1100px; line-height: 1.4; }}
</style></head><body>
<h1>skyreg: the paper's experiments, reproduced and pushed to failure</h1>
<p>Zhang et al., &ldquo;Astronomical calibration and spatial registration of multi-sensor&rdquo;, Optics and Precision
Engineering 25(6), 2017, section 4 and Figs. 5-8, on simulated frames with known truth (paper-orion: 4608 &times; 3702
px of 6.5 &micro;m, true focal length 393.02 mm, nominal 400 mm). <b>N = {s['frames']}</b> (--frames), seed
{s['seed']}: {n['fig6_per_reading']} rendered frames per Fig. 6 reading, {n['pool_images']} pooled rendered images
for the hint sweeps with {n['solves_per_step']} solves per step, {n['renders_per_step']} rendered frames per step of
the image sweeps, {n['starlist_per_step']} star-list frames per centroid step. Rendered figures carry the weight; the
star-list ones go through skyreg's own sky model and say so. {run_text}</p>
<pre>{esc(s['command'])}</pre>
<h2 id="headline">Headline: the paper beside skyreg</h2>
<table><tr><th>figure</th><th>quantity</th><th>paper</th><th>skyreg</th><th>measured with</th></tr>{head_rows}</table>
<p>Sections: {toc}</p>
{body}
<script>
window.addEventListener('load', function () {{
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; ++i) if (imgs[i].complete && imgs[i].naturalWidth > 0) ++ok;
  document.documentElement.setAttribute('data-images', ok + '/' + imgs.length);
}});
</script>
</body></html>
"""
    with open(os.path.join(out_dir, "report.html"), "w") as fh:
        fh.write(page)


if __name__ == "__main__":
    main()
