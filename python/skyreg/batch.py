"""Many frames: the batch run of `skyreg batch`, in this process or spread over Dask workers.

Both paths call the same library code (batch/batch.h): the same manifest reading, seed chains,
per-frame solve and JSON lines, so a Dask run writes the lines `skyreg batch` writes (timings
aside), and either can resume the other's output folder. docs/batch.md.

    import dask.distributed, skyreg
    client = dask.distributed.Client("tcp://scheduler:8786")
    lines = skyreg.batch.run("night.txt", client=client, out="results/")

The scheduling is the library's (batch/batch.h RunBatch), not re-implemented here: without a
client, run() is one call of that batch (its chains, seeding, jobs and threads; the lines go
to DIR/<name>.jsonl as they finish); with a Dask client, one task per seed chain runs that same
batch over the chain on a worker (frames in order, each seeded from the previous one's line)
and returns the chain's lines, which the driver (this process) writes to DIR/<name>.jsonl as
each task completes. Chains already complete in DIR/*.jsonl are not submitted; a partly done
chain's task gets its done lines, which it skips and seeds from. A worker that dies loses its
running chains, which the scheduler runs again elsewhere; each frame's line is written once, by
the driver. Each worker process loads the catalogue once (a module-level cache) and solves with
`threads_per_task` threads.
"""

import json
import os
import threading
import time

from . import _skyreg
from .catalog import default_catalog, Catalog, native as _native_catalog
from .solving import solve_options

__all__ = ["run", "options", "frames", "read_results", "solve_frame", "summary_table"]

_worker_catalogs = {}
_worker_lock = threading.Lock()


def options(chain_length=16, seed_max_move_deg=1.0, seed_pointing_tolerance_deg=0.25,
            seed_focal_tolerance=0.02, stars=False, threads=0, jobs=0, **solve):
    """Batch options (batch/batch.h BatchOptions), checked.

    Parameters
    ----------
    chain_length : int, optional
        Frames per seed chain (1: no seeding).
    seed_max_move_deg : float, optional
        Largest move of the reported pointing between two frames for seeding, degrees.
    seed_pointing_tolerance_deg, seed_focal_tolerance : float, optional
        Pointing (degrees) and relative focal tolerances of a seeded solve.
    stars : bool, optional
        Keep each solve's star list in its line.
    threads, jobs : int, optional
        Thread budget and concurrent chains (0: hardware threads / the budget).
    **solve
        `skyreg.solve` options (blind=True: frames not seeded are solved blind).

    Returns
    -------
    skyreg._skyreg.BatchOptions
        The checked options.

    Raises
    ------
    InputError
        On a value out of range (naming the field).
    TypeError
        On an unknown solve option.
    """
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
    """The planned frames of a run (the library's manifest reader and chain planner).

    Parameters
    ----------
    frames_or_manifest : str, os.PathLike or list
        A manifest path, a list of image paths / globs, or a list of frame dicts
        ({"image", "camera", "hints"}, or {"rig": path} for a rig registered as one unit, or
        {"night": path, "attitude": "tied" or "free"} for a night of one fixed camera).
    chain_length : int, optional
        Frames per seed chain.
    shard : tuple of int, optional
        (k, n): whole chains, as `skyreg batch --shard k/n` keeps them.

    Returns
    -------
    list of dict
        image, camera, hints, index, chain, seed_from, rig, night_attitude of each frame, in
        manifest order.

    Raises
    ------
    InputError
        On a malformed manifest (naming the file and line) or a pattern matching nothing.
    """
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
                elif "night" in d:  # a night of one fixed camera: {"night": path, "attitude": ...}
                    path = os.path.abspath(os.fspath(d.pop("night")))
                    attitude = d.pop("attitude", "tied")
                    if attitude not in ("tied", "free") or d:
                        raise _skyreg.InputError(f"batch: a night entry is {{'night': path, 'attitude': "
                                                 f"'tied' or 'free'}}, got attitude {attitude!r} and {sorted(d)}")
                    d = {"image": path, "rig": True, "night_attitude": attitude, "camera": "night " + path,
                         "hints": {}}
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
    """The lines already written to a results folder.

    Parameters
    ----------
    out : str or os.PathLike
        The output folder (missing: no lines).

    Returns
    -------
    dict
        {absolute image path: line dict} of every complete line in out/*.jsonl.
    """
    return _skyreg.batch_read_results(os.fspath(out))


def _catalog_on_worker(catalog_path):
    with _worker_lock:
        key = catalog_path or ""
        if key not in _worker_catalogs:
            _worker_catalogs[key] = (default_catalog() if not key else Catalog(key))
        return _worker_catalogs[key]


def solve_frame(frame, previous, batch_options, catalog_path=None):
    """Solves one planned frame as the batch does (no output file).

    Parameters
    ----------
    frame : dict
        A planned frame (from `frames`).
    previous : dict, str or None
        The line of the frame it is seeded from (dict or JSON text), or None.
    batch_options : skyreg._skyreg.BatchOptions
        From `options`.
    catalog_path : str, optional
        A catalogue file (None: the default), loaded once per process.

    Returns
    -------
    str
        The frame's JSON line.

    Raises
    ------
    InputError
        On a bad frame dict or options; the frame's own problems are lines, not exceptions.
    """
    if isinstance(previous, str):
        previous = json.loads(previous)
    catalog = _catalog_on_worker(catalog_path)
    return _skyreg.batch_solve_frame(frame, previous, batch_options, _native_catalog(catalog))


def _chain_task(chain_frames, done_lines, option_fields, catalog_path, threads_per_task):
    # One seed chain on a Dask worker: the C++ batch runs it (in order, seeded, skipping the
    # frames in done_lines); its lines go back to the driver, which writes them.
    # Options travel as plain fields (pickle-safe); rebuilt on the worker.
    o = options(**option_fields)
    o.threads, o.jobs = threads_per_task, 1
    catalog = _catalog_on_worker(catalog_path)
    return list(_skyreg.batch_run(chain_frames, done_lines, o, _native_catalog(catalog), None,
                                  None))


def run(frames_or_manifest, out, client=None, name=None, shard=(1, 1), catalog=None,
        threads_per_task=1, progress=None, **option_fields):
    """Solves every frame not yet in out/*.jsonl with the C++ batch of `skyreg batch`.

    Without a client the whole run is one call of the library's batch (batch/batch.h
    RunBatch: the chains, their seeding, ``jobs`` concurrent chains of ``threads`` threads),
    here; with a Dask client each seed chain is one task that runs that library batch on a
    worker, and this process writes the lines each task returns. Either way the lines are
    those `skyreg batch` writes for the same manifest (timings aside), and either can resume
    the other's folder.

    Parameters
    ----------
    frames_or_manifest : str, os.PathLike or list
        A manifest path, image paths / globs, or frame dicts (see `frames`).
    out : str or os.PathLike
        The output folder; frames with a line in any out/*.jsonl are not solved again.
    client : dask.distributed.Client, optional
        None: run here (Ctrl-C raises KeyboardInterrupt after the running frames are written).
    name : str, optional
        The .jsonl file written (default "dask.jsonl" with a client, "python.jsonl" without).
    shard : tuple of int, optional
        (k, n): the chains of shard k of n, as ``skyreg batch --shard k/n``.
    catalog : str or os.PathLike, optional
        A catalogue file (None: the default), loaded once per (worker) process.
    threads_per_task : int, optional
        Threads of each Dask task (one chain at a time; 1: one task per core).
    progress : callable, optional
        Called as ``progress(done, total, line)`` after each new line.
    **option_fields
        `options` keywords: chain_length, seed_*, stars, threads, jobs (the local run's thread
        budget and concurrent chains, 0 = hardware threads) and the solve options.

    Returns
    -------
    list of dict
        The lines of every frame (already done and new), in manifest order.

    Raises
    ------
    InputError
        On a bad manifest or option (naming it), or when another run holds the output file.
    TypeError
        When `catalog` is not a path.
    KeyboardInterrupt
        On Ctrl-C in a local run; the lines written so far stay and a rerun resumes.
    """
    if catalog is not None and not isinstance(catalog, (str, os.PathLike)):
        raise TypeError("catalog: give a catalogue file path (workers load it themselves)")
    catalog_path = os.fspath(catalog) if catalog is not None else None
    chain_length = option_fields.get("chain_length", 16)
    o = options(**option_fields)  # checks the options here, before anything runs
    planned = frames(frames_or_manifest, chain_length=chain_length, shard=shard)
    os.makedirs(out, exist_ok=True)
    done = read_results(out)
    writer = _skyreg.ResultsWriter(os.path.join(os.fspath(out),
                                                name or ("dask.jsonl" if client else "python.jsonl")))
    total = sum(1 for f in planned if f["image"] not in done)
    count = 0

    def finished(line_text):
        nonlocal count
        line = json.loads(line_text)
        done[line["image"]] = line
        count += 1
        if progress:
            progress(count, total, line)

    if client is None:
        catalog_object = _native_catalog(_catalog_on_worker(catalog_path))
        _skyreg.batch_run(planned, {f["image"]: done[f["image"]] for f in planned
                                    if f["image"] in done}, o, catalog_object, writer, finished)
    else:
        from dask.distributed import as_completed
        chains = {}
        for f in planned:  # in manifest order, so each chain's frames stay in order
            chains.setdefault(f["chain"], []).append(f)
        futures = []
        for c, chain in chains.items():
            if all(f["image"] in done for f in chain):
                continue
            done_lines = {f["image"]: done[f["image"]] for f in chain if f["image"] in done}
            futures.append(client.submit(
                _chain_task, chain, done_lines, option_fields, catalog_path, threads_per_task,
                key=f"skyreg-chain-{c}-{abs(hash(chain[0]['image'])) % 10**12}", pure=False,
                retries=2))
        for future in as_completed(futures):
            for line_text in future.result():
                writer.append(line_text)
                finished(line_text)
    return [done[f["image"]] for f in planned if f["image"] in done]


def summary_table(lines):
    """The table `skyreg batch` prints at the end of a run.

    Parameters
    ----------
    lines : iterable of dict
        Result lines (as `run` returns them).

    Returns
    -------
    str
        Frames, solved, not solved by reason, median residual, time per frame.
    """
    return _skyreg.batch_summary_table(list(lines))
