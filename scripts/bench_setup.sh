#!/usr/bin/env bash
# Times the set-up a user meets: a fresh clone of this repository's HEAD set up cold (a new .venv,
# every pinned wheel installed, the messages built), then again warm. Prints both and the venv's
# size. `make bench-setup` runs it; the clone is removed afterwards.
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
git clone --quiet "$PWD" "$work/clone"
cd "$work/clone"
# Set up as from a user's shell, not from inside this repository's venv.
unset VIRTUAL_ENV PYTHONPATH PYTHONHOME LD_LIBRARY_PATH
PATH=$(printf '%s' "$PATH" | tr ':' '\n' | grep -v "/.venv/bin$" | paste -sd: -)
ms() { echo $(($(date +%s%N) / 1000000)); }
start=$(ms)
bash scripts/setup.sh
cold=$(($(ms) - start))
start=$(ms)
bash scripts/setup.sh
warm=$(($(ms) - start))
.venv/bin/python -c "import rclpy, c4il_msgs.msg, c4il_sim, c4il_matcher, c4il_learner, mujoco, stable_baselines3, ray"
echo "set-up from a fresh clone: cold $((cold / 1000)) s, warm ${warm} ms, .venv $(du -sh .venv | cut -f1)"
