#!/usr/bin/env bash
# `make bench`: runs every Google Benchmark binary built with -DSKYREG_BUILD_BENCHMARKS=ON, then
# the peer comparisons, which print ratios against the peer measured in the same run.
# Benchmarks measure and report; they never fail the build on a number.
# Usage: tools/run_benchmarks.sh BUILD_DIR   (BUILD_DIR/bench holds the binaries)
set -uo pipefail
build=${1:-build-bench}
status=0
for b in "$build"/bench/*_benchmark; do
  [ -x "$b" ] || continue
  printf '\n== %s\n' "$(basename "$b")"
  "$b" --benchmark_counters_tabular=true || status=1
done
printf '\n== skyreg bench detect (ours vs SEP on one 4608 x 3702 frame)\n'
"$build/skyreg" bench detect || status=1
printf '\n== skyreg bench solve (FITS to WCS vs astrometry.net solve-field, paper-orion cam_a)\n'
"$build/skyreg" bench solve || status=1
printf '\n== skyreg bench register (3 cameras from FITS vs solve-field on each, paper-orion)\n'
"$build/skyreg" bench register || status=1
printf '\n== skyreg bench blind (blind solves vs solve-field: real images + simulated frames, star lists, 24 Mpx)\n'
"$build/skyreg" bench blind || status=1
printf '\n== skyreg bench wide (all-sky, diagonal fisheye, meteor: hinted and blind vs solve-field, WCS vs truth above 5 deg)\n'
"$build/skyreg" bench wide || status=1
printf '\n== tools/latency_bench.py (per-solve latency: serve, astap_cli, solve-field drop-in, skyreg solve, astrometry.net)\n'
/usr/bin/python3 "$(dirname "$0")/latency_bench.py" "$build" || status=1
printf '\n== skyreg experiment identify --preset paper --frames 100 --mode starlist\n'
"$build/skyreg" experiment identify --preset paper --frames 100 --mode starlist || status=1
exit $status
