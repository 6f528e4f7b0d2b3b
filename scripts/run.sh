#!/usr/bin/env bash
# Install rtm into .venv and start the main job: the service on
# http://127.0.0.1:8000/ with the example nets (the Puma pick-and-place demo
# among them), the simulated Puma 560 driver with its viser 3D scene on
# http://127.0.0.1:8080/, and the Puma PN Task Server. Extra arguments go to
# `rtm serve` (e.g. --port 8001, --data DIR, --no-robot).
#
# The install is editable, so only a change of pyproject.toml (dependencies,
# entry points), of the C kernels it compiles (backend/analysis/*.c) or of the
# Python interpreter needs it again: it is skipped when .venv/.rtm-installed
# records the same pyproject.toml, C sources and Python.
set -euo pipefail
cd "$(dirname "$0")/.."

stamp="$(cat pyproject.toml backend/analysis/*.c | sha256sum | cut -d' ' -f1) $(python3 -c 'import sys; print(sys.version.split()[0])')"
if [ -x .venv/bin/rtm ] && [ "$(cat .venv/.rtm-installed 2>/dev/null)" = "$stamp" ]; then
    echo "rtm: .venv is current (pyproject.toml and the C kernels unchanged): starting"
else
    python3 -m venv .venv
    .venv/bin/python -m pip install --quiet --upgrade pip
    .venv/bin/python -m pip install --quiet -e .
    printf '%s' "$stamp" > .venv/.rtm-installed
fi

exec .venv/bin/rtm serve "$@"
