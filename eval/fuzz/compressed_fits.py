"""Tile-compressed FITS files of every compression cfitsio offers, and their corruptions.

Written by astropy (and, for NOCOMPRESS, which astropy does not write, a binary table laid out
by hand as fpack -d writes it), never by skyreg. Used by the bad-input table
(bad_input_test.py), the fuzz seeds (tools/make_fuzz_seeds.py) and python/tests. Run with the
Debian interpreter (/usr/bin/python3).
"""
import io

import numpy as np
from astropy.io import fits

# astropy's names; cfitsio's reader is what skyreg uses (image/fits_tiles.cc).
ASTROPY_TYPES = ["RICE_1", "GZIP_1", "GZIP_2", "HCOMPRESS_1", "PLIO_1"]


def frame(dtype=np.int16, shape=(24, 40), seed=25):
    rng = np.random.default_rng(seed)
    a = rng.normal(1000, 20, shape)
    if np.dtype(dtype).kind == "u" and np.dtype(dtype).itemsize == 1:
        a = a - 900
    return np.clip(a, 0, None).astype(dtype)


def compressed(data, compression_type, **kw):
    """The bytes of a primary HDU + one tile-compressed image HDU."""
    buf = io.BytesIO()
    hdu = fits.CompImageHDU(data, compression_type=compression_type, **kw)
    fits.HDUList([fits.PrimaryHDU(), hdu]).writeto(buf)
    return buf.getvalue()


def nocompress(data):
    """ZCMPTYPE = 'NOCOMPRESS' (fpack -d): each row's pixels in UNCOMPRESSED_DATA."""
    assert data.dtype == np.int16 and data.ndim == 2
    rows = data.shape[0]
    empty = np.empty(rows, dtype=object)
    raw = np.empty(rows, dtype=object)
    for r in range(rows):
        empty[r] = np.zeros(0, dtype=np.uint8)
        raw[r] = data[r].astype(np.int16)
    table = fits.BinTableHDU.from_columns([
        fits.Column(name="COMPRESSED_DATA", format="PB()", array=empty),
        fits.Column(name="UNCOMPRESSED_DATA", format="PI()", array=raw)])
    h = table.header
    h["ZIMAGE"] = True
    h["ZTILE1"] = data.shape[1]
    h["ZTILE2"] = 1
    h["ZCMPTYPE"] = "NOCOMPRESS"
    h["ZBITPIX"] = 16
    h["ZNAXIS"] = 2
    h["ZNAXIS1"] = data.shape[1]
    h["ZNAXIS2"] = data.shape[0]
    buf = io.BytesIO()
    fits.HDUList([fits.PrimaryHDU(), table]).writeto(buf)
    return buf.getvalue()


def _table_layout(data):
    """(table rows offset, heap offset) in the file of the compressed HDU (HDU 2)."""
    with fits.open(io.BytesIO(data), disable_image_compression=True) as hdul:
        info = hdul[1].fileinfo()
        rows_at = info["datLoc"]
        h = hdul[1].header
        heap_at = rows_at + h.get("THEAP", h["NAXIS1"] * h["NAXIS2"])
    return rows_at, heap_at


def set_card(data, key, value):
    """Replaces the value of header card `key` (first occurrence) by `value` (right-aligned)."""
    data = bytearray(data)
    i = data.find(key.ljust(8).encode() + b"= ")
    assert i >= 0, key
    data[i + 10:i + 30] = str(value).rjust(20).encode()
    return bytes(data)


def corrupt_first_tile(data, how):
    """One corruption of tile 1 of a compressed file (COMPRESSED_DATA is column 1, 1PB)."""
    rows_at, heap_at = _table_layout(data)
    data = bytearray(data)
    length = int.from_bytes(data[rows_at:rows_at + 4], "big")
    offset = int.from_bytes(data[rows_at + 4:rows_at + 8], "big")
    tile = heap_at + offset
    if how == "garbage":          # the middle of the stream replaced by 0xff
        for i in range(tile + length // 3, tile + 2 * length // 3):
            data[i] = 0xFF
    elif how == "cut":            # the descriptor claims half the stream: it ends early
        data[rows_at:rows_at + 4] = (length // 2).to_bytes(4, "big")
    elif how == "zeros":          # the whole tile zeroed
        for i in range(tile, tile + length):
            data[i] = 0
    elif how == "header_byte":    # one byte of the tile's own header (HCOMPRESS nx, gzip FLG)
        data[tile + 3] ^= 0xE0
    else:
        raise ValueError(how)
    return bytes(data)
