#!/usr/bin/python3
"""Writes the seed corpus of the fuzz targets (docs/fuzzing.md) into eval/fuzz/corpus/.

Small valid files of every format and layout the readers accept, and the hostile shapes of the
issue-15 campaign (sizes that lie, truncations), written by independent encoders (astropy,
Pillow, zlib by hand), never by skyreg. Run with the Debian interpreter: /usr/bin/python3.
"""
import bz2
import io
import os
import shutil
import struct
import sys
import zlib

import numpy as np
from astropy.io import fits
from PIL import Image

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORPUS = os.path.join(ROOT, "eval", "fuzz", "corpus")
# Corpora this script does not write (pattern_index: `skyreg index build`, docs/fuzzing.md).
KEPT = {"pattern_index"}
sys.path.insert(0, os.path.join(ROOT, "eval", "fuzz"))
import compressed_fits  # noqa: E402  (the tile-compressed files and their corruptions)
rng = np.random.default_rng(15)


def put(target, name, data):
    d = os.path.join(CORPUS, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def fits_bytes(data, header=None, compressed=False):
    buf = io.BytesIO()
    if compressed:
        hdul = fits.HDUList([fits.PrimaryHDU(), fits.CompImageHDU(data, header=header)])
    else:
        hdul = fits.HDUList([fits.PrimaryHDU(data, header=header)])
    hdul.writeto(buf)
    return buf.getvalue()


def png_chunk(kind, payload):
    return (struct.pack(">I", len(payload)) + kind + payload +
            struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF))


def png_declaring(width, height, rows=b"\0\0"):
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", ihdr) +
            png_chunk(b"IDAT", zlib.compress(rows)) + png_chunk(b"IEND", b""))


def tiff_declaring(width, height, compression, data=b"\0" * 8192):
    """A little-endian grey 8-bit TIFF, one strip of `data`, declaring width x height."""
    entries = [(256, 4, 1, width), (257, 4, 1, height), (258, 3, 1, 8), (259, 3, 1, compression),
               (262, 3, 1, 1), (273, 4, 1, 0), (277, 3, 1, 1), (278, 4, 1, height),
               (279, 4, 1, len(data))]
    ifd_offset = 8
    data_offset = ifd_offset + 2 + 12 * len(entries) + 4
    ifd = struct.pack("<H", len(entries))
    for tag, kind, count, value in entries:
        if tag == 273:
            value = data_offset
        if kind == 3:
            ifd += struct.pack("<HHIHH", tag, kind, count, value, 0)
        else:
            ifd += struct.pack("<HHII", tag, kind, count, value)
    return b"II*\0" + struct.pack("<I", ifd_offset) + ifd + struct.pack("<I", 0) + data


def pil_bytes(image, fmt, **kw):
    buf = io.BytesIO()
    image.save(buf, fmt, **kw)
    return buf.getvalue()


def main():
    if os.path.isdir(CORPUS):
        for name in os.listdir(CORPUS):
            if name not in KEPT:
                shutil.rmtree(os.path.join(CORPUS, name))
    noise16 = rng.normal(1000, 20, (16, 16)).astype(np.int16)
    header = fits.Header()
    header["DATE-OBS"] = "2016-12-07T15:09:29"
    header["SITELAT"] = 39.904
    header["SITELONG"] = 116.4075
    header["SITEELEV"] = 50.0
    header["OBJCTRA"] = "05 36 12.8"
    header["OBJCTDEC"] = "-01 12 06.9"
    header["FOCALLEN"] = 400.0
    header["XPIXSZ"] = 6.5
    header["PRESSURE"] = 1010.0
    header["AMBTEMP"] = 5.0
    header["HUMIDITY"] = 40.0
    for target in ("image_fits", "image_any", "wcs"):
        put(target, "int16_hints.fits", fits_bytes(noise16, header))
        put(target, "float32.fits", fits_bytes(noise16.astype(np.float32)))
        put(target, "rice.fits", fits_bytes(noise16.astype(np.int16), compressed=True))
        put(target, "rgb_cube.fits", fits_bytes(np.stack([noise16] * 3)))
        put(target, "naxis4.fits", fits_bytes(noise16.reshape(1, 1, 16, 16)))
        lying = bytearray(fits_bytes(noise16))
        lying = lying.replace(b"NAXIS1  = " + b"16".rjust(20), b"NAXIS1  = " + b"100000".rjust(20))
        put(target, "lying_naxis1.fits", bytes(lying))
        put(target, "truncated.fits", fits_bytes(noise16)[:3000])
    bad = fits.Header()
    bad["FOCALLEN"] = 0.0
    bad["OBJCTALT"] = 95.0
    bad["OBJCTAZ"] = 10.0
    bad["SITELAT"] = 10.0
    bad["SITELONG"] = 999.0
    put("image_fits", "bad_hints.fits", fits_bytes(noise16, bad))

    grey8 = Image.fromarray(rng.integers(0, 255, (16, 16), dtype=np.uint8))
    rgb8 = Image.fromarray(rng.integers(0, 255, (16, 16, 3), dtype=np.uint8))
    grey16 = Image.fromarray(rng.integers(0, 65535, (16, 16)).astype(np.uint16))
    for target in ("image_png", "image_any"):
        put(target, "grey8.png", pil_bytes(grey8, "PNG"))
        put(target, "rgb8.png", pil_bytes(rgb8, "PNG"))
        put(target, "grey16.png", pil_bytes(grey16, "PNG"))
        put(target, "palette.png", pil_bytes(rgb8.convert("P"), "PNG"))
        put(target, "interlaced.png", pil_bytes(rgb8, "PNG", optimize=False))
        put(target, "declares_1e5_square.png", png_declaring(100000, 100000))
        put(target, "declares_1e4_square.png", png_declaring(10000, 10000))
        put(target, "truncated.png", pil_bytes(rgb8, "PNG")[:60])
    for target in ("image_tiff", "image_raw", "image_any"):
        put(target, "grey8.tif", pil_bytes(grey8, "TIFF"))
        put(target, "rgb8_lzw.tif", pil_bytes(rgb8, "TIFF", compression="tiff_lzw"))
        put(target, "grey16_deflate.tif", pil_bytes(grey16, "TIFF", compression="tiff_adobe_deflate"))
        put(target, "rgb8_packbits.tif", pil_bytes(rgb8, "TIFF", compression="packbits"))
        put(target, "declares_40000_square.tif", tiff_declaring(40000, 40000, 1))
        put(target, "declares_40000_square_lzw.tif", tiff_declaring(40000, 40000, 5))
        put(target, "declares_12000_square.tif", tiff_declaring(12000, 12000, 1))
        put(target, "declares_12000_square_lzw.tif", tiff_declaring(12000, 12000, 5))
        put(target, "truncated.tif", pil_bytes(grey8, "TIFF")[:100])
    for target in ("image_jpeg", "image_any"):
        put(target, "grey.jpg", pil_bytes(grey8, "JPEG"))
        put(target, "rgb.jpg", pil_bytes(rgb8, "JPEG"))
        put(target, "progressive.jpg", pil_bytes(rgb8, "JPEG", progressive=True))
        data = bytearray(pil_bytes(grey8, "JPEG"))
        sof = data.find(b"\xff\xc0")
        data[sof + 5:sof + 9] = struct.pack(">HH", 65000, 65000)
        put(target, "sof_65000_square.jpg", bytes(data))
        put(target, "truncated.jpg", pil_bytes(rgb8, "JPEG")[:200])

    testdata = os.path.join(ROOT, "src", "skyreg", "catalog", "testdata")
    sources = {"catalog_kstars": ["kstars_stars.dat"], "catalog_hip1": ["hip_main.dat"],
               "catalog_hip2": ["hip2.dat"], "catalog_tycho2": ["tycho2_catalog.dat"],
               "catalog_csv": ["stars.csv", "gaia.csv"]}
    for target, names in sources.items():
        for name in names:
            data = open(os.path.join(testdata, name), "rb").read()
            put(target, name, data)
            put(target, "truncated_" + name, data[: len(data) // 2])
            put("catalog_auto", name, data)
    kb = os.path.join(testdata, "kstars_binary")
    for name in sorted(os.listdir(kb)):
        data = open(os.path.join(kb, name), "rb").read()
        put("catalog_kstars_binary", name, data)
        put("catalog_kstars_binary", "truncated_" + name, data[: len(data) // 3])
    put("catalog_csv", "nan_inf.csv", b"ra_deg,dec_deg,mag\nnan,1,2\ninf,1,2\n1,1e400,3\n")

    rigdata = os.path.join(ROOT, "src", "skyreg", "rig", "testdata")
    for name in sorted(os.listdir(rigdata)):
        data = open(os.path.join(rigdata, name), "rb").read()
        put("rig", name, data)
        put("rig", "truncated_" + name, data[: len(data) // 2])
    put("rig", "nan.json", b'{"site": {"lon_deg": NaN}}')
    put("rig", "deep.json", b"[" * 5000 + b"]" * 5000)
    compressed_seeds()
    print("seeds written to", CORPUS)


def compressed_seeds():
    """Every tile compression (issue 25): whole files for image_fits / image_any, and single
    tiles for the fits_tile_<codec> targets (fits_tile_fuzz.cc: 3 bytes of layout, then the
    tile's stored bytes)."""
    cf = compressed_fits
    i16 = cf.frame(np.int16)
    files = {"nocompress": cf.nocompress(i16)}
    for ct in cf.ASTROPY_TYPES:
        files[ct.lower()] = cf.compressed(i16, ct)
    for ct in ("RICE_1", "GZIP_1", "GZIP_2"):
        files[ct.lower() + "_f32"] = cf.compressed(i16.astype(np.float32), ct, quantize_method=1,
                                                   dither_seed=7)
        files[ct.lower() + "_u8"] = cf.compressed(cf.frame(np.uint8), ct)
        files[ct.lower() + "_i32"] = cf.compressed(i16.astype(np.int32), ct)
    files["gzip_2_f32_lossless"] = cf.compressed(i16.astype(np.float32), "GZIP_2",
                                                 quantize_level=0.0)
    for name, data in sorted(files.items()):
        put("image_fits", "compressed_%s.fits" % name, data)
        put("image_any", "compressed_%s.fits" % name, data)
        if name == "nocompress":
            continue
        for how in ("garbage", "cut", "header_byte"):
            put("image_fits", "compressed_%s_%s.fits" % (name, how),
                cf.corrupt_first_tile(data, how))
    put("image_fits", "compressed_rice_1_ztile2_1000.fits",
        cf.set_card(files["rice_1"], "ZTILE2", 1000))
    put("image_fits", "compressed_rice_1_f32_zdither0_minus5.fits",
        cf.set_card(files["rice_1_f32"], "ZDITHER0", -5))
    put("image_fits", "compressed_rice_1_bytepix_4.fits",
        cf.set_card(files["rice_1"], "ZVAL2", 4))

    height, width = i16.shape
    layout = bytes([1, width - 1, height - 1])  # ZBITPIX 16, one tile of the whole frame
    tiles = {"nocompress": i16.astype(">i2").tobytes(),
             "bzip2": bz2.compress(i16.astype(">i2").tobytes())}
    for ct, codec in (("RICE_1", "rice"), ("GZIP_1", "gzip1"), ("GZIP_2", "gzip2"),
                      ("HCOMPRESS_1", "hcompress"), ("PLIO_1", "plio")):
        data = cf.compressed(i16, ct, tile_size=(width, height))
        with fits.open(io.BytesIO(data), disable_image_compression=True) as hdul:
            tiles[codec] = bytes(hdul[1].data["COMPRESSED_DATA"][0].tobytes())
    for codec, tile in sorted(tiles.items()):
        target = "fits_tile_" + codec
        put(target, "frame_40x24.bin", layout + tile)
        put(target, "cut.bin", layout + tile[: len(tile) // 2])
        damaged = bytearray(tile)
        for i in range(len(tile) // 3, 2 * len(tile) // 3):
            damaged[i] = 0xFF
        put(target, "garbage.bin", layout + bytes(damaged))
        put(target, "small_8x4.bin", bytes([0, 7, 3]) + tile[:40])


if __name__ == "__main__":
    sys.exit(main())
