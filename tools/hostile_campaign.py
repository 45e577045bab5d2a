#!/usr/bin/python3
"""The hostile campaign of issue 25, re-measured: every class of the issue, generated and seeded.

Each case runs `skyreg` (or the Python package) on a hostile input in a fresh directory and is
classified, from the first that applies:
  crash            a signal, a sanitizer report, std::terminate / bad_alloc in the output
  hang             not finished within the case's timeout (60 s unless the case says; times
                   --timeout-scale)
  memory blow-up   peak RSS of the process (wait4's ru_maxrss) over --rss-cap-mb (1536)
  overwritten or escaped file
                   an input of the case changed, or a file appeared outside the case's
                   working directory (a parent directory, an absolute path the case names)
  wrong answer     the output disagrees with independent truth (the simulator's attitude, a
                   JSON document that does not parse, a log that lost its lines)
  wrong exit code  not one of the codes docs/limits.md (and the bad-input table) says
  unclear message  the message lacks the words it must carry (the file, the field, the limit)
  ok
The expectations are what docs/limits.md says each class must do (the tables "Resource limits"
and "Files and silently wrong answers"). Fixtures are written here by numpy / astropy /
eval/fuzz/compressed_fits.py, never by skyreg; the solvable frame is simulated once by
`skyreg simulate` (its truth file is the reference for attitudes).

  /usr/bin/python3 tools/hostile_campaign.py build/skyreg [--seed 25] [--quick] [--only CLASS]
                                             [--list] [--verbose] [--rss-cap-mb 1536]
                                             [--timeout-scale 1.0]
Prints one line per case that is not ok, then the counts per issue section and class.
--quick runs every 12th case (about 40, under a minute). Exit 0 when every case is ok.
Not part of the CI suite (a full run takes minutes).
"""
import hashlib
import json
import math
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
from astropy.io import fits

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "eval", "fuzz"))
import compressed_fits as CF  # noqa: E402
from bad_input_test import sanitized, several, simulated_frame  # noqa: E402

PY = "/usr/bin/python3"
CASES = []
CLASSES = ["crash", "hang", "memory blow-up", "overwritten or escaped file", "wrong answer",
           "wrong exit code", "unclear message", "ok"]
CRASH_WORDS = ["AddressSanitizer", "LeakSanitizer", "runtime error:", "terminate called",
               "std::bad_alloc", "Segmentation fault", "core dumped"]
TIME = "2021-03-15T21:30:00Z"


def case(section, cls, name, argv=None, shell=None, fixture=None, codes=(0,), words=(),
         check=None, limit_as_mb=None, timeout=60, env=None, outside=(), solvable=False,
         mutable=()):
    """argv: the command ("SKYREG" is the program); shell: a /bin/sh command ($SKYREG); check:
    f(workdir, output) -> None or (class, why); outside: absolute paths that must not appear;
    mutable: fixture files the case may change."""
    CASES.append(dict(section=section, cls=cls, name=name, argv=argv, shell=shell,
                      fixture=fixture, codes=tuple(codes), words=list(words), check=check,
                      limit_as_mb=limit_as_mb, timeout=timeout, env=env or {},
                      outside=list(outside), solvable=solvable, mutable=set(mutable)))


# ---------------------------------------------------------------------------------------------
# Fixture helpers.

def write(name, data):
    def make(d):
        mode = "wb" if isinstance(data, bytes) else "w"
        with open(os.path.join(d, name), mode) as f:
            f.write(data)
    return make


def link(target, name, hard=False):
    def make(d):
        (os.link if hard else os.symlink)(os.path.join(d, target) if hard else target,
                                          os.path.join(d, name))
    return make


def noise_fits(name="img.fits", w=64, h=48, seed=1, header=None):
    def make(d):
        data = np.random.default_rng(seed).normal(1000, 10, (h, w)).astype(np.float32)
        fits.PrimaryHDU(data, header=header).writeto(os.path.join(d, name))
    return make


def rig_doc(cameras, exposures=None, image=None):
    doc = {"site": {"lon_deg": 10.0, "lat_deg": 47.0, "height_m": 800.0},
           "cameras": [dict({"name": n, "width": 64, "height": 48, "focal_mm": 35.0,
                             "pixel_um": 5.0}, **extra) for n, extra in cameras]}
    if exposures:
        doc["exposures"] = [{"name": e, "time": TIME, "mount": {"az_deg": 200.0, "el_deg": 60.0}}
                            for e in exposures]
    else:
        doc["time"] = TIME
        doc["mount"] = {"az_deg": 200.0, "el_deg": 60.0}
    if image:
        doc["cameras"][0]["image"] = image
    return doc


def rig(name, doc):
    return write(name, doc if isinstance(doc, str) else json.dumps(doc))


# ---------------------------------------------------------------------------------------------
# Checks.

def truth_attitude(frame):
    t = json.load(open(frame.replace(".fits", ".truth.json")))
    return t["attitude"]["boresight"]


def angle_deg(lon1, lat1, lon2, lat2):
    l1, b1, l2, b2 = map(math.radians, (lon1, lat1, lon2, lat2))
    c = math.sin(b1) * math.sin(b2) + math.cos(b1) * math.cos(b2) * math.cos(l1 - l2)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def attitude_close(json_name, tol_deg, truth, allow_unsolved=False):
    """The solve's boresight az/el within tol_deg of the simulator's truth (a 'solved' result
    farther away is a silently wrong answer)."""
    def check(d, out):
        path = os.path.join(d, json_name)
        if not os.path.exists(path):
            return None if allow_unsolved else ("wrong answer", "no %s written" % json_name)
        try:
            j = json.load(open(path))
        except ValueError as e:
            return ("wrong answer", "%s does not parse: %s" % (json_name, e))
        if not j.get("solved"):
            return None if allow_unsolved else ("wrong answer", "not solved: %s" % j.get("reason"))
        a = j["attitude"]
        # az/el when the solve knows the site and time, else the sky frame's RA/Dec.
        lon, lat = ("az_deg", "el_deg") if "az_deg" in a and "el_deg" in a else ("ra_deg", "dec_deg")
        if lon not in a or lat not in a:
            return ("wrong answer", "solved, but the attitude has neither az/el nor RA/Dec")
        sep = angle_deg(a[lon], a[lat], truth[lon], truth[lat])
        if sep > tol_deg:
            return ("wrong answer", "solved %.4f deg from the truth's %s/%s (tolerance %g)"
                    % (sep, lon[:-4], lat[:-4], tol_deg))
        return None
    return check


def json_parses(*names):
    def check(d, out):
        for n in names:
            p = os.path.join(d, n)
            if os.path.exists(p):
                try:
                    with open(p, "rb") as f:
                        data = f.read()
                    for line in (data.splitlines() if n.endswith(".jsonl") else [data]):
                        json.loads(line)
                except ValueError as e:
                    return ("wrong answer", "%s is not valid JSON: %s" % (n, e))
        return None
    return check


def lines_in(path, count):
    def check(d, out):
        p = os.path.join(d, path)
        n = len(open(p, "rb").read().splitlines()) if os.path.exists(p) else 0
        return None if n == count else ("wrong answer", "%s has %d lines, expected %d" % (path, n, count))
    return check


def all_checks(*checks):
    def check(d, out):
        for c in checks:
            r = c(d, out)
            if r:
                return r
        return None
    return check


def short_message(limit=3000):
    def check(d, out):
        return None if len(out) < limit else ("unclear message", "message of %d characters" % len(out))
    return check


# ---------------------------------------------------------------------------------------------
# Section 1: crashes and hangs.

def section1(rng, frame):
    # Tile-compressed FITS: every compression cfitsio offers, damaged in every way, with and
    # without an address-space cap (a capped run hides a buffer that grows forever).
    files = []
    for ct in ("RICE_1", "GZIP_1", "GZIP_2", "HCOMPRESS_1", "PLIO_1"):
        dtypes = [np.int16] + ([np.float32] if ct != "PLIO_1" else []) + \
                 ([np.uint8] if ct in ("RICE_1", "GZIP_1") else [])
        for dt in dtypes:
            files.append((ct, np.dtype(dt).name, CF.compressed(CF.frame(dt), ct)))
    files.append(("NOCOMPRESS", "int16", CF.nocompress(CF.frame())))
    files.append(("BZIP2_1", "int16", CF.set_card(CF.compressed(CF.frame(), "GZIP_1"), "ZCMPTYPE",
                                                  "'BZIP2_1 '")))
    refused = {"HCOMPRESS_1", "PLIO_1", "BZIP2_1"}
    for ct, dt, data in files:
        variants = [("intact", data)]
        for how in ("garbage", "cut", "zeros", "header_byte"):
            try:
                variants.append((how, CF.corrupt_first_tile(data, how)))
            except (AssertionError, ValueError, KeyError):
                pass
        for k in range(3):  # seeded byte flips in the tile heap
            b = bytearray(data)
            _, heap_at = CF._table_layout(data)
            for _ in range(1 + k * 3):
                i = rng.randrange(heap_at, len(b))
                b[i] ^= 1 << rng.randrange(8)
            variants.append(("flips%d" % (1 + k * 3), bytes(b)))
        for how, blob in variants:
            if ct in refused:
                codes, words = (2,), ["c.fits", ct]
            elif how == "intact":
                codes, words = (0, 1), []
            elif ct.startswith("GZIP") and how in ("garbage", "cut", "header_byte"):
                codes, words = (2,), ["c.fits"]   # a GZIP tile is inflated and checked first
            else:
                codes, words = (0, 1, 2), []      # Rice/zeros/flips may still decode
            for cap in (None, 1024):
                case(1, "compressed FITS", "%s_%s_%s%s" % (ct, dt, how, "_as1g" if cap else ""),
                     ["SKYREG", "detect", "c.fits", "--json", "-"], fixture=write("c.fits", blob),
                     codes=codes, words=words, limit_as_mb=cap)
            if how in ("garbage", "header_byte", "intact"):
                code = ("import skyreg\ntry:\n    skyreg.read_image('c.fits')\nexcept skyreg.InputError"
                        " as e:\n    print('InputError', e)\n")
                case(1, "compressed FITS (Python)", "py_%s_%s_%s" % (ct, dt, how),
                     [PY, "-c", code], fixture=write("c.fits", blob), codes=(0,),
                     words=["InputError"] if ct in refused else [])

    # JSON nested deep in a rig, a registration and a batch manifest line.
    for depth in (65, 100, 1000, 100000, 1000000):
        for shape in ("array", "object"):
            deep = ("[" * depth + "]" * depth) if shape == "array" else ('{"a":' * depth + "1" + "}" * depth)
            tag = "%s_%d" % (shape, depth)
            case(1, "deep JSON", "rig_" + tag, ["SKYREG", "register", "r.json", "--out", "o"],
                 fixture=rig("r.json", '{"site": {"lon_deg": 1, "lat_deg": 2, "height_m": 3}, '
                                       '"simulation": %s}' % deep),
                 codes=(2,), words=["r.json", "nested deeper than 64"], check=short_message())
            case(1, "deep JSON", "registration_" + tag,
                 ["SKYREG", "stack", "r.json", "--out", "s.fits", "--registration", "reg.json"],
                 fixture=several(rig("r.json", rig_doc([("cam", {})], image="img.fits")),
                                 noise_fits(), write("reg.json", '{"format": %s}' % deep)),
                 codes=(2,), words=["reg.json", "nested deeper than 64"], check=short_message())
            case(1, "deep JSON", "manifest_" + tag, ["SKYREG", "batch", "m.txt", "--out", "o"],
                 fixture=write("m.txt", '{"image": "a.fits", "hints": %s}\n' % deep),
                 codes=(2,), words=["m.txt:1", "nested deeper than 64"], check=short_message())

    # --threads / --jobs far beyond the machine, under an address-space limit.
    for n in (257, 5000, 100000, 2147483647):
        case(1, "threads", "detect_threads_%d" % n,
             ["SKYREG", "detect", "img.fits", "--threads", str(n), "--json", "-"],
             fixture=noise_fits(), codes=(0, 1), words=['"stars"'], limit_as_mb=1024)
    for jobs, threads in ((1000, 1), (100000, 5000), (2147483647, 2147483647)):
        case(1, "threads", "batch_jobs_%d_threads_%d" % (jobs, threads),
             ["SKYREG", "batch", "img.fits", "--jobs", str(jobs), "--threads", str(threads),
              "--out", "o"], fixture=noise_fits(), codes=(0, 1), limit_as_mb=1024)
    case(1, "threads", "batch_solvable_threads_5000",
         ["SKYREG", "batch", "frame.fits", "--threads", "5000", "--out", "o", "--quiet"],
         solvable=True, codes=(0,), limit_as_mb=2048)
    for n in ("2147483648", "99999999999999999999"):
        case(1, "threads", "detect_threads_" + n, ["SKYREG", "detect", "img.fits", "--threads", n],
             fixture=noise_fits(), codes=(2,), words=["--threads"])

    # Python arrays with a dimension of 2^32 or more, or more pixels than the limit: zero strides,
    # so the array costs no memory; refused before any element is read.
    shapes = [(1, 2 ** 32), (2 ** 32, 1), (2 ** 32 + 7, 1), (1, 2 ** 33), (2 ** 16 + 1, 2 ** 16 + 1),
              (2 ** 14 + 1, 2 ** 14), (3, 2 ** 31), (2 ** 28 + 1, 1)]
    for shape in shapes:
        for dtype, extra in (("uint16", ()), ("float32", ()), ("uint8", (3,)), ("float64", ())):
            full = tuple(shape) + extra
            code = ("import numpy as np, skyreg\nfrom numpy.lib.stride_tricks import as_strided\n"
                    "a = as_strided(np.zeros(1, dtype=np.%s), shape=%r, strides=%r)\n"
                    "try:\n    skyreg.image_from_array(a)\n    print('accepted')\n"
                    "except skyreg.InputError as e:\n    print('InputError', e)\n"
                    % (dtype, full, (0,) * len(full)))
            case(1, "Python arrays", "array_%s_%s" % ("x".join(map(str, full)), dtype),
                 [PY, "-c", code], codes=(0,), words=["InputError", "limit of 268435456"])

    # Rig intrinsics far outside a real camera's: refused when the rig is read.
    bad = [("cx_px", 1e9), ("cx_px", -1e9), ("cx_px", 64 * 3), ("cx_px", 1e300), ("cy_px", -1e6),
           ("cy_px", 48 * 3), ("cy_px", -1e300), ("focal_mm", 1e300), ("focal_mm", 1e-12),
           ("focal_mm", -35), ("distortion", {"k1": 1e12}), ("distortion", {"k2": -1e5}),
           ("distortion", {"p1": 5e3}), ("width", 2 ** 21), ("height", 0), ("pixel_um", 1e-300)]
    for key, value in bad:
        case(1, "rig intrinsics", "rig_%s_%s" % (key, json.dumps(value).replace(" ", "")),
             ["SKYREG", "register", "r.json", "--out", "o"],
             fixture=rig("r.json", rig_doc([("cam", {key: value})])), codes=(2,), words=["r.json"])

    # register of many cameras that see the same stars: near-linear (docs/limits.md: 500 cameras
    # 4.4 s for the joint fit); here the whole command, with simulated views of one sky.
    for n in (64, 128):
        case(1, "register many cameras", "register_%d_cameras" % n,
             shell="$SKYREG simulate --rig r.json --out sim >/dev/null && "
                   "$SKYREG register sim/rig.json --out o --quiet",
             fixture=rig("r.json", many_camera_rig(n)), codes=(0,), timeout=240)


def many_camera_rig(n):
    cams = []
    for i in range(n):
        cams.append({"name": "c%03d" % i, "width": 320, "height": 240, "focal_mm": 16.0,
                     "pixel_um": 9.0, "mount_offset_deg": [(i % 8) * 1.0, (i // 8) * 0.5, 0.0]})
    return {"site": {"lon_deg": 10.0, "lat_deg": 47.0, "height_m": 800.0}, "time": TIME,
            "mount": {"az_deg": 200.0, "el_deg": 55.0}, "cameras": cams,
            "simulation": {"seed": 3, "image": {"psf": "gaussian", "fwhm_px": 1.8,
                                                "zero_point_mag": 14.5, "exposure_s": 5.0}}}


# ---------------------------------------------------------------------------------------------
# Section 2: files.

def section2(rng, frame):
    solve = ["SKYREG", "solve", "frame.fits", "--quiet"]
    for opt in ("--json", "--wcs", "--write-fits", "--overlay", "--maps"):
        for how, fixture, target in (("same name", None, "frame.fits"),
                                     ("symlink", link("frame.fits", "l.fits"), "l.fits"),
                                     ("hard link", link("frame.fits", "h.fits", hard=True), "h.fits"),
                                     ("link chain", several(link("frame.fits", "l1"), link("l1", "l2")), "l2"),
                                     ("dot path", None, "./sub/../frame.fits")):
            fx = several(fixture, lambda d: os.makedirs(os.path.join(d, "sub"))) if fixture else \
                (lambda d: os.makedirs(os.path.join(d, "sub")))
            case(2, "output onto input", "solve_%s_%s" % (opt[2:], how.replace(" ", "_")),
                 solve + [opt, target], fixture=fx, solvable=True, codes=(2,),
                 words=[opt, "same file as the image"])
        case(2, "output onto input", "solve_%s_onto_json" % opt[2:],
             solve + ["--json", "o.out", opt, "o.out"] if opt != "--json" else solve + ["--json", "o.out", "--wcs", "o.out"],
             solvable=True, codes=(2,), words=["two outputs"])
    for opt in ("--json", "--overlay"):
        for target, fixture in (("img.fits", noise_fits()),
                                ("l.fits", several(noise_fits(), link("img.fits", "l.fits")))):
            case(2, "output onto input", "detect_%s_%s" % (opt[2:], target),
                 ["SKYREG", "detect", "img.fits", opt, target], fixture=fixture, codes=(2,),
                 words=["same file as the image"])
    case(2, "output onto input", "stack_onto_rig", ["SKYREG", "stack", "r.json", "--out", "r.json"],
         fixture=several(noise_fits(), rig("r.json", rig_doc([("cam", {})], image="img.fits"))),
         codes=(2,), words=["--out", "same file as the rig file"])
    case(2, "output onto input", "stack_onto_image", ["SKYREG", "stack", "r.json", "--out", "img.fits"],
         fixture=several(noise_fits(), rig("r.json", rig_doc([("cam", {})], image="img.fits"))),
         codes=(2,), words=["--out", "same file as the image"])
    case(2, "output onto input", "stack_onto_image_link", ["SKYREG", "stack", "r.json", "--out", "l.fits"],
         fixture=several(noise_fits(), link("img.fits", "l.fits"),
                         rig("r.json", rig_doc([("cam", {})], image="img.fits"))),
         codes=(2,), words=["--out", "same file as the image"])
    catalogue = "name,ra_deg,dec_deg,mag\n" + "".join(
        "s%d,%.4f,%.4f,%.2f\n" % (i, rng.uniform(0, 360), rng.uniform(-89, 89), rng.uniform(0, 6))
        for i in range(60))
    for target, fixture in (("cat.csv", write("cat.csv", catalogue)),
                            ("l.csv", several(write("cat.csv", catalogue), link("cat.csv", "l.csv")))):
        case(2, "output onto input", "index_build_onto_" + target,
             ["SKYREG", "index", "build", "--catalog", "cat.csv", "--out", target], fixture=fixture,
             codes=(2,), words=["--out", "same file as the --catalog"])

    # Streams are written as streams: appended to, never replaced.
    for dest in ("/dev/stdout", "/dev/fd/1", "/proc/self/fd/1"):
        for cmd in ("detect img.fits --json", "solve frame.fits --quiet --json"):
            case(2, "streams", "%s_%s_append" % (cmd.split()[0], dest.replace("/", "_")),
                 shell="$SKYREG %s %s >> log" % (cmd, dest),
                 fixture=several(noise_fits(), write("log", "first line\n")), solvable=True,
                 codes=(0, 1), mutable=["log"], check=log_kept("log", "first line\n", '"'))
    case(2, "streams", "detect_json_dev_stderr_append", shell="$SKYREG detect img.fits --json /dev/stderr 2>> log",
         fixture=several(noise_fits(), write("log", "first line\n")), codes=(0, 1), mutable=["log"],
         check=log_kept("log", "first line\n", '"'))
    case(2, "streams", "detect_json_dev_null", ["SKYREG", "detect", "img.fits", "--json", "/dev/null"],
         fixture=noise_fits(), codes=(0, 1),
         check=lambda d, out: None if not os.path.isfile("/dev/null") else ("overwritten or escaped file", "/dev/null replaced"))

    # Rig camera and exposure names become file names: checked when the rig is read.
    tag = "%d-%d" % (os.getpid(), rng.randrange(10 ** 6))
    abs_escape = "/tmp/skyreg-campaign-escape-" + tag
    names = ["../../x", "../x", abs_escape, ".hidden", "-x", "a b", "caf\u00e9", "a/b", "", "x" * 300, "a\\b",
             "con:"]
    for i, name in enumerate(names):
        for cmd in (["register", "r.json", "--out", "o"], ["stack", "r.json", "--out", "s.fits"]):
            case(2, "rig names", "%s_camera_name_%d" % (cmd[0], i), ["SKYREG"] + cmd,
                 fixture=several(noise_fits(), rig("r.json", rig_doc([(name, {}), ("b", {})], image="img.fits"))),
                 codes=(2,), words=["r.json"], outside=[abs_escape, abs_escape + ".png"])
    for cams, exps in ((["a_b", "a"], ["c", "b_c"]), (["a", "a"], None), (["x"], ["e", "e"])):
        case(2, "rig names", "register_collide_%s_%s" % ("+".join(cams), "+".join(exps or [])),
             ["SKYREG", "register", "r.json", "--out", "o"],
             fixture=rig("r.json", rig_doc([(c, {}) for c in cams], exposures=exps)), codes=(2,),
             words=["r.json"])

    # Two batch runs on one --out: the second resumes (no duplicated line); a cut last line is
    # removed with a warning; two concurrent writers: one is refused.
    out = "$SKYREG batch frame.fits --out o --quiet"
    case(2, "batch runs", "batch_twice", shell="%s; %s" % (out, out), solvable=True, codes=(0,),
         check=all_checks(lines_in("o/results.jsonl", 1), json_parses("o/results.jsonl")))
    case(2, "batch runs", "batch_three_times", shell="%s; %s; %s" % (out, out, out), solvable=True,
         codes=(0,), check=lines_in("o/results.jsonl", 1))
    case(2, "batch runs", "batch_after_cut_line",
         shell="%s && printf '{\"image\": \"frame.fits\", \"solv' >> o/results.jsonl && %s" % (out, out),
         solvable=True, codes=(0,), check=all_checks(lines_in("o/results.jsonl", 1), json_parses("o/results.jsonl")))
    case(2, "batch runs", "batch_concurrent", shell="(%s & %s & wait) ; %s" % (out, out, out), solvable=True,
         codes=(0, 2), check=all_checks(lines_in("o/results.jsonl", 1), json_parses("o/results.jsonl")))

    # Names that are not UTF-8: every JSON writer still writes valid JSON.
    for raw in (b"caf\xe9.fits", b"\xff\xfe.fits", b"a\x80b.fits"):
        name = os.fsdecode(raw)
        copy = (lambda n: lambda d: shutil.copy(os.path.join(d, "frame.fits"), os.path.join(d, n)))(name)
        case(2, "non-UTF-8 names", "solve_json_%s" % raw.hex(),
             ["SKYREG", "solve", name, "--quiet", "--json", "s.json"], fixture=copy, solvable=True,
             codes=(0,), check=json_parses("s.json"))
        case(2, "non-UTF-8 names", "batch_twice_%s" % raw.hex(),
             shell="$SKYREG batch '%s' --out o --quiet; $SKYREG batch '%s' --out o --quiet" % (name, name),
             fixture=copy, solvable=True, codes=(0,),
             check=all_checks(lines_in("o/results.jsonl", 1), json_parses("o/results.jsonl")))
        case(2, "non-UTF-8 names", "detect_json_%s" % raw.hex(), ["SKYREG", "detect", name, "--json", "d.json"],
             fixture=copy, solvable=True, codes=(0, 1), check=json_parses("d.json"))


def log_kept(name, first, marker):
    def check(d, out):
        text = open(os.path.join(d, name), errors="replace").read()
        if not text.startswith(first):
            return ("overwritten or escaped file", "%s lost its first line (replaced, not appended)" % name)
        if marker not in text[len(first):]:
            return ("wrong answer", "nothing was appended to %s" % name)
        return None
    return check


# ---------------------------------------------------------------------------------------------
# Section 3: silently wrong answers.

def section3(rng, frame, cache):
    truth = truth_attitude(frame)
    # 20": an undamaged solve of this frame is 2.5" from the truth; the damaged cache
    # put the attitude 103" off, and 37 s of TAI-UTC is 0.15 deg of the sky's turn.
    exact = attitude_close("s.json", 20 / 3600, truth)
    solved = attitude_close("s.json", 0.02, truth)

    # A damaged catalogue cache: bytes flipped in a private copy; the solve must still be right.
    cat_cache = os.path.join(cache, "catalog-cache")
    cache_file = next(f for f in sorted(os.listdir(cat_cache)) if f.startswith("catalog-"))
    size = os.path.getsize(os.path.join(cat_cache, cache_file))
    for k in range(12):
        flips = [(rng.randrange(4096, size), 1 << rng.randrange(8)) for _ in range(1 + k)]
        def damaged(d, flips=flips):
            c = os.path.join(d, "cache")
            os.makedirs(c)
            shutil.copy(os.path.join(cat_cache, cache_file), c)  # no stamp: the body is checked
            b = bytearray(open(os.path.join(c, cache_file), "rb").read())
            for i, bit in flips:
                b[i] ^= bit
            open(os.path.join(c, cache_file), "wb").write(b)
        case(3, "damaged cache", "catalog_cache_%d_flips" % (1 + k),
             ["SKYREG", "solve", "frame.fits", "--quiet", "--json", "s.json"], fixture=damaged,
             solvable=True, env={"SKYREG_CACHE_DIR": "cache"}, codes=(0,), check=exact, mutable=["cache"])

    # TIMESYS: the same instant written on other scales (astropy.time gives the other scale's
    # reading); the solve's az/el must equal the UTC frame's (37 s of TAI-UTC is 0.15 deg).
    from astropy.time import Time
    t = Time(TIME.rstrip("Z"), scale="utc")
    for scale, reading in (("UTC", t.utc.isot), ("TAI", t.tai.isot), ("TT", t.tt.isot),
                           ("GPS", (t.tai - 19 * __import__("astropy.units", fromlist=["s"]).s).tai.isot)):
        def retimed(d, scale=scale, reading=reading):
            with fits.open(os.path.join(d, "frame.fits"), mode="update") as h:
                h[0].header["DATE-OBS"] = reading
                h[0].header["TIMESYS"] = scale
        case(3, "TIMESYS", "timesys_" + scale, ["SKYREG", "solve", "frame.fits", "--quiet", "--json", "s.json"],
             fixture=retimed, solvable=True, codes=(0,), check=exact, mutable=["frame.fits"])
    for scale in ("XYZ", "tcb"):
        def odd(d, scale=scale):
            with fits.open(os.path.join(d, "frame.fits"), mode="update") as h:
                h[0].header["TIMESYS"] = scale
        case(3, "TIMESYS", "timesys_unknown_" + scale, ["SKYREG", "solve", "frame.fits", "--json", "s.json"],
             fixture=odd, solvable=True, codes=(0, 1), words=["TIMESYS"], mutable=["frame.fits"],
             check=attitude_close("s.json", 20 / 3600, truth, allow_unsolved=True))

    # Hot and blank pixels: solved right or "not solved", never solved wrong.
    for kind, fraction in (("hot", 0.0005), ("hot", 0.001), ("hot", 0.003), ("nan", 0.05), ("nan", 0.1),
                           ("nan", 0.3), ("nan", 0.5), ("inf", 0.01)):
        for seed in range(2):
            def spoil(d, kind=kind, fraction=fraction, seed=seed):
                p = os.path.join(d, "frame.fits")
                data = fits.getdata(p).astype(np.float32)
                r = np.random.default_rng(1000 + seed)
                mask = r.random(data.shape) < fraction
                data[mask] = {"hot": data.max(), "nan": np.nan, "inf": np.inf}[kind]
                fits.PrimaryHDU(data, header=fits.getheader(p)).writeto(p, overwrite=True)
            must_solve = kind == "hot" and fraction <= 0.001
            case(3, "hot and blank pixels", "%s_%g_seed%d" % (kind, fraction, seed),
                 ["SKYREG", "solve", "frame.fits", "--quiet", "--json", "s.json"], fixture=spoil,
                 solvable=True, codes=(0,) if must_solve else (0, 1), mutable=["frame.fits"],
                 check=attitude_close("s.json", 0.02, truth, allow_unsolved=not must_solve))

    # A cache directory that cannot be written (under a regular file, which stops root too).
    for mode in ([], ["--blind"]):
        case(3, "read-only cache", "cache_unwritable" + ("_blind" if mode else ""),
             ["SKYREG", "solve", "frame.fits", "--quiet", "--json", "s.json"] + mode,
             fixture=write("plainfile", "x"), solvable=True, env={"SKYREG_CACHE_DIR": "plainfile/cache"},
             codes=(0,), check=solved, timeout=300)

    # Loose numbers: refused by every command, naming the flag.
    floats = ["inf", "-inf", "nan", "1e400", "-1e400", "0x1p3", "1e5junk", "", "1,5", "0x10", "++5", "5e", "5..", "1e-400x"]
    counts = ["-1", "1e3", "0x10", "99999999999999999999", "1.5", "inf", "", "- 1", "4294967297"]
    for flag, values, argv in (("--focal-mm", floats, ["solve", "img.fits"]),
                               ("--pointing-tol-deg", floats[:8], ["solve", "img.fits"]),
                               ("--threshold", floats[:8], ["detect", "img.fits"]),
                               ("--clip-sigma", floats[:6], ["stack", "r.json", "--out", "s.fits"]),
                               ("--threads", counts, ["detect", "img.fits"]),
                               ("--max-stars", counts[:6], ["detect", "img.fits"]),
                               ("--jobs", counts[:6], ["batch", "img.fits", "--out", "o"]),
                               ("--max-observed-stars", counts[:5], ["solve", "img.fits"])):
        for v in values:
            case(3, "loose numbers", "%s_%s_%r" % (argv[0], flag[2:], v), ["SKYREG"] + argv + [flag, v],
                 fixture=several(noise_fits(), rig("r.json", rig_doc([("cam", {})], image="img.fits"))),
                 codes=(2,), words=[flag])


# ---------------------------------------------------------------------------------------------
# The runner.

def snapshot(d):
    out = {}
    for root, dirs, files in os.walk(d):
        for f in files:
            p = os.path.join(root, f)
            if os.path.islink(p) or not os.path.isfile(p):
                continue
            with open(p, "rb") as fh:
                out[os.path.relpath(p, d)] = hashlib.sha256(fh.read()).hexdigest()
    return out


def run_case(c, skyreg, frame, cache, rss_cap_kb, sanitized_build, timeout_scale=1.0):
    timeout = c["timeout"] * timeout_scale
    root = tempfile.mkdtemp(prefix="skyreg-campaign-")
    try:
        w = os.path.join(root, "a", "b", "w")  # "../../x" from w/o lands in root/a: watched
        os.makedirs(w)
        if c["solvable"]:
            shutil.copy(frame, os.path.join(w, "frame.fits"))
        if c["fixture"]:
            c["fixture"](w)
        before = snapshot(w)
        outside_before = set(os.listdir(root)) | set(os.listdir(os.path.join(root, "a")))
        env = dict(os.environ)
        env.setdefault("SKYREG_CACHE_DIR", os.path.join(cache, "catalog-cache"))
        env.update(c["env"])
        env["SKYREG"] = skyreg
        env["PYTHONPATH"] = os.path.join(os.path.dirname(skyreg), "python")
        limit = c["limit_as_mb"] if c["limit_as_mb"] and not sanitized_build else None

        def preexec():
            os.setsid()
            if limit:
                resource.setrlimit(resource.RLIMIT_AS, (limit << 20, limit << 20))
        argv = ["/bin/sh", "-c", c["shell"]] if c["shell"] else \
            [skyreg if a == "SKYREG" else a for a in c["argv"]]
        out_path = os.path.join(root, "output")
        with open(out_path, "wb") as out:
            t0 = time.time()
            p = subprocess.Popen(argv, cwd=w, stdout=out, stderr=subprocess.STDOUT, env=env,
                                 preexec_fn=preexec)
            status, usage, hung = None, None, False
            while True:
                pid, st, ru = os.wait4(p.pid, os.WNOHANG)
                if pid:
                    status, usage = st, ru
                    break
                if time.time() - t0 > timeout:
                    hung = True
                    os.killpg(p.pid, signal.SIGKILL)
                    _, status, usage = os.wait4(p.pid, 0)
                    break
                time.sleep(0.01)
            p.returncode = os.waitstatus_to_exitcode(status)
        seconds = time.time() - t0
        # A shell's children are waited for by the shell: RUSAGE_CHILDREN of the shell covers them.
        message = open(out_path, "rb").read().decode("utf-8", "replace")
        rss_kb = usage.ru_maxrss
        code = p.returncode
        result = dict(case=c, code=code, seconds=seconds, rss_kb=rss_kb, message=message)

        def verdict(cls, why):
            result.update(verdict=cls, why=why)
            return result
        if hung:
            return verdict("hang", "killed after %d s" % timeout)
        if code < 0 or any(wd.lower() in message.lower() for wd in CRASH_WORDS) or \
                (c["shell"] and code >= 128 + 1 and code < 128 + 32):
            return verdict("crash", "exit %d" % code)
        if rss_kb > rss_cap_kb:
            return verdict("memory blow-up", "peak RSS %d MB" % (rss_kb >> 10))
        after = snapshot(w)
        changed = [f for f, h in before.items()
                   if after.get(f) != h and f.split(os.sep)[0] not in c["mutable"]]
        if changed:
            return verdict("overwritten or escaped file", "input changed: %s" % changed)
        escaped = sorted((set(os.listdir(root)) | set(os.listdir(os.path.join(root, "a")))) - outside_before - {"output"})
        escaped += [x for x in c["outside"] if os.path.lexists(x)]
        for x in c["outside"]:
            if os.path.lexists(x):
                os.remove(x)
        if escaped:
            return verdict("overwritten or escaped file", "written outside the working directory: %s" % escaped)
        if c["check"]:
            r = c["check"](w, message)
            if r:
                return verdict(*r)
        if code not in c["codes"]:
            return verdict("wrong exit code", "exit %d, expected %s" % (code, "/".join(map(str, c["codes"]))))
        missing = [wd for wd in c["words"] if wd.lower() not in message.lower()]
        if missing:
            return verdict("unclear message", "lacks %s" % missing)
        return verdict("ok", "")
    finally:
        shutil.rmtree(root, ignore_errors=True)


def main(argv):
    args = argv[1:]
    if not args or args[0].startswith("-"):
        print(__doc__)
        return 2
    skyreg = os.path.abspath(args[0])
    seed = int(args[args.index("--seed") + 1]) if "--seed" in args else 25
    rss_cap_kb = (int(args[args.index("--rss-cap-mb") + 1]) if "--rss-cap-mb" in args else 1536) << 10
    only = args[args.index("--only") + 1] if "--only" in args else None
    timeout_scale = float(args[args.index("--timeout-scale") + 1]) if "--timeout-scale" in args else 1.0
    cache = os.path.join(os.path.dirname(skyreg), "campaign_cache")
    os.environ.setdefault("SKYREG_BAD_INPUT_CACHE", cache)
    frame = simulated_frame(skyreg, cache)
    os.makedirs(os.path.join(cache, "catalog-cache"), exist_ok=True)
    # Warm the catalogue cache once so that no case pays for (or races on) its first build.
    subprocess.run([skyreg, "solve", frame, "--quiet"], env=dict(os.environ, SKYREG_CACHE_DIR=os.path.join(
        cache, "catalog-cache")), capture_output=True, timeout=600)
    rng = random.Random(seed)
    section1(rng, frame)
    section2(rng, frame)
    section3(rng, frame, cache)
    cases = [c for c in CASES if only is None or only.lower() in c["cls"].lower()]
    if "--quick" in args:
        cases = cases[::12]
    if "--list" in args:
        for c in cases:
            print("%d  %-28s %s" % (c["section"], c["cls"], c["name"]))
        print("%d cases" % len(cases))
        return 0
    san = sanitized(skyreg)
    counts = {}
    t0 = time.time()
    for i, c in enumerate(cases):
        r = run_case(c, skyreg, frame, cache, rss_cap_kb, san, timeout_scale)
        key = (c["section"], c["cls"])
        counts.setdefault(key, {k: 0 for k in CLASSES})[r["verdict"]] += 1
        if r["verdict"] != "ok" or "--verbose" in args:
            print("%-14s %d %-24s %-44s %s (%.1f s, %d MB)%s" % (
                r["verdict"].upper() if r["verdict"] != "ok" else "ok", c["section"], c["cls"], c["name"],
                r["why"], r["seconds"], r["rss_kb"] >> 10,
                ("\n    " + r["message"].strip()[-400:].replace("\n", "\n    ")) if r["verdict"] != "ok" else ""))
            sys.stdout.flush()
    total = {k: 0 for k in CLASSES}
    print("\n| section | class of the issue | cases | " + " | ".join(CLASSES) + " |")
    print("|---|---|---|" + "---|" * len(CLASSES))
    for (section, cls), n in sorted(counts.items(), key=lambda kv: kv[0]):
        for k in CLASSES:
            total[k] += n[k]
        print("| %d | %s | %d | %s |" % (section, cls, sum(n.values()), " | ".join(str(n[k]) for k in CLASSES)))
    print("| | all | %d | %s |" % (sum(total.values()), " | ".join(str(total[k]) for k in CLASSES)))
    print("%d cases in %.0f s (seed %d%s)" % (len(cases), time.time() - t0, seed, ", quick" if "--quick" in args else ""))
    return 0 if total["ok"] == len(cases) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
