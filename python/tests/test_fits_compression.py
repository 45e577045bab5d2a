"""skyreg.read_image on tile-compressed FITS of every compression (issue 25): the ones skyreg
reads give astropy's pixels exactly; the ones it refuses, and corrupted tiles, raise
skyreg.InputError (never a crash: the same reader as the CLI, image/fits_tiles.cc)."""
import os
import sys

import numpy as np
import pytest

import skyreg

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "eval",
                                "fuzz"))
import compressed_fits as cf  # noqa: E402


def _write(tmp_path, data):
    path = tmp_path / "c.fits"
    path.write_bytes(data)
    return str(path)


@pytest.mark.parametrize("compression", ["RICE_1", "GZIP_1", "GZIP_2"])
@pytest.mark.parametrize("dtype", [np.uint8, np.int16, np.int32, np.float32])
def test_readable_compressions_give_astropys_pixels(tmp_path, compression, dtype):
    from astropy.io import fits
    path = _write(tmp_path, cf.compressed(cf.frame(dtype), compression))
    theirs = fits.getdata(path, 1).astype(np.float32)  # astropy's own decoder
    np.testing.assert_array_equal(skyreg.read_image(path), theirs)


def test_lossless_float_gzip_and_nocompress(tmp_path):
    from astropy.io import fits
    f32 = cf.frame(np.int16).astype(np.float32) + np.float32(0.25)
    path = _write(tmp_path, cf.compressed(f32, "GZIP_2", quantize_level=0.0))
    np.testing.assert_array_equal(skyreg.read_image(path), f32)
    path = _write(tmp_path, cf.nocompress(cf.frame(np.int16)))
    np.testing.assert_array_equal(skyreg.read_image(path), cf.frame(np.int16).astype(np.float32))
    with fits.open(path, disable_image_compression=True) as hdul:
        assert hdul[1].header["ZCMPTYPE"] == "NOCOMPRESS"


@pytest.mark.parametrize("compression", ["HCOMPRESS_1", "PLIO_1"])
def test_unsafe_decoders_are_refused(tmp_path, compression):
    path = _write(tmp_path, cf.compressed(cf.frame(), compression))
    with pytest.raises(skyreg.InputError, match=compression + ".*funpack"):
        skyreg.read_image(path)


@pytest.mark.parametrize("compression", ["RICE_1", "GZIP_1", "GZIP_2", "HCOMPRESS_1"])
@pytest.mark.parametrize("how", ["garbage", "cut", "header_byte", "zeros"])
def test_corrupted_tiles_raise_input_error(tmp_path, compression, how):
    path = _write(tmp_path, cf.corrupt_first_tile(cf.compressed(cf.frame(), compression), how))
    if compression == "RICE_1" and how != "cut":
        # Damaged Rice bits may still be a complete stream (zeros: blocks of equal pixels):
        # wrong pixels, no crash, nothing read past the tile (RiceTileIsSafe walks it).
        assert skyreg.read_image(path).shape == cf.frame().shape
        return
    with pytest.raises(skyreg.InputError, match="c.fits"):
        skyreg.read_image(path)
