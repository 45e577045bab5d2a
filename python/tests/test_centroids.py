"""skyreg.solve_centroids (a star list as tetra3 and cedar-solve users pass it) and `skyreg solve
STARS.xyls`, against the simulator's truth: every identified centroid is the true star, and the
solved camera puts the true stars where the simulator put them."""

import json

import numpy as np
import pytest
from astropy.io import fits

import skyreg
from conftest import run_cli

NOISE_PX = 0.05  # per axis, added to the true pixels


@pytest.fixture(scope="module")
def truth(small):
    return json.loads((small / "small_e1.truth.json").read_text())


@pytest.fixture(scope="module")
def star_list(truth):
    """The 120 brightest true stars in the image, brightest first, with Gaussian centroid noise."""
    stars = sorted((s for s in truth["stars"] if s["in_image"] and not s["companion"]), key=lambda s: s["mag"])[:120]
    rng = np.random.default_rng(7)
    uv = np.array([[s["u_px"], s["v_px"]] for s in stars]) + rng.normal(0, NOISE_PX, (len(stars), 2))
    return uv, [s["id"] for s in stars], np.array([[s["u_px"], s["v_px"]] for s in stars])


def check_against_truth(result, star_list, limit_px):
    uv, ids, true_uv = star_list
    assert result.solved, result.reason
    s = result.stars
    identified = 0
    for k, d in enumerate(s.detection_index):
        assert s.id[k] == ids[d], f"centroid {d} identified as {s.id[k]}, truth {ids[d]}"
        identified += 1
    assert identified >= 0.95 * len(ids)
    # The solved camera's prediction of each identified star against its TRUE pixel (no noise).
    predicted = np.stack([s.predicted_u_px, s.predicted_v_px], axis=1)
    err = np.linalg.norm(predicted - true_uv[np.asarray(s.detection_index)], axis=1)
    print("identified %d of %d, camera vs truth %.4f px RMS" % (identified, len(ids), np.sqrt(np.mean(err ** 2))))
    assert np.sqrt(np.mean(err ** 2)) < limit_px, np.sqrt(np.mean(err ** 2))
    return np.sqrt(np.mean(err ** 2))


def test_blind_centroids_solve_to_the_truth(star_list, truth):
    uv, _, _ = star_list
    r = skyreg.solve_centroids(uv, (truth["camera"]["width_px"], truth["camera"]["height_px"]), blind=True)
    # No site or time: a sky-frame solve, which fits refraction about a zenith and the epoch from
    # the proper motions (docs/solve.md); the camera from 120 stars at 0.05 px is good to
    # ~0.01 px. Measured 2026-12-24: 0.017 px (0.10 before both were fitted).
    check_against_truth(r, star_list, 0.03)
    assert r.camera.fx_px == pytest.approx(truth["camera"]["fx_px"], rel=2e-3)
    assert r.field is not None


def test_hinted_centroids_match_the_image_solve(star_list, truth, small):
    uv, _, _ = star_list
    hints = {"site": (truth["inputs"]["site"]["lon_deg"], truth["inputs"]["site"]["lat_deg"],
                      truth["inputs"]["site"]["height_m"]),
             "time": truth["exposure"]["time_utc"],
             "pointing_azel": tuple(truth["pointing_reported"][k] for k in ("az_deg", "el_deg", "roll_deg")),
             "focal_mm": truth["camera"]["focal_mm"], "pixel_um": truth["camera"]["pixel_um"]}
    w = truth["inputs"]["weather"]
    hints.update(pressure_hpa=w["pressure_hpa"], temperature_c=w["temperature_c"], humidity=w["relative_humidity"],
                 wavelength_um=w["wavelength_um"])
    r = skyreg.solve_centroids(uv, (800, 600), hints=hints)
    assert "az_deg" in r.attitude  # a horizontal solution
    # With the site, time and weather the sky model is exact: the noise floor (120 stars).
    check_against_truth(r, star_list, 0.03)


def test_fluxes_order_the_stars(star_list, truth):
    uv, _, _ = star_list
    flux = np.arange(len(uv), 0, -1, dtype=float)  # brightest first, as given
    rng = np.random.default_rng(3)
    perm = rng.permutation(len(uv))
    r = skyreg.solve_centroids(uv[perm], (800, 600), flux=flux[perm], blind=True)
    assert r.solved
    assert r.summary == skyreg.solve_centroids(uv, (800, 600), blind=True).summary


def test_bad_lists_are_input_errors():
    good = np.array([[10.0, 20.0], [30.0, 40.0]])
    for centroids, size, what in [
        (np.array([[np.nan, 1.0]]), (800, 600), "not finite"),
        (np.array([[900.0, 1.0]]), (800, 600), "outside"),
        (np.zeros((3, 3)), (800, 600), "shape"),
        (np.zeros((0, 2)), (800, 600), "centroids"),
        (good, (0, 600), "size"),
        (good, "big", "size"),
    ]:
        with pytest.raises(skyreg.InputError, match=what):
            skyreg.solve_centroids(centroids, size)
    with pytest.raises(skyreg.InputError, match="fluxes"):
        skyreg.solve_centroids(good, (800, 600), flux=[1.0])


def test_cli_solves_an_xyls_table(exe, star_list, tmp_path):
    uv, ids, true_uv = star_list
    cols = [fits.Column(name="X", format="D", array=uv[:, 0] + 1), fits.Column(name="Y", format="D", array=uv[:, 1] + 1)]
    table = fits.BinTableHDU.from_columns(cols)  # no IMAGEW/IMAGEH: the size from --image-size
    fits.HDUList([fits.PrimaryHDU(), table]).writeto(tmp_path / "stars.xyls")
    p = run_cli(exe, "solve", tmp_path / "stars.xyls", "--image-size", "800,600", "--json", tmp_path / "r.json",
                "--wcs", tmp_path / "r.wcs", "--quiet")
    assert p.returncode == 0, p.stderr
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["solved"]
    for s in doc["stars"]:
        assert s["catalog_id"] == ids[s["detection_index"]]
    # Without the size the table cannot be solved, and says why.
    p = run_cli(exe, "solve", tmp_path / "stars.xyls", check=False)
    assert p.returncode == 2 and "image size" in p.stderr
