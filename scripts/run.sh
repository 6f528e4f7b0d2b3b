#!/usr/bin/env bash
# Install rtm into .venv and start the main job. Until the service lands this
# analyses the Puma pick-and-place example net; see README.md.
set -euo pipefail
cd "$(dirname "$0")/.."

python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e .

exec .venv/bin/rtm analyze nets/examples/puma_pick_and_place.json "$@"
