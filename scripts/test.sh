#!/usr/bin/env bash
# Install rtm with its test tools into .venv and run every check:
# ruff (lint + format), the DOM-free frontend core (node --test, when present)
# and the whole pytest suite (warnings are errors, strict markers).
set -euo pipefail
cd "$(dirname "$0")/.."

python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test]'

.venv/bin/ruff check .
.venv/bin/ruff format --check .
if [ -d frontend/tests ] && ls frontend/tests/*.test.mjs >/dev/null 2>&1; then
  node --test frontend/tests/
fi
.venv/bin/python -m pytest "$@"
