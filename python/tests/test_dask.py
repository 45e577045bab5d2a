"""skyreg.batch.run through a real Dask cluster on localhost: a `dask scheduler` and two
`dask worker` processes; equal to `skyreg batch`; a worker killed half way loses nothing and
nothing is written twice."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

import skyreg
from test_batch import assert_same, lines_of, reference, stable  # noqa: F401  (the reference fixture)

distributed = pytest.importorskip("distributed")

DASK = shutil.which("dask", path="/usr/bin") or shutil.which("dask")


@pytest.fixture
def cluster(tmp_path):
    if DASK is None:
        pytest.skip("no `dask` program (Debian python3-distributed)")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)  # workers import skyreg
    sched_file = tmp_path / "scheduler.json"
    procs = {}
    log = open(tmp_path / "dask.log", "w")
    procs["scheduler"] = subprocess.Popen(
        [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(sched_file)], stdout=log, stderr=log, env=env)
    deadline = time.time() + 60
    while not sched_file.exists() and time.time() < deadline:
        time.sleep(0.1)
    assert sched_file.exists(), (tmp_path / "dask.log").read_text()
    for name in ("w1", "w2"):
        procs[name] = subprocess.Popen(
            [DASK, "worker", "--scheduler-file", str(sched_file), "--nworkers", "1",
             "--nthreads", "1", "--no-nanny", "--no-dashboard", "--name", name, "--host", "127.0.0.1",
             "--local-directory", str(tmp_path / name)], stdout=log, stderr=log, env=env)
    client = distributed.Client(scheduler_file=str(sched_file), timeout=60)
    client.wait_for_workers(2, timeout=60)
    yield client, procs, tmp_path
    client.close()
    for p in procs.values():
        if p.poll() is None:
            p.terminate()
    for p in procs.values():
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
    log.close()


def test_dask_equals_the_cli_and_survives_a_killed_worker(cluster, night, reference):
    client, procs, tmp = cluster
    by_image, _ = reference
    out = tmp / "out"
    killed = []

    def progress(done, total, line):
        if done == 4 and not killed:  # half way through the first chains
            procs["w2"].send_signal(signal.SIGKILL)
            killed.append(done)

    lines = skyreg.batch.run(str(night / "manifest.txt"), out=out, client=client, chain_length=4,
                             progress=progress)
    assert killed
    assert len(lines) == len(by_image)
    written = lines_of(out)
    images = [l["image"] for l in written]
    assert len(images) == len(set(images)) == len(by_image)  # nothing lost, nothing twice
    for l in written:
        assert_same(stable(l), stable(by_image[l["image"]]))
    # Each surviving worker process loaded the catalogue once, for all its tasks.
    loads = client.run(lambda: len(__import__("skyreg.batch").batch._worker_catalogs))
    assert loads and all(n == 1 for n in loads.values()), loads
    # A rerun submits nothing and writes nothing.
    again = skyreg.batch.run(str(night / "manifest.txt"), out=out, client=client, chain_length=4)
    assert len(again) == len(by_image)
    assert len(lines_of(out)) == len(by_image)
