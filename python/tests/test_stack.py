"""skyreg.stack (register/stack_rig.h) against the simulator's truth and `skyreg stack`'s bytes."""

import json

import numpy as np
import pytest
from astropy.io import fits
from astropy.wcs import WCS

import skyreg
from conftest import run_cli


def truth(pair, camera):
    return json.loads((pair / f"{camera}.truth.json").read_text())


def same_bytes(a, b):
    return a.read_bytes() == b.read_bytes()


@pytest.fixture(scope="module")
def stacked(pair, tmp_path_factory):
    out = tmp_path_factory.mktemp("stack") / "stack.fits"
    return skyreg.stack(pair / "rig.json", out), out


@pytest.fixture(scope="module")
def registration(exe, pair, tmp_path_factory):
    out = tmp_path_factory.mktemp("reg")
    run_cli(exe, "register", pair / "rig.json", "--out", out, "--quiet")
    return out / "registration.json"


def test_stack_summary_and_weights(stacked):
    summary, out = stacked
    assert summary["stacked"] and summary["reason"] == "" and not summary["nothing_registered"]
    assert summary["reference_camera"] == "a" and summary["left_out"] == []
    assert (summary["method"], summary["resample"]) == ("mean", "lanczos3")
    assert [c["camera"] for c in summary["inputs"]] == ["a", "b"]
    assert summary["stack_path"] == str(out)
    assert summary["weight_path"] == str(out.with_name("stack.weight.fits"))
    weight = fits.getdata(summary["weight_path"])
    assert weight.shape == (600, 800) and set(np.unique(weight)) == {1.0, 2.0}
    # Camera b is 4 deg (400 px at 36 arcsec/px) to the side of a's 800 px: about half of a's
    # pixels see b too (the simulator's truth mounting offset is 4.05 deg).
    assert 0.4 < np.mean(weight == 2) < 0.6
    header = fits.getheader(out)
    assert (header["NSTACK"], header["REFCAM"], header["STKIN1"], header["STKIN2"]) == (2, "a", "a", "b")


def test_stack_wcs_puts_catalogue_stars_at_their_true_pixels(stacked, pair):
    # The stack is in camera a's frame and carries a's TAN-SIP WCS (astrometric ICRS at the
    # exposure): catalogue places (proper motion to the epoch) land on the simulator's true
    # pixels of camera a.
    _, out = stacked
    wcs = WCS(fits.getheader(out))
    cat = skyreg.default_catalog().stars()
    errors = []
    for s in truth(pair, "a")["stars"]:
        if not s["in_image"] or s["companion"] or s["mag"] > 7.5:
            continue
        i = s["catalog_index"]
        dt = 2016.93 - cat.epoch_jyear[i]
        dec = cat.dec_deg[i] + cat.pmdec_masyr[i] * dt / 3.6e6
        ra = cat.ra_deg[i] + cat.pmra_masyr[i] * dt / 3.6e6 / np.cos(np.radians(dec))
        u, v = wcs.all_world2pix(ra, dec, 0)
        errors.append(np.hypot(u - s["u_px"], v - s["v_px"]))
    rms = np.sqrt(np.mean(np.square(errors)))
    # 0.0035 px measured (78 stars): the registered camera is good to ~0.01 px and the TAN-SIP
    # fit adds less; a frame or convention slip (half a pixel, the other camera's frame) is
    # 100 times this bound.
    assert len(errors) > 50 and rms < 0.03, (len(errors), rms)


def test_stack_puts_bright_stars_at_their_true_pixels(stacked, pair):
    # The co-added pixels themselves: a 7x7 first-moment centroid of bright unsaturated stars of
    # camera a's truth, background taken off (as the CLI test's stack case).
    _, out = stacked
    data = fits.getdata(out).astype(float)
    stars = [s for s in truth(pair, "a")["stars"] if s["in_image"] and not s["companion"]
             and s["mag"] <= 7.5 and not s["saturated"] and 6 < s["u_px"] < 793 and 6 < s["v_px"] < 593]
    stars = sorted(stars, key=lambda s: -s["flux_e"])[:8]
    vv, uu = np.mgrid[-3:4, -3:4]
    errors = []
    for s in stars:
        u0, v0 = int(round(s["u_px"])), int(round(s["v_px"]))
        patch = data[v0 - 3:v0 + 4, u0 - 3:u0 + 4]
        patch = patch - min(patch.min(), 0) - max(0, np.sort(patch.ravel())[10])
        patch[patch < 0] = 0
        total = patch.sum()
        errors.append(np.hypot((patch * uu).sum() / total + u0 - s["u_px"],
                               (patch * vv).sum() / total + v0 - s["v_px"]))
    rms = np.sqrt(np.mean(np.square(errors)))
    # 0.1 px: the CLI test's bound for the same window on the same rig (0.015 px measured there);
    # a misregistered stack is off by half a pixel or more.
    assert len(errors) == 8 and rms < 0.1, rms


def test_stack_writes_the_bytes_of_skyreg_stack(exe, pair, stacked, registration, tmp_path):
    # The same library call behind both: Python's files are the CLI's, byte for byte.
    _, out = stacked
    run_cli(exe, "stack", pair / "rig.json", "--out", tmp_path / "cli.fits", "--quiet")
    assert same_bytes(out, tmp_path / "cli.fits")
    assert same_bytes(out.with_name("stack.weight.fits"), tmp_path / "cli.weight.fits")
    # From a registration.json, another reference camera and method.
    run_cli(exe, "stack", pair / "rig.json", "--registration", registration, "--reference", "b",
            "--method", "median", "--out", tmp_path / "cli_b.fits", "--quiet")
    summary = skyreg.stack(pair / "rig.json", tmp_path / "py_b.fits", registration=registration,
                           reference_camera="b", method="median")
    assert summary["stacked"] and summary["reference_camera"] == "b"
    assert same_bytes(tmp_path / "py_b.fits", tmp_path / "cli_b.fits")
    assert same_bytes(tmp_path / "py_b.weight.fits", tmp_path / "cli_b.weight.fits")
    # A rig dict (image paths made absolute: a dict's are relative to the current folder).
    rig = json.loads((pair / "rig.json").read_text())
    for cam in rig["cameras"]:
        cam["image"] = str(pair / cam["image"])
    summary = skyreg.stack(rig, tmp_path / "dict.fits", registration=registration,
                           reference_camera="b", method="median")
    assert summary["stacked"]
    assert same_bytes(tmp_path / "dict.fits", tmp_path / "cli_b.fits")


def edited_registration(registration, tmp_path, name, edit):
    doc = json.loads(registration.read_text())
    edit(doc)
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def test_stack_no_answers_and_cameras_left_out(pair, registration, tmp_path):
    def unsolve(camera):
        def edit(doc):
            for v in doc["views"]:
                if v["camera"] == camera:
                    v["solved"], v["reason"] = False, f"test: {camera} unsolved"
        return edit

    def fail(doc):
        doc["summary"]["success"], doc["summary"]["message"] = False, "test: no joint fit"

    rig = pair / "rig.json"
    # The reference camera not solved: a correct "no", nothing written.
    bad_ref = edited_registration(registration, tmp_path, "a_unsolved.json", unsolve("a"))
    summary = skyreg.stack(rig, tmp_path / "x.fits", registration=bad_ref)
    assert not summary["stacked"] and not summary["nothing_registered"]
    assert summary["reason"] == 'the reference camera "a" did not solve'
    assert summary["stack_path"] is None and not (tmp_path / "x.fits").exists()
    # ... while b still can be the reference: a is left out with its reason.
    summary = skyreg.stack(rig, tmp_path / "b.fits", registration=bad_ref, reference_camera="b")
    assert summary["stacked"] and [c["camera"] for c in summary["inputs"]] == ["b"]
    assert summary["left_out"] == [{"camera": "a", "reason": "test: a unsolved"}]
    assert fits.getheader(tmp_path / "b.fits")["NSTACK"] == 1
    # Nothing registered.
    failed = edited_registration(registration, tmp_path, "failed.json", fail)
    summary = skyreg.stack(rig, tmp_path / "y.fits", registration=failed)
    assert not summary["stacked"] and summary["nothing_registered"]
    assert summary["reason"] == f"{failed}: test: no joint fit"
    assert not (tmp_path / "y.fits").exists()


def test_stack_refuses_bad_input(pair, registration, tmp_path):
    # Options are refused before the rig is read (the rig here does not exist).
    absent = tmp_path / "absent.json"
    with pytest.raises(skyreg.InputError, match="stack method"):
        skyreg.stack(absent, tmp_path / "x.fits", method="average")
    with pytest.raises(skyreg.InputError, match="clip_sigma"):
        skyreg.stack(absent, tmp_path / "x.fits", clip_sigma=0.0)
    with pytest.raises(skyreg.InputError, match="no exposure named"):
        skyreg.stack(pair / "rig.json", tmp_path / "x.fits", registration=registration, exposure="e9")
    with pytest.raises(skyreg.InputError, match="no camera named"):
        skyreg.stack(pair / "rig.json", tmp_path / "x.fits", registration=registration,
                     reference_camera="c")
    with pytest.raises(skyreg.InputError, match="another rig"):
        skyreg.stack(_other_rig(pair, tmp_path), tmp_path / "x.fits", registration=registration)
    assert not (tmp_path / "x.fits").exists()
    # A weight map that cannot be written: refused before any work, and the stack not written
    # either (both files or none).
    (tmp_path / "w.weight.fits").mkdir()
    with pytest.raises(skyreg.InputError, match="w.weight.fits: is a directory"):
        skyreg.stack(pair / "rig.json", tmp_path / "w.fits", registration=registration)
    assert not (tmp_path / "w.fits").exists()


def test_stack_never_overwrites_an_input(pair, registration, tmp_path):
    # OUT naming one of the rig's images, through a symbolic link to it, or the registration
    # itself: refused before any work, the input's bytes unchanged (skyreg stack refuses the
    # same through its file roles).
    image = pair / "a.fits"
    before = image.read_bytes()
    with pytest.raises(skyreg.InputError, match="image of camera a"):
        skyreg.stack(pair / "rig.json", image, registration=registration)
    link = tmp_path / "link.fits"
    link.symlink_to(image)
    with pytest.raises(skyreg.InputError, match="image of camera a"):
        skyreg.stack(pair / "rig.json", link, registration=registration)
    assert image.read_bytes() == before
    reg_copy = tmp_path / "reg.json"
    reg_copy.write_bytes(registration.read_bytes())
    with pytest.raises(skyreg.InputError, match="the registration"):
        skyreg.stack(pair / "rig.json", reg_copy, registration=reg_copy)
    assert reg_copy.read_bytes() == registration.read_bytes()


def _other_rig(pair, tmp_path):
    # The pair rig with camera b renamed: the registration is not of this rig.
    rig = json.loads((pair / "rig.json").read_text())
    rig["cameras"][1]["name"] = "c"
    for cam in rig["cameras"]:
        cam["image"] = str(pair / cam["image"])
    path = tmp_path / "other_rig.json"
    path.write_text(json.dumps(rig))
    return path
