#!/usr/bin/env bash
# Run `make test` (or the command given after N) N times in a row (default 3) while busy loops keep
# every core loaded, the way a shared CI machine can be; prints each run's status and duration, and
# stops at the first failure.
#   scripts/test_under_load.sh [N [command ...]]
#   scripts/test_under_load.sh 8 .venv/bin/python -m pytest -q tests/test_faults.py
set -u
runs=${1:-3}
shift $(( $# > 0 ? 1 : 0 ))
command=("$@")
[ ${#command[@]} -gt 0 ] || command=(make test)
cd "$(dirname "$0")/.."
cores=$(nproc)
pids=()
for _ in $(seq "$cores"); do
  python3 -c "while True: pass" &
  pids+=($!)
done
trap 'kill "${pids[@]}" 2>/dev/null' EXIT
echo "[load] $cores busy loop(s) on $cores core(s); ${command[*]} x $runs"
for i in $(seq "$runs"); do
  start=$(date +%s)
  "${command[@]}" > "test_under_load_$i.log" 2>&1
  status=$?
  echo "[load] run $i: exit $status in $(( $(date +%s) - start )) s ($(tail -n 1 "test_under_load_$i.log"))"
  [ "$status" -eq 0 ] || exit "$status"
done
