#!/usr/bin/env bash
# The same policy in both simulators: rl-baselines3-zoo's trained PPO agents for the PyBullet
# locomotion tasks, exported to coachnet's policy format, evaluated on 50 episodes in PyBullet
# (benches/zoo/pybullet_eval.py) and on the 50 held-out seeds here (`coachnet import` then
# `coachnet eval`). Prints one line per environment: return, forward distance (m) and failures.
#
#   benches/zoo/install.sh
#   git clone --depth 1 https://github.com/DLR-RM/rl-trained-agents /tmp/rl-trained-agents
#   benches/zoo/transfer.sh /tmp/rl-trained-agents runs/zoo-transfer
set -euo pipefail
agents="$1"
out="$2"
here="$(cd "$(dirname "$0")" && pwd)"
python="${SB3_VENV:-$HOME/.cache/coachnet/sb3}/bin/python"
coachnet="${COACHNET:-${CARGO_TARGET_DIR:-target}/release/coachnet}"
mkdir -p "$out"
summary() {
  "$python" - "$1" "$2" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
d = r.get("mean_distance", r.get("mean_forward_distance"))
print("%9s: return %8.1f  distance %6.2f m  failures %2d of %d  mean length %6.1f"
      % (sys.argv[2], r["mean_return"], d, r["failures"], r["episodes"], r["mean_length"]))
PY
}
for env in Hopper Walker2D HalfCheetah; do
  name="$(echo "$env" | tr '[:upper:]' '[:lower:]')"
  dir="$agents/ppo/${env}BulletEnv-v0_1"
  "$python" "$here/export_sb3.py" --model "$dir/${env}BulletEnv-v0.zip" \
    --vecnormalize "$dir/${env}BulletEnv-v0/vecnormalize.pkl" --time-feature --env "$name" \
    --source "rl-trained-agents ppo/${env}BulletEnv-v0_1" --out "$out/$name.json" >/dev/null
  "$python" "$here/pybullet_eval.py" --policy "$out/$name.json" --episodes 50 2>/dev/null \
    | sed -n '/^{/,$p' >"$out/$name-pybullet.json"
  rm -rf "$out/$name-checkpoint"
  "$coachnet" import "$out/$name.json" --out "$out/$name-checkpoint" 2>/dev/null
  "$coachnet" eval --checkpoint "$out/$name-checkpoint" --episodes 50 >"$out/$name-coachnet.json"
  echo "$name (zoo PPO, trained in PyBullet)"
  summary "$out/$name-pybullet.json" pybullet
  summary "$out/$name-coachnet.json" coachnet
done
