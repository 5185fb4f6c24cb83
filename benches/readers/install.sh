#!/usr/bin/env bash
# A Python environment with NumPy and scikit-learn for readers.py, outside the clone.
set -euo pipefail
venv="${READERS_VENV:-$HOME/.cache/coachnet/readers}"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --upgrade pip
"$venv/bin/pip" install --quiet numpy scikit-learn
"$venv/bin/python" -c 'import sklearn; print("scikit-learn", sklearn.__version__, "in", "'"$venv"'")'
