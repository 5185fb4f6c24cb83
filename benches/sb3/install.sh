#!/usr/bin/env bash
# Installs Stable-Baselines3, Gymnasium's MuJoCo environments and torch into a virtual
# environment for `cargo bench --bench versus_sb3` (default: ~/.cache/coachnet/sb3; override
# with SB3_VENV). About 3 GB, mostly torch and its libraries.
set -euo pipefail
venv="${SB3_VENV:-$HOME/.cache/coachnet/sb3}"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet "stable-baselines3>=2.3" "gymnasium[mujoco]>=1.0" torch
"$venv/bin/python" -c "import stable_baselines3, mujoco, torch; print('SB3', stable_baselines3.__version__, 'torch', torch.__version__, 'mujoco', mujoco.__version__)"
echo "installed in $venv"
