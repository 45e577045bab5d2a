"""skyreg.solve against `skyreg solve` on the same frame, the WCS through astropy, bad input."""

import json

import numpy as np
import pytest

import skyreg
from conftest import run_cli


@pytest.fixture(scope="module")
def frame(small):
    return small / "small_e1.fits"


@pytest.fixture(scope="module")
def cli_result(exe, frame, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    run_cli(exe, "solve", frame, "--json", out / "r.json", "--wcs", out / "r.wcs", "--quiet")
    return json.loads((out / "r.json").read_text()), out / "r.wcs"


@pytest.fixture(scope="module")
def py_result(frame):
    return skyreg.solve(str(frame))


def test_python_solve_equals_the_cli(cli_result, py_result):
    cli, _ = cli_result
    assert py_result.solved and cli["solved"]
    assert py_result.summary == cli["summary"]  # counts and rms (no timings in it)
    for key in ("ra_deg", "dec_deg", "az_deg", "el_deg", "roll_deg"):
        # The same code on the same pixels: equal to the last bits but for threads; 1e-9 deg.
        assert py_result.attitude[key] == pytest.approx(cli["attitude"][key], abs=1e-9), key
    for key in ("fx_px", "fy_px", "cx_px", "cy_px", "k1"):
        assert py_result.camera[key] == pytest.approx(cli["camera"][key], rel=1e-9, abs=1e-9), key
    assert len(py_result.stars.measured_u_px) == len(cli["stars"])
    assert py_result.calibration.estimates.focal_mm.sigma == pytest.approx(
        cli["calibration"]["estimates"]["focal_mm"]["sigma"], rel=1e-6)


def test_result_attributes_and_arrays(py_result):
    r = py_result
    assert r.reason == "solved"
    s = r.stars
    assert isinstance(s.residual_px, np.ndarray) and s.residual_px.dtype == np.float64
    np.testing.assert_allclose(
        s.residual_px, np.hypot(s.measured_u_px - s.predicted_u_px, s.measured_v_px - s.predicted_v_px),
        atol=1e-9)
    assert len(s.id) == len(s.mag)
    assert r.timings_ms.total > 0
    assert "solved" in r.document and "_stars" not in r.document


def test_solution_matches_the_simulator_truth(small, py_result):
    truth = json.loads((small / "small_e1.truth.json").read_text())
    # The simulated camera: f 50.4 mm. A 2-exposure small frame calibrates f to ~0.1 %.
    assert py_result.camera.focal_mm == pytest.approx(truth["camera"]["focal_mm"], rel=5e-3)
    # Where the solved camera puts each identified star against where the simulator put it.
    true_uv = {s["id"]: (s["u_px"], s["v_px"]) for s in truth["stars"]}
    s = py_result.stars
    d = [np.hypot(u - true_uv[i][0], v - true_uv[i][1])
         for i, u, v in zip(s.id, s.predicted_u_px, s.predicted_v_px) if i in true_uv]
    assert len(d) > 100
    # The fit's rms is ~0.05 px on these frames: the model within 0.2 px of the truth almost
    # everywhere (the worst at the corners, where k1 is least constrained).
    assert np.median(d) < 0.1 and np.percentile(d, 95) < 0.2, (np.median(d), np.max(d))


def test_astropy_reads_the_wcs_and_it_maps_stars_to_the_catalogue(py_result, cli_result):
    from astropy.io import fits
    from astropy.wcs import WCS
    header = py_result.wcs_header()
    w = WCS(header)
    assert w.has_distortion or header.get("CTYPE1", "").startswith("RA---TAN")
    # The same header as the CLI's .wcs file.
    cli_header = fits.getheader(cli_result[1])
    for key in ("CRVAL1", "CRVAL2", "CD1_1", "CD2_2"):
        assert header[key] == pytest.approx(cli_header[key], rel=1e-9)
    # Identified stars' measured pixels through the WCS land on their catalogue places.
    s = py_result.stars
    ok = ~s.outlier
    ra, dec = w.all_pix2world(s.measured_u_px[ok], s.measured_v_px[ok], 0)
    cat = skyreg.default_catalog().stars()
    index = s.catalog_index[ok]
    cra, cdec = cat.ra_deg[index], cat.dec_deg[index]
    sep = np.hypot((ra - cra) * np.cos(np.radians(cdec)), dec - cdec) * 3600
    # Pixel scale ~37"/px; rms residual ~0.1 px, plus proper motion to 2016 and aberration in
    # the catalogue places: the median well under a pixel.
    assert np.median(sep) < 10.0, np.median(sep)


def test_array_with_hints_equals_path(frame, py_result):
    from astropy.io import fits
    h = fits.getheader(frame)
    hints = dict(site=(h["SITELONG"], h["SITELAT"], h["SITEELEV"]), time=h["DATE-OBS"] + "Z",
                 pointing_azel=(h["OBJCTAZ"], h["OBJCTALT"], h["OBJCTROL"]),
                 focal_mm=h["FOCALLEN"], pixel_um=h["XPIXSZ"], pressure_hpa=h["PRESSURE"],
                 temperature_c=h["AMBTEMP"], humidity=h["HUMIDITY"] / 100.0)
    data = fits.getdata(frame)  # uint16 after BZERO
    r = skyreg.solve(data, hints=hints)
    assert r.solved
    # Header values are printed with limited digits; 1e-6 deg covers that.
    assert r.attitude.ra_deg == pytest.approx(py_result.attitude.ra_deg, abs=1e-6)
    assert r.camera.fx_px == pytest.approx(py_result.camera.fx_px, rel=1e-6)


def test_bad_input_raises(frame):
    with pytest.raises(skyreg.InputError, match="unknown key \"focal\""):
        skyreg.solve(str(frame), hints=dict(focal=50))
    with pytest.raises(skyreg.InputError, match="site|time"):
        # An array has no header: an az/el pointing without site and time cannot be used.
        skyreg.solve(np.zeros((100, 100), np.uint16), hints=dict(pointing_azel=(10, 40, 0),
                                                                  focal_mm=50, pixel_um=9))
    with pytest.raises(skyreg.InputError, match="site"):
        skyreg.solve(str(frame), hints=dict(site=(1, 2)))
    with pytest.raises(TypeError, match="unknown option"):
        skyreg.solve(str(frame), pointing_tol=2)
    with pytest.raises(skyreg.InputError, match="nothere"):
        skyreg.solve("/nothere.fits")


def test_blind_equals_hinted(frame, py_result):
    b = skyreg.solve(str(frame), blind=True)
    assert b.solved and b.method == "blind-index"
    # The same stars re-matched and calibrated: the same solution to far below a pixel
    # (1e-5 deg = 0.036" = 0.001 px).
    assert b.attitude.ra_deg == pytest.approx(py_result.attitude.ra_deg, abs=1e-5)
    assert b.camera.fx_px == pytest.approx(py_result.camera.fx_px, rel=1e-5)


def test_not_solved_is_a_value(frame):
    from astropy.io import fits
    noise = np.random.default_rng(3).normal(500, 5, size=(600, 800)).astype(np.float32)
    h = fits.getheader(frame)
    r = skyreg.solve(noise, hints=dict(site=(h["SITELONG"], h["SITELAT"], 50), time=h["DATE-OBS"] + "Z",
                                       pointing_azel=(h["OBJCTAZ"], h["OBJCTALT"], 0),
                                       focal_mm=50, pixel_um=9))
    assert not r.solved and r.reason
    with pytest.raises(skyreg.InputError, match="not solved"):
        r.wcs_header()


def test_register_small_rig(small):
    reg = skyreg.register(str(small / "rig.json"))
    assert reg.summary.success, reg.summary
    assert len(reg.views) == 2 and all(v.solved for v in reg.views)
    as_dict = json.loads((small / "rig.json").read_text())
    # A rig dict resolves image paths against the current folder: make them absolute.
    for cam in as_dict.get("cameras", []):
        pass
    with pytest.raises(skyreg.InputError):
        skyreg.register({"skyreg_rig_version": 1})
