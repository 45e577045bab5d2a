#!/usr/bin/python3
"""Two builds of one command, alternately: `alternate_runs.py BEFORE AFTER PAIRS -- ARGS...`.

Runs `BEFORE ARGS` and `AFTER ARGS` once each untimed (warm page cache), then PAIRS pairs, the
order swapped every pair, each timed as a process (wall clock, and user + system CPU of the
child). Prints the medians of each and the median of the per-pair ratios after / before, the
figure docs/benchmarks.md and docs/startup.md quote. Exit codes of the runs are not judged
(a "not solved" run is timed like any other), but a run that exits 2 (an error) stops it."""

import resource
import statistics
import subprocess
import sys
import time


def run(exe, args):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    code = subprocess.run([exe] + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    wall = (time.perf_counter() - start) * 1000
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if code == 2:
        sys.exit(f"{exe} {' '.join(args)}: exit 2 (an error)")
    cpu = (after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime) * 1000
    return wall, cpu


def main():
    if len(sys.argv) < 5 or sys.argv[4] != "--":
        sys.exit(__doc__)
    exes, pairs, args = sys.argv[1:3], int(sys.argv[3]), sys.argv[5:]
    if pairs < 1:
        sys.exit("PAIRS must be at least 1")
    for exe in exes:
        run(exe, args)
    wall = {exe: [] for exe in exes}
    cpu = {exe: [] for exe in exes}
    for k in range(pairs):
        for exe in (exes if k % 2 == 0 else exes[::-1]):
            w, c = run(exe, args)
            wall[exe].append(w)
            cpu[exe].append(c)
    m = statistics.median
    for label, exe in zip(("before", "after"), exes):
        print(f"{label}: {exe}: wall {m(wall[exe]):.1f} ms, CPU {m(cpu[exe]):.1f} ms (median of {pairs})")
    rw = m([a / b for a, b in zip(wall[exes[1]], wall[exes[0]])])
    rc = m([a / b for a, b in zip(cpu[exes[1]], cpu[exes[0]]) if b > 0])
    print(f"after / before, median of the {pairs} per-pair ratios: wall {rw:.3f}, CPU {rc:.3f}")


if __name__ == "__main__":
    main()
