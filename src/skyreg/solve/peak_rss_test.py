#!/usr/bin/python3
"""A blind solve of a 24 Mpx frame does not hold the image and the pattern index at once (issue 24
section 2; docs/benchmarks.md "Memory").

Two frames are simulated: one 6000 x 4000 camera of the mosaic scenario (135 mm, Orion; a 48 MB
16-bit FITS whose float image is 96 MB) and the small-test frame (800 x 600). Each is solved
blind, `skyreg solve FRAME --blind`, in a fresh process, and its peak RSS taken from wait4
(ru_maxrss; the small frame is solved twice and the second run counts, so that a first build of
the pattern index is not in it). Both must solve. The small solve's peak is the pattern index,
the catalogue and the libraries with next to no image; the large one's must not exceed it by
half the large frame's float image: SolveFile hands the image's pages back after the detection,
before the blind search reads the index (before that, the index came on top of the image: the
difference was the whole image, 96 MB, against a limit of 48).

Usage: peak_rss_test.py SKYREG WORKDIR
"""
import json
import os
import shutil
import subprocess
import sys

# The mosaic scenario's first camera (skyreg simulate --scenario mosaic writes it as tile_a).
RIG = {
    "skyreg_rig_version": 1,
    "description": "the mosaic scenario's tile_a alone: 135 mm, 6000 x 4000 px of 3.76 um, Orion from Beijing",
    "site": {"lon_deg": 116.4075, "lat_deg": 39.904, "height_m": 50.0},
    "weather": {"pressure_hpa": 1020.0, "temperature_c": -5.0, "relative_humidity": 0.3, "wavelength_um": 0.55},
    "time": "2016-12-07T15:09:29Z",
    "mount": {"az_deg": 146.3578, "el_deg": 43.5525, "roll_deg": -24.3},
    "cameras": [{"name": "tile_a", "width": 6000, "height": 4000, "focal_mm": 135.0, "pixel_um": 3.76,
                 "mount_offset_deg": [-5.2, 3.5, 0.0]}],
    "simulation": {
        "seed": 4,
        "mount_error": {"sigma_deg": [0.05, 0.05, 0.05], "max_abs_deg": 0.1},
        "image": {"psf": "gaussian", "fwhm_px": 2.0, "zero_point_mag": 16.9, "exposure_s": 2.0,
                  "sky_e_per_px_s": 15.0, "read_noise_e": 3.0, "gain_e_per_adu": 1.0, "bias_adu": 1024.0,
                  "full_well_e": 50000.0, "vignetting_corner_loss": 0.2},
        "cameras": {"tile_a": {"focal_mm": 134.1, "mount_offset_deg": [-5.16, 3.47, 0.3],
                               "distortion": {"k1": -0.01}}},
    },
}


def solve_peak_kb(skyreg, frame, json_path):
    """Exit code, the JSON's solved flag and the peak RSS in kB of `skyreg solve FRAME --blind`."""
    process = subprocess.Popen([skyreg, "solve", frame, "--blind", "--json", json_path],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    code = os.waitstatus_to_exitcode(status)
    solved = code == 0 and json.load(open(json_path)).get("solved") is True
    return code, solved, usage.ru_maxrss


def main():
    skyreg, work = sys.argv[1], sys.argv[2]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    rig = os.path.join(work, "tile.json")
    with open(rig, "w") as f:
        json.dump(RIG, f)
    subprocess.run([skyreg, "simulate", "--rig", rig, "--out", os.path.join(work, "big")], check=True,
                   stdout=subprocess.DEVNULL)
    subprocess.run([skyreg, "simulate", "--scenario", "small-test", "--out", os.path.join(work, "small")],
                   check=True, stdout=subprocess.DEVNULL)
    big = os.path.join(work, "big", "tile_a.fits")
    small = os.path.join(work, "small", "small_e1.fits")
    failures = []
    solve_peak_kb(skyreg, small, os.path.join(work, "small.json"))  # builds the index if need be
    code_small, solved_small, small_kb = solve_peak_kb(skyreg, small, os.path.join(work, "small.json"))
    code_big, solved_big, big_kb = solve_peak_kb(skyreg, big, os.path.join(work, "big.json"))
    image_kb = 6000 * 4000 * 4 / 1024.0
    file_kb = os.path.getsize(big) / 1024.0
    print("small-test blind: exit %d, peak RSS %d kB; 24 Mpx blind: exit %d, peak RSS %d kB (%.2fx its %.0f kB "
          "file); difference %d kB, limit %.0f kB (half the float image)"
          % (code_small, small_kb, code_big, big_kb, big_kb / file_kb, file_kb, big_kb - small_kb, image_kb / 2))
    if not solved_small:
        failures.append("the small-test frame was not solved blind (exit %d)" % code_small)
    if not solved_big:
        failures.append("the 24 Mpx frame was not solved blind (exit %d)" % code_big)
    if big_kb - small_kb > image_kb / 2:
        failures.append("the 24 Mpx blind solve's peak exceeds the small one's by %d kB, more than half its "
                        "float image (%.0f kB): the image and the pattern index were resident together"
                        % (big_kb - small_kb, image_kb / 2))
    for failure in failures:
        print("FAIL:", failure)
    if not failures:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
