"""`skyreg batch`: lines, resume after a kill, shards, seeding, and the Python in-process run."""

import json
import math
import os
import signal
import subprocess
import time

import pytest

import skyreg
from conftest import run_cli

# Fields that legitimately differ between two runs of the same frame.
VOLATILE = ("time_ms", "timings", "load_ms", "time_total_ms")


def stable(obj):
    """A line without its wall-clock fields."""
    if isinstance(obj, dict):
        return {k: stable(v) for k, v in obj.items() if k not in VOLATILE and not k.endswith("_ms")}
    if isinstance(obj, list):
        return [stable(v) for v in obj]
    return obj


def assert_same(a, b, path=""):
    """Two stable() lines equal, numbers to 1e-12 relative: every solved value of a rerun is the
    same to the last bit, but sigmas built on a linear-algebra library's threaded kernels
    (the covariance of the distortion model choice) may differ there by an ulp between runs."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert a.keys() == b.keys(), (path, sorted(set(a) ^ set(b)))
        for k in a:
            assert_same(a[k], b[k], f"{path}/{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), (path, len(a), len(b))
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300), (path, a, b)
    else:
        assert a == b, (path, a, b)


def lines_of(folder):
    out = []
    for name in sorted(os.listdir(folder)):
        if name.endswith(".jsonl"):
            with open(os.path.join(folder, name)) as f:
                out += [json.loads(l) for l in f if l.strip()]
    return out


@pytest.fixture(scope="module")
def reference(exe, night, tmp_path_factory):
    """One uninterrupted batch run of the night (2 jobs x 1 thread)."""
    out = tmp_path_factory.mktemp("ref")
    proc = run_cli(exe, "batch", night / "manifest.txt", "--out", out, "--jobs", "2", "--threads", "2",
                   "--chain-length", "4")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = lines_of(out)
    return {l["image"]: l for l in lines}, proc


def test_batch_solves_every_frame_once_with_a_summary(reference, night):
    by_image, proc = reference
    frames = [l for l in (night / "manifest.txt").read_text().splitlines() if l and not l.startswith("#")]
    assert sorted(by_image) == sorted(str(night / f) for f in frames)
    assert all(l["solved"] for l in by_image.values())
    assert "median rms residual" in proc.stdout and "solved" in proc.stdout
    # Plain log lines when stderr is not a terminal: one per frame.
    assert proc.stderr.count("[") >= len(frames)


def test_seeding_follows_cameras_and_stops_at_a_slew(reference):
    by_image, _ = reference
    lines = sorted(by_image.values(), key=lambda l: l["index"])
    cameras = {l["camera"] for l in lines}
    assert cameras == {"INSTRUME east", "INSTRUME west"}
    for l in lines:
        seed = l["seed"]
        if seed.get("seeded"):
            prev = by_image[seed["from"]]
            assert prev["camera"] == l["camera"] and prev["index"] < l["index"]
            assert seed["moved_deg"] < 1.0
    seeded = [l for l in lines if l["seed"].get("seeded")]
    # Chains of 4 over 8 frames per camera: frames 2-4 and 6-8 of each chain may be seeded, but
    # the 3 deg slew (exposure 6) breaks one: at least 8 seeded, at most 12.
    assert 8 <= len(seeded) <= 12, [l["seed"] for l in lines]
    moved = [l for l in lines if l["seed"].get("moved_deg", 0) > 1.0]
    assert moved and all(not l["seed"]["seeded"] for l in moved)


def test_resume_after_kill_redoes_nothing_and_gives_identical_lines(exe, night, reference, tmp_path):
    by_image, _ = reference
    out = tmp_path / "resumed"
    cmd = [exe, "batch", str(night / "manifest.txt"), "--out", str(out), "--jobs", "2",
           "--threads", "2", "--chain-length", "4"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    results = out / "results.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline:
        if results.exists() and results.read_text().count("\n") >= 5:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first = lines_of(out)
    assert 5 <= len(first) < len(by_image), len(first)
    # Cut the last line in half, as a kill in the middle of a write would.
    text = results.read_text()
    results.write_text(text + text.splitlines()[0][:40])
    proc2 = subprocess.run(cmd, capture_output=True, text=True)
    assert proc2.returncode == 0, proc2.stdout + proc2.stderr
    after = lines_of(out)
    images = [l["image"] for l in after]
    assert len(images) == len(set(images)) == len(by_image)  # nothing lost, nothing twice
    assert f"{len(first)} already done" in proc2.stdout
    for l in after:
        assert_same(stable(l), stable(by_image[l["image"]]))


def test_sigint_stops_cleanly_and_resumes(exe, night, reference, tmp_path):
    by_image, _ = reference
    out = tmp_path / "int"
    cmd = [exe, "batch", str(night / "manifest.txt"), "--out", str(out), "--jobs", "1",
           "--threads", "1", "--chain-length", "4"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    results = out / "results.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline and not (results.exists() and results.read_text().count("\n") >= 2):
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, stdout
    assert "INTERRUPTED" in stdout
    subprocess.run(cmd, capture_output=True, check=True)
    after = lines_of(out)
    assert sorted(l["image"] for l in after) == sorted(by_image)
    # --jobs 1 --threads 1: detection on one thread, as in the reference (1 thread per job).
    for l in after:
        assert_same(stable(l), stable(by_image[l["image"]]))


def test_shards_together_equal_the_whole(exe, night, reference, tmp_path):
    by_image, _ = reference
    out = tmp_path / "shards"
    for k in (1, 2, 3):
        run_cli(exe, "batch", night / "manifest.txt", "--out", out, "--jobs", "2", "--threads", "2",
                "--chain-length", "4", "--shard", f"{k}/3")
    names = sorted(os.listdir(out))
    assert names == ["results-1of3.jsonl", "results-2of3.jsonl", "results-3of3.jsonl"]
    after = lines_of(out)
    assert sorted(l["image"] for l in after) == sorted(by_image)
    for l in after:
        assert_same(stable(l), stable(by_image[l["image"]]))


def test_python_in_process_run_equals_the_cli(night, reference, tmp_path):
    by_image, _ = reference
    lines = skyreg.batch.run(str(night / "manifest.txt"), out=tmp_path, chain_length=4)
    assert len(lines) == len(by_image)
    for l in lines:
        assert_same(stable(l), stable(by_image[l["image"]]))
    assert "frames" in skyreg.batch.summary_table(lines)
    # A second run does nothing and returns the same lines.
    again = skyreg.batch.run(str(night / "manifest.txt"), out=tmp_path, chain_length=4)
    assert_same([stable(l) for l in again], [stable(l) for l in lines])
    assert sum(1 for _ in open(tmp_path / "python.jsonl")) == len(by_image)


def test_python_run_is_the_cli_batch_line_for_line(exe, night, reference, tmp_path):
    # The same manifest through `skyreg batch` and skyreg.batch.run (one RunBatch call with the
    # same jobs and threads) gives the same lines in the same per-chain order, timings aside.
    by_image, _ = reference
    lines = skyreg.batch.run(str(night / "manifest.txt"), out=tmp_path / "py", chain_length=4,
                             jobs=2, threads=2)
    written = lines_of(tmp_path / "py")
    assert len(written) == len(lines) == len(by_image)
    for l in written:
        ref = by_image[l["image"]]
        assert_same(stable(l), stable(ref))
        assert l["seed"] == ref["seed"] and l["chain"] == ref["chain"]
    assert sum(1 for l in written if l["seed"].get("seeded")) == sum(
        1 for l in by_image.values() if l["seed"].get("seeded")) > 0


def test_a_dask_chain_task_resumes_inside_its_chain(night, reference):
    # One chain as a Dask task runs it (the C++ batch over the chain): given the lines of its
    # first two frames, it solves only the others, seeded from the second, as the CLI did.
    by_image, _ = reference
    planned = skyreg.batch.frames(str(night / "manifest.txt"), chain_length=4)
    chain = [f for f in planned if f["chain"] == planned[0]["chain"]]
    assert len(chain) == 4
    done = {f["image"]: by_image[f["image"]] for f in chain[:2]}
    texts = skyreg.batch._chain_task(chain, done, {"chain_length": 4}, None, 1)
    got = [json.loads(t) for t in texts]
    assert [l["image"] for l in got] == [f["image"] for f in chain[2:]]
    for l in got:
        assert_same(stable(l), stable(by_image[l["image"]]))


def test_bad_manifest_and_usage(exe, tmp_path):
    bad = tmp_path / "m.txt"
    bad.write_text('{"image": "a.fits", "hint": {}}\n')
    proc = run_cli(exe, "batch", bad, "--out", tmp_path / "o", check=False)
    assert proc.returncode == 2 and "m.txt:1" in proc.stderr
    proc = run_cli(exe, "batch", tmp_path / "*.nothing", "--out", tmp_path / "o", check=False)
    assert proc.returncode == 2 and "no file matches" in proc.stderr
    proc = run_cli(exe, "batch", bad, "--out", tmp_path / "o", "--shard", "3/2", check=False)
    assert proc.returncode == 2


def test_unreadable_frame_is_a_line_not_a_crash(exe, night, tmp_path):
    m = tmp_path / "m.txt"
    m.write_text(f"{night / 'east_e00.fits'}\n{tmp_path / 'missing.fits'}\n")
    proc = run_cli(exe, "batch", m, "--out", tmp_path / "o")
    assert proc.returncode == 1
    lines = {l["image"]: l for l in lines_of(tmp_path / "o")}
    assert lines[str(tmp_path / "missing.fits")]["reason"] == "error"
    assert lines[str(night / "east_e00.fits")]["solved"]


def test_python_ctrl_c_raises_keyboard_interrupt_and_resumes(night, reference, tmp_path):
    by_image, _ = reference
    import sys
    out = tmp_path / "py"
    code = ("import skyreg, sys\n"
            f"skyreg.batch.run({str(night / 'manifest.txt')!r}, out={str(out)!r}, chain_length=4)\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True, env=env)
    results = out / "python.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline and not (results.exists() and results.read_text().count("\n") >= 2):
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode != 0 and "KeyboardInterrupt" in stderr, stderr
    first = lines_of(out)
    assert 2 <= len(first) < len(by_image)
    lines = skyreg.batch.run(str(night / "manifest.txt"), out=out, chain_length=4)
    written = lines_of(out)
    assert len(written) == len({l["image"] for l in written}) == len(by_image)
    for l in lines:
        assert_same(stable(l), stable(by_image[l["image"]]))


def test_a_rig_line_registers_the_rig(exe, small, tmp_path):
    m = tmp_path / "m.txt"
    m.write_text(f'{{"rig": "{small / "rig.json"}"}}\n{small / "small_e1.fits"}\n')
    proc = run_cli(exe, "batch", m, "--out", tmp_path / "o")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = {l["image"]: l for l in lines_of(tmp_path / "o")}
    rig = lines[str(small / "rig.json")]
    assert rig["solved"] and rig["rig"] and len(rig["registration"]["views"]) == 2
    assert lines[str(small / "small_e1.fits")]["solved"]
    # The same through Python, with the rig given as a dict entry.
    py = skyreg.batch.run([{"rig": str(small / "rig.json")}], out=tmp_path / "p")
    assert py[0]["solved"]
    # The same library call on one thread both times: the same joint fit to rounding.
    assert py[0]["rms_residual_px"] == pytest.approx(rig["rms_residual_px"], rel=1e-9)
    assert py[0]["identified"] == rig["identified"]


def test_a_night_line_calibrates_one_model(exe, small, tmp_path):
    # small-test's one camera over its two exposures as a night (free: its mount moved), through
    # `skyreg batch` and skyreg.batch.run; the model's focal length against the simulator's truth.
    m = tmp_path / "m.txt"
    m.write_text(f'{{"night": "{small / "rig.json"}", "attitude": "free"}}\n')
    proc = run_cli(exe, "batch", m, "--out", tmp_path / "o")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (line,) = lines_of(tmp_path / "o")
    assert line["solved"] and line["night"]["attitude"] == "free", line.get("reason")
    assert line["night"]["summary"]["solved"] == 2
    truth = json.loads((small / "small_e1.truth.json").read_text())
    fx = line["night"]["camera"]["estimates"]["fx_px"]["value"]
    # 0.1 %: the joint focal length is good to ~0.005 % (test_night.py)
    assert abs(fx / truth["camera"]["fx_px"] - 1) < 1e-3, (fx, truth["camera"]["fx_px"])
    py = skyreg.batch.run([{"night": str(small / "rig.json"), "attitude": "free"}], out=tmp_path / "p")
    assert py[0]["solved"] and py[0]["identified"] == line["identified"]
    with pytest.raises(skyreg.InputError, match="night"):
        skyreg.batch.run([{"night": str(small / "rig.json"), "attitude": "often"}], out=tmp_path / "q")


# Issue 23 section 3: a folder of JPEGs without lens hints (no pixel size, so a blind solve
# knows the focal length in pixels only) used to fail every frame after a solved one with
# "no focal length", even with --blind. Truth: astrometry.net's solutions of the same images.
REAL = os.environ.get("SKYREG_SHARED_DATA_DIR", os.path.join(os.path.dirname(__file__), "..", "..",
                                                             "..", "shared", "data"))
JPEGS = ["orion2.jpg", "orion_belt.jpg", "orion_trees.jpg"]


@pytest.mark.parametrize("blind", [False, True], ids=["auto", "blind"])
def test_jpegs_without_lens_hints_solve_after_a_solved_frame(exe, tmp_path, blind):
    src = os.path.join(REAL, "real", "images", "cedar-solve")
    table = os.path.join(REAL, "real", "astrometry-net-solutions.tsv")
    if not all(os.path.exists(os.path.join(src, j)) for j in JPEGS) or not os.path.exists(table):
        pytest.skip("the real images of ../shared/data are absent")
    truth = {}
    with open(table) as f:
        for line in f:
            cols = line.rstrip("\n").split("\t")
            if cols[0].startswith("images/cedar-solve/") and cols[1] == "yes":
                truth[os.path.basename(cols[0])] = (float(cols[4]), float(cols[5]))
    folder = tmp_path / "jpegs"
    folder.mkdir()
    for j in JPEGS:
        os.symlink(os.path.join(src, j), folder / j)
    out = tmp_path / "out"
    args = ["batch", *[folder / j for j in JPEGS], "--out", out, "--quiet"] + (["--blind"] if blind else [])
    proc = run_cli(exe, *args)
    lines = {os.path.basename(l["image"]): l for l in lines_of(out)}
    assert sorted(lines) == sorted(JPEGS), proc.stderr
    for name, line in lines.items():
        assert "error" not in line, (name, line.get("error"))
        assert line["solved"], (name, line["reason"])
        # Not seeded: the blind solutions have no focal length in mm to seed a hinted solve.
        assert not line["seed"]["seeded"], line["seed"]
        # The boresight (through the fitted principal point) against astrometry.net's field
        # centre: within 0.5 deg of a 10 deg field (a wrong solution is degrees away).
        ra, dec = truth[name]
        att = line["result"]["attitude"]
        cos_dec = math.cos(math.radians(dec))
        assert math.hypot(((att["ra_deg"] - ra + 180) % 360 - 180) * cos_dec, att["dec_deg"] - dec) < 0.5, \
            (name, att["ra_deg"], att["dec_deg"], ra, dec)
    assert proc.returncode == 0
    # The first frame of the chain has no previous frame; the others say why they were not seeded.
    reasons = sorted(l["seed"]["why_not"] for l in lines.values())
    assert sum("focal length" in r for r in reasons) == len(JPEGS) - 1, reasons


def test_a_bad_previous_line_costs_only_the_seed(night):
    """A damaged previous line (a quaternion that is text) seeds nothing and the frame solves."""
    frames = skyreg.batch.frames(str(night / "manifest.txt"))
    first, second = frames[0], next(f for f in frames if f["seed_from"] == frames[0]["index"])
    options = skyreg.batch.options()
    good = json.loads(skyreg.batch.solve_frame(first, None, options))
    assert good["solved"]
    bad = json.loads(json.dumps(good))
    bad["result"]["attitude"]["cam_from_icrs"] = {"w": "one", "x": 0, "y": 0, "z": 0}
    line = json.loads(skyreg.batch.solve_frame(second, bad, options))
    assert line["solved"] and "error" not in line
    assert not line["seed"]["seeded"] and line["seed"]["why_not"].startswith("bad seed"), line["seed"]
    assert "cam_from_icrs" in line["seed"]["why_not"]
    # The same frame seeded from the good line is seeded.
    assert json.loads(skyreg.batch.solve_frame(second, good, options))["seed"]["seeded"]
