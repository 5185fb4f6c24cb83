#!/usr/bin/env bash
# Adds PyBullet and gym 0.26 (which pybullet_envs' environment classes need) to the virtual
# environment of benches/sb3/install.sh, for benches/zoo/*.py. setuptools below 80 still has
# the pkg_resources module that pybullet_envs imports.
set -euo pipefail
venv="${SB3_VENV:-$HOME/.cache/coachnet/sb3}"
[ -x "$venv/bin/python" ] || bash "$(dirname "$0")/../sb3/install.sh"
"$venv/bin/pip" install --quiet pybullet "gym==0.26.2" "setuptools<80"
"$venv/bin/python" -c "import pybullet, torch; print('pybullet', pybullet.getAPIVersion(), 'torch', torch.__version__)"
