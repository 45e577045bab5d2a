#!/usr/bin/env bash
# Runs every libFuzzer target of a fuzz build (make fuzz; docs/fuzzing.md) for a set time each,
# under ASan + UBSan, starting from the kept seed corpus: the first half of the time with a
# memory limit (-rss_limit_mb / -malloc_limit_mb), the second half without one, both with
# -timeout (a capped run reports unbounded growth as out-of-memory and may stop it before it
# shows as a hang; an uncapped run lets a runaway loop show as the timeout it is).
# Usage: tools/run_fuzz.sh BUILD_DIR [SECONDS_PER_TARGET] [TARGET_NAME_FILTER]
# Exit 0 when no target found anything; else 1, with the crashing inputs in
# BUILD_DIR/fuzz/artifacts/<target>/ (copy each into eval/fuzz/crashers/<target>/ once
# fixed: the test suite then replays it).
set -uo pipefail
cd "$(dirname "$0")/.."
build=${1:?usage: tools/run_fuzz.sh BUILD_DIR [SECONDS] [FILTER]}
seconds=${2:-60}
filter=${3:-}
rss_mb=${FUZZ_RSS_MB:-2048}
root=$(pwd)
export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export LSAN_OPTIONS=suppressions=$root/tools/lsan.supp
failed=()
shopt -s nullglob
for binary in "$build"/fuzz/fuzz_*; do
  name=$(basename "$binary"); name=${name#fuzz_}
  [[ "$name" == replay_* ]] && continue
  [[ -n "$filter" && "$name" != *$filter* ]] && continue
  work="$build/fuzz/work/$name"; artifacts="$build/fuzz/artifacts/$name"
  mkdir -p "$work" "$artifacts"
  seeds="$root/eval/fuzz/corpus/$name"
  crashers="$root/eval/fuzz/crashers/$name"
  dirs=("$work"); [[ -d "$seeds" ]] && dirs+=("$seeds"); [[ -d "$crashers" ]] && dirs+=("$crashers")
  half=$(( (seconds + 1) / 2 ))
  for pass in capped uncapped; do
    if [[ $pass == capped ]]; then limit=$rss_mb; else limit=0; fi
    log="$build/fuzz/$name.$pass.log"
    echo "fuzz: $name for ${half}s ($pass: rss/malloc limit ${limit} MB, 0 = none; timeout 20 s)"
    if ! TMPDIR="$work/.." "$binary" -max_total_time="$half" -rss_limit_mb="$limit" \
        -malloc_limit_mb="$limit" -timeout=20 -print_final_stats=1 \
        -artifact_prefix="$artifacts/" "${dirs[@]}" >"$log" 2>&1; then
      echo "fuzz: $name FOUND something: $log, inputs in $artifacts/"
      failed+=("$name/$pass")
    fi
    grep -E "^stat::number_of_executed_units|^stat::peak_rss_mb" "$log" | tr '\n' ' '
    echo
  done
done
if [[ ${#failed[@]} -gt 0 ]]; then
  echo "fuzz: findings in ${failed[*]}"
  exit 1
fi
echo "fuzz: no finding"
