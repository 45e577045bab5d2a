#!/usr/bin/python3
"""The bad-input table (issue 15; docs/fuzzing.md): one row per hostile input.

Each row is (name, command, expected exit code, words the message must contain, words it must
not contain, and a check of the file system afterwards). Every row runs the `skyreg` program
given on the command line in a fresh temporary directory holding the fixtures; the message is
stdout + stderr. Fixtures are written here by astropy / numpy / struct (never by skyreg) or
taken from the kept fuzz corpus (eval/fuzz/corpus). Rows that need a solvable image use
a small frame simulated once per run by `skyreg simulate` (its truth is not used: these rows
test the paths, not the solution).

  bad_input_test.py SKYREG              every row
  bad_input_test.py SKYREG --row NAME   one row (CTest runs one test per row)
  bad_input_test.py --list              the row names
  bad_input_test.py SKYREG --setup      simulate the solvable frame (CTest fixture)
Exit 0 all rows pass, 1 a row failed.
"""
import json
import os
import resource
import shutil
import signal
import struct
import subprocess
import sys
import tempfile

import numpy as np
from astropy.io import fits

HERE = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.join(HERE, "corpus")
sys.path.insert(0, HERE)
import compressed_fits  # noqa: E402  (tile-compressed files and their corruptions)
ROWS = []
# Words that must never reach a user: internal names and bare library exception texts.
FORBIDDEN = ["std::bad_alloc", "internal error", "check failed", "terminate called",
             "what():", "Options.", "IdentifyStars", "PredictStarMap", "margin_deg",
             "AddressSanitizer", "runtime error:"]

SOLVE_TIME = "2021-03-15T21:30:00Z"
SOLVE_SITE = "10,47,800"


def row(name, args, code, words=(), absent=(), check=None, fixture=None, solvable=False,
        xfail=None, limit_as_mb=None, limit_file_kb=None):
    """xfail: the reason a row is expected to fail today (someone else's fix pending); such a
    row passes when it fails, and says XPASS (remove the mark) when it passes.
    limit_as_mb: run under that address-space limit (`ulimit -v`; not under ASan, whose shadow
    memory needs terabytes of address space).
    limit_file_kb: no file may grow beyond that (`ulimit -f`, SIGXFSZ ignored, so a write past
    it fails with EFBIG): a full device, for an unprivileged test on a normal file system."""
    ROWS.append(dict(name=name, args=args, code=code, words=list(words), absent=list(absent),
                     check=check, fixture=fixture, solvable=solvable, xfail=xfail,
                     limit_as_mb=limit_as_mb, limit_file_kb=limit_file_kb))


# ---------------------------------------------------------------------------------------------
# Fixtures (written into the row's working directory).

def write_fits(path, data, header=None):
    fits.PrimaryHDU(data, header=header).writeto(path, overwrite=True)


def noise_frame(w=64, h=48, seed=1):
    return np.random.default_rng(seed).normal(1000, 10, (h, w)).astype(np.float32)


def fits_with(**keys):
    def make(d):
        h = fits.Header()
        for k, v in keys.items():
            h[k.replace("_", "-") if k == "DATE_OBS" else k] = v
        write_fits(os.path.join(d, "img.fits"), noise_frame(), h)
    return make


def copy_corpus(target, name, as_name=None):
    def make(d):
        shutil.copy(os.path.join(CORPUS, target, name), os.path.join(d, as_name or name))
    return make


def flat(value, dtype):
    def make(d):
        write_fits(os.path.join(d, "flat.fits"), np.full((256, 256), value, dtype=dtype))
    return make


def several(*makers):
    def make(d):
        for m in makers:
            m(d)
    return make


def text_file(name, text):
    def make(d):
        with open(os.path.join(d, name), "w") as f:
            f.write(text)
    return make


def truncated_fits(d):
    path = os.path.join(d, "trunc.fits")
    write_fits(path, noise_frame(256, 256))
    data = open(path, "rb").read()
    open(path, "wb").write(data[: len(data) // 2])


def lying_fits(d):
    """A header that declares 100000 x 100000 BITPIX 16 with one block of data."""
    cards = ["SIMPLE  =                    T", "BITPIX  =                   16",
             "NAXIS   =                    2", "NAXIS1  =               100000",
             "NAXIS2  =               100000", "END"]
    header = "".join(c.ljust(80) for c in cards).ljust(2880).encode()
    open(os.path.join(d, "lying.fits"), "wb").write(header + b"\0" * 2880)


def naxis4_fits(d):
    write_fits(os.path.join(d, "cube4.fits"), noise_frame(32, 24)[None, None, :, :].repeat(2, 0))


def nan_fits(d):
    write_fits(os.path.join(d, "nan.fits"), np.full((64, 64), np.nan, dtype=np.float32))


def inf_fits(d):
    data = noise_frame()
    data[10:20, 10:20] = np.inf
    write_fits(os.path.join(d, "inf.fits"), data)


def zero_size_fits(d):
    cards = ["SIMPLE  =                    T", "BITPIX  =                   16",
             "NAXIS   =                    2", "NAXIS1  =                    0",
             "NAXIS2  =                   10", "END"]
    open(os.path.join(d, "zero.fits"), "wb").write("".join(c.ljust(80) for c in cards).ljust(2880).encode())


def png_declaring(width, height):
    import zlib
    def chunk(kind, payload):
        return (struct.pack(">I", len(payload)) + kind + payload +
                struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0\0")) +
            chunk(b"IEND", b""))


def write_bytes(name, data):
    def make(d):
        open(os.path.join(d, name), "wb").write(data)
    return make


def make_dir(name):
    def make(d):
        os.makedirs(os.path.join(d, name), exist_ok=True)
    return make


def rig_file(name, doc):
    def make(d):
        with open(os.path.join(d, name), "w") as f:
            f.write(doc if isinstance(doc, str) else json.dumps(doc))
    return make


def exists(*names):
    return lambda d: all(os.path.exists(os.path.join(d, n)) for n in names)


def is_dir(name):
    return lambda d: os.path.isdir(os.path.join(d, name))


def only(*names):
    """The directory holds exactly these entries besides the fixtures (no temporaries left)."""
    return lambda d: not [n for n in os.listdir(d) if ".skyreg-" in n or n.endswith(".tmp")]


def all_of(*checks):
    return lambda d: all(c(d) for c in checks)


# ---------------------------------------------------------------------------------------------
# The table.

# Memory exhaustion from tiny files: refused before any allocation, naming both sizes.
row("png_declares_1e5_square", ["detect", "big.png"], 2,
    ["big.png", "100000 x 100000", "268435456", "docs/limits.md"],
    fixture=write_bytes("big.png", png_declaring(100000, 100000)))
row("png_declares_more_than_file_holds", ["detect", "big.png"], 2,
    ["big.png", "10000 x 10000", "bytes", "deflate"],
    fixture=write_bytes("big.png", png_declaring(10000, 10000)))
row("tiff_declares_40000_square", ["detect", "big.tif"], 2,
    ["big.tif", "40000 x 40000", "268435456"],
    fixture=copy_corpus("image_tiff", "declares_40000_square.tif", "big.tif"))
row("tiff_declares_more_than_file_holds", ["detect", "big.tif"], 2,
    ["big.tif", "12000 x 12000", "bytes", "uncompressed"],
    fixture=copy_corpus("image_tiff", "declares_12000_square.tif", "big.tif"))
row("tiff_lzw_declares_more_than_file_holds", ["detect", "big.tif"], 2,
    ["big.tif", "12000 x 12000", "LZW"],
    fixture=copy_corpus("image_tiff", "declares_12000_square_lzw.tif", "big.tif"))
row("jpeg_declares_65000_square", ["detect", "big.jpg"], 2, ["big.jpg", "JPEG"],
    fixture=copy_corpus("image_jpeg", "sof_65000_square.jpg", "big.jpg"))
row("fits_declares_1e5_square", ["detect", "lying.fits"], 2,
    ["lying.fits", "100000 x 100000", "268435456"], fixture=lying_fits)
row("fits_naxis1_lies", ["detect", "lying.fits"], 2, ["lying.fits", "100000 x 16", "bytes"],
    fixture=copy_corpus("image_fits", "lying_naxis1.fits", "lying.fits"))
row("raw_garbage", ["detect", "x.cr2"], 2, ["x.cr2"],
    fixture=write_bytes("x.cr2", b"II*\0\x08\0\0\0CR" + b"\xff" * 300))

# Truncated files of each format.
row("fits_truncated", ["detect", "trunc.fits"], 2, ["trunc.fits", "bytes"], fixture=truncated_fits)
row("png_truncated", ["detect", "t.png"], 2, ["t.png", "PNG"],
    fixture=copy_corpus("image_png", "truncated.png", "t.png"))
row("tiff_truncated", ["detect", "t.tif"], 2, ["t.tif", "TIFF"],
    fixture=copy_corpus("image_tiff", "truncated.tif", "t.tif"))
row("jpeg_truncated", ["detect", "t.jpg"], 2, ["t.jpg", "JPEG"],
    fixture=copy_corpus("image_jpeg", "truncated.jpg", "t.jpg"))
row("fits_zero_width", ["detect", "zero.fits"], 2, ["zero.fits"], fixture=zero_size_fits)
row("fits_naxis4", ["detect", "cube4.fits", "--json", "-"], (0, 1), ["cube4.fits"],
    ["element"], fixture=naxis4_fits)

# Not images, directories, empty and missing files.
row("text_is_not_an_image", ["detect", "rig.json"], 2, ["rig.json", "not an image"],
    fixture=text_file("rig.json", '{"site": {}}\n'))
row("solve_text_is_not_an_image",
    ["solve", "notes.txt", "--site", SOLVE_SITE, "--time", SOLVE_TIME], 2,
    ["notes.txt", "not an image"], ["no site", "no pointing"],
    fixture=text_file("notes.txt", "hello\n"))
row("directory_as_image", ["detect", "adir"], 2, ["adir", "is a directory"], ["empty"],
    fixture=make_dir("adir"))
row("empty_file", ["detect", "e.fits"], 2, ["e.fits", "empty"], fixture=write_bytes("e.fits", b""))
row("missing_file", ["detect", "nothere.fits"], 2, ["nothere.fits", "no such file"])
row("png_named_fits", ["detect", "x.fits"], 2, ["x.fits", "PNG"],
    fixture=copy_corpus("image_png", "grey8.png", "x.fits"))

# NaN / Inf pixels.
row("fits_all_nan", ["detect", "nan.fits"], 1, ["nan.fits"], fixture=nan_fits)
row("fits_some_inf", ["detect", "inf.fits", "--json", "-"], (0, 1), ["inf.fits"], fixture=inf_fits)

# Degenerate frames: flat and noiseless give no stars (exit 1, a correct "no").
for value, dtype, label in ((65535, np.uint16, "65535"), (4095, np.uint16, "4095"),
                            (30000.5, np.float32, "30000_5"), (0, np.float32, "0")):
    row("flat_frame_" + label, ["detect", "flat.fits"], 1, ["0 stars"], fixture=flat(value, dtype))

# Values silently ignored: every given value is used or refused with exit 2.
SOLVE = ["solve", "img.fits", "--site", SOLVE_SITE, "--time", SOLVE_TIME,
         "--pointing-azel", "200,60,5", "--pixel-um", "4.5"]
for value in ("-5", "0", "nan", "inf"):
    row("focal_mm_" + value.replace("-", "minus"), SOLVE + ["--focal-mm", value], 2,
        ["--focal-mm", value], fixture=fits_with(FOCALLEN=35.0))
row("pixel_um_0", SOLVE[:-2] + ["--focal-mm", "35", "--pixel-um", "0"], 2, ["--pixel-um"],
    fixture=fits_with(XPIXSZ=4.5))
row("site_empty", ["solve", "img.fits", "--site", "", "--time", SOLVE_TIME], 2,
    ["--site", "empty"], fixture=fits_with(SITELAT=47.0, SITELONG=10.0))
row("site_longitude_999", SOLVE[:2] + ["--site", "999,47,800"] + SOLVE[4:] + ["--focal-mm", "35"],
    2, ["--site", "LON", "999"], fixture=fits_with())
row("site_latitude_91", SOLVE[:2] + ["--site", "10,91,800"] + SOLVE[4:] + ["--focal-mm", "35"],
    2, ["--site", "LAT"], fixture=fits_with())
row("elevation_95", SOLVE[:6] + ["--pointing-azel", "200,95,5", "--pixel-um", "4.5",
                                 "--focal-mm", "35"], 2, ["--pointing-azel", "EL", "95"],
    fixture=fits_with())
row("ra_400", SOLVE[:6] + ["--pointing-radec", "400,10,0", "--pixel-um", "4.5", "--focal-mm",
                           "35"], 2, ["--pointing-radec", "RA", "400"], fixture=fits_with())
row("pointing_tol_31", SOLVE + ["--focal-mm", "35", "--pointing-tol-deg", "31"], 2,
    ["--pointing-tol-deg"], fixture=fits_with())
row("pointing_tol_nan", SOLVE + ["--focal-mm", "35", "--pointing-tol-deg", "nan"], 2,
    ["--pointing-tol-deg"], fixture=fits_with())
row("threshold_0", SOLVE + ["--focal-mm", "35", "--threshold", "0"], 2, ["--threshold"],
    fixture=fits_with())
row("parity_2", SOLVE + ["--focal-mm", "35", "--parity", "2"], 2, ["--parity"],
    fixture=fits_with())
row("humidity_nan", SOLVE + ["--focal-mm", "35", "--humidity", "nan"], 2, ["--humidity"],
    fixture=fits_with())
row("time_garbage", ["solve", "img.fits", "--site", SOLVE_SITE, "--time", "yesterday",
                     "--pointing-azel", "200,60,5", "--pixel-um", "4.5", "--focal-mm", "35"], 2,
    ["yesterday"], fixture=fits_with())
# A header card that cannot be read is a warning naming it, and that hint is dropped; the frame
# (noise) is then not solved, exit 1, never refused (issue 21 section 4).
row("fits_focallen_0", ["solve", "img.fits", "--site", SOLVE_SITE, "--time", SOLVE_TIME,
                        "--pointing-azel", "200,60,5", "--pixel-um", "4.5"], 1,
    ["img.fits: FITS FOCALLEN = 0", "focal length must be > 0", "hint is not used"],
    fixture=fits_with(FOCALLEN=0.0))
row("fits_objctalt_95", ["solve", "img.fits", "--site", SOLVE_SITE, "--time", SOLVE_TIME,
                         "--pixel-um", "4.5", "--focal-mm", "35"], 1,
    ["img.fits: FITS OBJCTAZ = 10.0, OBJCTALT = 95.0", "elevation"],
    fixture=fits_with(OBJCTAZ=10.0, OBJCTALT=95.0))
row("fits_sitelong_999", ["solve", "img.fits", "--time", SOLVE_TIME, "--pointing-azel",
                          "200,60,5", "--pixel-um", "4.5", "--focal-mm", "35"], 1,
    ["img.fits: FITS SITELAT = 47.0, SITELONG = 999.0", "longitude", "pointing", "not used"],
    fixture=fits_with(SITELAT=47.0, SITELONG=999.0))
row("fits_date_obs_garbage", ["solve", "img.fits", "--site", SOLVE_SITE, "--pointing-azel",
                              "200,60,5", "--pixel-um", "4.5", "--focal-mm", "35"], 1,
    ["img.fits: FITS DATE-OBS = 'not a date'", "time hint is not used", "pointing"],
    fixture=fits_with(DATE_OBS="not a date"))
row("catalog_format_without_catalog", ["catalog", "info", "--format", "csv"], 2,
    ["--format", "--catalog"])
row("catalog_unknown_format", ["catalog", "info", "--catalog", "c.csv", "--format", "sao"], 2,
    ["sao"], fixture=copy_corpus("catalog_csv", "stars.csv", "c.csv"))
row("catalog_truncated", ["catalog", "info", "--catalog", "hip.dat", "--format", "hip1"], 2,
    ["hip.dat"], fixture=copy_corpus("catalog_hip1", "truncated_hip_main.dat", "hip.dat"))
row("catalog_csv_nan", ["catalog", "info", "--catalog", "n.csv", "--format", "csv"], 2,
    ["n.csv:2", "nan"], fixture=copy_corpus("catalog_csv", "nan_inf.csv", "n.csv"))
row("catalog_directory", ["catalog", "info", "--catalog", "cdir"], 2, ["cdir", "directory"],
    fixture=make_dir("cdir"))
row("cone_dec_nan", ["catalog", "cone", "--ra-deg", "10", "--dec-deg", "nan", "--radius-deg",
                     "1"], 2, ["--dec-deg"])
row("cone_ra_400", ["catalog", "cone", "--ra-deg", "400", "--dec-deg", "0", "--radius-deg",
                    "1"], 2, ["--ra-deg"])
SKY = ["--site", "116.4075,39.904,50", "--time", "2016-12-07T15:09:29Z"]
row("sky_ra_nan", ["sky", "altaz", "--ra-deg", "nan", "--dec-deg", "0"] + SKY, 2, ["--ra-deg"])
row("sky_dec_inf", ["sky", "altaz", "--ra-deg", "10", "--dec-deg", "inf"] + SKY, 2, ["--dec-deg"])
row("sky_el_nan", ["sky", "radec", "--az-deg", "10", "--el-deg", "nan"] + SKY, 2, ["--el-deg"])
row("sky_az_nan", ["sky", "radec", "--az-deg", "nan", "--el-deg", "10"] + SKY, 2, ["--az-deg"])
row("sky_site_999", ["sky", "altaz", "--ra-deg", "10", "--dec-deg", "0", "--site", "999,0,0",
                     "--time", "2016-12-07T15:09:29Z"], 2, ["--site", "LON"])
row("sky_pressure_nan", ["sky", "altaz", "--ra-deg", "10", "--dec-deg", "0", "--pressure-hpa",
                         "nan"] + SKY, 2, ["--pressure-hpa"])
row("sky_pm_nan", ["sky", "altaz", "--ra-deg", "10", "--dec-deg", "0", "--pmra-masyr",
                   "nan"] + SKY, 2, ["--pmra-masyr"])
row("sky_time_empty", ["sky", "altaz", "--ra-deg", "10", "--dec-deg", "0", "--site",
                       "116.4075,39.904,50", "--time", ""], 2, ["--time"])
row("detect_threshold_nan", ["detect", "img.fits", "--threshold", "nan"], 2, ["threshold"],
    fixture=fits_with())

# Rig files.
row("rig_not_json", ["register", "r.json", "--out", "o"], 2, ["r.json"],
    fixture=rig_file("r.json", "{ not json"))
row("rig_nan", ["register", "r.json", "--out", "o"], 2, ["r.json"],
    fixture=rig_file("r.json", '{"site": {"lon_deg": NaN}}'))
row("rig_truncated", ["register", "r.json", "--out", "o"], 2, ["r.json"],
    fixture=copy_corpus("rig", "truncated_example_rig.json", "r.json"))
row("rig_directory", ["register", "rdir", "--out", "o"], 2, ["rdir", "directory"],
    fixture=make_dir("rdir"))

# Issue 25, section 1: crashes and hangs (rel-crash). Every tile compression cfitsio offers is
# checked before cfitsio decodes a tile, or refused (image/fits_tiles.cc, docs/limits.md).
CF = compressed_fits


def compressed_file(name, compression, corrupt=None, dtype=np.int16, card=None, **kw):
    def make(d):
        data = (CF.nocompress(CF.frame()) if compression == "NOCOMPRESS"
                else CF.compressed(CF.frame(dtype), compression, **kw))
        if corrupt:
            data = CF.corrupt_first_tile(data, corrupt)
        if card:
            data = CF.set_card(data, *card)
        open(os.path.join(d, name), "wb").write(data)
    return make


for ct in ("RICE_1", "GZIP_1", "GZIP_2", "NOCOMPRESS"):
    row("fits_%s_reads" % ct.lower(), ["detect", "c.fits", "--json", "-"], (0, 1),
        ['"width_px": 40'], fixture=compressed_file("c.fits", ct))
for ct in ("HCOMPRESS_1", "PLIO_1"):
    row("fits_%s_refused" % ct.lower(), ["detect", "c.fits"], 2,
        ["c.fits", ct, "funpack"], fixture=compressed_file("c.fits", ct))
# The reproducer: one changed byte in an HCOMPRESS tile's header (a heap overflow).
row("fits_hcompress_1_header_byte", ["detect", "c.fits"], 2, ["c.fits", "HCOMPRESS_1"],
    fixture=compressed_file("c.fits", "HCOMPRESS_1", "header_byte"))
for ct in ("RICE_1", "GZIP_1", "GZIP_2"):
    for how in ("garbage", "cut", "header_byte"):
        # Garbled Rice bits may still be a valid stream (wrong pixels, nothing read past the
        # tile): exit 0/1 or 2, never a crash; a cut tile and any GZIP damage are refused.
        refused = ct != "RICE_1" or how == "cut"
        row("fits_%s_tile_%s" % (ct.lower(), how), ["detect", "c.fits"], 2 if refused else (0, 1, 2),
            ["c.fits"] + (["corrupt tile-compressed image", "tile 1"] if refused else []),
            fixture=compressed_file("c.fits", ct, how))
row("fits_gzip_1_float_tile_cut", ["detect", "c.fits"], 2, ["c.fits", "GZIP_1", "tile 1"],
    fixture=compressed_file("c.fits", "GZIP_1", "cut", np.float32))
row("fits_compressed_bzip2", ["detect", "c.fits"], 2, ["c.fits", "BZIP2_1"],
    fixture=compressed_file("c.fits", "GZIP_1", card=("ZCMPTYPE", "'BZIP2_1 '")))
# cfitsio itself refuses ZTILE2 beyond the image, ZNAXIS 7 and an unknown ZCMPTYPE while
# opening (the HDU is then not an image, "no HDU holds a 2-D image"): fits_io.cc's header scan
# names the HDU and the keyword first; fits_tiles.cc checks the rest, naming the HDU too.
row("fits_compressed_ztile_beyond_image", ["detect", "c.fits"], 2,
    ["c.fits", "HDU 2", "ZTILE2 = 1000", "rows", "one row per tile"],
    absent=["no HDU holds"], fixture=compressed_file("c.fits", "RICE_1", card=("ZTILE2", 1000)))
row("fits_compressed_zbitpix_12", ["detect", "c.fits"], 2, ["c.fits", "HDU 2", "ZBITPIX = 12"],
    fixture=compressed_file("c.fits", "GZIP_1", card=("ZBITPIX", 12)))
row("fits_compressed_znaxis_7", ["detect", "c.fits"], 2,
    ["c.fits", "HDU 2", "ZNAXIS = 7, expected 1 to 6"], absent=["no HDU holds"],
    fixture=compressed_file("c.fits", "GZIP_1", card=("ZNAXIS", 7)))
row("fits_compressed_zcmptype_unknown", ["detect", "c.fits"], 2,
    ["c.fits", "HDU 2", "ZCMPTYPE = 'XYZ_1' is not a tile compression"], absent=["no HDU holds"],
    fixture=compressed_file("c.fits", "GZIP_1", card=("ZCMPTYPE", "'XYZ_1   '")))
row("fits_compressed_zdither0_negative", ["detect", "c.fits"], 2, ["c.fits", "ZDITHER0 = -5"],
    fixture=compressed_file("c.fits", "RICE_1", dtype=np.float32, card=("ZDITHER0", -5),
                            quantize_method=1, dither_seed=7))
# (This fixture's 22-character value shifts the cards after it by two columns, so the header has
# no END card where FITS wants it: cfitsio cannot read the HDU, and the message says so and why.)
row("fits_compressed_zquantiz_unknown", ["detect", "c.fits"], 2,
    ["c.fits", "HDU 2 cannot be read", "illegal character"],
    fixture=compressed_file("c.fits", "RICE_1", dtype=np.float32,
                            card=("ZQUANTIZ", "'SUBTRACTIVE_DITHER_9'")))
row("fits_compressed_rice_bytepix_4_for_16_bit", ["detect", "c.fits"], 2,
    ["c.fits", "BYTEPIX = 4"], fixture=compressed_file("c.fits", "RICE_1", card=("ZVAL2", 4)))

# JSON nested 100,000 deep, and values too long to print whole.
DEEP = "[" * 100000 + "]" * 100000
row("rig_nested_100000_deep", ["register", "r.json", "--out", "o"], 2,
    ["r.json", "nested deeper than 64"], fixture=rig_file(
        "r.json", '{"site": {"lon_deg": 1, "lat_deg": 2, "height_m": 3}, "simulation": %s}' % DEEP))
row("rig_value_of_a_megabyte", ["register", "r.json", "--out", "o"], 2,
    ["r.json", "skyreg_rig_version"], ["x" * 300],
    fixture=rig_file("r.json", '{"skyreg_rig_version": ["%s"]}' % ("x" * 1000000)))
row("registration_nested_100000_deep", ["stack", "r.json", "--out", "s.fits", "--registration",
                                       "reg.json"], 2, ["reg.json", "nested deeper than 64"],
    fixture=several(copy_corpus("rig", "example_rig.json", "r.json"),
                    text_file("reg.json", '{"format": %s}' % DEEP)))
row("batch_manifest_nested_100000_deep", ["batch", "m.txt", "--out", "o"], 2,
    ["m.txt:1", "nested deeper than 64"],
    fixture=text_file("m.txt", '{"image": "a.fits", "hints": %s}\n' % DEEP))

# Thread counts beyond reason under an address-space limit: clamped (util/threads.h), and a
# thread that cannot start runs its work on the caller.
row("detect_threads_5000_ulimit", ["detect", "img.fits", "--threads", "5000", "--json", "-"],
    (0, 1), ['"stars"'], fixture=fits_with(), limit_as_mb=1024)
# (Without --site, which batch does not take: with it the row stopped at the command line.)
row("batch_jobs_100000_ulimit", ["batch", "img.fits", "--jobs", "100000", "--threads", "5000",
                                 "--out", "o"], (0, 1), [],
    ["terminate"], fixture=fits_with(), limit_as_mb=1024)

# Rig intrinsics far outside a real camera's: refused when the rig is read, before Ceres.
def rig_with_camera(**camera):
    doc = json.load(open(os.path.join(CORPUS, "rig", "example_rig.json")))
    doc["cameras"][0].update(camera)
    return rig_file("r.json", doc)


row("rig_cx_1e9", ["register", "r.json", "--out", "o"], 2,
    ["r.json", "cameras[0].cx_px", "far outside"], fixture=rig_with_camera(cx_px=1e9))
row("rig_cy_minus_1e6", ["register", "r.json", "--out", "o"], 2,
    ["r.json", "cameras[0].cy_px", "far outside"], fixture=rig_with_camera(cy_px=-1e6))
row("rig_focal_1e300", ["register", "r.json", "--out", "o"], 2,
    ["r.json", "canon_400mm", "focal length"], fixture=rig_with_camera(focal_mm=1e300))
row("rig_k1_1e12", ["register", "r.json", "--out", "o"], 2,
    ["r.json", "canon_400mm", "k1"], fixture=rig_with_camera(distortion={"k1": 1e12}))

# Hostile output paths: plain paths only, never a directory, nothing deleted, atomic.
row("detect_json_is_directory", ["detect", "img.fits", "--json", "out"], 2,
    ["out", "is a directory"], check=is_dir("out"), fixture=several(fits_with(), make_dir("out")))
row("detect_overlay_is_directory", ["detect", "img.fits", "--overlay", "out"], 2,
    ["out", "is a directory"], check=is_dir("out"), fixture=several(fits_with(), make_dir("out")))
row("detect_json_trailing_slash", ["detect", "img.fits", "--json", "new/"], 2,
    ["new/", "directory"], fixture=fits_with())
row("detect_json_missing_parent", ["detect", "img.fits", "--json", "nodir/x.json"], 2,
    ["nodir", "does not exist"], fixture=fits_with())
row("detect_json_device", ["detect", "img.fits", "--json", "/dev/null"], (0, 1), [],
    check=lambda d: os.path.exists("/dev/null") and not os.path.isfile("/dev/null"),
    fixture=fits_with())  # a device is written as a stream (util/output_file.h), never replaced
row("detect_json_brackets", ["detect", "flat.fits", "--json", "s[1].json"], 1, [],
    check=all_of(exists("s[1].json"), only()), fixture=flat(100.0, np.float32))
row("wcs_is_directory", SOLVE + ["--focal-mm", "35", "--wcs", "wdir"], 2,
    ["wdir", "is a directory"], check=is_dir("wdir"), fixture=several(fits_with(), make_dir("wdir")))
row("wcs_mem_url", SOLVE + ["--focal-mm", "35", "--wcs", "mem://x"], 2,
    ["mem://x", "does not exist"], fixture=fits_with())
row("write_fits_is_directory", SOLVE + ["--focal-mm", "35", "--write-fits", "fdir"], 2,
    ["fdir", "is a directory"], check=is_dir("fdir"), fixture=several(fits_with(), make_dir("fdir")))
row("stack_out_is_directory", ["stack", "r.json", "--out", "sdir"], 2, ["sdir", "directory"],
    check=is_dir("sdir"), fixture=several(make_dir("sdir"),
                                          copy_corpus("rig", "example_rig.json", "r.json")))
# Solved frames: the outputs must appear under the exact plain names.
SOLVED = ["solve", "frame.fits", "--quiet"]
row("wcs_template_name", SOLVED + ["--wcs", "f(template)"], 0, [],
    check=all_of(exists("f(template)"), only()), solvable=True)
row("wcs_bang_name", SOLVED + ["--wcs", "!x.wcs"], 0, [], check=all_of(exists("!x.wcs"), only()),
    solvable=True)
row("write_fits_brackets", SOLVED + ["--write-fits", "img[1].fits"], 0, [],
    check=all_of(exists("img[1].fits"), only()), solvable=True)
row("write_fits_in_place", SOLVED + ["--write-fits", "frame.fits"], 2,
    ["--write-fits", "same file as the image"], check=all_of(exists("frame.fits"), only()),
    solvable=True)  # an output is never an input (util/output_file.h)
row("pointing_tol_29_5", ["solve", "frame.fits", "--pointing-tol-deg", "29.5", "--quiet"],
    (0, 1), [], solvable=True)


# Strict numbers (issue 25 section 3; house-options): inf, overflow, hex floats, trailing junk,
# octal-looking integers and -1 for counts are refused by every command, naming the flag and
# the accepted range (cli/validators.h, solve/solve_options_table.h).
def not_made(name):
    return lambda d: not os.path.exists(os.path.join(d, name))


row("solve_focal_tol_inf", SOLVE + ["--focal-tol", "inf"], 2, ["--focal-tol", "[0, 0.5)"],
    fixture=fits_with())
row("solve_pointing_tol_1e400", SOLVE + ["--pointing-tol-deg", "1e400"], 2,
    ["--pointing-tol-deg", "(0, 30]"], fixture=fits_with())
row("solve_fov_hex_float", SOLVE + ["--fov-max-deg", "0x1p3"], 2, ["--fov-max-deg", "[0, 180]"],
    fixture=fits_with())
row("solve_max_observed_minus_1", SOLVE + ["--max-observed-stars", "-1"], 2,
    ["--max-observed-stars", "[0, 10000000]"], fixture=fits_with())
row("solve_threshold_junk", SOLVE + ["--threshold", "5sigma"], 2, ["--threshold"],
    fixture=fits_with())
row("solve_hdu_hex", SOLVE + ["--hdu", "0x1"], 2, ["--hdu", "[0, 100000]"], fixture=fits_with())
row("batch_jobs_minus_1", ["batch", "img.fits", "--out", "o", "--jobs", "-1"], 2,
    ["--jobs", "[0, "], check=not_made("o"), fixture=fits_with())
row("batch_chain_length_0", ["batch", "img.fits", "--out", "o", "--chain-length", "0"], 2,
    ["--chain-length", "[1, 1000000]"], check=not_made("o"), fixture=fits_with())
row("batch_shard_hex", ["batch", "img.fits", "--out", "o", "--shard", "0x1/2"], 2,
    ["--shard", "K/N"], fixture=fits_with())
row("batch_focal_tol_nan", ["batch", "img.fits", "--out", "o", "--focal-tol", "nan"], 2,
    ["--focal-tol"], check=not_made("o"), fixture=fits_with())
row("detect_max_stars_minus_1", ["detect", "img.fits", "--max-stars", "-1"], 2,
    ["--max-stars"], fixture=fits_with())
row("detect_mesh_octal", ["detect", "img.fits", "--mesh", "010"], 2,
    ["--mesh", "leading zeros"], fixture=fits_with())
row("detect_gain_1e400", ["detect", "img.fits", "--gain", "1e400"], 2, ["--gain"],
    fixture=fits_with())
row("stack_clip_sigma_inf", ["stack", "r.json", "--out", "s.fits", "--clip-sigma", "inf"], 2,
    ["--clip-sigma"], fixture=copy_corpus("rig", "example_rig.json", "r.json"))
row("register_dense_maps_hex", ["register", "r.json", "--out", "o", "--dense-maps", "0x10"], 2,
    ["--dense-maps"], fixture=copy_corpus("rig", "example_rig.json", "r.json"))
row("simulate_seed_minus_1", ["simulate", "--scenario", "small-test", "--out", "o", "--seed", "-1"],
    2, ["--seed"], check=not_made("o"))
row("index_selftest_fields_minus_1", ["index", "selftest", "--fields", "-1"], 2, ["--fields"])
row("catalog_cone_limit_minus_1", ["catalog", "cone", "--ra-deg", "10", "--dec-deg", "0",
                                   "--radius-deg", "1", "--limit", "-1"], 2, ["--limit"])


# ---------------------------------------------------------------------------------------------
# Issue 25 sections 2-3 (files, silently wrong answers): rows of the rel-files change.

def fits_is_intact(name):
    return lambda d: open(os.path.join(d, name), "rb").read(6) == b"SIMPLE"


def json_is_intact(name):
    def check(d):
        with open(os.path.join(d, name)) as f:
            json.load(f)
        return True
    return check


def symlink(target, name):
    def make(d):
        os.symlink(target, os.path.join(d, name))
    return make


def rig_of_cameras(*names, image=None, exposures=None):
    doc = {"site": {"lon_deg": 10.0, "lat_deg": 47.0, "height_m": 800.0},
           "cameras": [{"name": n, "width": 64, "height": 48, "focal_mm": 35.0,
                        "pixel_um": 5.0} for n in names]}
    if exposures:
        doc["exposures"] = [{"name": e, "time": SOLVE_TIME,
                             "mount": {"az_deg": 200.0, "el_deg": 60.0}} for e in exposures]
    else:
        doc["time"] = SOLVE_TIME
        doc["mount"] = {"az_deg": 200.0, "el_deg": 60.0}
    if image:
        doc["cameras"][0]["image"] = image
    return doc


HINTED = ["--site", SOLVE_SITE, "--time", SOLVE_TIME, "--pointing-azel", "200,60,0",
          "--focal-mm", "35", "--pixel-um", "5"]
# Outputs that are inputs or each other: refused before any work, the input intact.
row("solve_json_onto_input", ["solve", "img.fits", "--json", "img.fits"] + HINTED, 2,
    ["--json", "same file as the image"], check=fits_is_intact("img.fits"), fixture=fits_with())
row("solve_wcs_link_to_input", ["solve", "img.fits", "--wcs", "l.wcs"] + HINTED, 2,
    ["--wcs", "same file as the image"], check=fits_is_intact("img.fits"),
    fixture=several(fits_with(), symlink("img.fits", "l.wcs")))
row("solve_two_outputs_one_file", ["solve", "img.fits", "--json", "a.out", "--overlay", "a.out"]
    + HINTED, 2, ["--overlay", "two outputs"], fixture=fits_with())
row("detect_json_onto_input", ["detect", "img.fits", "--json", "img.fits"], 2,
    ["same file as the image"], check=fits_is_intact("img.fits"), fixture=fits_with())
row("stack_out_onto_rig", ["stack", "r.json", "--out", "r.json"], 2,
    ["--out", "same file as the rig file"], check=json_is_intact("r.json"),
    fixture=rig_file("r.json", rig_of_cameras("cam", image="img.fits")))
row("stack_out_onto_image", ["stack", "r.json", "--out", "img.fits"], 2,
    ["--out", "same file as the image of camera cam"], check=fits_is_intact("img.fits"),
    fixture=several(fits_with(), rig_file("r.json", rig_of_cameras("cam", image="img.fits"))))
# An output folder's files: a symbolic link in --out to an input is refused before any work,
# naming the file, and the input is left intact (util/output_file.h FileRoles::AddOutputsIn).
def folder(name):
    return lambda d: os.makedirs(os.path.join(d, name))


row("register_out_file_link_to_image", ["register", "r.json", "--out", "o"], 2,
    ["--out/cam.solve.json", "same file as the image of camera cam"], check=fits_is_intact("img.fits"),
    fixture=several(fits_with(), rig_file("r.json", rig_of_cameras("cam", image="img.fits")),
                    folder("o"), symlink("../img.fits", "o/cam.solve.json")))
row("night_out_file_link_to_image", ["night", "img.fits", "--out", "o"], 2,
    ["--out/camera_img.solve.json", "same file as the input img.fits"], check=fits_is_intact("img.fits"),
    fixture=several(fits_with(), folder("o"), symlink("../img.fits", "o/camera_img.solve.json")))
row("night_out_is_a_file", ["night", "img.fits", "--out", "o"], 2,
    ["--out", "not a directory"], check=fits_is_intact("img.fits"),
    fixture=several(fits_with(), text_file("o", "a file")))
row("stack_weight_map_link_to_image", ["stack", "r.json", "--out", "s.fits"], 2,
    ["--out's weight map", "same file as the image of camera cam"], check=fits_is_intact("img.fits"),
    fixture=several(fits_with(), rig_file("r.json", rig_of_cameras("cam", image="img.fits")),
                    symlink("img.fits", "s.weight.fits")))
row("index_build_onto_catalogue", ["index", "build", "--catalog", "cat.csv", "--out", "cat.csv"],
    2, ["--out", "same file as the --catalog"], check=exists("cat.csv"),
    fixture=text_file("cat.csv", "ra_deg,dec_deg,mag\n10,20,5\n"))
# Streams are written as streams: /dev/stdout is the open descriptor (here the harness's pipe).
row("detect_json_dev_stdout", ["detect", "img.fits", "--json", "/dev/stdout"], (0, 1),
    ['"summary"'], fixture=fits_with())
# Rig names become file names: checked when the rig is read, before any work.
row("rig_camera_name_escapes", ["register", "r.json", "--out", "o"], 2,
    ["cameras[0].name", "file names"], check=lambda d: not os.path.exists(os.path.join(d, "o")),
    fixture=rig_file("r.json", rig_of_cameras("../../x")))
row("rig_camera_name_absolute", ["register", "r.json", "--out", "o"], 2, ["cameras[0].name"],
    fixture=rig_file("r.json", rig_of_cameras("/abs/x")))
row("rig_names_collide", ["register", "r.json", "--out", "o"], 2,
    ["a_b_c.wcs", "rename one"], check=lambda d: not os.path.exists(os.path.join(d, "o")),
    fixture=rig_file("r.json", rig_of_cameras("a_b", "a", exposures=["c", "b_c"])))
# TIMESYS the reader cannot convert: the header's time is not used, and the message says why;
# the az/el pointing that needed it is dropped and the (noise) frame is not solved blind.
row("fits_timesys_unknown", ["solve", "img.fits", "--site", SOLVE_SITE, "--pointing-azel",
                             "200,60,0", "--focal-mm", "35", "--pixel-um", "5"], 1,
    ["TIMESYS 'LOCAL'", "--time", "az/el pointing (--pointing-azel) is not used"],
    fixture=fits_with(DATE_OBS="2021-03-15T21:30:00", TIMESYS="LOCAL"))
# A file name that is not UTF-8: the batch writes its line (lossless hex) and never aborts.
def latin1_frame(d):
    write_fits(os.path.join(d, os.fsdecode(b"caf\xe9.fits")), noise_frame())


# `solve --maps` (sky_maps.h, WriteFitsPlanes) and the other outputs on hostile paths: refused at
# the command line, before the solve (so a --json beside it is never written), or, for a device
# that fills up, a clear failure with nothing left under a final name (util/output_file.h).
MAPS = SOLVED + ["--json", "s.json", "--maps"]
row("maps_is_directory", MAPS + ["mdir"], 2, ["--maps", "mdir", "is a directory"],
    check=all_of(is_dir("mdir"), not_made("s.json")), fixture=make_dir("mdir"), solvable=True)
row("maps_parent_is_a_file", MAPS + ["afile/m.fits"], 2, ["--maps", "afile is not a directory"],
    check=all_of(exists("afile"), not_made("s.json")), fixture=text_file("afile", "x"),
    solvable=True)
row("maps_onto_input", MAPS + ["frame.fits"], 2, ["--maps", "same file as the image"],
    check=all_of(fits_is_intact("frame.fits"), not_made("s.json")), solvable=True)
row("maps_link_to_input", MAPS + ["l.fits"], 2, ["--maps", "l.fits", "same file as the image"],
    check=all_of(fits_is_intact("frame.fits"), not_made("s.json")),
    fixture=symlink("frame.fits", "l.fits"), solvable=True)
row("maps_hard_link_to_input", ["solve", "img.fits", "--quiet", "--json", "s.json", "--maps",
                                "h.fits"] + HINTED, 2, ["--maps", "h.fits", "same file as the image"],
    check=all_of(fits_is_intact("img.fits"), not_made("s.json")),
    fixture=several(fits_with(), lambda d: os.link(os.path.join(d, "img.fits"), os.path.join(d, "h.fits"))))
row("maps_onto_json", MAPS + ["s.json"], 2, ["--maps", "same file as --json", "two outputs"],
    check=not_made("s.json"), solvable=True)
row("maps_under_dev_full", MAPS + ["/dev/full/m.fits"], 2, ["--maps", "/dev/full is not a directory"],
    check=not_made("s.json"), solvable=True)
row("maps_in_proc", MAPS + ["/proc/skyreg-maps.fits"], 2, ["--maps", "cannot create a file in /proc"],
    check=not_made("s.json"), solvable=True)
row("maps_in_sys", MAPS + ["/sys/skyreg-maps.fits"], 2, ["--maps", "cannot create a file in /sys"],
    check=not_made("s.json"), solvable=True)
if os.geteuid() != 0:  # root writes into a mode-0555 directory (the /proc and /sys rows stop it)
    def read_only_dir(d):
        os.makedirs(os.path.join(d, "ro"))
        os.chmod(os.path.join(d, "ro"), 0o555)
    row("maps_read_only_dir", MAPS + ["ro/m.fits"], 2, ["--maps", "cannot create a file in ro"],
        check=not_made("s.json"), fixture=read_only_dir, solvable=True)
# A device that is full: /dev/full is a stream (written when the maps are done), and a regular
# file on a full file system is made by `ulimit -f` (the maps are 17 MB, the limit 1 MB).
row("maps_dev_full", MAPS + ["/dev/full"], 2, ["/dev/full", "No space left on device"],
    check=not_made("s.json"), solvable=True)
row("maps_file_system_full", MAPS + ["m.fits"], 2, ["m.fits", "cannot write the pixels of AZ",
                                                     "File too large"],
    check=all_of(not_made("m.fits"), not_made("s.json"), only()), solvable=True,
    limit_file_kb=1024)
for opt in ("--json", "--wcs", "--write-fits", "--overlay"):
    row("solve_%s_file_system_full" % opt[2:].replace("-", "_"), SOLVED + [opt, "o.out"], 2,
        ["o.out"], check=all_of(not_made("o.out"), only()), solvable=True, limit_file_kb=4)

def batch_line_has_hex(d):
    with open(os.path.join(d, "o", "results.jsonl"), "rb") as f:
        lines = f.read().splitlines()
    return len(lines) == 1 and json.loads(lines[0])["image_bytes_hex"].endswith("636166e92e66697473")


row("batch_non_utf8_name", ["batch", os.fsdecode(b"caf\xe9.fits"), "--out", "o", "--quiet"],
    (0, 1), [],
    check=batch_line_has_hex, fixture=latin1_frame)

# ---------------------------------------------------------------------------------------------

def simulated_frame(skyreg, cache):
    """A small solvable frame (one 35 mm camera, 1200 x 900 px), simulated once per run."""
    frame = os.path.join(cache, "sim", "frame.fits")
    if os.path.exists(frame):
        return frame
    os.makedirs(cache, exist_ok=True)
    rig = {
        "site": {"lon_deg": 10.0, "lat_deg": 47.0, "height_m": 800.0},
        "time": SOLVE_TIME,
        "mount": {"az_deg": 200.0, "el_deg": 60.0, "roll_deg": 5.0},
        "cameras": [{"name": "frame", "width": 1200, "height": 900, "focal_mm": 35.0,
                     "pixel_um": 13.5}],
        "simulation": {"seed": 15, "image": {"psf": "gaussian", "fwhm_px": 1.8,
                                             "zero_point_mag": 14.5, "exposure_s": 5.0}},
    }
    rig_path = os.path.join(cache, "sim_rig.json")
    with open(rig_path, "w") as f:
        json.dump(rig, f)
    out = os.path.join(cache, "sim")
    result = subprocess.run([skyreg, "simulate", "--rig", rig_path, "--out", out],
                            capture_output=True, text=True, timeout=300)
    if result.returncode != 0 or not os.path.exists(frame):
        raise RuntimeError("cannot simulate the solvable frame: " + result.stdout + result.stderr)
    return frame


def sanitized(skyreg):
    """True when the program is built with ASan (make asan): it links libasan."""
    out = subprocess.run(["ldd", skyreg], capture_output=True, text=True).stdout
    return "libasan" in out


def run_row(skyreg, r, cache):
    with tempfile.TemporaryDirectory(prefix="skyreg-bad-input-") as d:
        if r["fixture"]:
            r["fixture"](d)
        if r["solvable"]:
            shutil.copy(simulated_frame(skyreg, cache), os.path.join(d, "frame.fits"))
        env = dict(os.environ)
        env.setdefault("SKYREG_CACHE_DIR", os.path.join(cache, "catalog-cache"))
        limit = r["limit_as_mb"] if r["limit_as_mb"] and not sanitized(skyreg) else None

        def set_limit():
            if limit:
                resource.setrlimit(resource.RLIMIT_AS, (limit << 20, limit << 20))
            if r["limit_file_kb"]:
                signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
                resource.setrlimit(resource.RLIMIT_FSIZE, (r["limit_file_kb"] << 10,) * 2)
        try:
            result = subprocess.run([skyreg] + r["args"], cwd=d, capture_output=True, text=True,
                                    timeout=120, env=env, preexec_fn=set_limit)
        except subprocess.TimeoutExpired:
            return ["timed out after 120 s"]
        message = result.stdout + result.stderr
        problems = []
        codes = r["code"] if isinstance(r["code"], tuple) else (r["code"],)
        if result.returncode not in codes:
            problems.append("exit %d, expected %s" % (result.returncode, codes))
        for w in r["words"]:
            if w.lower() not in message.lower():
                problems.append("message lacks %r" % w)
        for w in r["absent"] + FORBIDDEN:
            if w.lower() in message.lower():
                problems.append("message contains %r" % w)
        if r["check"] and not r["check"](d):
            problems.append("file-system check failed: " + " ".join(sorted(os.listdir(d))))
        if problems:
            problems.append("command: skyreg " + " ".join(repr(a) for a in r["args"]))
            problems.append("output: " + message.strip()[:2000])
        return problems


def main(argv):
    if "--list" in argv:
        print(";".join(r["name"] for r in ROWS))
        return 0
    skyreg = os.path.abspath(argv[1])
    if "--setup" in argv:  # CTest fixture: simulate the solvable frame once, before the rows
        cache = os.environ.get("SKYREG_BAD_INPUT_CACHE",
                               os.path.join(os.path.dirname(skyreg), "bad_input_cache"))
        print("solvable frame:", simulated_frame(skyreg, cache))
        return 0
    wanted = argv[argv.index("--row") + 1] if "--row" in argv else None
    cache = os.environ.get("SKYREG_BAD_INPUT_CACHE",
                           os.path.join(os.path.dirname(skyreg), "bad_input_cache"))
    failed = 0
    selected = [r for r in ROWS if wanted is None or r["name"] == wanted]
    if not selected:
        print("no row named", wanted)
        return 1
    for r in selected:
        problems = run_row(skyreg, r, cache)
        if r["xfail"]:
            print(("xfail " if problems else "XPASS (remove the xfail mark) ") + r["name"] +
                  ": " + r["xfail"])
            problems = []
        else:
            print(("FAIL " if problems else "ok   ") + r["name"])
        for p in problems:
            print("     " + p)
        failed += bool(problems)
    print("%d of %d rows pass" % (len(selected) - failed, len(selected)))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
