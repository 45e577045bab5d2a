#!/usr/bin/python3
"""Throughput benchmark (not a test: it times): frames per second and peak memory on this
machine for the paper's 17 Mpx frames (4608 x 3702, three 400 mm cameras), hinted and blind,
through `skyreg batch` (one process), skyreg.batch.run in-process, and through Dask
(LocalClusters of 1 worker x 2 threads and 2 workers x 1 thread).

    PYTHONPATH=build/python /usr/bin/python3 python/bench/throughput.py --exe build/skyreg \
        --work /tmp/skyreg-bench --exposures 4 [--blind] [--dask]

Prints one table row per configuration: frames, solved, wall s, frames/s, median solve ms (the
library's own total), median per-frame wall in its job, per-frame overhead beyond the solve
(image read, WCS fit, JSON), peak RSS, and (skyreg batch rows) process CPU per frame, which a
loaded machine inflates far less than wall time (Dask rows: the workers' CPU; the scheduler's
round trip of an empty task is printed under each). Say the machine load next to any figure you
quote (the load average is printed before and after).
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time


def paper_rig(exposures):
    """paper-orion with `exposures` exposures 30 s apart (the mount tracks: ~0.1 deg a frame)."""
    exe = ARGS.exe
    scen = subprocess.run([exe, "simulate", "--scenario", "paper-orion", "--out", ARGS.work + "/scen"],
                          capture_output=True, text=True, check=True)
    rig = json.load(open(os.path.join(ARGS.work, "scen", "input_rig.json")))
    mount = rig.pop("mount")
    rig.pop("time")
    rig["exposures"] = [{"name": f"e{i:02d}", "time": f"2016-12-07T15:{9 + (29 + 30 * i) // 60:02d}:{(29 + 30 * i) % 60:02d}Z",
                         "mount": dict(mount, az_deg=mount["az_deg"] + 0.1 * i)}
                        for i in range(exposures)]
    return rig


def frames_dir():
    d = os.path.join(ARGS.work, f"frames{ARGS.exposures}")
    manifest = os.path.join(d, "manifest.txt")
    if not os.path.exists(manifest):
        os.makedirs(d, exist_ok=True)
        json.dump(paper_rig(ARGS.exposures), open(os.path.join(d, "input.json"), "w"))
        subprocess.run([ARGS.exe, "simulate", "--rig", os.path.join(d, "input.json"), "--out", d],
                       check=True, capture_output=True)
        names = sorted(f for f in os.listdir(d) if f.endswith(".fits"))
        names.sort(key=lambda n: (n.rsplit("_", 1)[1], n))
        open(manifest, "w").write("".join(n + "\n" for n in names))
    return manifest


def lines_in(out):
    lines = []
    for n in sorted(os.listdir(out)):
        if n.endswith(".jsonl"):
            lines += [json.loads(l) for l in open(os.path.join(out, n)) if l.strip()]
    return lines


def row(label, lines, wall, rss_mb, cpu_s=float("nan")):
    solve = [l["result"]["timings_ms"]["total"] for l in lines if "result" in l and "timings_ms" in l["result"]]
    per = [l["time_ms"] for l in lines]
    solved = sum(l["solved"] for l in lines)
    over = statistics.median(p - s for p, s in zip(per, solve)) if solve else float("nan")
    print(f"{label:34s} {len(lines):4d} {solved:4d} {wall:8.2f} {len(lines) / wall:7.2f} "
          f"{statistics.median(solve) if solve else float('nan'):9.1f} {statistics.median(per):9.1f} "
          f"{over:8.1f} {rss_mb:8.0f} {1000 * cpu_s / len(lines):8.0f}", flush=True)


def cli(manifest, jobs, threads, blind, tag):
    out = os.path.join(ARGS.work, f"out-{tag}")
    subprocess.run(["rm", "-rf", out])
    args = ["/usr/bin/time", "-f", "%M %U %S", ARGS.exe, "batch", manifest, "--out", out, "--jobs", str(jobs),
            "--threads", str(threads), "--quiet"] + (["--blind"] if blind else [])
    t = time.perf_counter()
    p = subprocess.run(args, capture_output=True, text=True)
    wall = time.perf_counter() - t
    rss_kb, user_s, sys_s = p.stderr.strip().splitlines()[-1].split()
    rss_mb, cpu_s = int(rss_kb) / 1024, float(user_s) + float(sys_s)
    row(f"skyreg batch -j{jobs} -t{threads}{' blind' if blind else ''}{' (half)' if tag == 'half' else ''}",
        lines_in(out), wall, rss_mb, cpu_s)


def python_inprocess(manifest, blind):
    import skyreg
    out = os.path.join(ARGS.work, "out-py")
    subprocess.run(["rm", "-rf", out])
    skyreg.default_catalog()
    t = time.perf_counter()
    # One RunBatch call in this process (the CLI's batch): a budget of 2 threads, as
    # `skyreg batch --threads 2` (threads_per_task is the Dask tasks' setting).
    lines = skyreg.batch.run(manifest, out=out, threads=2, blind=blind) if blind else \
        skyreg.batch.run(manifest, out=out, threads=2)
    wall = time.perf_counter() - t
    row("skyreg.batch.run (in-process, 2 thr)", lines, wall,
        resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def worker_cpu_s():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def dask_run(manifest, blind, workers, threads):
    import skyreg
    from dask.distributed import Client, LocalCluster
    out = os.path.join(ARGS.work, f"out-dask{workers}")
    subprocess.run(["rm", "-rf", out])
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        # Warm the workers: import skyreg and load the catalogue once each (not timed).
        client.run(lambda: __import__("skyreg").default_catalog() and None)
        # The scheduler's own cost per task: 400 empty tasks through the same client.
        t = time.perf_counter()
        client.gather(client.map(lambda i: i, range(400), pure=False))
        per_task_ms = 1000 * (time.perf_counter() - t) / 400
        cpu0 = sum(client.run(worker_cpu_s).values())
        t = time.perf_counter()
        extra = {"blind": True} if blind else {}
        lines = skyreg.batch.run(manifest, out=out, client=client, threads_per_task=threads, **extra)
        wall = time.perf_counter() - t
        cpu_s = sum(client.run(worker_cpu_s).values()) - cpu0
        rss = client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    row(f"dask {workers} worker{'s' if workers > 1 else ''} x {threads} thr{' blind' if blind else ''}",
        lines, wall, max(rss.values()), cpu_s)
    print(f"    (scheduler round trip of an empty task: {per_task_ms:.2f} ms wall; worker CPU only in the CPU column)",
          flush=True)


def main():
    global ARGS
    p = argparse.ArgumentParser()
    p.add_argument("--exe", default="build/skyreg")
    p.add_argument("--work", default="/tmp/skyreg-bench")
    p.add_argument("--exposures", type=int, default=4, help="frames = 3 x exposures")
    p.add_argument("--blind", action="store_true")
    p.add_argument("--dask", action="store_true")
    p.add_argument("--python", action="store_true")
    p.add_argument("--linearity-only", action="store_true",
                   help="only skyreg batch -j2 -t2 on all the frames and on the first half")
    ARGS = p.parse_args()
    os.makedirs(ARGS.work, exist_ok=True)
    manifest = frames_dir()
    print("load:", open("/proc/loadavg").read().strip(), f"cores: {os.cpu_count()}")
    print(f"{'configuration':34s} {'n':>4s} {'ok':>4s} {'wall s':>8s} {'fr/s':>7s} {'solve ms':>9s} "
          f"{'frame ms':>9s} {'over ms':>8s} {'RSS MB':>8s} {'CPU ms/fr':>8s}")
    if not ARGS.linearity_only:
        cli(manifest, 1, 1, False, "j1t1")
        cli(manifest, 1, 2, False, "j1t2")
    cli(manifest, 2, 2, False, "j2t2")
    # Linearity: the first half of the frames (same cameras, same chains).
    names = [l for l in open(manifest) if l.strip()]
    half = manifest.replace(".txt", "-half.txt")
    open(half, "w").write("".join(names[: len(names) // 2]))
    cli(half, 2, 2, False, "half")
    if ARGS.blind:
        cli(manifest, 2, 2, True, "blind")
    if ARGS.python:
        python_inprocess(manifest, False)
    if ARGS.dask:
        dask_run(manifest, False, 1, 2)
        dask_run(manifest, False, 2, 1)
        if ARGS.blind:
            dask_run(manifest, True, 2, 1)
    print("load:", open("/proc/loadavg").read().strip())


if __name__ == "__main__":
    main()
