#!/usr/bin/env bash
# Parity with PyBullet, step by step: one action sequence from one initial state, in PyBullet
# and here under each physics setting, and how far each joint drifts apart after 1, 10, 20, 50
# and 100 steps.
#
#   bash benches/parity/install.sh
#   benches/parity/run.sh <env> <actions: a checkpoint, a run dir or a policy.json> <out dir> \
#     [episodes] [policy.json]
#
# <env> is hopper, walker2d or halfcheetah. The actions are an agent's own: `eval --trace`
# records them closed loop (a policy file, such as a zoo agent exported by
# benches/zoo/export_sb3.py, is imported first), then `open-loop` replays them under the env's
# preset (the paper's reset, so that PyBullet can be given the same initial state) with each
# setting below, and `pybullet_replay.py` replays them in PyBullet from the as-built trace's
# first observations. Prints a Markdown table: per setting, at each step, the median
# torso-pitch divergence (rad) / the mean over the joints of the median joint divergence
# (half-ranges), with the number of seeds still running in both. With a policy file as the
# fifth argument, a second table gives that policy's held-out failures and mean episode length
# here under each setting (50 episodes).
set -euo pipefail
env="$1"
source="$2"
out="$3"
episodes="${4:-20}"
policy="${5:-}"
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
python="${PARITY_VENV:-$HOME/.cache/coachnet/parity}/bin/python"
coachnet="${COACHNET:-${CARGO_TARGET_DIR:-$repo/target}/release/coachnet}"
case "$env" in
  hopper) feet=1; joints=thigh,leg,foot; file=hopper.xml ;;
  walker2d) feet=2; joints=thigh,leg,foot,thigh_left,leg_left,foot_left; file=walker2d.xml ;;
  halfcheetah) feet=6; joints=bthigh,bshin,bfoot,fthigh,fshin,ffoot; file=half_cheetah.xml ;;
  *) echo "env must be hopper, walker2d or halfcheetah, not $env" >&2; exit 2 ;;
esac
mkdir -p "$out"
checkpoint="$source"
if [[ "$source" == *.json ]]; then
  checkpoint="$out/source-checkpoint"
  rm -rf "$checkpoint"
  "$coachnet" import "$source" --out "$checkpoint" --config "$env" >/dev/null 2>&1
fi
"$coachnet" eval --checkpoint "$checkpoint" --episodes "$episodes" --trace "$out/closed-loop.jsonl" \
  >"$out/closed-loop.json"
robot="$repo/assets/robots/$env.toml"
# The file PyBullet's environment loads, shipped with the repo.
pybullet_file="$repo/assets/robots/reference/pybullet/$file"
# Each setting: a robot file (the built-in robot with one thing set to PyBullet's value) and
# config overrides.
sed 's/^damping = .*/damping = 0.0/' "$robot" >"$out/damping-0.toml"
sed 's/^friction = .*/friction = 0.8/' "$robot" >"$out/friction-0.8.toml"
sed 's/^damping = \(.*\)/damping = \1\narmature = 1.0/' "$robot" >"$out/armature-1.toml"
"$python" "$here/pybullet_inertia.py" --env "$env" --robot "$robot" \
  --out "$out/inertia-pybullet.toml" >/dev/null 2>"$out/pybullet-inertia.log" \
  || { cat "$out/pybullet-inertia.log" >&2; exit 1; }
sed 's/^damping = .*/damping = 0.0/' "$out/inertia-pybullet.toml" \
  >"$out/inertia-pybullet-damping-0.toml"
sed -e 's/^damping = .*/damping = 0.0/' -e 's/^friction = .*/friction = 0.8/' \
  "$out/inertia-pybullet.toml" >"$out/all-pybullet.toml"
"$python" "$here/pybullet_inertia.py" --env "$env" --robot "$robot" --mass --ranges \
  --out "$out/bodies-pybullet.toml" >/dev/null 2>>"$out/pybullet-inertia.log" \
  || { cat "$out/pybullet-inertia.log" >&2; exit 1; }
sed -e 's/^damping = .*/damping = 0.0/' -e 's/^friction = .*/friction = 0.8/' \
  "$out/bodies-pybullet.toml" >"$out/all-bodies-pybullet.toml"
# PyBullet leaves the HalfCheetah's front foot past its upper limit (-0.3 rad, its reset ~0):
# the same robot with that one range unenforced.
"$python" - "$out/all-bodies-pybullet.toml" "$out/all-bodies-pybullet-ffoot-free.toml" <<'EOF'
import re, sys
text = open(sys.argv[1]).read()
text = re.sub(r'(\[\[joints\]\]\nname = "ffoot"\n)', r'\1limited = false\n', text)
open(sys.argv[2], "w").write(text)
EOF
labels=("as built" "no joint damping (PyBullet's)" "friction 0.8 on every body, multiplied (PyBullet's)"
  "inertia as PyBullet reports it" "5 solver iterations (PyBullet's count)"
  "ground contact at 30 Hz (rapier: 60)" "ground contact at 120 Hz"
  "contacts observed a step late (PyBullet's order)"
  "PyBullet's inertia and damping"
  "PyBullet's damping, friction, inertia and iteration count together"
  "all of PyBullet's, contacts a step late too"
  "armature 1 on every joint (the MuJoCo file's)"
  "PyBullet's masses, centres of mass, inertias and joint ranges"
  "all of PyBullet's, with its masses, centres and ranges"
  "all of PyBullet's, its masses, centres and ranges, the front foot's range unenforced"
  "PyBullet's own file, read as PyBullet reads it"
  "Bullet's link damping, 0.04 (PyBullet's)"
  "PyBullet's own file read as PyBullet reads it, with all of PyBullet's and its link damping")
robots=("" "$out/damping-0.toml" "$out/friction-0.8.toml" "$out/inertia-pybullet.toml" "" "" ""
  "" "$out/inertia-pybullet-damping-0.toml" "$out/all-pybullet.toml" "$out/all-pybullet.toml"
  "$out/armature-1.toml" "$out/bodies-pybullet.toml" "$out/all-bodies-pybullet.toml"
  "$out/all-bodies-pybullet-ffoot-free.toml" "$pybullet_file" "" "$pybullet_file")
# Config overrides of each setting, space-separated.
extras=("" "" "env.friction_combine=multiply" "" "physics.solver_iterations=5" "physics.ground_contact_frequency=30"
  "physics.ground_contact_frequency=120" "env.contact_flags=previous_step" ""
  "physics.solver_iterations=5 env.friction_combine=multiply"
  "physics.solver_iterations=5 env.friction_combine=multiply env.contact_flags=previous_step" ""
  "" "physics.solver_iterations=5 env.friction_combine=multiply env.contact_flags=previous_step"
  "physics.solver_iterations=5 env.friction_combine=multiply env.contact_flags=previous_step"
  "env.mjcf_reading=pybullet" "env.link_damping=0.04"
  "env.mjcf_reading=pybullet env.link_damping=0.04 physics.solver_iterations=5 env.friction_combine=multiply env.contact_flags=previous_step")
# The last row is the HalfCheetah's alone.
if [ "$env" != halfcheetah ]; then
  unset 'labels[14]' 'robots[14]' 'extras[14]'
fi
settings_of() {
  sets=()
  [ -n "${robots[$1]}" ] && sets+=(--set "env.robot=\"${robots[$1]}\"")
  for extra in ${extras[$1]}; do sets+=(--set "$extra"); done
  return 0
}
for k in "${!labels[@]}"; do
  settings_of "$k"
  "$coachnet" open-loop --config "$env" "${sets[@]}" --actions "$out/closed-loop.jsonl" \
    --trace "$out/here-$k.jsonl" >"$out/here-$k.json"
done
"$python" "$here/pybullet_replay.py" --env "$env" --trace "$out/here-0.jsonl" \
  --out "$out/pybullet.jsonl" >/dev/null 2>"$out/pybullet.log" \
  || { cat "$out/pybullet.log" >&2; exit 1; }
echo "| setting | step 1 | step 10 | step 20 | step 50 | step 100 |"
echo "|---|---|---|---|---|---|"
for k in "${!labels[@]}"; do
  "$python" "$here/divergence.py" --reference "$out/pybullet.jsonl" --trace "$out/here-$k.jsonl" \
    --feet "$feet" --joints "$joints" --label "${labels[$k]}" --row
done
[ -z "$policy" ] && exit 0
echo
echo "| setting | the policy's failures, of 50 | its mean episode length |"
echo "|---|---|---|"
for k in "${!labels[@]}"; do
  settings_of "$k"
  rm -rf "$out/policy-$k"
  "$coachnet" import "$policy" --out "$out/policy-$k" --config "$env" "${sets[@]}" >/dev/null 2>&1
  "$coachnet" eval --checkpoint "$out/policy-$k" --episodes 50 >"$out/policy-$k.json"
  "$python" -c "import json,sys; r=json.load(open(sys.argv[1])); print('| %s | %d | %.1f |' % (sys.argv[2], r['failures'], r['mean_length']))" \
    "$out/policy-$k.json" "${labels[$k]}"
done
