#!/usr/bin/env bash
# Parity with PyBullet, step by step: one action sequence from one initial state, in PyBullet
# and here under each physics setting, and how far each joint drifts apart after 1, 10, 20, 50
# and 100 steps.
#
#   bash benches/parity/install.sh
#   benches/parity/run.sh <checkpoint or run dir of a hopper agent> <out dir> [episodes]
#
# The actions are the agent's own: `eval --trace` records them closed loop, then `open-loop`
# replays them under the `hopper` preset (the paper's reset, so that PyBullet can be given
# the same initial state) with each robot file below, and `pybullet_replay.py` replays them in
# PyBullet from the as-built trace's first observations. Prints one Markdown table: per
# setting, at each step, the median torso-pitch divergence (rad) / the mean over the joints of
# the median joint divergence (half-ranges), with the number of seeds still running in both.
set -euo pipefail
checkpoint="$1"
out="$2"
episodes="${3:-20}"
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
python="${PARITY_VENV:-$HOME/.cache/coachnet/parity}/bin/python"
coachnet="${COACHNET:-${CARGO_TARGET_DIR:-$repo/target}/release/coachnet}"
mkdir -p "$out"
"$coachnet" eval --checkpoint "$checkpoint" --episodes "$episodes" --trace "$out/closed-loop.jsonl" \
  >"$out/closed-loop.json"
robot="$repo/assets/robots/hopper.toml"
# Each setting as a robot file: the built-in Hopper with one thing set to PyBullet's value.
sed 's/^damping = .*/damping = 0.0/' "$robot" >"$out/damping-0.toml"
sed 's/^friction = .*/friction = 0.8/' "$robot" >"$out/friction-0.8.toml"
sed -e 's/^damping = .*/damping = 0.0/' -e 's/^friction = .*/friction = 0.8/' "$robot" \
  >"$out/damping-0-friction-0.8.toml"
settings=("as built" "no joint damping" "friction 0.8 on every body" "both")
files=("" "$out/damping-0.toml" "$out/friction-0.8.toml" "$out/damping-0-friction-0.8.toml")
for k in "${!settings[@]}"; do
  set_robot=()
  [ -n "${files[$k]}" ] && set_robot=(--set "env.robot=\"${files[$k]}\"")
  "$coachnet" open-loop --config hopper "${set_robot[@]}" --actions "$out/closed-loop.jsonl" \
    --trace "$out/here-$k.jsonl" >"$out/here-$k.json"
done
"$python" "$here/pybullet_replay.py" --env hopper --trace "$out/here-0.jsonl" \
  --out "$out/pybullet.jsonl" >/dev/null 2>"$out/pybullet.log" \
  || { cat "$out/pybullet.log" >&2; exit 1; }
echo "| setting | step 1 | step 10 | step 20 | step 50 | step 100 |"
echo "|---|---|---|---|---|---|"
for k in "${!settings[@]}"; do
  "$python" "$here/divergence.py" --reference "$out/pybullet.jsonl" --trace "$out/here-$k.jsonl" \
    --joints thigh,leg,foot --label "${settings[$k]}" --row
done
