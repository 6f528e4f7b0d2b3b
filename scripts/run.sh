#!/usr/bin/env bash
# Install rtm into .venv and start the main job: the service on
# http://127.0.0.1:8000/ with the example nets (the Puma pick-and-place demo
# among them), the simulated Puma 560 driver with its viser 3D scene on
# http://127.0.0.1:8080/, and the Puma PN Task Server. Extra arguments go to
# `rtm serve` (e.g. --port 8001, --data DIR, --no-robot).
set -euo pipefail
cd "$(dirname "$0")/.."

python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e .

exec .venv/bin/rtm serve "$@"
