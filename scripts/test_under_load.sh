#!/usr/bin/env bash
# Run `make test` N times in a row (default 3) while busy loops keep every core loaded, the way a
# shared CI machine can be; prints each run's status and duration, and stops at the first failure.
#   scripts/test_under_load.sh [N]
set -u
runs=${1:-3}
cd "$(dirname "$0")/.."
cores=$(nproc)
pids=()
for _ in $(seq "$cores"); do
  python3 -c "while True: pass" &
  pids+=($!)
done
trap 'kill "${pids[@]}" 2>/dev/null' EXIT
echo "[load] $cores busy loop(s) on $cores core(s); make test x $runs"
for i in $(seq "$runs"); do
  start=$(date +%s)
  make test > "test_under_load_$i.log" 2>&1
  status=$?
  echo "[load] run $i: exit $status in $(( $(date +%s) - start )) s ($(tail -n 1 "test_under_load_$i.log"))"
  [ "$status" -eq 0 ] || exit "$status"
done
