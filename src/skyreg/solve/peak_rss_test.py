#!/usr/bin/python3
"""A blind solve of a 24 Mpx frame does not hold the image and the pattern index at once (issue 24
section 2; docs/benchmarks.md "Memory").

One 6000 x 4000 camera of the mosaic scenario is simulated (135 mm, Orion; a 48 MB 16-bit FITS
whose float image is 96 MB). In fresh processes, `skyreg detect FRAME` (the image, detection and
the libraries: no catalogue, no pattern index) and `skyreg solve FRAME --blind` (must solve; its
second run counts, the first may build the pattern index); each peak RSS from wait4
(ru_maxrss). The solve's peak must not exceed the detection's by half the float image:
SolveFile hands the image's pages back after the detection and only then opens the pattern
index, so the solve's peak is the larger of the detection and the index search, and the index
search (index and catalogue pages, the libraries, next to no image) stays below the detection
of a frame this size. Before, the index came on top of the image: 77-97 MB more than
the detection (how much of the index is resident depends on the page cache), against a limit
of 48.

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


def peak_kb(command, json_path):
    """Exit code, the JSON's solved flag (a solve) and the peak RSS in kB of `command --json PATH`."""
    process = subprocess.Popen(command + ["--json", json_path], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE)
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
    big = os.path.join(work, "big", "tile_a.fits")
    failures = []
    code_detect, _, detect_kb = peak_kb([skyreg, "detect", big], os.path.join(work, "stars.json"))
    # The first blind solve on a machine builds the pattern index (cached): not what is measured.
    peak_kb([skyreg, "solve", big, "--blind"], os.path.join(work, "solve.json"))
    code_solve, solved, solve_kb = peak_kb([skyreg, "solve", big, "--blind"], os.path.join(work, "solve.json"))
    image_kb = 6000 * 4000 * 4 / 1024.0
    file_kb = os.path.getsize(big) / 1024.0
    print("24 Mpx: detect exit %d, peak RSS %d kB; solve --blind exit %d, peak RSS %d kB (%.2fx its %.0f kB "
          "file); difference %d kB, limit %.0f kB (half the float image)"
          % (code_detect, detect_kb, code_solve, solve_kb, solve_kb / file_kb, file_kb, solve_kb - detect_kb,
             image_kb / 2))
    if code_detect != 0:
        failures.append("skyreg detect failed (exit %d)" % code_detect)
    if not solved:
        failures.append("the 24 Mpx frame was not solved blind (exit %d)" % code_solve)
    if solve_kb - detect_kb > image_kb / 2:
        failures.append("the blind solve's peak exceeds the detection's by %d kB, more than half the float "
                        "image (%.0f kB): the image and the pattern index were resident together"
                        % (solve_kb - detect_kb, image_kb / 2))
    for failure in failures:
        print("FAIL:", failure)
    if not failures:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
