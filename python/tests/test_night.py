"""skyreg.calibrate_night (night/night.h, docs/night.md) on small-test's one camera over its two
exposures, against the simulator's truth; the rig, file-list and array forms agree; bad input
raises InputError."""

import json
import os

import numpy as np
import pytest

import skyreg


def truth(small, name):
    return json.loads((small / f"small_{name}.truth.json").read_text())


def check_model(night, small):
    assert night.summary["success"], night.summary
    assert night.summary["solved"] == 2
    est = night.camera["estimates"]
    t = truth(small, "e1")["camera"]
    # The joint fit over ~2 x 270 stars fixes the focal length to ~0.005 % (docs/night.md,
    # CliCommands.night); 0.1 % and 0.005 in k1 catch a wrong model, far above the noise.
    assert abs(est["fx_px"]["value"] / t["fx_px"] - 1) < 1e-3, (est["fx_px"], t["fx_px"])
    assert abs(est["k1"]["value"] - t["distortion"]["k1"]) < 0.005, (est["k1"], t["distortion"])
    assert est["fx_px"]["sigma"] > 0


def test_rig_files_and_arrays_give_one_model(small, tmp_path):
    from astropy.io import fits
    by_rig = skyreg.calibrate_night(small / "rig.json", attitude="free", out=tmp_path / "n")
    check_model(by_rig, small)
    assert (tmp_path / "n" / "night.json").exists() and (tmp_path / "n" / "camera_e1.wcs").exists()
    assert [f["name"] for f in by_rig.frames] == ["e1", "e2"]
    paths = [small / "small_e1.fits", small / "small_e2.fits"]
    by_files = skyreg.calibrate_night(paths, attitude="free")
    check_model(by_files, small)
    # Arrays carry no header: the hints come from the caller (site for all, time per frame).
    frames = []
    for p, name in zip(paths, ["e1", "e2"]):
        header = fits.getheader(p)
        frames.append({"image": fits.getdata(p).astype(np.float32), "name": name,
                       "hints": {"time": header["DATE-OBS"].rstrip("Z") + "Z",  # FITS: UTC, no zone
                                 "pointing_azel": [header["OBJCTAZ"], header["OBJCTALT"], header.get("OBJCTROL", 0.0)],
                                 "focal_mm": header["FOCALLEN"], "pixel_um": header["XPIXSZ"]}})
    hints = {"site": [header["SITELONG"], header["SITELAT"], header["SITEELEV"]]}
    by_arrays = skyreg.calibrate_night(frames, attitude="free", hints=hints)
    check_model(by_arrays, small)
    fx = [n.camera["estimates"]["fx_px"]["value"] for n in (by_rig, by_files, by_arrays)]
    assert max(fx) - min(fx) < 0.05, fx  # the same frames and hints (the rig's weather aside)


def test_bad_input_raises(small):
    with pytest.raises(skyreg.InputError, match="no frames"):
        skyreg.calibrate_night([])
    with pytest.raises(skyreg.InputError, match="tied"):
        skyreg.calibrate_night(small / "rig.json", attitude="sometimes")
    image = np.zeros((50, 60), np.float32)
    with pytest.raises(skyreg.InputError, match="no time"):
        skyreg.calibrate_night([{"image": image, "hints": {"site": [10, 47, 800]}}])


def test_learned_sky_mask_masks_what_the_frame_cannot_see(exe, tmp_path):
    """learn_mask=True on the simulated all-sky camera (one frame): the mask has the frame's
    shape, its masked fraction is the document's, the corners beyond the image circle (which
    look below the horizon: the truth's circle radius) are masked and the zenith is sky; it
    pickles with the result and solves the frame through skyreg.solve(mask=)."""
    import pickle
    import subprocess
    sim = tmp_path / "allsky"
    subprocess.run([str(exe), "simulate", "--scenario", "allsky", "--out", str(sim)], check=True,
                   capture_output=True)
    night = skyreg.calibrate_night(sim / "rig.json", learn_mask=True, out=tmp_path / "n")
    assert night.summary["success"], night.summary
    mask = night.sky_mask
    t = json.loads((sim / "allsky.truth.json").read_text())
    h, w = t["camera"]["height_px"], t["camera"]["width_px"]
    assert mask.shape == (h, w) and mask.dtype == np.uint8
    assert abs(float(np.mean(mask == 0)) - night.sky_obstruction.masked_fraction) < 1e-12
    cx, cy, radius = t["camera"]["cx_px"], t["camera"]["cy_px"], t["camera"]["image_circle_px"]
    for u, v in [(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)]:
        assert np.hypot(u - cx, v - cy) > radius and mask[v, u] == 0, (u, v)
    assert mask[int(round(cy)), int(round(cx))] == 255
    assert (tmp_path / "n" / "sky_mask.png").exists()
    again = pickle.loads(pickle.dumps(night))
    assert np.array_equal(again.sky_mask, mask)
    r = skyreg.solve(sim / "allsky.fits", mask=mask)
    assert r.solved and r.document["sky_mask"]["masked_px"] == int(np.sum(mask == 0))


def test_out_never_overwrites_a_frame(small, tmp_path):
    """A file in `out` named like one of the night's outputs that is a symbolic link to a frame's
    image: refused before any work (the solves would take seconds), naming both, and the
    image's bytes unchanged (`skyreg night` refuses the same through its file roles)."""
    frames = []
    for name in ("e1", "e2"):
        frames.append(tmp_path / f"{name}.fits")
        frames[-1].write_bytes((small / f"small_{name}.fits").read_bytes())
    out = tmp_path / "n"
    out.mkdir()
    (out / "camera_e1.wcs").symlink_to(frames[0])
    before = frames[0].read_bytes()
    items = [{"image": f, "name": f.stem} for f in frames]
    with pytest.raises(skyreg.InputError, match=r"camera_e1\.wcs.*same file as the image of frame e1"):
        skyreg.calibrate_night(items, attitude="free", out=out)
    assert frames[0].read_bytes() == before
    assert not (out / "night.json").exists()
    # The same through a hard link, and an `out` that is a file.
    (out / "camera_e1.wcs").unlink()
    os.link(frames[1], out / "camera_e2.solve.json")
    with pytest.raises(skyreg.InputError, match="same file as the image of frame e2"):
        skyreg.calibrate_night(items, attitude="free", out=out)
    with pytest.raises(skyreg.InputError, match="not a directory"):
        skyreg.calibrate_night(items, attitude="free", out=frames[1])
    assert frames[1].read_bytes() == (small / "small_e2.fits").read_bytes()
