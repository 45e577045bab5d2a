"""SolveResult.field (image centre, field size, pixel scale, orientation, parity) against
astropy.wcs evaluating the WCS file `skyreg solve --wcs` writes for the same simulated frame,
and the pixel scale against the simulated camera."""

import json

import numpy as np
import pytest

import skyreg
from conftest import run_cli

astropy_wcs = pytest.importorskip("astropy.wcs")
from astropy.coordinates import SkyCoord  # noqa: E402
from astropy.io import fits  # noqa: E402
import astropy.units as u  # noqa: E402


@pytest.fixture(scope="module")
def solved(exe, small, tmp_path_factory):
    frame = small / "small_e1.fits"
    out = tmp_path_factory.mktemp("field")
    run_cli(exe, "solve", frame, "--wcs", out / "r.wcs", "--quiet")
    header = fits.getheader(out / "r.wcs")
    return skyreg.solve(str(frame)), astropy_wcs.WCS(header), header


def sky(w, u_px, v_px):
    ra, dec = w.all_pix2world([u_px], [v_px], 0)  # origin 0: skyreg's pixel centres
    return SkyCoord(ra[0] * u.deg, dec[0] * u.deg, frame="icrs")


def test_field_against_astropy_wcs(solved):
    r, w, header = solved
    f = r.field
    width, height = header["IMAGEW"], header["IMAGEH"]
    cu, cv = (width - 1) / 2, (height - 1) / 2
    centre = sky(w, cu, cv)
    here = SkyCoord(f.ra_center_deg * u.deg, f.dec_center_deg * u.deg, frame="icrs")
    assert centre.separation(here).arcsec < 1e-3
    assert f.width_deg == pytest.approx(sky(w, -0.5, cv).separation(sky(w, width - 0.5, cv)).deg,
                                        rel=1e-7)
    assert f.height_deg == pytest.approx(
        sky(w, cu, -0.5).separation(sky(w, cu, height - 0.5)).deg, rel=1e-7)
    # Pixel scale: the square root of the sky area of the centre pixel (astropy separations).
    du = sky(w, cu - 0.5, cv).separation(sky(w, cu + 0.5, cv)).arcsec
    dv = sky(w, cu, cv - 0.5).separation(sky(w, cu, cv + 0.5)).arcsec
    pa_u = sky(w, cu - 0.5, cv).position_angle(sky(w, cu + 0.5, cv)).rad
    pa_v = sky(w, cu, cv - 0.5).position_angle(sky(w, cu, cv + 0.5))
    area = du * dv * abs(np.sin(pa_v.rad - pa_u))
    assert f.pixscale_arcsec == pytest.approx(np.sqrt(area), rel=1e-5)
    d_pa = (f.orientation_deg - pa_v.deg + 180) % 360 - 180
    assert abs(d_pa) < 1e-4, (f.orientation_deg, pa_v.deg)
    assert f.parity == int(np.sign(np.linalg.det(w.pixel_scale_matrix)))
    assert f.parity == r.camera.parity == 1  # the simulator's camera is not mirrored


def test_field_against_the_simulated_camera(small, solved):
    r, _, header = solved
    truth = json.loads((small / "small_e1.truth.json").read_text())
    cam = truth["camera"]  # fx_px 5600, principal point (401.7, 298.2), k1 -0.03
    assert r.field.pixscale_arcsec == pytest.approx(np.degrees(1 / cam["fx_px"]) * 3600, rel=2e-3)
    edges = np.array([-0.5, header["IMAGEW"] - 0.5]) - cam["cx_px"]
    width = np.degrees(np.arctan(-edges[0] / cam["fx_px"]) + np.arctan(edges[1] / cam["fx_px"]))
    assert r.field.width_deg == pytest.approx(width, rel=2e-3)


def test_field_is_none_without_a_wcs(small):
    r = skyreg.solve(str(small / "small_e1.fits"), wcs=False)
    assert r.field is None
