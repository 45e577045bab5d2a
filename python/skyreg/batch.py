"""Many frames: the batch run of `skyreg batch`, in this process or spread over Dask workers.

Both paths call the same library code (batch/batch.h): the same manifest reading, seed chains,
per-frame solve and JSON lines, so a Dask run writes the lines `skyreg batch` writes (timings
aside), and either can resume the other's output folder. docs/batch.md.

    import dask.distributed, skyreg
    client = dask.distributed.Client("tcp://scheduler:8786")
    lines = skyreg.batch.run("night.txt", client=client, out="results/")

One Dask task per frame; a frame seeded from the previous frame of its chain depends on that
frame's task (its result is passed as an argument), so chains run in order and different
chains in parallel. The driver (this process) writes every result as one line of
DIR/<name>.jsonl as it arrives; frames already in DIR/*.jsonl are not submitted. A worker that
dies loses only its running tasks, which the scheduler runs again elsewhere; each frame's line
is written once, by the driver, when its future completes. Each worker process loads the
catalogue once (a module-level cache) and solves with `threads_per_task` detection threads.
"""

import json
import os
import threading
import time

from . import _skyreg
from .catalog import default_catalog, Catalog, native as _native_catalog
from .solving import solve_options

_worker_catalogs = {}
_worker_lock = threading.Lock()


def options(chain_length=16, seed_max_move_deg=1.0, seed_pointing_tolerance_deg=0.25,
            seed_focal_tolerance=0.02, stars=False, threads=0, jobs=0, **solve):
    """BatchOptions (batch/batch.h); `solve` keywords as skyreg.solve's options (blind=True:
    frames not seeded are solved blind)."""
    o = _skyreg.BatchOptions()
    o.solve = solve_options(**solve)
    o.chain_length = chain_length
    o.seed_max_move_deg = seed_max_move_deg
    o.seed_pointing_tolerance_deg = seed_pointing_tolerance_deg
    o.seed_focal_tolerance = seed_focal_tolerance
    o.stars = stars
    o.threads = threads
    o.jobs = jobs
    o.check()
    return o


def frames(frames_or_manifest, chain_length=16, shard=(1, 1)):
    """Planned frames (dicts: image, camera, hints, index, chain, seed_from, rig) of a manifest
    path, a list of image paths / globs, or a list of frame dicts ({"image", "camera", "hints"},
    or {"rig": path} for a rig registered as one unit);
    shard (k, n) keeps whole chains as `skyreg batch --shard k/n` does."""
    if isinstance(frames_or_manifest, (str, os.PathLike)):
        path = os.fspath(frames_or_manifest)
        if os.path.isfile(path) and not _looks_like_image(path):
            listed = _skyreg.batch_read_manifest(path)
        else:
            listed = _skyreg.batch_frames_from_patterns([path])
    else:
        items = list(frames_or_manifest)
        if all(isinstance(x, (str, os.PathLike)) for x in items):
            listed = _skyreg.batch_frames_from_patterns([os.fspath(x) for x in items])
        else:
            listed = []
            for x in items:
                d = dict(x)
                if "rig" in d:  # a rig to register: {"rig": path}
                    path = os.path.abspath(os.fspath(d.pop("rig")))
                    d = {"image": path, "rig": True, "camera": "rig " + path, "hints": {}}
                d["image"] = os.path.abspath(os.fspath(d["image"]))
                d.setdefault("hints", {})
                listed.append(d)
    planned = _skyreg.batch_plan(listed, chain_length)
    k, n = shard
    return _skyreg.batch_select_shard(planned, k, n)


def _looks_like_image(path):
    with open(path, "rb") as f:
        head = f.read(16)
    return (head.startswith(b"SIMPLE  =") or head.startswith(b"\x89PNG") or head[:2] == b"\xff\xd8"
            or head[:4] in (b"II*\x00", b"MM\x00*"))


def read_results(out):
    """{absolute image path: line dict} of every complete line in out/*.jsonl."""
    return _skyreg.batch_read_results(os.fspath(out))


def _catalog_on_worker(catalog_path):
    with _worker_lock:
        key = catalog_path or ""
        if key not in _worker_catalogs:
            _worker_catalogs[key] = (default_catalog() if not key else Catalog(key))
        return _worker_catalogs[key]


def solve_frame(frame, previous, batch_options, catalog_path=None):
    """One frame's JSON line (text), seeded from `previous` (the previous frame's line: dict,
    JSON text, or None). Loads the catalogue once per process."""
    if isinstance(previous, str):
        previous = json.loads(previous)
    catalog = _catalog_on_worker(catalog_path)
    return _skyreg.batch_solve_frame(frame, previous, batch_options, _native_catalog(catalog))


def _task(frame, previous, option_fields, catalog_path):
    # Options travel as plain fields (pickle-safe); rebuilt on the worker.
    return solve_frame(frame, previous, options(**option_fields), catalog_path)


def run(frames_or_manifest, out, client=None, name=None, shard=(1, 1), catalog=None,
        threads_per_task=1, progress=None, **option_fields):
    """Solves every frame not yet in out/*.jsonl; returns the lines (dicts) of all the frames
    (already done and new), in manifest order.

    client: a dask.distributed.Client (None: solve here, one frame at a time, in order).
    name: the .jsonl file written (default "dask.jsonl" with a client, "python.jsonl" without).
    catalog: a catalogue file path (None: the default), loaded once per worker process.
    threads_per_task: detection threads of each task (1: one task per core on the workers).
    progress: called with (done, total, line) after each frame.
    option_fields: options() keywords (chain_length, seed_*, stars, and solve options).
    """
    if catalog is not None and not isinstance(catalog, (str, os.PathLike)):
        raise TypeError("catalog: give a catalogue file path (workers load it themselves)")
    catalog_path = os.fspath(catalog) if catalog is not None else None
    chain_length = option_fields.get("chain_length", 16)
    option_fields = dict(option_fields)
    option_fields.setdefault("num_threads", threads_per_task)
    options(**option_fields)  # checks the options here, before anything is submitted
    planned = frames(frames_or_manifest, chain_length=chain_length, shard=shard)
    os.makedirs(out, exist_ok=True)
    done = read_results(out)
    writer = _skyreg.ResultsWriter(os.path.join(os.fspath(out),
                                                name or ("dask.jsonl" if client else "python.jsonl")))
    by_index = {f["index"]: f for f in planned}
    todo = [f for f in planned if f["image"] not in done]
    total = len(todo)
    count = 0

    def finished(line_text):
        nonlocal count
        writer.append(line_text)
        line = json.loads(line_text)
        done[line["image"]] = line
        count += 1
        if progress:
            progress(count, total, line)

    if client is None:
        o = options(**option_fields)
        for f in todo:
            prev = _previous(f, by_index, done)
            finished(solve_frame(f, prev, o, catalog_path))
    else:
        from dask.distributed import as_completed
        futures = {}
        for f in planned:  # manifest order: a chain's previous frame is always submitted first
            if f["image"] in done:
                continue
            src = f["seed_from"]
            if src >= 0 and by_index[src]["image"] not in done:
                previous = futures[src]  # a dependency: runs after it, gets its line
            else:
                previous = _previous(f, by_index, done)
            futures[f["index"]] = client.submit(
                _task, f, previous, option_fields, catalog_path,
                key=f"skyreg-frame-{f['index']}-{abs(hash(f['image'])) % 10**12}", pure=False,
                retries=2)
        for future in as_completed(list(futures.values())):
            finished(future.result())
    return [done[f["image"]] for f in planned if f["image"] in done]


def _previous(frame, by_index, done):
    src = frame["seed_from"]
    if src < 0:
        return None
    return done.get(by_index[src]["image"])


def summary_table(lines):
    """The table `skyreg batch` prints: frames, solved, not solved by reason, median residual,
    time per frame."""
    return _skyreg.batch_summary_table(list(lines))
