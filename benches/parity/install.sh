#!/usr/bin/env bash
# PyBullet, gym 0.26 (which pybullet_envs' environment classes need) and numpy in a virtual
# environment of their own, for benches/parity/*.py. setuptools below 80 still has the
# pkg_resources module that pybullet_envs imports.
set -euo pipefail
venv="${PARITY_VENV:-$HOME/.cache/coachnet/parity}"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install --quiet pybullet "gym==0.26.2" "setuptools<80" numpy
"$venv/bin/python" -c "import pybullet; print('pybullet', pybullet.getAPIVersion())"
