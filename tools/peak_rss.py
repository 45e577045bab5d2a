#!/usr/bin/python3
"""Peak RSS of `skyreg solve FILE` against the size of FILE (issue 24 section 2, docs/benchmarks.md).

Runs `SKYREG solve FILE [ARGS...]` RUNS times (default 5), each a fresh process, and prints for
each run the peak resident set size (wait4's ru_maxrss, the kernel's high-water mark, as
`/usr/bin/time -v` reports it) and the wall time, then the medians and the ratio of the median
peak to FILE's size. With --breakdown, one more run is sampled every 10 ms through
/proc/PID/smaps and the resident kB per mapping of the largest sample are printed: the anonymous
memory (the float image and the heap) and the file mappings (the binary, the shared libraries,
the catalogue and pattern-index caches, which the kernel maps in 2 MiB folios: one byte read
makes 2 MiB resident). With --before OTHER, OTHER (e.g. build-before/skyreg) runs alternately
with SKYREG (OTHER first in odd runs, second in even ones) and both medians are printed. With
--max-ratio R the exit status is 1 when SKYREG's median ratio exceeds R (issue 24's target is
2.5), so the script can serve as a check. By hand, not a ctest.

Usage: /usr/bin/python3 tools/peak_rss.py SKYREG FILE [--runs N] [--before OTHER] [--breakdown]
       [--max-ratio R] [-- SOLVE ARGS...]
Example: /usr/bin/python3 tools/peak_rss.py build/skyreg paper/cam_a.fits --breakdown -- --blind"""
import argparse
import collections
import os
import re
import statistics
import subprocess
import sys
import time


def run_once(command):
    start = time.monotonic()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.monotonic() - start
    code = os.waitstatus_to_exitcode(status)
    return usage.ru_maxrss, wall, code


def breakdown(command):
    """Resident kB per mapping at the largest of the 10 ms samples of one run."""
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    best_total, best = 0, collections.Counter()
    while process.poll() is None:
        try:
            text = open("/proc/%d/smaps" % process.pid).read()
        except OSError:
            break
        per, name, total = collections.Counter(), None, 0
        for line in text.splitlines():
            if re.match(r"^[0-9a-f]+-[0-9a-f]+ ", line):
                fields = line.split()
                name = fields[5] if len(fields) > 5 else "[anonymous]"
            elif line.startswith("Rss:"):
                kb = int(line.split()[1])
                per[name] += kb
                total += kb
        if total > best_total:
            best_total, best = total, per
        time.sleep(0.01)
    process.wait()
    return best_total, best


def main():
    argv = sys.argv[1:]
    extra = []
    if "--" in argv:
        extra = argv[argv.index("--") + 1:]
        argv = argv[:argv.index("--")]
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("skyreg")
    parser.add_argument("file")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--before", default="")
    parser.add_argument("--breakdown", action="store_true")
    parser.add_argument("--max-ratio", type=float, default=0.0)
    args = parser.parse_args(argv)
    file_kb = os.path.getsize(args.file) / 1024.0
    binaries = [args.skyreg] + ([args.before] if args.before else [])
    peaks = {b: [] for b in binaries}
    walls = {b: [] for b in binaries}
    for i in range(args.runs):
        order = binaries if i % 2 == 1 else binaries[::-1]
        for binary in order:
            peak_kb, wall, code = run_once([binary, "solve", args.file] + extra)
            peaks[binary].append(peak_kb)
            walls[binary].append(wall)
            print("run %d %s: peak RSS %d kB (%.2fx the file), wall %.3f s, exit %d"
                  % (i + 1, binary, peak_kb, peak_kb / file_kb, wall, code))
    ratio = 0.0
    for binary in binaries[::-1]:
        peak = statistics.median(peaks[binary])
        print("%s solve %s %s: file %.0f kB; median peak RSS %.0f kB = %.2fx the file; median wall %.3f s "
              "(%d runs; load average %.1f)" % (binary, args.file, " ".join(extra), file_kb, peak, peak / file_kb,
                                                statistics.median(walls[binary]), args.runs, os.getloadavg()[0]))
        ratio = peak / file_kb  # the last printed: SKYREG's
    command = [args.skyreg, "solve", args.file] + extra
    if args.breakdown:
        total, per = breakdown(command)
        print("resident at the largest 10 ms sample: %d kB" % total)
        for name, kb in per.most_common(12):
            print("  %8d kB  %s" % (kb, name))
    if args.max_ratio > 0 and ratio > args.max_ratio:
        print("FAIL: %.2fx exceeds --max-ratio %.2f" % (ratio, args.max_ratio))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
