#!/usr/bin/env bash
# Entry point of the local Viam module: viam-server runs `run.sh SOCKET_PATH [--log-level=...]`.
set -euo pipefail
cd "$(dirname "$0")"
./setup.sh
exec venv/bin/python -m handeye.viam "$@"
