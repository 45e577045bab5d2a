"""Fixtures of the skyreg pytest suite (run by CTest as Python.Pytest; docs/python.md).

Frames are simulated once per session with `skyreg simulate` (small 800 x 600 frames: each
solve takes tens of milliseconds), so every test takes seconds.
"""

import json
import os
import shutil
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


def _skyreg_exe():
    exe = os.environ.get("SKYREG_EXE")
    if exe:
        return exe
    import skyreg  # build/python/skyreg -> build/skyreg
    guess = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(skyreg.__file__))), "skyreg")
    if os.path.exists(guess):
        return guess
    pytest.exit("set SKYREG_EXE to the skyreg program", returncode=2)


@pytest.fixture(scope="session")
def exe():
    return _skyreg_exe()


def run_cli(exe, *args, check=True, **kwargs):
    proc = subprocess.run([exe, *map(str, args)], capture_output=True, text=True, **kwargs)
    if check and proc.returncode not in (0, 1):
        raise AssertionError(f"skyreg {' '.join(map(str, args))} exited {proc.returncode}:\n"
                             f"{proc.stdout}\n{proc.stderr}")
    return proc


# A night of one small camera: 6 exposures 40 s apart while the mount tracks (reported pointing
# moves ~0.1 deg a frame), then a slew of 3 deg and 2 more; the simulator's mount error is drawn
# per exposure. Two cameras on the mount (unknown offsets of ~0.1 deg), so chains follow each
# camera (INSTRUME).
def night_rig(n_first=6, n_after=2):
    exposures = []
    for i in range(n_first + n_after):
        slew = 3.0 if i >= n_first else 0.0
        exposures.append({
            "name": f"e{i:02d}",
            "time": f"2016-12-07T15:{10 + (i * 40) // 60:02d}:{(i * 40) % 60:02d}Z",
            "mount": {"az_deg": 146.3578 + 0.1 * i + slew, "el_deg": 43.5525 + 0.05 * i,
                      "roll_deg": -24.3}})
    cam = {"width": 800, "height": 600, "focal_mm": 50.0, "pixel_um": 9.0}
    return {
        "skyreg_rig_version": 1,
        "description": "pytest night: two small cameras, 8 exposures",
        "site": {"lon_deg": 116.4075, "lat_deg": 39.904, "height_m": 50.0},
        "weather": {"pressure_hpa": 1010.0, "temperature_c": 0.0, "relative_humidity": 0.4,
                    "wavelength_um": 0.55},
        "exposures": exposures,
        "cameras": [dict(cam, name="east"), dict(cam, name="west")],
        "simulation": {
            "seed": 13,
            "mount_error": {"sigma_deg": [0.05, 0.05, 0.05], "max_abs_deg": 0.1},
            "image": {"psf": "moffat", "fwhm_px": 2.0, "moffat_beta": 3.0, "zero_point_mag": 16.0,
                      "exposure_s": 2.0, "sky_e_per_px_s": 20.0, "read_noise_e": 4.0,
                      "gain_e_per_adu": 1.0, "bias_adu": 500.0, "full_well_e": 60000.0,
                      "hot_pixel_fraction": 1e-4},
            "cameras": {"east": {"focal_mm": 50.4, "cx_px": 401.7, "cy_px": 298.2,
                                 "distortion": {"k1": -0.03},
                                 "mount_offset_deg": [0.12, 0.01, 0.0]},
                        "west": {"focal_mm": 49.8, "cx_px": 398.9, "cy_px": 301.0,
                                 "mount_offset_deg": [-0.1, -0.02, 0.1]}}}}


# Two 800 x 600 cameras on one mount, 4 deg apart in azimuth, overlapping by half (the CLI
# test's pair rig: src/skyreg/cli/cli_commands_test.py TWO_CAMERA_RIG); truths differ from the
# nominal focal lengths, principal points and mounting offsets.
def pair_rig():
    cam = {"width": 800, "height": 600, "focal_mm": 50.0, "pixel_um": 9.0}
    return {
        "skyreg_rig_version": 1,
        "description": "pytest pair: two 50 mm cameras 4 deg apart in azimuth, overlapping",
        "site": {"lon_deg": 116.4075, "lat_deg": 39.904, "height_m": 50.0},
        "weather": {"pressure_hpa": 1010.0, "temperature_c": 0.0, "relative_humidity": 0.4},
        "time": "2016-12-07T15:09:29Z",
        "mount": {"az_deg": 146.3578, "el_deg": 43.5525, "roll_deg": -24.3},
        "cameras": [dict(cam, name="a"), dict(cam, name="b", mount_offset_deg=[4.0, 0.0, 0.0])],
        "simulation": {
            "seed": 11,
            "cameras": {"a": {"focal_mm": 50.3, "cx_px": 402.0, "cy_px": 297.5},
                        "b": {"focal_mm": 49.8, "cx_px": 398.0, "cy_px": 301.0,
                              "mount_offset_deg": [4.05, -0.03, 0.2]}},
            "mount_error": {"sigma_deg": [0.05, 0.05, 0.05], "max_abs_deg": 0.1},
            "image": {"fwhm_px": 2.0, "exposure_s": 2.0, "sky_e_per_px_s": 20.0,
                      "read_noise_e": 4.0, "zero_point_mag": 16.0, "full_well_e": 60000.0}}}


@pytest.fixture(scope="session")
def pair(exe, tmp_path_factory):
    """The pair rig simulated: rig.json, a.fits, b.fits and their truth files."""
    out = tmp_path_factory.mktemp("pair")
    rig = out / "input_rig.json"
    rig.write_text(json.dumps(pair_rig()))
    run_cli(exe, "simulate", "--rig", rig, "--out", out)
    return out


@pytest.fixture(scope="session")
def small(exe, tmp_path_factory):
    """The small-test scenario: one camera, two exposures (FITS with full header hints)."""
    out = tmp_path_factory.mktemp("small")
    run_cli(exe, "simulate", "--scenario", "small-test", "--out", out)
    return out


@pytest.fixture(scope="session")
def night(exe, tmp_path_factory):
    """16 frames (2 cameras x 8 exposures) and a manifest listing them in time order."""
    out = tmp_path_factory.mktemp("night")
    rig = out / "input.json"
    rig.write_text(json.dumps(night_rig()))
    run_cli(exe, "simulate", "--rig", rig, "--out", out)
    frames = sorted(out.glob("*.fits"), key=lambda p: (p.stem.split("_")[1], p.stem))
    assert len(frames) == 16, frames
    manifest = out / "manifest.txt"
    manifest.write_text("# pytest night\n" + "".join(f"{p.name}\n" for p in frames))
    return out
