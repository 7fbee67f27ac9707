#!/usr/bin/env bash
# Prepare the local Viam module: ./venv with handeye[viam] at the versions pinned in
# constraints.txt. Installs once; again only when pyproject.toml or constraints.txt change.
set -euo pipefail
cd "$(dirname "$0")"

VENV=venv
MARKER="$VENV/.handeye-installed"
PYTHON="${PYTHON:-python3}"

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup.sh: creating $VENV with $PYTHON" >&2
  "$PYTHON" -m venv "$VENV"
fi

if [ ! -f "$MARKER" ] || [ pyproject.toml -nt "$MARKER" ] || [ constraints.txt -nt "$MARKER" ]; then
  echo "setup.sh: installing handeye[viam] into $VENV" >&2
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -c constraints.txt pip setuptools wheel >&2
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -c constraints.txt ".[viam]" >&2
  touch "$MARKER"
fi
