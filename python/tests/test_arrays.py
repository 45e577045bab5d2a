"""numpy arrays of every dtype the readers accept become the same image skyreg reads."""

import numpy as np
import pytest

import skyreg

DTYPES = [np.uint8, np.uint16, np.uint32, np.int8, np.int16, np.int32, np.int64, np.float32,
          np.float64]


@pytest.mark.parametrize("dtype", DTYPES)
def test_grey_arrays_of_every_dtype_convert_exactly(dtype):
    rng = np.random.default_rng(1)
    hi = 100 if np.dtype(dtype).itemsize == 1 else 60000
    a = rng.integers(0, hi, size=(7, 11)).astype(dtype)
    out = skyreg.image_from_array(a)
    assert out.dtype == np.float32 and out.shape == (7, 11)
    # Values below 2^24 are exact in float32.
    np.testing.assert_array_equal(out, a.astype(np.float32))


def test_non_contiguous_and_fortran_arrays():
    a = np.arange(200, dtype=np.uint16).reshape(10, 20)
    np.testing.assert_array_equal(skyreg.image_from_array(a[:, ::2]), a[:, ::2].astype(np.float32))
    np.testing.assert_array_equal(skyreg.image_from_array(np.asfortranarray(a)), a.astype(np.float32))


def _luma(r, g, b):
    # Rec. 709 weights, the readers' colour rule (image/image_io.h), in float32 as they compute.
    return (np.float32(0.2126) * r.astype(np.float32) + np.float32(0.7152) * g.astype(np.float32)
            + np.float32(0.0722) * b.astype(np.float32))


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_colour_interleaved_and_planar(dtype):
    rng = np.random.default_rng(2)
    rgb = rng.integers(0, 250, size=(5, 6, 3)).astype(dtype)
    expected = _luma(rgb[..., 0], rgb[..., 1], rgb[..., 2])
    # 1e-4 relative: the same float32 products summed in the same order; numpy may fuse.
    np.testing.assert_allclose(skyreg.image_from_array(rgb), expected, rtol=1e-6, atol=1e-4)
    rgba = np.concatenate([rgb, np.full((5, 6, 1), 255, dtype)], axis=2)  # alpha ignored
    np.testing.assert_allclose(skyreg.image_from_array(rgba), expected, rtol=1e-6, atol=1e-4)
    planar = np.moveaxis(rgb, 2, 0)  # (3, rows, columns) as astropy gives a FITS RGB cube
    np.testing.assert_allclose(skyreg.image_from_array(planar), expected, rtol=1e-6, atol=1e-4)


def test_fits_pixels_equal_astropys(small):
    from astropy.io import fits
    path = small / "small_e1.fits"
    ours = skyreg.read_image(str(path))
    theirs = fits.getdata(path).astype(np.float32)  # BZERO 32768 applied by astropy
    np.testing.assert_array_equal(ours, theirs)


@pytest.mark.parametrize("bad, message", [
    (np.zeros(5), "2-D"),
    (np.zeros((2, 3, 4, 5)), "2-D"),
    (np.zeros((4, 5, 2)), "3-D array must be"),
    (np.zeros((0, 5)), "no pixels"),
    (np.zeros((3, 3), dtype=np.complex64), "not an image type"),
    (np.array([["a", "b"]]), "not an image type"),
])
def test_bad_arrays_raise_input_error(bad, message):
    with pytest.raises(skyreg.InputError, match=message):
        skyreg.image_from_array(bad)
    with pytest.raises(ValueError):  # InputError is a ValueError
        skyreg.detect(bad)


def test_detect_array_equals_detect_path(small):
    path = small / "small_e1.fits"
    from_path = skyreg.detect(str(path), num_threads=1)
    from_array = skyreg.detect(skyreg.read_image(str(path)).astype(np.uint16), num_threads=1)
    assert len(from_path) > 20
    np.testing.assert_array_equal(from_path.u_px, from_array.u_px)
    np.testing.assert_array_equal(from_path.flux_adu, from_array.flux_adu)
    assert from_path.summary.stars == len(from_path)


def test_detect_finds_the_simulated_stars(small):
    import json
    truth = json.loads((small / "small_e1.truth.json").read_text())
    bright = [s for s in truth["stars"] if s["in_image"] and s["mag"] < 7.0 and not s["saturated"]]
    det = skyreg.detect(str(small / "small_e1.fits"))
    uv = np.stack([det.u_px, det.v_px], axis=1)
    found = 0
    for s in bright:
        d = np.hypot(uv[:, 0] - s["u_px"], uv[:, 1] - s["v_px"]).min()
        found += d < 0.5  # 0.5 px: a bright star's centroid is good to < 0.1 px (detect.h)
    # Stars fainter than the simulated limit or blended may be missed; most bright ones not.
    assert found >= 0.9 * len(bright), (found, len(bright))


def test_detect_options_are_checked():
    with pytest.raises(TypeError, match="unknown option"):
        skyreg.detect(np.zeros((10, 10)), threshold=3)
    with pytest.raises(skyreg.InputError):
        skyreg.detect(np.zeros((10, 10)), threshold_sigma=-1)
    with pytest.raises(skyreg.InputError, match="centroid"):
        skyreg.detect(np.zeros((10, 10)), centroid="best")


def test_missing_file_raises_with_the_path(tmp_path):
    with pytest.raises(skyreg.InputError, match="nothere.fits"):
        skyreg.detect(str(tmp_path / "nothere.fits"))


def _huge_view(shape, dtype=np.uint8):
    """An array of `shape` over one element (strides 0): no memory behind its size."""
    base = np.zeros(1, dtype=dtype)
    return np.lib.stride_tricks.as_strided(base, shape=shape, strides=(0,) * len(shape))


@pytest.mark.parametrize("shape", [
    (1, 2**32),            # a dimension >= 2^32: was truncated to 0 columns (or read past)
    (2**32 + 5, 3),        # rows >= 2^32
    (3, 2**31, 2),         # planar: 2^32 pixels
    (2**15, 2**15, 3),     # interleaved colour: 2^30 pixels
    (16385, 16384),        # one row past the file readers' limit (2^28 pixels, docs/limits.md)
])
def test_arrays_beyond_the_pixel_limit_raise_input_error(shape):
    with pytest.raises(skyreg.InputError, match="more than skyreg's limit of 268435456 pixels"):
        skyreg.image_from_array(_huge_view(shape))
    with pytest.raises(skyreg.InputError, match="268435456"):
        skyreg.detect(_huge_view(shape, np.float32))

